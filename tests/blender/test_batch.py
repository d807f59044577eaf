"""The batch command inside Blender: BVH in, average.blend/.bvh/metrics.json out."""
import hashlib
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from addon.blender import batch  # noqa: E402
from addon.core.options import AverageOptions  # noqa: E402
from addon.core import average_takes, bvh, rotations, takes  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
SAMPLES = REPO / "sample_bvh"
OPTIONS = {"mode": "per-bone", "iterations": 5, "tolerance": 1e-5, "window": 10, "init": "medoid",
           "seed": 0, "band": None, "fps": None, "root_translation": True}


def _inputs(n=3):
    files = sorted(SAMPLES.glob("take_*.bvh"))[:n]
    if len(files) < n:
        pytest.fail(f"sample takes missing in {SAMPLES}")
    return files


def _digest(paths):
    return {str(p): hashlib.sha256(Path(p).read_bytes()).hexdigest() for p in paths}


def test_batch_writes_outputs_and_matches_the_core(clean, tmp_path):
    inputs = _inputs()
    before = _digest(inputs)
    out = tmp_path / "out"
    assert batch.run_batch(inputs, out, AverageOptions.from_mapping(OPTIONS)) == 0
    assert _digest(inputs) == before
    for name in ("average.blend", "average.bvh", "metrics.json"):
        assert (out / name).is_file(), name
    metrics = json.loads((out / "metrics.json").read_text())
    datas = [bvh.read_bvh(str(p)) for p in inputs]
    tk = [takes.take_from_bvh(d, name=p.name) for d, p in zip(datas, inputs)]
    longest = max(t.quats.shape[0] for t in tk)
    assert metrics["frames"] == longest and metrics["take_frames"] == [t.quats.shape[0] for t in tk]

    # the BVH written through Blender's exporter imports back with the right bones and frames
    bpy.ops.wm.read_homefile(use_empty=True)
    batch.enable_bvh_io()
    obj = batch.import_take(out / "average.bvh", "Back")
    names = {b.name for b in obj.data.bones}
    assert set(datas[0].joint_names) <= names
    start, end = obj.animation_data.action.frame_range
    assert int(round(end - start)) + 1 == longest

    # the same average as the numpy core computes from the same files (the Blender path reads
    # float32 keys, so the alignment may differ by a frame here and there)
    ref = average_takes([t.quats for t in tk], root_positions=[t.root_positions for t in tk],
                        iterations=5, window=10, bone_names=tk[0].bones)
    got = takes.take_from_bvh(bvh.read_bvh(str(out / "average.bvh")), name="avg")
    idx = [got.bones.index(n) for n in tk[0].bones]
    ang = np.degrees(rotations.quat_angle(ref.smoothed, got.quats[:, idx]))
    assert np.median(ang) < 0.05 and np.mean(ang) < 0.5, (np.median(ang), np.mean(ang), ang.max())
    assert np.abs(ref.root_smoothed - got.root_positions).max() < 1e-2
    # the exported BVH keeps the takes' own axes: the same offsets as the first take
    back = bvh.read_bvh(str(out / "average.bvh"))
    for name in datas[0].joint_names:
        np.testing.assert_allclose(back.joints[back.joint_index(name)].offset,
                                   datas[0].joints[datas[0].joint_index(name)].offset, atol=1e-4)


def test_batch_figures_stand_upright_in_the_blend(clean, tmp_path):
    """The takes' worlds are Y up: in average.blend the figures stand on Blender's Z axis."""
    out = tmp_path / "out"
    assert batch.run_batch(_inputs(2), out, AverageOptions.from_mapping(OPTIONS, iterations=1)) == 0
    bpy.ops.wm.open_mainfile(filepath=str(out / "average.blend"))
    arms = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    assert len(arms) == 3  # two takes and the average
    scene = bpy.context.scene
    scene.frame_set(scene.frame_start)
    for obj in arms:
        head = obj.matrix_world @ obj.pose.bones["Head"].head
        foot = obj.matrix_world @ obj.pose.bones["LeftFoot"].head
        hips = obj.matrix_world @ obj.pose.bones["Hips"].head
        height = head.z - foot.z
        assert height > 100.0, (obj.name, tuple(head), tuple(foot))  # ~1.5 m tall in cm, along Z
        assert abs(head.x - foot.x) < 0.3 * height and abs(head.y - foot.y) < 0.3 * height
        assert foot.z < hips.z < head.z


def test_batch_zero_frame_time(clean, tmp_path):
    """'Frame Time: 0.0' (as in the real karate takes) is read at 100 Hz from a fixed copy."""
    src = _inputs(2)
    inputs = []
    for p in src:
        text = p.read_text()
        lines = [("Frame Time: 0.0" if ln.strip().lower().startswith("frame time") else ln)
                 for ln in text.splitlines()]
        q = tmp_path / p.name
        q.write_text("\n".join(lines) + "\n")
        inputs.append(q)
    before = _digest(inputs)
    out = tmp_path / "out"
    assert batch.run_batch(inputs, out, AverageOptions.from_mapping(OPTIONS, iterations=2)) == 0
    assert _digest(inputs) == before
    assert "Frame Time: 0.010000" in (out / "average.bvh").read_text()


def test_batch_bad_input(clean, tmp_path):
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n")
    good = _inputs(1)[0]
    assert batch.run_batch([good, bad], tmp_path / "out", AverageOptions.from_mapping(OPTIONS)) == 2
    assert batch.run_batch([good], tmp_path / "out", AverageOptions.from_mapping(OPTIONS)) == 2
    other = tmp_path / "other.bvh"
    shutil.copy(good, other)
    assert batch.run_batch([good, tmp_path / "missing.bvh"], tmp_path / "out", AverageOptions.from_mapping(OPTIONS)) == 2
