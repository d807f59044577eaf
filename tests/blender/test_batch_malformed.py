"""The batch command inside Blender on every malformed and oddly formed BVH file of
``tests/fixtures/malformed_bvh.py``: the numpy path's verdict on each, never a traceback.

- A file the core reader rejects: exit status 2 and one error line naming the file (its path
  as given), the same message as the numpy command line prints.
- A file the core reader accepts (a byte-order mark, CR line ends, glued braces, frames over
  several lines, Latin-1 or UTF-8 joint names, Frame Time 0, deep and wide hierarchies):
  paired with a take of the same skeleton, exit status 0 and an average; paired with
  ``sample_bvh/take_00.bvh``, the numpy path's verdict (an average, or one line saying the
  skeleton differs).
"""
import json
import re
import warnings
from pathlib import Path

import pytest

from tests.data_paths import import_or_require  # noqa: E402

bpy = import_or_require("bpy", "BPY")

from addon import cli  # noqa: E402
from addon.blender import batch  # noqa: E402
from addon.core import bvh  # noqa: E402
from addon.core.options import AverageOptions  # noqa: E402
from tests.fixtures import malformed_bvh  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
GOOD = REPO / "sample_bvh" / "take_00.bvh"
OTHER = REPO / "sample_bvh" / "take_01.bvh"
FAST = {"iterations": 1, "window": 0}
OPTIONS = AverageOptions.from_mapping(FAST)
CLI_FAST = ["--iterations", "1", "--window", "0", "--quiet"]


def _base(path):
    if not path.is_file():
        pytest.fail(f"sample take missing: {path}")
    return path.read_bytes()


MALFORMED = malformed_bvh.malformed_cases(GOOD.read_bytes()) if GOOD.is_file() else []
TOLERATED = malformed_bvh.tolerated_cases(GOOD.read_bytes()) if GOOD.is_file() else []
TOLERATED_OTHER = dict(malformed_bvh.tolerated_cases(OTHER.read_bytes())) if OTHER.is_file() else {}


def _reader_verdict(path):
    """None when the core reader accepts the file, else its one-line error."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            bvh.read_bvh(path)
    except bvh.BvhError as exc:
        return str(exc)
    return None


def _errors(text):
    """The error lines of a run, without the command's prefix."""
    out = []
    for line in text.splitlines():
        m = re.match(r"^(?:\[average-actions\] |average-actions: )error: (.*)$", line)
        if m:
            out.append(m.group(1))
    return out


def _numpy_verdict(inputs, out, capfd):
    """(exit status, error lines) of the numpy command line on ``inputs``."""
    capfd.readouterr()
    status = cli.main([*map(str, inputs), "-o", str(out), "--runner", "numpy", *CLI_FAST])
    return status, _errors(capfd.readouterr().err)


def _batch(inputs, out, capfd):
    capfd.readouterr()
    status = batch.run_batch(inputs, out, OPTIONS, quiet=True)
    captured = capfd.readouterr()
    text = captured.out + captured.err
    assert "Traceback" not in text, text[-2000:]
    return status, _errors(captured.err)


def test_every_case_is_here():
    assert len(MALFORMED) > 100 and len(TOLERATED) >= 10
    assert {"same_bom", "latin1_joint_name", "same_glued_braces", "same_frames_split_over_lines",
            "frame_time_zero"} <= {n for n, _ in TOLERATED}
    assert {"one_rotation_channel", "two_rotation_channels", "offset_1e308"} <= {n for n, _ in MALFORMED}


@pytest.mark.parametrize("name,data", MALFORMED, ids=[n for n, _ in MALFORMED])
def test_rejected_file_is_one_line_naming_it(clean, tmp_path, capfd, name, data):
    bad = tmp_path / f"{name}.bvh"
    bad.write_bytes(data)
    reason = _reader_verdict(bad)
    assert reason is not None, f"{name}: the core reader accepts it (move it to the tolerated cases)"
    out = tmp_path / "out"
    status, errors = _batch([GOOD, bad], out, capfd)
    assert status == 2
    assert len(errors) == 1 and str(bad) in errors[0], errors
    assert errors[0] == reason
    assert not out.exists()
    # the numpy command line says the same
    np_status, np_errors = _numpy_verdict([GOOD, bad], tmp_path / "out_numpy", capfd)
    assert (np_status, np_errors) == (status, errors)


def _check_average(out, first, labels):
    for f in ("average.bvh", "average.blend", "metrics.json"):
        assert (out / f).is_file(), f
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["takes"] == labels
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bvh.BvhWarning)
        back = bvh.read_bvh(out / "average.bvh")
        data = bvh.read_bvh(first)
    assert back.joint_names == data.joint_names  # every joint, in the file's order
    assert back.n_frames == metrics["frames"]


@pytest.mark.parametrize("name,data", TOLERATED, ids=[n for n, _ in TOLERATED])
def test_accepted_file_is_averaged(clean, tmp_path, capfd, name, data):
    odd = tmp_path / "a" / f"{name}.bvh"
    odd.parent.mkdir()
    odd.write_bytes(data)
    assert _reader_verdict(odd) is None, f"{name}: the core reader rejects it"

    # paired with the sample take: the numpy path's verdict, word for word
    out = tmp_path / "out"
    status, errors = _batch([GOOD, odd], out, capfd)
    np_status, np_errors = _numpy_verdict([GOOD, odd], tmp_path / "out_numpy", capfd)
    assert (status, errors) == (np_status, np_errors)
    if name.startswith("same_") or name == "frame_time_zero":
        assert (status, errors) == (0, [])
        _check_average(out, GOOD, [GOOD.name, odd.name])
        return
    assert status == 2 and len(errors) == 1, errors
    assert errors[0].startswith(f"{odd}: skeleton differs from {GOOD}: "), errors
    assert not out.exists()

    # paired with a take of its own skeleton (the same oddity made from another take)
    partner = tmp_path / "b" / f"{name}.bvh"
    partner.parent.mkdir()
    partner.write_bytes(TOLERATED_OTHER.get(name, data))
    status, errors = _batch([odd, partner], out, capfd)
    assert (status, errors) == (0, [])
    _check_average(out, odd, [f"a/{name}.bvh", f"b/{name}.bvh"])


def test_quiet_leaves_out_blender_s_own_lines(tmp_path, capfd):
    capfd.readouterr()
    assert batch.run_batch([GOOD, OTHER], tmp_path / "quiet", OPTIONS, quiet=True) == 0
    quiet = capfd.readouterr()
    assert (tmp_path / "quiet" / "average.blend").is_file()
    assert "Saved" not in quiet.out and len(quiet.err.splitlines()) == 1  # what it wrote, only
    assert batch.run_batch([GOOD, OTHER], tmp_path / "loud", OPTIONS) == 0
    loud = capfd.readouterr()
    assert "wrote average.blend" in loud.err and "averaged 2 takes" in loud.err
