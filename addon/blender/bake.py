"""Bake an ``AverageResult`` into ``<lead>_average``: the lead take's armature, transform and
rotation modes, keyed on every frame."""
import bpy
import numpy as np

from ..core import rotations
from ..core.prepare import bone_positions_for_writing
from . import action_compat, reduce_keys
from .read_actions import bvh_pose, rotation_path, scene_fps

AVERAGE_PALETTE = "THEME09"  # the bone colour that tells the average from its takes


def write_fcurve(action, obj, data_path, index, frames, values, group):
    """A new F-curve of ``action`` with a LINEAR key on every frame."""
    fc = action_compat.new_fcurve(action, obj, data_path, index, group)
    action_compat.replace_keys(fc, frames, values)
    return fc


def link_beside(obj, source, scene):
    """Link ``obj`` into the first of ``source``'s collections in ``scene`` (else the scene's)."""
    for coll in source.users_collection:
        if coll == scene.collection or coll in scene.collection.children_recursive:
            coll.objects.link(obj)
            return
    scene.collection.objects.link(obj)


def remove_created(items):
    """Remove the objects, armatures and actions ``items`` made by a run that failed half way."""
    for item in items:
        try:
            getattr(bpy.data, item.id_type.lower() + "s").remove(item)
        except (ReferenceError, RuntimeError, AttributeError):
            pass


def select_only(context, objects, active) -> None:
    """Select exactly ``objects`` and make ``active`` the active object."""
    for o in list(context.selected_objects):
        o.select_set(False)
    for o in objects:
        o.select_set(True)
    context.view_layer.objects.active = active


def mark_average(obj) -> None:
    """Give the average's bones their own colour and draw it in front of the takes."""
    for bone in obj.data.bones:
        bone.color.palette = AVERAGE_PALETTE
    obj.data.show_bone_colors = True
    obj.show_in_front = True


def bake_result(context, first, inputs, result, skip=0, keys=None):
    """The averaged armature of ``result`` beside the lead take ``first``, selected and active,
    keyed from the lead's first frame after ``skip``; ``keys``: options for ``reduce_keys``."""
    from .render.body import hide_helpers
    scene, view_layer = context.scene, context.view_layer
    base = f"{first.name}_average"
    lead = inputs.takes[0]
    arm = first.data.copy()
    arm.name = base
    made = [arm]
    try:
        obj = bpy.data.objects.new(base, arm)
        made.insert(0, obj)
        obj.matrix_world = first.matrix_world.copy()
        link_beside(obj, first, scene)
        view_layer.update()  # builds obj.pose
        mark_average(obj)
        for pb in obj.pose.bones:
            pb.rotation_mode = first.pose.bones[pb.name].rotation_mode
        action = action_compat.ensure_action(obj, base)
        made.insert(1, action)
        quats = np.asarray(result.output, dtype=np.float64)
        positions = bone_positions_for_writing(result, len(lead.bones))
        pose, loc = bvh_pose(obj, lead.bones, lead.parents, quats, positions)
        src = inputs.sources[0]
        step = scene_fps(scene) / float(result.fps or lead.fps)
        frames = src.start + src.step * skip + step * np.arange(len(quats))
        for b, bone in enumerate(lead.bones):
            pb = obj.pose.bones[bone]
            mode = pb.rotation_mode
            q = rotations.make_continuous(pose[:, b], axis=0)
            values = (q if mode == "QUATERNION" else rotations.quat_to_axis_angle(q) if mode == "AXIS_ANGLE"
                      else rotations.quat_to_euler(pose[:, b], mode, continuous=True))
            for i in range(values.shape[1]):
                write_fcurve(action, obj, pb.path_from_id(rotation_path(mode)[0]), i, frames, values[:, i], bone)
        for j in result.position_joints if loc is not None else ():
            pb = obj.pose.bones[lead.bones[j]]
            for i in range(3):
                write_fcurve(action, obj, pb.path_from_id("location"), i, frames, loc[:, j, i], pb.name)
        reduce_keys.apply(obj, result, lead, keys)

        select_only(context, [obj], obj)
        scene.frame_start = int(np.floor(src.start))  # the lead's first frame, trimmed or not
        scene.frame_end = int(np.ceil(frames[-1] - 1e-6))
        if not (scene.frame_start <= scene.frame_current <= scene.frame_end):
            scene.frame_current = scene.frame_start
        view_layer.update()
        hide_helpers(obj)  # the bones that are not the body, as the renders leave them out
        return obj
    except BaseException:
        remove_created(made)
        raise
