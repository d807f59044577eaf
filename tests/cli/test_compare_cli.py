"""``average-actions compare`` on the command line: an averaging run writes reference.npz, a
take with a known error is flagged where it is, bad references and takes give one line."""
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from addon.core.bvh import read_bvh, write_bvh
from addon.core.rotations import axis_angle_to_quat, quat_multiply
from addon.core.takes import bvh_from_average, take_from_bvh

REPO = Path(__file__).resolve().parents[2]
TAKES = sorted((REPO / "sample_bvh").glob("take_*.bvh"))


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "addon.cli", *map(str, args)], cwd=REPO,
                          capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "average"
    proc = run_cli(*TAKES[:9], "-o", out, "--iterations", "30", "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert (out / "reference.npz").is_file()
    manifest = json.loads((out / "average-actions.json").read_text())
    assert "reference.npz" in manifest["files"]
    return out


def _injected(tmp_path, bone_name="LeftLeg", angle=24.0):
    data = read_bvh(TAKES[9])
    take = take_from_bvh(data)
    q = take.quats.copy()
    b = take.bones.index(bone_name)
    n = len(q)
    f0, f1 = int(round(0.4 * (n - 1))), int(round(0.6 * (n - 1)))
    turn = axis_angle_to_quat(np.array([math.radians(angle), 0.9, 0.4, 0.1]) / [1, *[np.linalg.norm([0.9, 0.4, 0.1])] * 3])
    q[f0:f1 + 1, b] = quat_multiply(q[f0:f1 + 1, b], turn)
    path = tmp_path / "new_take.bvh"
    write_bvh(path, bvh_from_average(data, q, take.positions, fps=take.fps))
    return path, f0 / take.fps, f1 / take.fps


def test_an_injected_error_is_flagged_where_it_is(reference, tmp_path):
    path, s0, s1 = _injected(tmp_path)
    proc = run_cli("compare", reference, path, "-o", tmp_path / "cmp")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    for key in ("take", "bones", "bone_score", "bone_percentile", "flagged_bones", "intervals", "timing"):
        assert key in doc, key
    assert doc["flagged_bones"] == ["LeftLeg"]  # that bone, and no other
    assert (tmp_path / "cmp" / "compare.html").read_text().count("LeftLeg") > 0
    intervals = doc["intervals"]["LeftLeg"]
    covered = sum(max(0.0, min(iv[1], s1) - max(iv[0], s0)) for iv in intervals)
    assert covered >= 0.8 * (s1 - s0)


def test_the_unchanged_take_is_not_flagged(reference, tmp_path):
    proc = run_cli("compare", reference, TAKES[9], "-o", tmp_path / "cmp", "--quiet")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    assert doc["flagged_bones"] == []


def test_several_takes_get_a_folder_each(reference, tmp_path):
    proc = run_cli("compare", reference, TAKES[8], TAKES[9], "-o", tmp_path / "cmp", "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in (tmp_path / "cmp").iterdir()) == ["take_08", "take_09"]
    assert (tmp_path / "cmp" / "take_09" / "compare.json").is_file()


@pytest.mark.parametrize("make", ["missing", "garbage"])
def test_a_bad_reference_is_one_line(reference, tmp_path, make):
    ref = tmp_path / "reference.npz"
    if make == "garbage":
        ref.write_bytes(b"not a reference")
    proc = run_cli("compare", ref, TAKES[9], "-o", tmp_path / "cmp")
    assert proc.returncode == 2
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and str(ref) in lines[0] and "Traceback" not in proc.stderr
    assert not (tmp_path / "cmp").exists()


def test_a_bad_take_is_one_line(reference, tmp_path):
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n")
    proc = run_cli("compare", reference, bad, "-o", tmp_path / "cmp")
    assert proc.returncode == 2
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and str(bad) in lines[0]
    assert not (tmp_path / "cmp").exists()


def test_per_bone_mode_compares_against_a_runs_reference(reference, tmp_path):
    proc = run_cli("compare", reference, TAKES[9], "-o", tmp_path / "cmp", "--mode", "per-bone", "--quiet")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    assert doc["mode"] == "per-bone" and len(doc["bone_score"]) == len(doc["bones"])
