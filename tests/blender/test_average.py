"""The operator on armatures made in Blender: identical takes give back the take, inputs stay
unchanged, sparse keys are evaluated, the result is selected and sets the frame range."""
import numpy as np
import pytest

from tests.data_paths import import_or_require  # noqa: E402

bpy = import_or_require("bpy", "BPY")

import blender_helpers as H  # noqa: E402
from addon.blender import action_compat, operators, read_actions, run  # noqa: E402

FRAMES = 48


def _three_copies(mode, seed=0, root=True, frame_start=1, step=1):
    a = H.make_armature("TakeA", rotation_mode=mode)
    q = H.smooth_motion(FRAMES, len(H.BONES), seed=seed)
    loc = np.stack([np.linspace(0, 0.5, FRAMES), 0.1 * np.sin(np.linspace(0, 3, FRAMES)),
                    np.zeros(FRAMES)], axis=-1) if root else None
    H.key_take(a, q, loc, frame_start=frame_start, name="ActA", step=step)
    b = H.copy_take(a, "TakeB")
    c = H.copy_take(a, "TakeC")
    H.select([a, b, c], active=a)
    return a, b, c


def _settings(**kw):
    """Scene settings; ``window`` in frames is set as seconds at the scene's frame rate."""
    s = bpy.context.scene.average_actions
    render = bpy.context.scene.render
    fps = render.fps / render.fps_base
    s.window_seconds = 0  # no smoothing: the average of identical takes is the take itself
    for k, v in kw.items():
        if k == "window":
            k, v = "window_seconds", v / fps
        assert hasattr(s, k), k
        setattr(s, k, v)
    return s


MIXED = {"Hips": "QUATERNION", "Spine": "XYZ", "Head": "ZYX", "LeftArm": "AXIS_ANGLE",
         "RightArm": "YZX", "LeftLeg": "ZXY", "RightLeg": "XZY"}


@pytest.mark.parametrize("mode", ["QUATERNION", "XYZ", "ZYX", "MIXED"])
def test_identical_takes_give_back_the_take(clean, mode):
    a, b, c = _three_copies(MIXED if mode == "MIXED" else mode, seed=3)
    _settings()
    assert bpy.ops.anim.average_actions() == {"FINISHED"}
    new = bpy.context.view_layer.objects.active
    assert new not in (a, b, c) and new.type == "ARMATURE" and new.select_get()
    # the new armature is active; the inputs stay selected beside it (Graph Editor comparison)
    assert set(bpy.context.selected_objects) == {new, a, b, c}
    assert new.data != a.data and [bn.name for bn in new.data.bones] == [bn.name for bn in a.data.bones]
    for pb in new.pose.bones:
        assert pb.rotation_mode == a.pose.bones[pb.name].rotation_mode
    scene = bpy.context.scene
    assert (scene.frame_start, scene.frame_end) == (1, FRAMES)
    names = [pb.name for pb in a.pose.bones]
    frames = list(range(1, FRAMES + 1))
    qa, pa = H.pose_rotations(a, names, frames)
    qn, pn = H.pose_rotations(new, names, frames)
    ang = H.quat_angle(qa, qn)
    assert ang.max() < 1e-4, (mode, ang.max(axis=0))
    assert np.abs(pa - pn).max() < 1e-4
    # every bone keyed on every frame, linear
    fcs = list(action_compat.iter_fcurves(new))
    assert fcs and all(len(fc.keyframe_points) == FRAMES for fc in fcs)
    assert all(k.interpolation == "LINEAR" for fc in fcs for k in fc.keyframe_points)
    # summary on the scene
    s = scene.average_actions
    assert s.has_result and s.last_object == new.name and s.last_takes == 3
    assert s.last_frames == FRAMES and s.last_worst_bone in names


def test_euler_keys_are_continuous(clean):
    """A bone that spins past 180 degrees keeps continuous Euler keys."""
    a = H.make_armature("Spin", rotation_mode="XYZ")
    t = np.linspace(0, 2.5 * np.pi, FRAMES)
    q = np.tile(np.array([1.0, 0, 0, 0]), (FRAMES, len(H.BONES), 1))
    q[:, 1] = np.stack([np.cos(t / 2), np.zeros_like(t), np.zeros_like(t), np.sin(t / 2)], -1)
    H.key_take(a, q, name="SpinAct")
    b = H.copy_take(a, "Spin2")
    H.select([a, b])
    _settings()
    bpy.ops.anim.average_actions()
    new = bpy.context.view_layer.objects.active
    fcm = action_compat.fcurve_map(new)
    fc = fcm[(new.pose.bones["Spine"].path_from_id("rotation_euler"), 2)]
    z = np.array([k.co[1] for k in fc.keyframe_points])
    assert np.abs(np.diff(z)).max() < 0.5
    assert z.max() - z.min() > 1.5 * np.pi


def test_inputs_unchanged(clean):
    a, b, c = _three_copies(MIXED, seed=5)
    c.pose.bones["Spine"].rotation_mode = "YXZ"  # a take in another mode than the first
    state = H.fcurves_hash([a, b, c])
    actions = {o.name: action_compat.active_action(o).name for o in (a, b, c)}
    _settings(window=5)
    bpy.ops.anim.average_actions()
    assert H.fcurves_hash([a, b, c]) == state
    assert {o.name: action_compat.active_action(o).name for o in (a, b, c)} == actions


def test_sparse_keys_are_evaluated(clean):
    """Keys every 6 frames (Bezier): the reader evaluates the F-curves on every frame."""
    a = H.make_armature("Sparse", rotation_mode="XYZ")
    q = H.smooth_motion(FRAMES, len(H.BONES), seed=7)
    H.key_take(a, q, name="SparseAct", step=6)
    quats, _start = read_actions.pose_rotations(a, [pb.name for pb in a.pose.bones], 24.0)
    assert quats.shape == (FRAMES, len(H.BONES), 4)
    names = [pb.name for pb in a.pose.bones]
    frames = list(range(1, FRAMES + 1))
    scene = bpy.context.scene
    for i, f in enumerate(frames):
        scene.frame_set(f)
        for b, n in enumerate(names):
            ref = np.array(a.pose.bones[n].matrix_basis.to_quaternion())
            assert H.quat_angle(ref, quats[i, b]) < 1e-5


def test_frame_start_and_root_location(clean):
    a, b, c = _three_copies("QUATERNION", seed=8, frame_start=11)
    _settings(root_translation=True)
    bpy.ops.anim.average_actions()
    new = bpy.context.view_layer.objects.active
    scene = bpy.context.scene
    assert (scene.frame_start, scene.frame_end) == (11, 10 + FRAMES)
    for f in (11, 30, 10 + FRAMES):
        scene.frame_set(f)
        assert (new.pose.bones["Hips"].location - a.pose.bones["Hips"].location).length < 1e-5


def test_root_translation_off(clean):
    a, b, c = _three_copies("QUATERNION", seed=9)
    _settings(root_translation=False)
    bpy.ops.anim.average_actions()
    new = bpy.context.view_layer.objects.active
    paths = {fc.data_path for fc in action_compat.iter_fcurves(new)}
    assert not any(p.endswith(".location") for p in paths)


def test_sync_function_is_the_button_code_path(clean):
    """``run_average`` (used by the batch) gives the same keys as the button."""
    a, b, c = _three_copies("ZYX", seed=10)
    _settings(window=4)
    bpy.ops.anim.average_actions()
    first = bpy.context.view_layer.objects.active
    opts = bpy.context.scene.average_actions.to_options()
    H.select([a, b, c], active=a)
    outcome = run.run_average(bpy.context, [a, b, c], opts)
    k1 = {(fc.data_path, fc.array_index): [tuple(k.co) for k in fc.keyframe_points]
          for fc in action_compat.iter_fcurves(first)}
    k2 = {(fc.data_path, fc.array_index): [tuple(k.co) for k in fc.keyframe_points]
          for fc in action_compat.iter_fcurves(outcome.object)}
    assert k1 == k2


def test_panel_draws(clean, registered):
    """The panel and its sub-panels are registered in the sidebar's Average tab."""
    from addon.blender import panel
    assert panel.VIEW3D_PT_average_actions.bl_category == "Average"
    assert hasattr(bpy.types, "VIEW3D_PT_average_actions")
    for sub in panel.PANELS[1:]:
        assert sub.bl_parent_id == panel.PANEL_ID and hasattr(bpy.types, sub.bl_idname)
