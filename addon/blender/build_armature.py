"""A Blender armature and its action from the core reader's parse of a BVH file, read back
exactly as the numpy path reads it and built as Blender's BVH importer builds it
(``rotate_mode="NATIVE"``, no axis conversion, ``use_fps_scale=False``; bone tails at the
children's mean OFFSET as in Blender 4.5+); names cut to 63 bytes and made unique as Blender
does."""
from __future__ import annotations

import math

import numpy as np

import bpy
from mathutils import Vector

from ..core import rotations
from ..core.bvh import BvhData
from ..core.takes import take_from_bvh
from . import action_compat
from .bake import select_only, write_fcurve

ZERO_LENGTH = 0.001
MAX_NAME_BYTES = 63  # Blender's longest name (bones, objects, actions), in bytes of UTF-8
_FPS_MAX = 32767  # Blender's range of ``RenderSettings.fps`` (``fps_base``: 1e-5 to 1e6)


def scene_rate(fps):
    """``(fps, fps_base)`` within Blender's ranges with ``fps / fps_base == fps``."""
    fps = float(fps)
    if not math.isfinite(fps) or fps <= 0:
        raise ValueError(f"frame rate {fps!r} is not a positive number")
    whole = max(1, min(_FPS_MAX, int(round(fps))))
    base = whole / fps
    if not 1e-5 <= base <= 1e6:
        raise ValueError(f"frame rate {fps:g} fps is outside what Blender's scene can hold")
    return whole, base


def _cut(name: str, limit: int) -> str:
    return name.encode("utf-8")[:limit].decode("utf-8", errors="ignore")  # drops a cut character


def blender_name(name: str, used=()) -> str:
    """``name`` in at most 63 bytes and not in ``used`` (else ``name.001``, ``name.002``...)."""
    base = _cut(name, MAX_NAME_BYTES)
    k = 0
    while base in used:
        k += 1
        suffix = f".{k:03d}"
        base = _cut(name, MAX_NAME_BYTES - len(suffix)) + suffix
    return base


def rest_tails(data: BvhData):
    """``(head, tail, tail_local)``, each ``(J, 3)``: rest heads and tails in the file's world
    and the importer's "local" tail (the OFFSET plus the tail's offset from the head)."""
    joints = data.joints
    n = len(joints)
    offsets = np.array([j.offset for j in joints], dtype=np.float64).reshape(n, 3)
    head = np.empty((n, 3))
    for i, j in enumerate(joints):  # parents come before their children in a BVH
        head[i] = offsets[i] if j.parent < 0 else head[j.parent] + offsets[i]
    # the tail at the End Site, else at the mean of the children's heads (a leaf: at its head)
    step = np.array([j.end_site if j.end_site is not None else
                     offsets[j.children].mean(axis=0) if j.children else np.zeros(3) for j in joints],
                    dtype=np.float64).reshape(n, 3)
    step[np.linalg.norm(step, axis=1) <= ZERO_LENGTH, 1] += 0.1
    return head, head + step, offsets + step


def _edit_bones(obj, data: BvhData):
    """Make the edit bones; return the bone name of every joint (Blender may shorten names)."""
    arm = obj.data
    joints = data.joints
    offsets = np.array([j.offset for j in joints], dtype=np.float64).reshape(-1, 3)
    head, tail, tail_local = rest_tails(data)
    lengths = np.linalg.norm(offsets - tail_local, axis=1)
    mean_length = float(lengths[lengths != 0].mean()) if lengths.any() else 0.1

    bones, zero_area, used = [], set(), set()
    for i, j in enumerate(joints):
        bone = arm.edit_bones.new(blender_name(j.name, used))
        used.add(bone.name)
        bone.head = Vector(head[i])
        bone.tail = Vector(tail[i])
        if (bone.head - bone.tail).length < ZERO_LENGTH:  # away from the parent, else along +Y
            ofs = Vector(offsets[j.parent] - tail_local[j.parent]) if j.parent >= 0 else Vector()
            if ofs.length:
                bone.tail = bone.tail - ofs
            else:
                bone.tail.y = bone.tail.y + mean_length
            zero_area.add(i)
        bones.append(bone)
    for i, j in enumerate(joints):
        if j.parent < 0:
            continue
        bones[i].parent = bones[j.parent]
        if (not data.position_channels(i) and j.parent not in zero_area
                and Vector(tail_local[j.parent]) == Vector(offsets[i])):
            bones[i].use_connect = True
    return [b.name for b in bones]


def armature_from_bvh(data: BvhData, name: str, *, frame_start: int = 1, step: float = 1.0, context=None):
    """A new armature object named ``name`` (selected, active, identity transform) keyed on
    every frame of ``data``, file frame ``k`` on scene frame ``frame_start + k * step``."""
    context = context or bpy.context
    take = take_from_bvh(data, name=name)
    name = blender_name(str(name))

    if context.object is not None and context.object.mode != "OBJECT":
        bpy.ops.object.mode_set(mode="OBJECT")
    obj = bpy.data.objects.new(name, bpy.data.armatures.new(name))
    context.collection.objects.link(obj)
    select_only(context, [obj], obj)
    bpy.ops.object.mode_set(mode="EDIT", toggle=False)
    try:
        bone_names = _edit_bones(obj, data)
    finally:
        bpy.ops.object.mode_set(mode="OBJECT", toggle=False)

    action = action_compat.ensure_action(obj, name)
    frames = frame_start + float(step) * np.arange(data.n_frames, dtype=np.float64)
    for i, j in enumerate(data.joints):
        bname = bone_names[i]
        pb = obj.pose.bones[bname]
        rot = [c for c in j.channels if c.lower().endswith("rotation")]  # the importer's NATIVE mode:
        pb.rotation_mode = rotations.bvh_channels_to_order(rot)[::-1] if rot else "XYZ"
        rest = np.array(obj.data.bones[bname].matrix_local, dtype=np.float64)[:3, :3]
        if data.position_channels(i):
            loc = (take.positions[:, i] - take.offsets[i]) @ rest  # R_rest^T @ v per frame
            for axis in range(3):
                write_fcurve(action, obj, pb.path_from_id("location"), axis, frames, loc[:, axis], bname)
        if data.rotation_channels(i):
            q_rest = rotations.matrix_to_quat(rest)
            q = rotations.quat_multiply(rotations.quat_multiply(rotations.quat_conjugate(q_rest),
                                                                take.quats[:, i]), q_rest)
            euler = rotations.quat_to_euler(q, pb.rotation_mode, continuous=True)
            for axis in range(3):
                write_fcurve(action, obj, pb.path_from_id("rotation_euler"), axis, frames, euler[:, axis], bname)
    context.view_layer.update()
    return obj


def take_armature(data, name, *, step=1.0):
    """:func:`armature_from_bvh`, the object turned from the BVH's Y up, -Z forward to Blender's
    Z up (the bones and the action keep the file's axes, as the numpy path reads them)."""
    from bpy_extras.io_utils import axis_conversion
    obj = armature_from_bvh(data, name, step=step)
    obj.matrix_world = axis_conversion(from_forward="-Z", from_up="Y").to_4x4() @ obj.matrix_world
    return obj
