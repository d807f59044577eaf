"""The numpy batch command on malformed BVH files: exit status 2 and one line naming the file.

Every case of ``tests/fixtures/malformed_bvh.py``, made from ``sample_bvh/take_00.bvh``, is
given as the second take beside the good ``take_00.bvh``, by a relative path. The command
(in-process ``addon.cli.main``; a few cases also as ``python -m addon.cli``) must exit with
status 2, print exactly one line on stderr that names the bad file as given, never a
traceback, and leave the output folder as it was (not created when absent; an existing one
unchanged).
"""

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

from addon import cli
from tests.fixtures import malformed_bvh

REPO = Path(__file__).resolve().parents[2]
GOOD = REPO / "sample_bvh" / "take_00.bvh"
CASES = malformed_bvh.malformed_cases(GOOD.read_bytes())
EXPECTED = malformed_bvh.expected_reasons(GOOD.read_bytes())
# The numpy runner whatever is installed (the option exists once the CLI can pick a runner).
RUNNER = ["--runner", "numpy"] if "--runner" in cli.build_parser().format_help() else []
FAST = ["--iterations", "1", *RUNNER]
IN_SUBPROCESS = ["empty", "nul_filled", "huge_token", "frame_short", "value_arabic_indic",
                 "frames_superscript", "deep_1000_unclosed"]


def tree_digest(folder: Path) -> dict:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "dir"
            for p in sorted(folder.rglob("*"))}


def check_one_line(stderr: str, given: str) -> str:
    assert "Traceback" not in stderr, stderr
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, stderr
    assert given in lines[0], lines[0]
    return lines[0]


def test_every_case_is_here():
    assert len(CASES) > 100 and len(EXPECTED) > 0.8 * len(CASES)


@pytest.mark.parametrize("name, data", CASES, ids=[name for name, _ in CASES])
def test_malformed_take_exits_2_with_one_line(tmp_path, monkeypatch, capsys, name, data):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "takes").mkdir()
    given = f"takes/{name}.bvh"
    Path(given).write_bytes(data)
    status = cli.main([str(GOOD), given, "-o", "out", *FAST])
    captured = capsys.readouterr()
    assert status == 2, captured.err
    line = check_one_line(captured.err, given)
    assert line.startswith(f"{cli.PROG}: error: {given}, line "), line
    assert not (tmp_path / "out").exists()
    if name in EXPECTED:
        assert EXPECTED[name] in line.lower(), line
    assert captured.out == ""


@pytest.mark.parametrize("name", IN_SUBPROCESS)
def test_malformed_take_in_a_subprocess(tmp_path, name):
    data = dict(CASES)[name]
    (tmp_path / "takes").mkdir()
    given = f"takes/{name}.bvh"
    (tmp_path / given).write_bytes(data)
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("kept\n")
    before = tree_digest(out)
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.run([sys.executable, "-m", "addon.cli", str(GOOD), given, "-o", "out", *FAST],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, proc.stderr
    check_one_line(proc.stderr, given)
    assert tree_digest(out) == before


@pytest.mark.parametrize("name", ["same_bom", "same_crlf", "same_frames_split_over_lines"])
def test_tolerated_take_is_averaged(tmp_path, monkeypatch, capsys, name):
    data = dict(malformed_bvh.tolerated_cases(GOOD.read_bytes()))[name]
    monkeypatch.chdir(tmp_path)
    Path("odd.bvh").write_bytes(data)
    status = cli.main([str(GOOD), "odd.bvh", "-o", "out", "--quiet", *FAST])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    assert (tmp_path / "out" / "average.bvh").is_file()
    assert "Traceback" not in captured.err
