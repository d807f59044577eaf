"""Recordings from other sources through the numpy command line (generated fixtures).

Each set stands for data users brought: a 30 fps walker whose Hips travel under a static root
with 6 channels on every joint; a 60 fps 100-joint skeleton with still fingers and a T-pose
first frame; takes walking in opposite directions; one motion at 30, 60 and 120 fps; a take
with a long hold.
"""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from addon.core.bvh import read_bvh
from addon.core.rotations import quat_angle
from addon.core.takes import take_from_bvh
from tests.fixtures import realdata

REPO = Path(__file__).resolve().parents[2]


def run_cli(*args):
    proc = subprocess.run([sys.executable, "-m", "addon.cli", *map(str, args), "--runner", "numpy"],
                          cwd=REPO, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return proc


@pytest.fixture(scope="module")
def sets(tmp_path_factory):
    return realdata.generate_all(tmp_path_factory.mktemp("realdata"))


def _hips_travel(take):
    hips = take.bones.index("Hips")
    p = take.positions[:, hips]
    return float(np.linalg.norm(p[-1, [0, 2]] - p[0, [0, 2]]))


def test_walker_travels_like_its_takes(sets, tmp_path):
    files = sets["walker_30fps"]
    run_cli(*files, "-o", tmp_path / "out", "--iterations", "20")
    avg = take_from_bvh(read_bvh(tmp_path / "out" / "average.bvh"))
    takes = [take_from_bvh(read_bvh(f)) for f in files]
    travel = np.mean([_hips_travel(t) for t in takes])
    assert travel > 300  # the fixture's takes do walk (cm)
    assert abs(_hips_travel(avg) - travel) <= 0.10 * travel
    assert avg.fps == pytest.approx(30.0, abs=1e-6)
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert m["settings"]["window"] == 3 and m["settings"]["window_seconds"] == pytest.approx(0.1)
    assert "Hips" in m["position_joints"]


def test_t_pose_frame_is_trimmed_and_still_joints_are_marked(sets, tmp_path):
    files = sets["skeleton_100_joints_60fps"]
    proc = run_cli(*files, "-o", tmp_path / "out", "--iterations", "10")
    assert proc.stderr.count("trimmed its 1 first frame") == len(files)
    avg = take_from_bvh(read_bvh(tmp_path / "out" / "average.bvh"))
    takes = [take_from_bvh(read_bvh(f)) for f in files]
    start = np.mean([t.positions[1, 0] for t in takes], axis=0)  # first frame after the T-pose
    assert np.linalg.norm(avg.positions[0, 0] - start) < 20  # no smear towards the origin (cm)
    steps = np.linalg.norm(np.diff(avg.positions[:, 0], axis=0), axis=-1)
    assert steps.max() < 10
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    moving = np.array(m["moving_bones"])
    assert (~moving).sum() >= 30
    assert m["mean_distance_moving"] > m["mean_distance"]


def test_opposite_directions_warn_and_align(sets, tmp_path):
    files = sets["opposite_directions"]
    proc = run_cli(*files, "-o", tmp_path / "plain", "--iterations", "10")
    assert "faces 178 deg away" in proc.stderr and "travels the other way" in proc.stderr
    run_cli(*files, "-o", tmp_path / "aligned", "--iterations", "10", "--align-heading")
    plain = json.loads((tmp_path / "plain" / "metrics.json").read_text())["mean_distance"]
    aligned = json.loads((tmp_path / "aligned" / "metrics.json").read_text())["mean_distance"]
    assert aligned < 0.1 * plain


def test_mixed_rates_are_resampled_to_the_highest(sets, tmp_path):
    files = sets["multi_rate"]
    proc = run_cli(*files, "-o", tmp_path / "out", "--iterations", "10")
    assert "to 120 fps" in proc.stderr
    avg = read_bvh(tmp_path / "out" / "average.bvh")
    assert avg.fps == pytest.approx(120.0, abs=1e-6)
    high = take_from_bvh(read_bvh(files[-1]))
    assert abs(avg.n_frames - high.n_frames) <= 2
    a = take_from_bvh(avg)
    n = min(a.n_frames, high.n_frames)
    assert np.degrees(np.median(quat_angle(a.quats[:n], high.quats[:n]))) < 3.0


def test_per_take_weighting_keeps_a_lingering_take_from_pulling(sets, tmp_path):
    files = sets["long_hold"]
    takes = [take_from_bvh(read_bvh(f)) for f in files]
    take_step = max(float(np.degrees(quat_angle(t.quats[1:], t.quats[:-1]).max())) for t in takes)
    from addon.core import average_takes
    steps = {}
    for w in ("per-pair", "per-take"):
        r = average_takes([t.quats for t in takes], weighting=w, iterations=20, fps=60)
        steps[w] = float(np.degrees(quat_angle(r.raw[1:], r.raw[:-1]).max()))
    assert steps["per-take"] <= 1.5 * take_step
    assert steps["per-take"] <= steps["per-pair"] + 1e-9


def test_an_outlier_take_is_marked_and_can_be_left_out(tmp_path):
    """A take of another motion among the sample takes: named in the warnings, metrics.json and
    the report; --exclude leaves it out without editing the input list."""
    takes = sorted((REPO / "sample_bvh").glob("take_*.bvh"))[:5]
    odd = tmp_path / "odd_take.bvh"
    data = read_bvh(takes[0])
    t = take_from_bvh(data)
    rng = np.random.default_rng(3)
    from addon.core.rotations import axis_angle_to_quat, quat_multiply
    from addon.core.takes import bvh_from_average
    from addon.core.bvh import write_bvh
    turn = axis_angle_to_quat(np.concatenate([[0.9], [0.0, 0.0, 1.0]]))
    q = t.quats.copy()
    for b in range(1, q.shape[1]):
        q[:, b] = quat_multiply(q[:, b], turn if rng.random() < 0.5 else turn * [1, -1, -1, -1])
    write_bvh(odd, bvh_from_average(data, q, t.positions, fps=t.fps))
    proc = run_cli(*takes, odd, "-o", tmp_path / "out", "--iterations", "5")
    assert "odd_take.bvh is far from the other takes" in proc.stderr
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert m["outlier_takes"] == ["odd_take.bvh"]
    assert 'id="outliers"' in (tmp_path / "out" / "report.html").read_text()
    proc = run_cli(*takes, odd, "-o", tmp_path / "without", "--iterations", "5", "--exclude", "odd_take")
    m = json.loads((tmp_path / "without" / "metrics.json").read_text())
    assert "odd_take.bvh" not in m["takes"] and len(m["takes"]) == 5 and m["outlier_takes"] == []
    bad = subprocess.run([sys.executable, "-m", "addon.cli", *map(str, takes), "-o", str(tmp_path / "x"),
                          "--exclude", "nosuch"], cwd=REPO, capture_output=True, text=True)
    assert bad.returncode == 2 and "--exclude nosuch: no such take" in bad.stderr
