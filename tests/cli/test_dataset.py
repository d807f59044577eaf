"""``python -m addon.cli dataset``: groups, the index, resuming, failures, interruption, and the
same results on every path (single runs, the local pool, a dask LocalCluster)."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from addon import cli
from addon.dataset import COLUMNS, find_groups
from addon.outputs import is_complete

REPO = Path(__file__).resolve().parents[2]
TAKES = sorted((REPO / "sample_bvh").glob("take_*.bvh"))
FAST = ["--iterations", "3", "--quiet"]


def small_take(src: Path, dst: Path, frames: int = 30, start: int = 0) -> Path:
    """``dst``: the sample take ``src`` cut to ``frames`` frames from ``start``."""
    lines = src.read_text().splitlines()
    m = lines.index("MOTION")
    body = lines[m + 3:][start:start + frames]
    dst.parent.mkdir(parents=True, exist_ok=True)
    dst.write_text("\n".join(lines[:m + 1] + [f"Frames: {len(body)}", lines[m + 2]] + body) + "\n")
    return dst


def make_dataset(root: Path, groups: dict) -> Path:
    """``groups``: folder -> number of takes (small takes of the samples, each a little apart)."""
    for g, (folder, n) in enumerate(groups.items()):
        for k in range(n):
            small_take(TAKES[(g + k) % len(TAKES)], root / folder / f"take{k}.bvh", start=2 * k)
    return root


def run(*args):
    return cli.main(["dataset", *map(str, args)])


def index(out: Path) -> dict:
    data = json.loads((out / "index.json").read_text())
    return {r["group"]: r for r in data["groups"]}


def metrics(folder: Path) -> dict:
    m = json.loads((folder / "metrics.json").read_text())
    m.pop("seconds")
    m["settings"].pop("threads", None)
    return m


# ------------------------------------------------------------------------------------ grouping

def test_groups_by_folder_named_by_their_path_and_out_never_scanned(tmp_path):
    root = make_dataset(tmp_path / "root", {"kick": 2, "arm/left": 3, "lonely": 1, "res/old": 2})
    groups, loose = find_groups([root], root / "res")
    assert [(g.name, len(g.files)) for g in groups] == [("arm/left", 3), ("kick", 2)]
    assert [p.name for p in loose] == ["take0.bvh"] and loose[0].parent.name == "lonely"
    groups, _ = find_groups([root / "kick"], tmp_path / "out")
    assert [g.name for g in groups] == ["kick"]  # the ROOT itself by its name
    (root / "linked").symlink_to(root / "arm")  # a linked folder is followed, a loop is not
    (root / "arm" / "loop").symlink_to(root)
    groups, _ = find_groups([root], root / "res")
    assert [g.name for g in groups] == ["arm/left", "kick"]
    (root / "arm").rename(root / "zz")  # now the link is reached first (and OUT by a link too)
    (root / "linked").unlink()
    (root / "linked").symlink_to(root / "zz")
    (root / "to-res").symlink_to(root / "res")
    groups, _ = find_groups([root], root / "res")
    assert [g.name for g in groups] == ["kick", "linked/left"]


def test_groups_by_pattern_and_unmatched_files(tmp_path):
    folder = tmp_path / "root" / "s1"
    for name in ("walk_normal_001", "walk_normal_002", "walk_fast_001", "walk_fast_002",
                 "jump_001", "notes"):
        small_take(TAKES[0], folder / f"{name}.bvh")
    import re
    groups, loose = find_groups([tmp_path / "root"], tmp_path / "out",
                                re.compile(r"(?P<group>[a-z]+_[a-z]+)_\d+\.bvh$"))
    assert [(g.name, [f.name for f in g.files]) for g in groups] == [
        ("s1/walk_fast", ["walk_fast_001.bvh", "walk_fast_002.bvh"]),
        ("s1/walk_normal", ["walk_normal_001.bvh", "walk_normal_002.bvh"])]
    assert sorted(p.name for p in loose) == ["jump_001.bvh", "notes.bvh"]


@pytest.mark.parametrize("pattern, says", [(r"walk_\d+", "needs a named group (?P<group>...)"),
                                           (r"(?P<group>[a-z", "not a regular expression")])
def test_a_pattern_without_the_named_group_is_a_usage_error(tmp_path, capsys, pattern, says):
    make_dataset(tmp_path / "root", {"a": 2})
    with pytest.raises(SystemExit) as exc:
        run(tmp_path / "root", "-o", tmp_path / "out", "--group-pattern", pattern)
    err = capsys.readouterr().err.strip()
    assert exc.value.code == 2 and "\n" not in err and says in err and "--group-pattern" in err
    assert not (tmp_path / "out").exists()


def test_one_name_from_two_roots_is_an_error_naming_both(tmp_path, capsys):
    one = make_dataset(tmp_path / "one", {"kick": 2})
    two = make_dataset(tmp_path / "two", {"kick": 2})
    assert run(one, two, "-o", tmp_path / "out") == 2
    err = capsys.readouterr().err.strip()
    assert "group kick" in err and str(one) in err and str(two) in err and "\n" not in err


def test_a_closed_output_pipe_stops_quietly(tmp_path):
    # `dataset --list | head -1`: the reader is gone before the list is written
    root = make_dataset(tmp_path / "root", {"a": 2, "b": 2})
    read, write = os.pipe()
    os.close(read)
    try:
        proc = subprocess.run([sys.executable, "-m", "addon.cli", "dataset", str(root), "--list"], cwd=REPO,
                              stdout=write, stderr=subprocess.PIPE, text=True, timeout=120)
    finally:
        os.close(write)
    assert proc.returncode == 141 and proc.stderr == ""


def test_list_prints_the_groups_and_writes_nothing(tmp_path, capsys):
    root = make_dataset(tmp_path / "root", {"a": 2, "b": 3, "c": 1})
    assert run(root, "-o", tmp_path / "out", "--list") == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("a\t2 takes") and lines[1].startswith("b\t3 takes")
    assert lines[2] == f"not grouped\t{root / 'c' / 'take0.bvh'}"
    assert not (tmp_path / "out").exists()
    assert run(root, "--list") == 0 and capsys.readouterr().out.splitlines() == lines  # no -o needed
    assert run(root) == 2 and "-o/--output is needed" in capsys.readouterr().err


# ------------------------------------------------------------------------------------ running

@pytest.fixture(scope="module")
def failed_run(tmp_path_factory):
    """Three groups, one holding a file that is not BVH; the default workers (two here)."""
    base = tmp_path_factory.mktemp("ds")
    root = make_dataset(base / "root", {"a": 3, "b": 2, "c": 2})
    (root / "b" / "take1.bvh").write_text("not a motion file\n")
    code = run(root, "-o", base / "out", *FAST)
    return code, root, base / "out"


def test_a_bad_file_fails_its_group_only_with_exit_4(failed_run):
    code, root, out = failed_run
    assert code == 4
    rows = index(out)
    assert [r["status"] for r in rows.values()] == ["done", "failed", "done"]
    bad = rows["b"]
    assert bad["error"].startswith(f"{root / 'b' / 'take1.bvh'}, line 1") and "\n" not in bad["error"]
    assert all(bad[k] is None for k in ("takes", "frames", "fps", "mean_distance", "mean_degrees"))
    assert not (out / "b").exists()
    for g in ("a", "c"):
        assert is_complete(out / g) and rows[g]["error"] is None and rows[g]["folder"] == g


def test_the_index_has_the_schema_and_its_three_forms(failed_run):
    _code, _root, out = failed_run
    data = json.loads((out / "index.json").read_text())
    assert data["schema_version"] == 1 and all(list(r) == list(COLUMNS) for r in data["groups"])
    a = data["groups"][0]
    m = json.loads((out / "a" / "metrics.json").read_text())
    assert (a["takes"], a["frames"], a["mean_distance"], a["worst_bone"], a["stop_reason"]) == (
        3, m["frames"], m["mean_distance"], m["worst_bone"], m["stop_reason"])
    assert isinstance(a["fps"], float) and 0 < a["mean_degrees"] < 90 and a["seconds"] > 0
    csv_lines = (out / "index.csv").read_text().splitlines()
    assert csv_lines[0] == ",".join(COLUMNS) and csv_lines[2].startswith("b,failed,b,,")
    page = (out / "index.html").read_text()
    assert 'href="a/report.html"' in page and 'href="b/report.html"' not in page
    assert 'class="sortable"' in page and 'class="chart"' in page and "http" not in page


def test_the_group_manifest_lists_inputs_and_settings(failed_run):
    _code, root, out = failed_run
    m = json.loads((out / "a" / "average-actions.json").read_text())
    import hashlib
    f = root / "a" / "take0.bvh"
    assert m["inputs"][0] == {"name": "take0.bvh", "size": f.stat().st_size,
                              "sha256": hashlib.sha256(f.read_bytes()).hexdigest()}
    assert m["settings"]["iterations"] == 3 and "threads" not in m["settings"]
    assert m["row"]["mean_distance"] == index(out)["a"]["mean_distance"] and "status" not in m["row"]
    assert is_complete(out / "a", verify=True)  # the one manifest of the commit, with the extras


def test_counts_of_one_read_in_the_singular(tmp_path, capsys):
    root = make_dataset(tmp_path / "root", {"a": 2, "b": 1})
    assert run(root, "-o", tmp_path / "out", "--iterations", "3", "--workers", "1") == 0
    err = capsys.readouterr().err
    assert "not grouped: 1 file (see --list)" in err
    assert "1 group: 0 up to date or refused, 1 to average on 1 worker\n" in err
    assert "1 group averaged or up to date, 0 failed" in err
    assert "1 group \u00b7 0 failed" in (tmp_path / "out" / "index.html").read_text()


def test_resume_redoes_only_what_changed(tmp_path):
    root = make_dataset(tmp_path / "root", {"a": 2, "b": 2})
    out = tmp_path / "out"
    assert run(root, "-o", out, *FAST, "--workers", "1") == 0
    stamp = {g: (out / g / "metrics.json").stat().st_ino for g in "ab"}
    assert run(root, "-o", out, *FAST, "--workers", "1") == 0
    rows = index(out)
    assert [r["status"] for r in rows.values()] == ["up to date"] * 2
    assert {g: (out / g / "metrics.json").stat().st_ino for g in "ab"} == stamp
    assert rows["a"]["mean_distance"] == json.loads((out / "a" / "metrics.json").read_text())["mean_distance"]
    small_take(TAKES[5], root / "b" / "take1.bvh", start=7)  # a changed file: that group only
    assert run(root, "-o", out, *FAST, "--workers", "1") == 0
    assert [r["status"] for r in index(out).values()] == ["up to date", "done"]
    assert (out / "a" / "metrics.json").stat().st_ino == stamp["a"]
    assert run(root, "-o", out, "--iterations", "2", "--quiet", "--workers", "1") == 0  # a setting
    assert [r["status"] for r in index(out).values()] == ["done", "done"]
    assert json.loads((out / "a" / "metrics.json").read_text())["settings"]["iterations"] == 2
    assert run(root, "-o", out, "--iterations", "2", "--quiet", "--workers", "1", "--force") == 0
    assert [r["status"] for r in index(out).values()] == ["done", "done"]


def test_results_are_those_of_single_runs_on_every_path(tmp_path):
    root = make_dataset(tmp_path / "root", {"a": 3, "b": 2})
    assert run(root, "-o", tmp_path / "pool", *FAST, "--workers", "2") == 0
    for g in ("a", "b"):
        files = sorted((root / g).glob("*.bvh"))
        assert cli.main([*map(str, files), "-o", str(tmp_path / "single" / g), *FAST]) == 0
        assert metrics(tmp_path / "pool" / g) == metrics(tmp_path / "single" / g)
    pytest.importorskip("distributed")
    assert run(root, "-o", tmp_path / "dask", *FAST, "--scheduler", "local", "--workers", "2") == 0
    assert run(root, "-o", tmp_path / "sent", *FAST, "--scheduler", "local", "--workers", "2",
               "--send-files") == 0
    for g in ("a", "b"):
        assert metrics(tmp_path / "dask" / g) == metrics(tmp_path / "single" / g)
        assert metrics(tmp_path / "sent" / g) == metrics(tmp_path / "single" / g)


def test_scheduler_without_dask_is_one_line_naming_the_package(tmp_path, capsys, monkeypatch):
    root = make_dataset(tmp_path / "root", {"a": 2})
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    assert run(root, "-o", tmp_path / "out", "--scheduler", "local") == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "--scheduler needs the package distributed" in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("workers", ["1", "2"])
def test_ctrl_c_leaves_finished_groups_complete_and_the_others_as_they_were(tmp_path, workers):
    root = make_dataset(tmp_path / "root", {f"g{k}": 2 for k in range(12)})
    out = tmp_path / "out"
    scratch = tmp_path / "scratch"  # the workers' temporary folders
    scratch.mkdir()
    env = dict(os.environ, PYTHONPATH=str(REPO), TMPDIR=str(scratch))
    proc = subprocess.Popen([sys.executable, "-m", "addon.cli", "dataset", str(root), "-o", str(out),
                             "--iterations", "20", "--tolerance", "0", "--workers", workers],
                            cwd=REPO, env=env, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            if any(r["status"] == "done" for r in json.loads((out / "index.json").read_text())["groups"]):
                break
        except (OSError, ValueError):
            pass
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    rows = index(out)
    done = [n for n, r in rows.items() if r["status"] == "done"]
    assert done and len(done) < 12
    line = next(x for x in err.splitlines() if "interrupted" in x)
    assert (f"{len(done)} group{'s' if len(done) > 1 else ''} averaged and written ({', '.join(done[:10])}"
            in line and f"left as they were: {12 - len(done)} groups;" in line), line
    for k in range(12):
        folder = out / f"g{k}"
        if f"g{k}" in done:
            assert is_complete(folder)
        else:
            assert not folder.exists() or not any(folder.iterdir()), sorted(os.listdir(folder))
    assert not [p.name for p in scratch.iterdir() if p.name.startswith("average-actions-group-")]


def test_a_failed_group_is_said_even_with_quiet(tmp_path, capsys):
    root = make_dataset(tmp_path / "root", {"a": 2, "b": 2})
    (root / "b" / "take1.bvh").write_text("not a motion file\n")
    assert run(root, "-o", tmp_path / "out", *FAST, "--workers", "1") == 4
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 2, lines  # the failed group, then the summary; nothing about the good one
    assert "b: failed" in lines[0] and str(root / "b" / "take1.bvh") in lines[0]
    assert "1 failed" in lines[1]
