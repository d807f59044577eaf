"""The sidebar averages what the command line averages: real-data-shaped takes imported with
Import Takes and with Blender's own BVH importer, averaged by the button's synchronous path,
measured in the lead take's frame and file units."""
import numpy as np
import pytest

from tests.data_paths import import_or_require  # noqa: E402

bpy = import_or_require("bpy", "BPY")

import blender_helpers as H  # noqa: E402
from addon.blender import import_ui, read_actions, run  # noqa: E402
from addon.core import heading  # noqa: E402
from addon.core.bvh import read_bvh  # noqa: E402
from addon.core.options import AverageOptions  # noqa: E402
from addon.core.takes import take_from_bvh  # noqa: E402
from addon.file_run import average_read, read_checked  # noqa: E402
from tests.fixtures import realdata  # noqa: E402

OPTIONS = AverageOptions(iterations=10)
FIXTURES = {"walker_30fps": realdata.walker_30fps, "skeleton_100_joints_60fps": realdata.skeleton_100_joints_60fps}


def _hips(take):
    """``(T, 3)`` world positions of the hips and the take's up vector."""
    up = heading.up_vector(heading.up_axis(take))
    return heading.world_positions(take)[:, take.bones.index("Hips")], up


def _travel(take):
    p, up = _hips(take)
    d = p[-1] - p[0]
    return float(np.linalg.norm(d - np.dot(d, up) * up))


def _figures(average_obj, files, scene):
    """What the issue measures: the average's hips travel, its first frame's distance to the
    mean of the takes' second frames, its duration, and the takes' own."""
    fps = scene.render.fps / scene.render.fps_base
    avg, _src = read_actions.read_take(average_obj, [b.name for b in average_obj.data.bones], fps)
    takes = [take_from_bvh(read_bvh(f)) for f in files]
    start, end = average_obj.animation_data.action.frame_range
    second = np.mean([heading.world_positions(t)[1] for t in takes], axis=0)
    # the imported skeleton may be turned (Blender's importer: Z up); compare in its own axes
    first = heading.world_positions(avg)[0]
    rot = _axes(takes[0], avg)
    return dict(travel=_travel(avg), takes=float(np.median([_travel(t) for t in takes])),
                first=float(np.max(np.linalg.norm(first - second @ rot.T, axis=-1))),
                seconds=(end - start) / fps, longest=max((t.n_frames - 1) / t.fps for t in takes))


def _axes(file_take, avg_take):
    """The rotation from the file's axes to the armature's (identity or Y up -> Z up)."""
    a = heading.rest_positions(file_take.parents, file_take.offsets)
    b = heading.rest_positions(avg_take.parents, avg_take.offsets)
    idx = [file_take.bones.index(n) for n in avg_take.bones]
    u, _s, vt = np.linalg.svd((a[idx] - a[idx].mean(0)).T @ (b - b.mean(0)))
    return (u @ vt).T


def _file_run(files):
    datas, caught = read_checked(files)
    return average_read(files, datas, caught, OPTIONS)


def _assert_figures(f, trimmed):
    assert abs(f["travel"] - f["takes"]) <= 0.15 * f["takes"], f
    assert abs(f["seconds"] - f["longest"]) <= 0.05 * f["longest"], f
    if trimmed:
        assert f["first"] <= 20.0, f  # centimetres: the T-pose frame is not in the average


@pytest.mark.parametrize("name", sorted(FIXTURES))
def test_import_takes_averages_as_the_command_line(clean, tmp_path, name):
    files = FIXTURES[name](tmp_path, n=4)
    made, problems, note = import_ui.import_takes(bpy.context, files)
    assert problems == [] and "scene set to" in note
    scene = bpy.context.scene
    assert scene.render.fps / scene.render.fps_base == pytest.approx(read_bvh(files[0]).fps, rel=1e-4)
    assert all(o.scale[0] == pytest.approx(0.01) for o in made)  # centimetre skeletons
    H.select(made, active=made[0])
    outcome = run.run_average(bpy.context, None, OPTIONS)
    cli = _file_run(files)
    q, p = np.asarray(outcome.result.output), np.asarray(cli.result.output)
    sign = np.where(np.sum(q * p, axis=-1, keepdims=True) < 0, -1.0, 1.0)
    assert np.abs(q * sign - p).max() <= 1e-6
    assert outcome.result.position_joints == cli.result.position_joints
    lead = cli.prep.takes[0]
    size = np.ptp(heading.rest_positions(lead.parents, lead.offsets), axis=0).max()
    assert np.abs(np.asarray(outcome.result.output_positions) - cli.result.output_positions).max() <= 1e-6 * size
    assert outcome.result.take_names == [o.name for o in made]
    f = _figures(outcome.object, files, scene)
    print(name, "Import Takes", f)
    _assert_figures(f, trimmed=name.startswith("skeleton"))
    if name == "walker_30fps":  # the static Root is not the body: hidden, as the renders leave it out
        bones = outcome.object.data.bones
        assert bones["Root"].hide and not any(bones[n].hide for n in ("Hips", "LeftFoot", "Head"))


@pytest.mark.parametrize("name", sorted(FIXTURES))
def test_blenders_importer_averages_as_the_command_line(clean, tmp_path, name):
    files = FIXTURES[name](tmp_path, n=4)
    # File > Import > BVH with Update Scene FPS (so the takes play at their recorded speed)
    made = [H.blender_import(f, update_scene_fps=True) for f in files]
    H.select(made, active=made[0])
    outcome = run.run_average(bpy.context, None, OPTIONS)
    cli = _file_run(files)
    # keys hold 32-bit floats: the normalized distances per take and over the moving bones agree
    # to 1 % (single bones may differ more: a 1e-8 change of the takes flips warping paths
    # between near-equal costs)
    a, b = outcome.result, cli.result
    np.testing.assert_allclose(np.mean(a.normalized_distance, 1), np.mean(b.normalized_distance, 1), rtol=0.01)
    assert a.moving_mean_distance == pytest.approx(b.moving_mean_distance, rel=0.01)
    f = _figures(outcome.object, files, bpy.context.scene)
    print(name, "Blender's importer", f)
    _assert_figures(f, trimmed=name.startswith("skeleton"))


def test_sample_metrics_through_the_sidebar(clean):
    """The stored sample metrics (tests/cli/test_sample_metrics.py) through Import Takes and the
    button: the same numbers as the command line's."""
    import json
    from pathlib import Path

    from tests.cli.test_sample_metrics import STORED, _equal

    files = sorted((Path(__file__).resolve().parents[2] / "sample_bvh").glob("take_*.bvh"))
    made, problems, _note = import_ui.import_takes(bpy.context, files)
    assert problems == []
    H.select(made, active=made[0])
    # as the command line test runs it: the rounds version 1 ran (--step 1 --tolerance 1e-5) and
    # --no-settle (settled bones move the last costs by 1.7e-7)
    outcome = run.run_average(bpy.context, None, AverageOptions(backend="numpy", settle=False, step=1.0,
                                                                tolerance=1e-5))
    old = json.loads(STORED.read_text())
    # the runner's own entries: the takes are named after their objects here
    for key in ("seconds", "inputs", "takes", "backend"):
        old.pop(key, None)
    new = outcome.result.to_metrics()
    assert outcome.result.take_names == [f.stem for f in files]
    assert new["frame_rate"] == pytest.approx(old.pop("fps"))
    assert outcome.warnings == old.pop("warnings")
    _equal(old, new, "metrics")


def _duration(obj, scene):
    start, end = obj.animation_data.action.frame_range
    return (end - start) / (scene.render.fps / scene.render.fps_base)


def test_mixed_rates_and_a_scene_with_other_animation_play_at_the_recorded_speed(clean, tmp_path):
    """A scene that holds other animation keeps its rate: the takes are keyed in scene time and
    read at their own keys; mixed rates are resampled to the highest, as on the command line."""
    bpy.ops.mesh.primitive_cube_add()
    cube = bpy.context.active_object
    cube.keyframe_insert("location", frame=1)
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = 24, 1.0
    files = realdata.multi_rate(tmp_path)  # 30, 60 and 120 fps
    made, problems, note = import_ui.import_takes(bpy.context, files)
    assert problems == [] and "keyed at the scene's 24 fps" in note
    assert scene.render.fps == 24
    takes = [take_from_bvh(read_bvh(f)) for f in files]
    for obj, t in zip(made, takes):  # each take lasts as long as recorded, in scene time
        assert _duration(obj, scene) == pytest.approx((t.n_frames - 1) / t.fps, rel=1e-3)
    H.select(made, active=made[0])
    outcome = run.run_average(bpy.context, None, OPTIONS)
    assert outcome.result.fps == pytest.approx(120.0, rel=1e-4)
    assert any("to 120 fps" in w for w in outcome.warnings)
    longest = max((t.n_frames - 1) / t.fps for t in takes)
    assert _duration(outcome.object, scene) == pytest.approx(longest, rel=0.05)
    cli = _file_run(files)
    q, p = np.asarray(outcome.result.output), np.asarray(cli.result.output)
    sign = np.where(np.sum(q * p, axis=-1, keepdims=True) < 0, -1.0, 1.0)
    assert np.abs(q * sign - p).max() <= 1e-6


def test_renders_map_the_paths_onto_the_kept_frames_of_trimmed_takes(clean, tmp_path):
    """A take whose T-pose first frame was trimmed: the renders' aligned frames start at its
    second frame, and a take averaged with its own copy is aligned frame for frame."""
    import json
    import shutil

    from addon.blender.reference_store import RENDER_PROP
    from addon.blender.render.actors import aligned_take_frames

    first = realdata.skeleton_100_joints_60fps(tmp_path, n=1)[0]
    copy = tmp_path / "copy.bvh"
    shutil.copy(first, copy)
    made, problems, _note = import_ui.import_takes(bpy.context, [first, copy])
    assert problems == []
    H.select(made, active=made[0])
    outcome = run.run_average(bpy.context, None, OPTIONS)
    data = json.loads(outcome.object[RENDER_PROP])
    f0, f1 = made[0].animation_data.action.frame_range
    assert data["take_starts"] == pytest.approx([f0 + 1] * 2)  # the T-pose frame left out
    assert data["take_lengths"] == pytest.approx([f1 - f0] * 2)
    a0, a1 = outcome.object.animation_data.action.frame_range
    n_avg = int(round(a1 - a0)) + 1
    frames = aligned_take_frames(data["paths"][0], n_avg, data["take_lengths"][0], data["take_starts"][0])
    np.testing.assert_allclose(frames, f0 + 1 + np.arange(n_avg), atol=1e-6)


def test_compare_take_reads_a_take_keyed_in_scene_time_at_its_recorded_rate(clean, tmp_path):
    """30 fps takes keyed into a 24 fps scene: Compare Take times the take in seconds at its own
    rate, so a take of the average lines up frame for frame over its recorded duration."""
    from addon.blender import compare_ui
    from addon.core.options import CompareOptions

    bpy.ops.mesh.primitive_cube_add()
    bpy.context.active_object.keyframe_insert("location", frame=1)  # other animation: keep 24 fps
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = 24, 1.0
    files = realdata.walker_30fps(tmp_path, n=3)
    made, problems, note = import_ui.import_takes(bpy.context, files)
    assert problems == [] and "keyed at the scene's 24 fps" in note
    H.select(made, active=made[0])
    avg = run.run_average(bpy.context, None, OPTIONS).object
    H.select([made[1], avg], active=avg)
    (_take, _copy, comparison, _page), = compare_ui.compare_selected(
        bpy.context, CompareOptions(), str(tmp_path / "reports"))
    recorded = (read_bvh(files[1]).n_frames - 1) / 30.0
    assert comparison.take_time_s[-1] == pytest.approx(recorded, rel=0.03)
