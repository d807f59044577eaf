"""Bad input gets a clear error report and changes nothing."""
import pytest

from tests.data_paths import import_or_require  # noqa: E402

bpy = import_or_require("bpy", "BPY")

import blender_helpers as H  # noqa: E402

BONES_NO_ARM = tuple(b for b in H.BONES if b[0] != "LeftArm")
BONES_OTHER_ROOT = (("Pelvis", None, (0, 0, 1.0), (0, 0, 1.2)),) + tuple(
    (n, "Pelvis" if p == "Hips" else p, h, t) for n, p, h, t in H.BONES if n != "Hips")


def _take(name, bones=H.BONES, frames=20, seed=0):
    obj = H.make_armature(name, bones=bones, rotation_mode="XYZ")
    H.key_take(obj, H.smooth_motion(frames, len(bones), seed=seed), name=f"{name}Act")
    return obj


def _run_expect_error(objs, match):
    H.select(objs)
    state = H.scene_state()
    hashes = H.fcurves_hash([o for o in objs if o.type == "ARMATURE" and o.animation_data])
    with pytest.raises(RuntimeError, match=match):
        bpy.ops.anim.average_actions()
    assert H.scene_state() == state
    assert H.fcurves_hash([o for o in objs if o.type == "ARMATURE" and o.animation_data]) == hashes
    assert not bpy.context.scene.average_actions.has_result


def test_one_armature(clean):
    a = _take("Only")
    _run_expect_error([a], r"at least two armatures.*'Only'")


def test_no_armature(clean):
    mesh = bpy.data.objects.new("Plain", None)
    bpy.context.scene.collection.objects.link(mesh)
    _run_expect_error([mesh], r"at least two armatures.*none")


def test_armature_without_action(clean):
    a = _take("WithAct")
    b = H.make_armature("NoAct")
    _run_expect_error([a, b], r"Armature 'NoAct' has no active action")


def test_action_without_keys(clean):
    a = _take("Keyed")
    b = H.make_armature("Empty")
    b.animation_data_create()
    b.animation_data.action = bpy.data.actions.new("EmptyAct")
    _run_expect_error([a, b], r"Action 'EmptyAct' of armature 'Empty' has no keyframes")


def test_bone_names_differ_without_common_root(clean):
    a = _take("Std")
    b = _take("Renamed", bones=BONES_OTHER_ROOT, seed=1)
    _run_expect_error([a, b], r"root bone 'Hips'.*'Renamed' lacks 'Hips'.*'Renamed' has 'Pelvis'")


def test_bone_names_differ_with_common_root_warns_and_averages_common(clean):
    a = _take("Full")
    b = _take("NoLeftArm", bones=BONES_NO_ARM, seed=1)
    H.select([a, b])
    bpy.ops.anim.average_actions()
    new = bpy.context.view_layer.objects.active
    assert new.name == "Full_average"
    s = bpy.context.scene.average_actions
    assert "common bones" in s.last_warning and "'NoLeftArm' lacks 'LeftArm'" in s.last_warning
    from addon.blender import action_compat
    keyed = {fc.data_path.split('"')[1] for fc in action_compat.iter_fcurves(new)}
    assert keyed == {b[0] for b in BONES_NO_ARM}


def test_wrong_mode(clean):
    a, b = _take("A"), _take("B", seed=1)
    H.select([a, b])
    bpy.ops.object.mode_set(mode="POSE")
    with pytest.raises(RuntimeError, match="poll"):
        bpy.ops.anim.average_actions()
    bpy.ops.object.mode_set(mode="OBJECT")
