"""The figure, the aligned copies and the PNG tools, checked inside this bpy process."""
import numpy as np
import pytest

from addon.blender.render import png
from tests.pngs import read_png


def _fcurves(action):
    from addon.blender import action_compat
    return action_compat.fcurves_for_slot(action)


def _load(name):
    """The render modules as the child loads them (no registration needed)."""
    import importlib
    return importlib.import_module(f"addon.blender.render.{name}")


def _group_points(obj, group, depsgraph):
    import bpy  # noqa: F401
    oe = obj.evaluated_get(depsgraph)
    mesh = oe.to_mesh()
    try:
        gi = obj.vertex_groups[group].index
        pts = [tuple(oe.matrix_world @ v.co) for v in mesh.vertices
               if any(g.group == gi for g in obj.data.vertices[v.index].groups)]
    finally:
        oe.to_mesh_clear()
    return np.array(pts)


def test_one_skinned_mesh_per_armature(fresh_scene):
    import bpy
    figure = _load("figure")
    _, names, _ = fresh_scene
    arm = bpy.data.objects[names[0]]
    n_objects = len(bpy.data.objects)
    body = figure.build_figure(arm, name="body")
    assert len(bpy.data.objects) == n_objects + 1
    assert body.type == "MESH" and body.parent == arm
    mods = [m for m in body.modifiers if m.type == "ARMATURE"]
    assert len(mods) == 1 and mods[0].object == arm and mods[0].use_vertex_groups
    # every bone but those without a length of their own (the BVH leaves without an End Site,
    # which the importer gives a 0.1 stub)
    hidden = {b.name for b in arm.data.bones if b.length < 1e-3 * figure.rig_size(arm)}
    assert hidden and body["average_actions_hidden"] == ",".join(sorted(hidden))
    assert {g.name for g in body.vertex_groups} == {b.name for b in arm.data.bones} - hidden
    weights = [(len(v.groups), v.groups[0].weight) for v in body.data.vertices]
    assert all(n == 1 and w == 1.0 for n, w in weights)
    assert 1000 < len(body.data.vertices) < 20000
    assert tuple(body.active_material.diffuse_color) == pytest.approx(figure.AVERAGE_COLOR)


def test_figure_follows_the_bones(fresh_scene):
    """At every frame the evaluated vertices of a bone's group sit around that posed bone."""
    import bpy
    figure = _load("figure")
    _, names, n = fresh_scene
    arm = bpy.data.objects[names[0]]
    body = figure.build_figure(arm, name="body")
    size = figure.rig_size(arm)
    scene = bpy.context.scene
    leg = next(b.name for b in arm.data.bones if "right" in b.name.lower()
               and ("leg" in b.name.lower() or "shin" in b.name.lower()))
    for f in (1, n // 2, n):
        scene.frame_set(f)
        dg = bpy.context.evaluated_depsgraph_get()
        pts = _group_points(body, leg, dg)
        pb = arm.pose.bones[leg]
        head = np.array(tuple(arm.matrix_world @ pb.head))
        tail = np.array(tuple(arm.matrix_world @ pb.tail))
        d = tail - head
        t = np.clip((pts - head) @ d / (d @ d), 0, 1)
        dist = np.linalg.norm(pts - (head + t[:, None] * d), axis=1)
        assert dist.max() < 0.08 * size, f"frame {f}: body strays {dist.max():.2f} from {leg}"


def test_projected_foot_moves_with_the_kick(fresh_scene):
    """Seen by a fixed camera, the right foot's part of the body moves when the leg kicks."""
    import bpy
    from bpy_extras.object_utils import world_to_camera_view
    figure, stage, actors = _load("figure"), _load("stage"), _load("actors")
    kick_frames = _load("kick_frames")
    _, names, n = fresh_scene
    scene = bpy.context.scene
    arm = bpy.data.objects[names[0]]
    body = figure.build_figure(arm, name="body")
    coll = stage.render_collection(scene)
    cam = stage.add_camera(scene, coll)
    pts = stage.corners(scene, [body], range(1, n + 1, 10)).reshape(-1, 3)
    center = (pts.min(0) + pts.max(0)) / 2
    d = stage.view_direction(-90, 10)
    stage.place_camera(cam, center, d, stage.fit_distance(cam.data, 4 / 3, pts, center, d))
    tails = actors.bone_trajectories(scene, arm, range(1, n + 1))[2]
    frames, info = kick_frames.pick_frames(arm, list(range(1, n + 1)), tails)
    foot = info["effector"]
    if foot not in body.vertex_groups:  # a stub without length of its own: its shin carries it
        foot = arm.data.bones[foot].parent.name
    boxes = {}
    for f in (1, info["highest_frame"]):
        scene.frame_set(f)
        pts = _group_points(body, foot, bpy.context.evaluated_depsgraph_get())
        from mathutils import Vector
        uv = np.array([tuple(world_to_camera_view(scene, cam, Vector(p)))[:2] for p in pts])
        boxes[f] = uv.min(0), uv.max(0)
    (a0, a1), (b0, b1) = boxes[1], boxes[info["highest_frame"]]
    assert np.all((a0 >= 0) & (a1 <= 1) & (b0 >= 0) & (b1 <= 1)), "foot leaves the picture"
    centre_shift = np.linalg.norm((a0 + a1) / 2 - (b0 + b1) / 2)
    assert centre_shift > 0.1          # a tenth of the picture
    assert b1[1] > a1[1] + 0.05        # the kicking foot is higher in the picture


def test_aligned_take_frames_follow_the_path(need_bpy):
    actors = _load("actors")
    path = np.array([[0, 0], [1, 0], [2, 1], [2, 2], [3, 3], [4, 3], [4, 4]])
    j = actors.aligned_take_frames(path, 5, 5, take_start=1)
    assert j.tolist() == [1, 1, 2.5, 4, 4.5]
    # a take twice as long: the resampled index maps onto its own frames
    j = actors.aligned_take_frames(path, 5, 9, take_start=1)
    assert j.tolist() == [1, 1, 4, 7, 8]
    # no path: uniform retiming end to end
    assert actors.aligned_take_frames(None, 3, 5, 10).tolist() == [10, 12, 14]


def test_aligned_copies_leave_the_inputs_alone(fresh_scene):
    import bpy
    import render_scenes
    actors = _load("actors")
    _, names, n = fresh_scene
    scene = bpy.context.scene
    take = bpy.data.objects[names[1]]
    act = take.animation_data.action
    before = {(fc.data_path, fc.array_index): [tuple(k.co) for k in fc.keyframe_points]
              for fc in _fcurves(act)}
    path = render_scenes.uniform_path(n, n)
    bone = next(pb.name for pb in take.pose.bones if "right" in pb.name.lower()
                and "leg" in pb.name.lower())
    t0, t1 = actors.frame_range(take)
    scene.frame_set(t1)
    want = np.array(tuple(take.pose.bones[bone].matrix_basis.to_quaternion()))
    cast = actors.cast(scene, names[0], [names[1]], [path], None, layout="overlay")
    shown = cast.takes[0].armature
    assert shown is not take and shown.animation_data.action is not act
    assert take.animation_data.action is act
    after = {(fc.data_path, fc.array_index): [tuple(k.co) for k in fc.keyframe_points]
             for fc in _fcurves(act)}
    assert after == before
    # the copy at average frame i shows the take at its aligned frame
    aligned = actors.aligned_take_frames(path, n, t1 - t0 + 1, t0)
    orig = {(fc.data_path, fc.array_index): fc for fc in _fcurves(act)}
    copy = _fcurves(shown.animation_data.action)
    assert len(copy) == len(orig)
    for fc in copy:
        src = orig[(fc.data_path, fc.array_index)]
        for i in (0, n // 3, n // 2, 2 * n // 3, n - 1):
            assert fc.evaluate(1 + i) == pytest.approx(src.evaluate(float(aligned[i])), abs=1e-4)
    # and the pose follows: at the last frame the copy stands where the take ends
    scene.frame_set(n)
    got = np.array(tuple(shown.pose.bones[bone].matrix_basis.to_quaternion()))
    assert min(np.abs(want - got).max(), np.abs(want + got).max()) < 1e-3

def test_the_tests_png_reader_matches_blender(kick_render):
    from addon.blender.render.kick_frames import image_pixels
    _, result = kick_render
    f = result["kick-frames"]["files"][0]
    mine, theirs = read_png(f).astype(int), image_pixels(f).astype(int)
    assert np.abs(mine[..., :3] - theirs).max() <= 1


def test_png_roundtrip_and_font(tmp_path):
    img = np.zeros((20, 30, 3), np.uint8)
    img[..., 0] = np.arange(30)[None, :] * 8
    png.draw_label(img, "F 120", 1, 1, scale=1)
    path = png.write_png(tmp_path / "a.png", img)
    back = read_png(path)
    assert back.shape == (20, 30, 3) and np.array_equal(back, img)
    m = png.text_mask("0123456789", scale=2)
    assert m.shape == (14, (6 * 10 - 1) * 2) and m.any()
    sheet = png.contact_sheet([img, img, img], ["1", "2", "3"], columns=2)
    assert sheet.shape == (2 * 20 + 3 * 6, 2 * 30 + 3 * 6, 3)


def test_figures_stand_upright_whatever_the_import_axes(need_bpy, tmp_path):
    """Imported with Z-up axes the sample lies along Y; the render stands it on the ground."""
    import bpy
    import render_scenes
    actors = _load("actors")
    files = render_scenes.fixed_copies(render_scenes.sample_files(1), tmp_path)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    import addon_utils
    addon_utils.enable("io_anim_bvh", default_set=True)
    bpy.ops.import_anim.bvh(filepath=str(files[0]), frame_start=1, use_fps_scale=False,
                            axis_forward="Y", axis_up="Z")
    arm = bpy.context.active_object
    scene = bpy.context.scene
    up = actors.motion_up(scene, arm, [1, 50])
    assert abs(up[2]) < 0.5  # this import lies down
    cast = actors.cast(scene, arm.name, [], layout="overlay")
    shown = cast.average.armature
    for f in (1, 60):
        scene.frame_set(f)
        pos = {pb.name: np.array(tuple(shown.matrix_world @ pb.head)) for pb in shown.pose.bones}
        head = pos[next(n for n in pos if "head" in n.lower())]
        feet = [p for n, p in pos.items() if "foot" in n.lower()]
        assert head[2] - max(p[2] for p in feet) > 0.5 * actors.figure.rig_size(arm) * 0.5
