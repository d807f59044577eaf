"""Every setting is declared once: the command line shows the core's defaults, choices and
ranges (the Blender properties are checked against the same declarations in
tests/blender/test_properties.py)."""
import argparse

import pytest

from addon import cli
from addon.core.options import AverageOptions, CompareOptions, OptionError, RenderOptions, settings_of


def _actions():
    return {a.dest: a for a in cli.build_parser()._actions}


def test_defaults_and_choices_come_from_the_options():
    actions = _actions()
    for cls in (AverageOptions, RenderOptions):
        for name, (s, default, _kind) in settings_of(cls).items():
            if s.cli == "":
                continue
            a = actions[name]
            # the averaging settings are set only where given (--paper fills the others); their
            # defaults come from AverageOptions itself (test_paper_flag_gives_the_papers_settings)
            assert a.default == (argparse.SUPPRESS if cls is AverageOptions else default), name
            if s.choices:
                assert tuple(a.choices) == s.values, name
            if isinstance(default, bool):
                assert ("(default: do)" if default else "(default: off)") in a.help, name
            else:
                assert str(default if default is not None else s.none_label) in a.help, name


def test_parsed_defaults_are_the_core_defaults(tmp_path):
    args = cli.build_parser().parse_args(["a.bvh", "b.bvh", "-o", str(tmp_path)])
    avg, render, kinds, frames = cli.options_from_args(args)
    assert avg == AverageOptions().validated()
    assert render == RenderOptions().validated()
    assert kinds is None and frames is None


@pytest.mark.parametrize("flag,value", [("--iterations", "-1"), ("--band", "0"), ("--band", "1.5"),
                                        ("--seed", "-1"), ("--window-seconds", "-0.1"),
                                        ("--threads", "x"), ("--samples", "5000"), ("--starts", "0"),
                                        ("--starts", "many")])
def test_ranges_come_from_the_options(flag, value, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.build_parser().parse_args(["a.bvh", "-o", "out", flag, value])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert flag in err


def test_starts_auto_is_the_word_of_none(tmp_path):
    args = cli.build_parser().parse_args(["a.bvh", "-o", str(tmp_path), "--starts", "auto", "--budget", "2"])
    avg = cli.options_from_args(args)[0]
    assert avg.starts is None and avg.budget == 2.0
    assert AverageOptions(starts="auto").validated().starts is None


def test_validation_names_the_setting():
    with pytest.raises(OptionError, match="^band: "):
        AverageOptions(band=0.0).validated()
    with pytest.raises(OptionError, match="^mode: "):
        AverageOptions(mode="sideways").validated()
    with pytest.raises(OptionError, match="unknown setting"):
        AverageOptions().replace(nonsense=1)


def test_window_seconds_and_frames():
    assert AverageOptions().window_frames(100) == 10  # the paper's 10 frames at 100 Hz
    assert AverageOptions().window_frames(30) == 3
    assert AverageOptions(window=7).window_frames(30) == 7  # frames win when given
    assert AverageOptions.paper().validated().window_frames(30) == 10


def test_paper_flag_gives_the_papers_settings(tmp_path):
    args = cli.build_parser().parse_args(["a.bvh", "b.bvh", "-o", str(tmp_path), "--paper"])
    assert cli.options_from_args(args)[0] == AverageOptions.paper().validated()
    args = cli.build_parser().parse_args(["a.bvh", "b.bvh", "-o", str(tmp_path), "--paper", "--iterations", "7"])
    assert cli.options_from_args(args)[0] == AverageOptions.paper(iterations=7).validated()
    # an option given keeps its value even where it is the usual default (here all of them are)
    usual = AverageOptions()
    given = ["--step", str(usual.step), "--tolerance", str(usual.tolerance), "--cost", usual.cost,
             "--levels", str(usual.levels), "--window-seconds", str(usual.window_seconds)]
    for argv in (["--paper", *given], [*given, "--paper"]):
        args = cli.build_parser().parse_args(["a.bvh", "b.bvh", "-o", str(tmp_path), *argv])
        assert cli.options_from_args(args)[0] == AverageOptions.paper(
            step=usual.step, tolerance=usual.tolerance, cost=usual.cost, levels=usual.levels,
            window_seconds=usual.window_seconds).validated()
    from addon.dataset import build_parser as dataset_parser

    parser = dataset_parser()
    cli.add_averaging(parser)
    args = parser.parse_args(["root", "-o", str(tmp_path), "--paper", "--cost", usual.cost])
    assert cli.average_options(args) == AverageOptions.paper(cost=usual.cost).validated()
    args = parser.parse_args(["root", "-o", str(tmp_path)])
    assert cli.average_options(args) == usual.validated()


def test_settings_doc_shows_the_settings_as_declared():
    import importlib.util
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    spec = importlib.util.spec_from_file_location("settings_table", root / "tools" / "settings_table.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    doc = (root / "docs" / "SETTINGS.md").read_text(encoding="utf-8")
    assert mod.in_doc(doc) == mod.tables(), \
        "docs/SETTINGS.md's settings tables differ: run `python tools/settings_table.py --write`"
    for cls in (AverageOptions, RenderOptions, CompareOptions):
        for name, (s, _default, _kind) in settings_of(cls).items():
            assert f"| {s.help} |" in doc, name  # every declared setting has its row


def test_usage_errors_are_one_line_and_help_shows_ranges(capsys):
    from addon import cli

    with pytest.raises(SystemExit) as exc:
        cli.build_parser().parse_args(["a.bvh", "-o", "out", "--starts", "0"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.strip().splitlines() == [
        "average-actions: error: argument --starts: 0 is out of range (expected > 0 and <= 10) (see --help)"]
    text = cli.build_parser().format_help()
    assert "> 0 and <= 10" in " ".join(text.split())  # --starts (or auto)
    assert ">= 0 and <= 1024" in " ".join(text.split())  # --threads
