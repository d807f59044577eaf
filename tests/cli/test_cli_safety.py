"""The command line's rules for inputs and outputs: the same file twice, one take, colliding
names, outputs that would overwrite an input, interruption, a previous run's set."""
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from addon.inputs import InputFilesError, collect_inputs, take_labels

REPO = Path(__file__).resolve().parents[2]
TAKES = sorted((REPO / "sample_bvh").glob("take_*.bvh"))


def run_cli(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "addon.cli", *map(str, args)], cwd=REPO,
                          capture_output=True, text=True, timeout=timeout)


def tree(root: Path) -> dict:
    out = {}
    for p in sorted(root.rglob("*")):
        rel = str(p.relative_to(root))
        out[rel] = ("link", os.readlink(p)) if p.is_symlink() else (
            ("dir",) if p.is_dir() else ("file", p.read_bytes()))
    return out


def one_error_line(proc):
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    return lines[0]


def test_same_file_twice_is_refused(tmp_path):
    link = tmp_path / "again.bvh"
    os.link(TAKES[0], link)
    proc = run_cli(TAKES[0], link, "-o", tmp_path / "out")
    assert proc.returncode == 2
    line = one_error_line(proc)
    assert str(link) in line and "same file" in line
    assert not (tmp_path / "out").exists()
    with pytest.raises(InputFilesError, match="same file"):
        collect_inputs([TAKES[0], TAKES[0]])


def test_one_take_is_refused(tmp_path):
    proc = run_cli(TAKES[0], "-o", tmp_path / "out")
    assert proc.returncode == 2 and "at least two takes" in one_error_line(proc)


def test_colliding_names_carry_their_folders(tmp_path):
    for d in ("a/kick", "b/kick"):
        (tmp_path / d).mkdir(parents=True)
        shutil.copy(TAKES[0 if d[0] == "a" else 1], tmp_path / d / "sample0.bvh")
    assert take_labels([tmp_path / "a/kick/sample0.bvh", tmp_path / "b/kick/sample0.bvh", TAKES[2]]) == [
        "a/kick/sample0.bvh", "b/kick/sample0.bvh", "take_02.bvh"]
    proc = run_cli(tmp_path / "a/kick", tmp_path / "b/kick", "-o", tmp_path / "out", "--iterations", "1",
                   "--quiet")
    assert proc.returncode == 0, proc.stderr
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert m["takes"] == ["a/kick/sample0.bvh", "b/kick/sample0.bvh"]
    header = (tmp_path / "out" / "distances.csv").read_text().splitlines()[1:]
    assert len({row.split(",")[0] for row in header}) == 2


def test_output_names_linked_to_an_input_are_refused(tmp_path):
    inputs = tmp_path / "in"
    inputs.mkdir()
    for t in TAKES[:2]:
        shutil.copy(t, inputs / t.name)
    out = tmp_path / "out"
    out.mkdir()
    (out / "average.bvh").symlink_to(inputs / TAKES[0].name)
    os.link(inputs / TAKES[1].name, out / "metrics.json")
    before = tree(tmp_path)
    proc = run_cli(inputs / TAKES[0].name, inputs / TAKES[1].name, "-o", out, "--iterations", "1")
    assert proc.returncode == 2, proc.stderr
    one_error_line(proc)
    assert tree(tmp_path) == before


def test_empty_output_is_refused(tmp_path):
    proc = run_cli(*TAKES[:2], "-o", "")
    assert proc.returncode == 2 and "error" in one_error_line(proc)


def test_previous_set_is_replaced_as_a_set(tmp_path):
    out = tmp_path / "out"
    assert run_cli(*TAKES[:2], "-o", out, "--iterations", "1", "--quiet").returncode == 0
    (out / "average.blend").write_bytes(b"from an earlier Blender run")
    (out / "notes.txt").write_text("mine")
    proc = run_cli(*TAKES[:3], "-o", out, "--iterations", "1")
    assert proc.returncode == 0, proc.stderr
    assert "replaced the previous run's files" in proc.stderr
    assert not (out / "average.blend").exists()  # a stale member of the old set is gone
    assert (out / "notes.txt").read_text() == "mine"  # other files are never touched
    assert len(json.loads((out / "metrics.json").read_text())["takes"]) == 3
    assert not [p for p in out.iterdir() if p.name.startswith(".average-actions")]  # no staging, no lock


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_interrupted_run_leaves_the_folder_as_it_was(tmp_path, sig):
    out = tmp_path / "out"
    assert run_cli(*TAKES[:2], "-o", out, "--iterations", "1", "--quiet").returncode == 0
    before = tree(out)
    proc = subprocess.Popen([sys.executable, "-m", "addon.cli", *map(str, TAKES), "-o", str(out),
                             "--iterations", "500", "--tolerance", "0"], cwd=REPO,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    line = ""
    while time.time() < deadline:  # wait until it is averaging
        line = proc.stderr.readline()
        if "Averaging: round 2 " in line:
            break
    assert "Averaging" in line
    proc.send_signal(sig)
    rest = proc.stderr.read()
    assert proc.wait(60) == 130
    assert "interrupted" in rest and "Traceback" not in rest
    assert tree(out) == before
