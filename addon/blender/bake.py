"""Bake an ``AverageResult`` into a new armature object with a new action.

The new armature copies the first take's armature data (its rest pose) and object transform;
each bone gets the first take's rotation mode and is keyed on every frame, written in bulk.
The average's rotations and translations are in the joint convention of
:mod:`read_actions` and keyed back as pose-bone values on the lead's rest pose. The average is named ``<lead>_average``, its bones
get their own colour and it is drawn in front (``mark_average``).
"""
import numpy as np

from ..core import rotations
from . import action_compat, reduce_keys


def rotation_channels(quats, mode):
    """``(L, n)`` channel values of the ``(L, 4)`` quaternions in rotation ``mode``:
    quaternions with sign continuity, Euler angles continuous frame to frame, or axis-angle."""
    quats = np.asarray(quats, dtype=np.float64)
    if mode == "QUATERNION":
        return "rotation_quaternion", rotations.make_continuous(quats, axis=0)
    if mode == "AXIS_ANGLE":
        q = rotations.make_continuous(quats, axis=0)
        return "rotation_axis_angle", rotations.quat_to_axis_angle(q)
    return "rotation_euler", rotations.quat_to_euler(quats, mode, continuous=True)


def write_fcurve(action, obj, data_path, index, frames, values, group):
    """One F-curve with a LINEAR key on every frame, written with ``foreach_set``."""
    fc = action_compat.new_fcurve(action, obj, data_path, index, group)
    n = len(frames)
    fc.keyframe_points.add(n)
    co = np.empty(2 * n, dtype=np.float32)
    co[0::2] = frames
    co[1::2] = values
    fc.keyframe_points.foreach_set("co", co)
    fc.keyframe_points.foreach_set("interpolation", [_LINEAR] * n)
    fc.update()
    return fc


def _linear_enum():
    import bpy
    items = bpy.types.Keyframe.bl_rna.properties["interpolation"].enum_items
    return items["LINEAR"].value


_LINEAR = _linear_enum()


def _link(obj, source, scene):
    for coll in source.users_collection:
        if coll == scene.collection or coll in scene.collection.children_recursive:
            coll.objects.link(obj)
            return
    scene.collection.objects.link(obj)


AVERAGE_PALETTE = "THEME09"  # the bone colour that tells the average from its takes


def average_name(lead_name: str) -> str:
    """The name of the average of takes led by ``lead_name``: ``"<lead>_average"``."""
    return f"{lead_name}_average"


def mark_average(obj) -> None:
    """Give the average's bones their own colour (Blender 4.0+ bone colour palettes) and draw
    it in front of the takes, so it stands out among them."""
    for bone in obj.data.bones:
        color = getattr(bone, "color", None)
        if color is not None:
            color.palette = AVERAGE_PALETTE
    if hasattr(obj.data, "show_bone_colors"):
        obj.data.show_bone_colors = True
    obj.show_in_front = True


def remove_created(obj=None, armature=None, action=None):
    """Remove data made by ``bake_result`` (used when a run fails half way)."""
    import bpy
    for coll, item in ((bpy.data.objects, obj), (bpy.data.actions, action),
                       (bpy.data.armatures, armature)):
        if item is not None:
            try:
                coll.remove(item)
            except ReferenceError:
                pass


def bake_result(context, first, inputs, result, name=None, skip=0, keys=None):
    """Create the averaged armature for ``result`` next to ``first`` (the lead take's object).

    ``inputs`` is the ``read_actions.Inputs`` the result was computed from: the rotations and
    translations (joint convention, :mod:`read_actions`) are keyed as pose-bone values, from
    the lead take's first frame (after the ``skip`` frames trimmed from it), one key every
    ``scene fps / average fps`` frames so that the average plays at the takes' speed. Returns the new object; selects it, makes it active and
    sets the scene's frame range to its action.
    """
    import bpy

    from .read_actions import bvh_pose
    from .render.body import hide_helpers
    scene = context.scene
    view_layer = context.view_layer
    base = name or average_name(first.name)
    lead = inputs.takes[0]
    arm = first.data.copy()
    arm.name = base
    obj = action = None
    try:
        obj = bpy.data.objects.new(base, arm)
        obj.matrix_world = first.matrix_world.copy()
        _link(obj, first, scene)
        view_layer.update()  # builds obj.pose
        mark_average(obj)
        for pb in obj.pose.bones:
            pb.rotation_mode = first.pose.bones[pb.name].rotation_mode

        action = action_compat.ensure_action(obj, base)
        quats = np.asarray(result.output, dtype=np.float64)
        moved = np.asarray(result.output_positions) if result.output_positions is not None else None
        positions = None
        if moved is not None:
            positions = np.repeat(lead.offsets[None], len(quats), axis=0)
            positions[:, result.position_joints] = moved
        pose, loc = bvh_pose(obj, lead.bones, lead.parents, quats, positions)
        src = inputs.sources[0]
        step = float(scene.render.fps / scene.render.fps_base) / float(result.fps or lead.fps)
        frames = src.start + src.step * skip + step * np.arange(len(quats))
        for b, bone in enumerate(lead.bones):
            pb = obj.pose.bones[bone]
            prop, values = rotation_channels(pose[:, b], pb.rotation_mode)
            for i in range(values.shape[1]):
                write_fcurve(action, obj, pb.path_from_id(prop), i, frames, values[:, i], bone)
        for j in result.position_joints if loc is not None else ():
            pb = obj.pose.bones[lead.bones[j]]
            for i in range(3):
                write_fcurve(action, obj, pb.path_from_id("location"), i, frames, loc[:, j, i], pb.name)
        reduce_keys.apply(obj, result, lead, keys)  # Keys: Reduced of the options ``keys``

        for o in list(context.selected_objects):
            o.select_set(False)
        obj.select_set(True)
        view_layer.objects.active = obj
        scene.frame_start = int(np.floor(src.start))  # the lead's first frame, trimmed or not
        scene.frame_end = int(np.ceil(frames[-1] - 1e-6))
        if not (scene.frame_start <= scene.frame_current <= scene.frame_end):
            scene.frame_current = scene.frame_start
        view_layer.update()
        hide_helpers(obj)  # the bones that are not the body, as the renders leave them out
        return obj
    except BaseException:
        remove_created(obj, arm, action)
        raise
