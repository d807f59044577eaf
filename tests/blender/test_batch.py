"""The batch command inside Blender: BVH in, average.blend/.bvh/metrics.json out."""
import hashlib
import json
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest

from tests.data_paths import import_or_require  # noqa: E402

bpy = import_or_require("bpy", "BPY")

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


def _import(path, name):
    """Blender's own BVH importer, as File > Import > BVH runs it without axis conversion."""
    from tests.blender.blender_helpers import blender_import
    return blender_import(path, name, rotate_mode="NATIVE", use_fps_scale=False,
                          update_scene_fps=False, update_scene_duration=False, frame_start=1,
                          axis_forward="Y", axis_up="Z")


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
    obj = _import(out / "average.bvh", "Back")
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
    print(f"average.bvh against the numpy core: median {np.median(ang):.4f} deg, mean "
          f"{np.mean(ang):.4f} deg, max {ang.max():.3f} deg; root "
          f"{np.abs(ref.root_smoothed - got.root_positions).max():.2e}")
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
    """'Frame Time: 0.0' (as in the real karate takes) is read at 100 Hz, the file untouched."""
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
    assert bvh.read_bvh(out / "average.bvh").fps == pytest.approx(100.0, abs=1e-6)


def test_batch_bad_input(clean, tmp_path):
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n")
    good = _inputs(1)[0]
    assert batch.run_batch([good, bad], tmp_path / "out", AverageOptions.from_mapping(OPTIONS)) == 2
    assert batch.run_batch([good], tmp_path / "out", AverageOptions.from_mapping(OPTIONS)) == 2
    other = tmp_path / "other.bvh"
    shutil.copy(good, other)
    assert batch.run_batch([good, tmp_path / "missing.bvh"], tmp_path / "out", AverageOptions.from_mapping(OPTIONS)) == 2


def _pose_matrices(obj, frames):
    """``{frame: {bone: 4x4 array}}`` of the evaluated pose (armature space)."""
    scene = bpy.context.scene
    out = {}
    for f in frames:
        scene.frame_set(f)
        out[f] = {pb.name: np.array(pb.matrix, dtype=np.float64) for pb in obj.pose.bones}
    return out


def _karate_file():
    from tests.data_paths import karate_dir
    files = sorted(karate_dir().glob("*/*/*.bvh"))
    if not files:
        pytest.fail(f"no BVH files under {karate_dir()}")
    return files[0]


@pytest.mark.parametrize("which", ["sample", "karate"])
def test_built_armature_poses_like_blenders_importer(clean, which):
    """armature_from_bvh, built from the core reader's parse, is interchangeable with what
    Blender's BVH importer makes of the same file: the same bones (rest matrices, parents,
    connections, rotation modes), the same frame range and the same evaluated pose matrices
    on every bone and several frames."""
    from addon.blender.build_armature import armature_from_bvh
    path = _inputs(1)[0] if which == "sample" else _karate_file()
    ref = _import(path, "importer")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bvh.BvhWarning)  # the karate takes' Frame Time: 0.0
        data = bvh.read_bvh(str(path))
    mine = armature_from_bvh(data, "built")
    assert [b.name for b in mine.data.bones] == [b.name for b in ref.data.bones]
    for b in ref.data.bones:
        m = mine.data.bones[b.name]
        assert (m.parent.name if m.parent else None) == (b.parent.name if b.parent else None)
        assert m.use_connect == b.use_connect, b.name
        np.testing.assert_allclose(np.array(m.matrix_local), np.array(b.matrix_local), atol=1e-5,
                                   err_msg=b.name)
        assert mine.pose.bones[b.name].rotation_mode == ref.pose.bones[b.name].rotation_mode
    assert tuple(mine.animation_data.action.frame_range) == tuple(ref.animation_data.action.frame_range)
    n = data.n_frames
    frames = sorted({1, 2, n // 3, n // 2, n - 1, n})
    got, want = _pose_matrices(mine, frames), _pose_matrices(ref, frames)
    scale = max(1.0, max(np.abs(m[:3, 3]).max() for fr in want.values() for m in fr.values()))
    worst_rot = worst_loc = 0.0
    for f in frames:
        for name, w in want[f].items():
            g = got[f][name]
            worst_rot = max(worst_rot, float(np.abs(g[:3, :3] - w[:3, :3]).max()))
            worst_loc = max(worst_loc, float(np.abs(g[:3, 3] - w[:3, 3]).max()) / scale)
    print(f"{path.name}: {len(want[1])} bones, frames {frames}: rotation part {worst_rot:.2e}, "
          f"location {worst_loc:.2e} of {scale:.1f}")
    assert worst_rot < 1e-5 and worst_loc < 1e-5, (worst_rot, worst_loc)
    # and the rotations are the core's: the pose reproduces the BVH joint's local rotation
    take = takes.take_from_bvh(data)
    bpy.context.scene.frame_set(2)
    for i, j in enumerate(data.joints):
        pb = mine.pose.bones[j.name]
        rest = np.array(pb.bone.matrix_local)[:3, :3]
        local = rest @ np.array(pb.matrix_basis)[:3, :3] @ rest.T
        np.testing.assert_allclose(local, rotations.quat_to_matrix(take.quats[1, i]), atol=1e-5)


def test_scene_rate_holds_every_rate_the_reader_accepts():
    for fps in (bvh.MIN_FPS, 0.5, 1.0, 23.976, 29.97, 100.0, 119.88, 1000.0, 33333.3, bvh.MAX_FPS):
        whole, base = batch.scene_rate(fps)
        assert 1 <= whole <= 32767 and 1e-5 <= base <= 1e6
        assert abs(whole / base - fps) <= 1e-9 * fps
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError):
            batch.scene_rate(bad)


def test_batch_takes_carry_the_cli_labels(clean, tmp_path):
    """Takes of the same file name in different folders: objects and metrics.json's takes are
    the numpy path's labels (folder/name), not Blender's 'name.001'."""
    src = _inputs(2)
    inputs = []
    for k, p in enumerate(src):
        d = tmp_path / f"set{k}"
        d.mkdir()
        q = d / "take.bvh"
        shutil.copy(p, q)
        inputs.append(q)
    out = tmp_path / "out"
    assert batch.run_batch(inputs, out, AverageOptions.from_mapping(OPTIONS, iterations=1, window=0)) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["takes"] == ["set0/take.bvh", "set1/take.bvh"]
    names = {o.name for o in bpy.data.objects if o.type == "ARMATURE"}
    assert {"set0_take", "set1_take"} <= names


def test_batch_refuses_a_different_skeleton_like_the_numpy_path(clean, tmp_path, capfd):
    good = _inputs(2)
    text = good[1].read_text()
    first_joint = bvh.read_bvh(str(good[1])).joint_names[1]
    other = tmp_path / "renamed.bvh"
    other.write_text(text.replace(f"JOINT {first_joint}", "JOINT Renamed", 1))
    capfd.readouterr()
    assert batch.run_batch([good[0], other], tmp_path / "out", AverageOptions.from_mapping(OPTIONS)) == 2
    err = [ln for ln in capfd.readouterr().err.splitlines() if "error" in ln]
    assert err == [f"[average-actions] error: {other}: skeleton differs from {good[0]}: "
                   f"lacks {first_joint}; has extra joints Renamed"], err
    assert not (tmp_path / "out").exists()


ODD_SKELETON = """HIERARCHY
ROOT Hips
{
  OFFSET 1 2 3
  CHANNELS 3 Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 0 10 0
    CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
    JOINT Neck
    {
      OFFSET 0 12 1
      CHANNELS 0
      JOINT Head
      {
        OFFSET 0 5 0
        CHANNELS 4 Yposition Xrotation Zrotation Yrotation
        End Site
        {
          OFFSET 0 4 0
        }
      }
    }
  }
  JOINT Tail
  {
    OFFSET 0 0 0
    CHANNELS 3 Yrotation Zrotation Xrotation
  }
  JOINT Leg
  {
    OFFSET 4 -9 0.5
    CHANNELS 3 Yrotation Xrotation Zrotation
    End Site
    {
      OFFSET 0 -8 0
    }
  }
}
MOTION
Frames: {frames}
Frame Time: 0.0333333
{rows}
"""


def test_built_armature_reads_odd_skeletons_as_the_core_does(clean, tmp_path):
    """Joints the importer cannot take or reads otherwise (no channels, position channels
    below the root, some position axes only, a zero-length leaf, no root position): the
    evaluated joint positions of the built armature are the core's forward kinematics."""
    from addon.blender.build_armature import armature_from_bvh
    from addon.core.heading import world_positions
    rng = np.random.default_rng(3)
    frames = 7
    rows = "\n".join(" ".join(f"{v:.4f}" for v in np.r_[rng.uniform(-170, 170, 3),
                                                       rng.uniform(-5, 5, 3), rng.uniform(-170, 170, 3),
                                                       rng.uniform(-3, 3, 1), rng.uniform(-170, 170, 9)])
                     for _ in range(frames))
    path = tmp_path / "odd.bvh"
    path.write_text(ODD_SKELETON.replace("{frames}", str(frames)).replace("{rows}", rows))
    data = bvh.read_bvh(str(path))
    obj = armature_from_bvh(data, "odd", frame_start=3)
    take = takes.take_from_bvh(data)
    want = world_positions(take)  # (T, J, 3) in the file's world
    modes = {pb.name: pb.rotation_mode for pb in obj.pose.bones}
    assert modes == {"Hips": "ZXY", "Spine": "ZYX", "Neck": "XYZ", "Head": "XZY", "Tail": "YZX",
                     "Leg": "YXZ"}
    assert tuple(obj.animation_data.action.frame_range) == (3.0, 3.0 + frames - 1)
    scene = bpy.context.scene
    for t in range(frames):
        scene.frame_set(3 + t)
        for j, joint in enumerate(data.joints):
            head = np.array(obj.pose.bones[joint.name].head)
            np.testing.assert_allclose(head, want[t, j], atol=1e-4, err_msg=f"{joint.name} frame {t}")


def test_batch_long_joint_names_are_averaged_with_a_warning(clean, tmp_path, capfd):
    """Names the core reader accepts (up to 1000 bytes) but Blender shortens to 63 bytes, two
    of them alike in their first 63 bytes: averaged, with one warning line naming the file."""
    inputs = []
    long = "\u00e9" * 40  # 80 bytes of UTF-8
    for k, p in enumerate(_inputs(2)):
        text = p.read_text()
        text = text.replace("JOINT LeftLeg", f"JOINT {long}LeftLeg", 1)
        text = text.replace("JOINT RightLeg", f"JOINT {long}RightLeg", 1)
        q = tmp_path / f"long{k}.bvh"
        q.write_text(text)
        inputs.append(q)
    capfd.readouterr()
    out = tmp_path / "out"
    assert batch.run_batch(inputs, out, AverageOptions.from_mapping(OPTIONS, iterations=1, window=0)) == 0
    err = capfd.readouterr().err
    warned = [ln for ln in err.splitlines() if "longer than Blender's 63 bytes" in ln]
    assert len(warned) == 1 and str(inputs[0]) in warned[0], err[-2000:]
    back = bvh.read_bvh(str(out / "average.bvh"))
    first = bvh.read_bvh(str(inputs[0]))
    # average.bvh is written by the core writer from the parse: the names are kept whole, as
    # the numpy path keeps them; only the bones in Blender are shortened
    assert back.joint_names == first.joint_names
    bones = [b.name for o in bpy.data.objects if o.type == "ARMATURE" for b in o.data.bones]
    assert bones and all(len(n.encode()) <= 63 for n in bones)


@pytest.mark.parametrize("frame_time", ["10", "0.00001", "0.0333667"])
def test_batch_extreme_frame_rates(clean, tmp_path, frame_time):
    """The slowest and fastest rates the reader accepts (0.1 and 100,000 fps) and a
    fractional one: the scene holds them and average.bvh says the takes' frame time."""
    inputs = []
    for p in _inputs(2):
        lines = [(f"Frame Time: {frame_time}" if ln.strip().lower().startswith("frame time") else ln)
                 for ln in p.read_text().splitlines()]
        q = tmp_path / p.name
        q.write_text("\n".join(lines) + "\n")
        inputs.append(q)
    out = tmp_path / "out"
    assert batch.run_batch(inputs, out, AverageOptions.from_mapping(OPTIONS, iterations=1, window=0)) == 0
    scene = bpy.context.scene
    assert scene.render.fps / scene.render.fps_base == pytest.approx(1.0 / float(frame_time), rel=1e-6)
    back = bvh.read_bvh(str(out / "average.bvh"))
    assert back.frame_time == pytest.approx(float(frame_time), rel=1e-4)


def test_blender_name_cuts_at_a_character_and_stays_unique():
    from addon.blender.build_armature import blender_name
    long = "\u00e9" * 40 + "Leg"
    a = blender_name(long)
    assert len(a.encode()) <= 63 and a == "\u00e9" * 31
    b = blender_name(long, {a})
    assert b == "\u00e9" * 29 + ".001" and len(b.encode()) <= 63
    assert blender_name("Hips", {"Hips", "Hips.001"}) == "Hips.002"
    assert blender_name("Hips") == "Hips"


def test_batch_blend_keeps_a_reference_compare_take_can_use(clean, tmp_path):
    """The averaged armature in average.blend carries the run's reference in pose-bone space:
    Compare Take's reading of a take armature finds the unmodified take inside the range."""
    from addon.blender import read_actions, reference_store
    from addon.core.compare import compare_take

    inputs = _inputs(4)
    out = tmp_path / "out"
    assert batch.run_batch(inputs[:3], out, AverageOptions.from_mapping(OPTIONS, iterations=5)) == 0
    avg = next(o for o in bpy.data.objects if o.name.endswith("_average"))
    ref = reference_store.load(avg)
    assert ref.bone_names == [b.name for b in avg.data.bones]
    take = next(o for o in bpy.data.objects if o.type == "ARMATURE" and o is not avg)
    got, _start = read_actions.pose_rotations(take, ref.bone_names, ref.fps)
    c = compare_take(ref, got, take_name=take.name, fps=ref.fps, bone_names=list(ref.bone_names))
    assert c.flagged_bones == []
    # the distances of a reference take to the average, read back in pose space, are the
    # reference's own (angles do not depend on the space)
    assert float(np.median(c.deviation_deg)) < 5.0
