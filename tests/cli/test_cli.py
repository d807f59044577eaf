"""The numpy-only batch command: python -m addon.cli."""

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from addon.core.bvh import read_bvh

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "sample_bvh"
TAKES = sorted(SAMPLE.glob("take_*.bvh"))

REQUIRED_KEYS = {"mode", "takes", "bones", "frames", "iterations", "converged", "normalized_distance",
                 "normalized_distance_raw", "bone_mean", "bone_std", "whole_body_distance",
                 "cost_history", "seconds"}


def run_cli(*args, cwd=REPO):
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.run([sys.executable, "-m", "addon.cli", *map(str, args)], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)


def digest(paths):
    return {p: hashlib.sha256(Path(p).read_bytes()).hexdigest() for p in paths}


@pytest.fixture(scope="module")
def sample_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("avg")
    before = digest(TAKES)
    proc = run_cli(*TAKES[:4], "-o", out, "--iterations", "6", "--tolerance", "0", "--mode", "whole-body")
    return proc, out, before


def test_writes_every_output(sample_run):
    proc, out, _ = sample_run
    assert proc.returncode == 0, proc.stderr
    for name in ("average.bvh", "metrics.json", "distances.csv", "report.html"):
        assert (out / name).is_file(), name


def test_one_progress_line_per_iteration(sample_run):
    proc, _, _ = sample_run
    lines = [ln for ln in proc.stderr.splitlines() if "Averaging: round" in ln and "total DTW cost" in ln]
    assert [ln.split("round ")[1].split(",")[0] for ln in lines] == [f"{i} of 6" for i in range(1, 7)]


def test_metrics_schema(sample_run):
    _, out, _ = sample_run
    m = json.loads((out / "metrics.json").read_text())
    assert REQUIRED_KEYS <= set(m)
    assert m["mode"] == "whole-body"
    assert m["takes"] == [p.name for p in TAKES[:4]]
    assert m["iterations"] == 6 and m["converged"] is False
    k, b = len(m["takes"]), len(m["bones"])
    assert np.array(m["normalized_distance"]).shape == (k, b)
    assert np.array(m["normalized_distance_raw"]).shape == (k, b)
    assert len(m["bone_mean"]) == len(m["bone_std"]) == b
    assert len(m["whole_body_distance"]) == k
    assert len(m["cost_history"]) == 7  # the initial average and six updates
    assert m["frames"] == max(read_bvh(p).n_frames for p in TAKES[:4])
    assert set(m["seconds"]) >= {"prepare", "dba", "smoothing", "measures"}


def test_average_bvh_keeps_the_first_takes_skeleton(sample_run):
    _, out, _ = sample_run
    avg = read_bvh(out / "average.bvh")
    first = read_bvh(TAKES[0])
    assert avg.joint_names == first.joint_names
    assert [j.channels for j in avg.joints] == [j.channels for j in first.joints]
    np.testing.assert_allclose([j.offset for j in avg.joints], [j.offset for j in first.joints])
    assert avg.frame_time == pytest.approx(first.frame_time)
    m = json.loads((out / "metrics.json").read_text())
    assert avg.n_frames == m["frames"]
    # Euler output is continuous: no channel jumps by more than 180 degrees between frames
    rot = np.concatenate([avg.motion[:, avg.rotation_columns(j)] for j in range(len(avg.joints))], axis=1)
    assert np.abs(np.diff(rot, axis=0)).max() < 180.0


def test_inputs_are_not_modified(sample_run):
    _, _, before = sample_run
    assert digest(TAKES) == before


def test_folder_input(tmp_path):
    folder = tmp_path / "takes"
    folder.mkdir()
    for p in TAKES[:3]:
        (folder / p.name).write_bytes(p.read_bytes())
    proc = run_cli(folder, "-o", tmp_path / "out", "--iterations", "2", "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert json.loads((tmp_path / "out" / "metrics.json").read_text())["takes"] == [p.name for p in TAKES[:3]]


def _one_error_line(proc):
    assert proc.returncode != 0
    lines = [ln for ln in proc.stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1, proc.stderr
    return lines[0]


def test_missing_file(tmp_path):
    line = _one_error_line(run_cli(tmp_path / "nope.bvh", TAKES[0], "-o", tmp_path / "o"))
    assert "nope.bvh" in line and "no such file" in line


def test_malformed_bvh_names_file_and_line(tmp_path):
    bad = tmp_path / "broken.bvh"
    text = TAKES[1].read_text().splitlines()
    motion = text.index("MOTION")
    text[motion + 5] = text[motion + 5] + " 1.0"  # one value too many on a frame line
    bad.write_text("\n".join(text) + "\n")
    line = _one_error_line(run_cli(TAKES[0], bad, "-o", tmp_path / "o"))
    assert "broken.bvh" in line and f"line {motion + 6}" in line
    assert not (tmp_path / "o" / "average.bvh").exists()


def test_different_skeletons_are_named(tmp_path):
    other = tmp_path / "other.bvh"
    other.write_text(TAKES[1].read_text().replace("JOINT LeftHand", "JOINT LeftPalm"))
    line = _one_error_line(run_cli(TAKES[0], other, "-o", tmp_path / "o"))
    assert "other.bvh" in line and "LeftHand" in line


def test_bad_settings_exit_non_zero(tmp_path):
    for args in (["--window", "-3"], ["--mode", "sideways"], ["--band", "zero"], ["--iterations", "x"]):
        proc = run_cli(TAKES[0], TAKES[1], "-o", tmp_path / "o", *args)
        assert proc.returncode == 2, (args, proc.stderr)
        assert "error" in proc.stderr


def test_output_over_an_input_is_refused(tmp_path):
    take = tmp_path / "average.bvh"
    take.write_bytes(TAKES[0].read_bytes())
    before = digest([take])
    line = _one_error_line(run_cli(take, TAKES[1], "-o", tmp_path))
    assert "average.bvh" in line
    assert digest([take]) == before


def test_frame_time_zero_warns_and_falls_back(tmp_path):
    files = []
    for p in TAKES[:2]:
        q = tmp_path / p.name
        lines = p.read_text().splitlines()
        lines = [("Frame Time: 0.0" if ln.startswith("Frame Time") else ln) for ln in lines]
        q.write_text("\n".join(lines) + "\n")
        files.append(q)
    proc = run_cli(*files, "-o", tmp_path / "o", "--iterations", "1", "--fps", "120")
    assert proc.returncode == 0, proc.stderr
    assert "Frame Time" in proc.stderr
    assert read_bvh(tmp_path / "o" / "average.bvh").frame_time == pytest.approx(1 / 120)


def test_render_without_blender_is_refused_before_any_work(tmp_path):
    out = tmp_path / "out"
    proc = run_cli(*map(str, TAKES[:3]), "-o", str(out), "--runner", "numpy", "--render", "kick-frames")
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "--render needs Blender" in lines[0], proc.stderr
    assert not out.exists()


def test_metrics_record_every_setting_that_shapes_the_average(tmp_path):
    out = tmp_path / "out"
    assert run_cli(*map(str, TAKES[:3]), "-o", str(out), "--quiet", "--paper", "--iterations", "3").returncode == 0
    settings = json.loads((out / "metrics.json").read_text())["settings"]
    assert settings["keep_pose_frames"] is True and settings["align_heading"] is False  # --paper's
    assert settings["root_translation"] is True and settings["up"] == "auto" and settings["resample_fps"] is None
