"""Build a Blender armature and its action from the core reader's parse of a BVH file.

    obj = armature_from_bvh(data, "take_00", frame_start=1)    # data: addon.core.bvh.BvhData

The batch command reads every file with :func:`addon.core.bvh.read_bvh` and builds the scene
from that parse, so every file the core reader accepts (a byte-order mark, Latin-1 joint names,
glued braces, frames over several lines, ``Frame Time: 0``, ...) is imported, and read exactly
as the numpy path reads it. The result is interchangeable with what Blender's BVH importer
(``io_anim_bvh``, ``bvh_node_dict2armature``) makes from the same file with
``rotate_mode="NATIVE"``, ``axis_forward="Y"``, ``axis_up="Z"`` (no axis conversion),
``use_fps_scale=False``:

- Edit bones: the head at the joint's rest position in the file's world (the sum of the OFFSETs
  from the root), the tail at the End Site, at the only child's head, or at the mean of the
  children's heads; roll 0. A bone shorter than 0.001 is lengthened as the importer does (0.1
  along +Y when its local tail is at its head; otherwise away from its parent, or by the mean
  bone length along +Y). A child is connected to its parent under the importer's rule
  (no position channels, and the parent's local tail at the child's OFFSET); the parent's
  local tail with several children is the head plus the mean OFFSET of the children, as in
  Blender 4.5 and later.
- Rotation mode: the Euler order named by the joint's rotation channels in file order
  (``Zrotation Yrotation Xrotation`` gives ``"ZYX"``, as the importer's ``NATIVE`` mode and
  Blender's BVH exporter use; it is the reverse of
  :func:`addon.core.rotations.bvh_channels_to_order`, which names the same rotation by its
  application order). A joint without rotation channels gets ``"XYZ"`` and no rotation keys.
- Keys on frames ``frame_start .. frame_start + T - 1``, LINEAR, grouped by bone:
  ``rotation_euler`` of every joint with rotation channels, the bone-space form
  ``R_rest^-1 @ R_bvh @ R_rest`` of the joint's local rotation; ``location`` of every joint
  with position channels, ``R_rest^-1 @ (position - OFFSET)``. The rotations and positions are
  those of :func:`addon.core.takes.take_from_bvh` (an axis without a position channel keeps
  the OFFSET's value, as the numpy path reads it; the importer would put 0 there).

Blender names are at most 63 bytes: a longer joint (or object) name is shortened here, at a
character boundary (Blender 4.2 to 4.5 would cut a UTF-8 character in two and then fail to read
the name back), and made unique with ``.001``, ``.002`` ... as Blender does.
"""
from __future__ import annotations

import math

import numpy as np

import bpy
from mathutils import Vector

from ..core import rotations
from ..core.bvh import BvhData
from ..core.takes import take_from_bvh
from . import action_compat

__all__ = ["armature_from_bvh", "take_armature", "blender_name", "native_rotation_mode", "rest_tails"]

ZERO_LENGTH = 0.001
MAX_NAME_BYTES = 63  # Blender's longest name (bones, objects, actions), in bytes of UTF-8
_FPS_MAX = 32767  # Blender's range of ``RenderSettings.fps`` and ``fps_base``
_FPS_BASE_RANGE = (1e-5, 1e6)


def scene_rate(fps):
    """``(fps, fps_base)`` for Blender's scene so that ``fps / fps_base`` is ``fps``, for every
    rate the core reader accepts (0.1 to 100,000 frames per second): a whole ``fps`` within
    Blender's range and a ``fps_base`` within its range."""
    fps = float(fps)
    if not math.isfinite(fps) or fps <= 0:
        raise ValueError(f"frame rate {fps!r} is not a positive number")
    whole = max(1, min(_FPS_MAX, int(round(fps))))
    base = whole / fps
    lo, hi = _FPS_BASE_RANGE
    if not lo <= base <= hi:
        raise ValueError(f"frame rate {fps:g} fps is outside what Blender's scene can hold")
    return whole, base


def _cut(name: str, limit: int) -> str:
    data = name.encode("utf-8")
    if len(data) <= limit:
        return name
    return data[:limit].decode("utf-8", errors="ignore")  # drops a cut character's bytes


def blender_name(name: str, used=()) -> str:
    """``name`` as Blender can hold it: at most 63 bytes, cut at a character boundary, and not
    in ``used`` (then ``name.001``, ``name.002`` ..., still within 63 bytes)."""
    base = _cut(name, MAX_NAME_BYTES)
    k = 0
    while base in used:
        k += 1
        suffix = f".{k:03d}"
        base = _cut(name, MAX_NAME_BYTES - len(suffix)) + suffix
    return base


def native_rotation_mode(channels) -> str:
    """The pose bone's ``rotation_mode`` for a joint's channels, as Blender's BVH importer sets
    it with ``rotate_mode="NATIVE"``: the rotation axes in file order (``"XYZ"`` without
    rotation channels)."""
    rot = [c for c in channels if c.lower().endswith("rotation")]
    if not rot:
        return "XYZ"
    return rotations.bvh_channels_to_order(rot)[::-1]


def rest_tails(data: BvhData):
    """Rest heads and tails of every joint as Blender's BVH importer computes them.

    Returns
    -------
    head_world, tail_world, tail_local : ndarray ``(J, 3)`` float64
        The joint's rest position in the file's world, its bone's tail there, and the tail in
        the importer's "local" form (the OFFSET plus the tail's offset from the head).
    """
    joints = data.joints
    n = len(joints)
    offsets = np.array([j.offset for j in joints], dtype=np.float64).reshape(n, 3)
    head = np.empty((n, 3))
    for i, j in enumerate(joints):  # parents come before their children in a BVH
        head[i] = offsets[i] if j.parent < 0 else head[j.parent] + offsets[i]
    tail = np.empty((n, 3))
    tail_local = np.empty((n, 3))
    for i, j in enumerate(joints):
        if j.end_site is not None:
            tail[i] = head[i] + j.end_site
            tail_local[i] = offsets[i] + j.end_site
        elif not j.children:
            tail[i] = head[i]
            tail_local[i] = offsets[i]
        elif len(j.children) == 1:
            tail[i] = head[j.children[0]]
            tail_local[i] = offsets[i] + offsets[j.children[0]]
        else:
            tail[i] = head[j.children].mean(axis=0)
            tail_local[i] = offsets[i] + offsets[j.children].mean(axis=0)
        if np.linalg.norm(tail_local[i] - offsets[i]) <= ZERO_LENGTH:
            tail_local[i, 1] += 0.1
            tail[i, 1] += 0.1
    return head, tail, tail_local


def _edit_bones(obj, data: BvhData):
    """Make the edit bones; return the bone name of every joint (Blender may shorten names)."""
    arm = obj.data
    joints = data.joints
    offsets = [np.asarray(j.offset, dtype=np.float64) for j in joints]
    head, tail, tail_local = rest_tails(data)
    lengths = [float(np.linalg.norm(offsets[i] - tail_local[i])) for i in range(len(joints))]
    nonzero = [v for v in lengths if v]
    mean_length = sum(nonzero) / len(nonzero) if nonzero else 0.1

    bones, zero_area, used = [], set(), set()
    for i, j in enumerate(joints):
        bone = arm.edit_bones.new(blender_name(j.name, used))
        used.add(bone.name)
        bone.head = Vector(head[i])
        bone.tail = Vector(tail[i])
        if (bone.head - bone.tail).length < ZERO_LENGTH:
            if j.parent >= 0:
                ofs = Vector(offsets[j.parent] - tail_local[j.parent])
                if ofs.length:
                    bone.tail = bone.tail - ofs
                else:
                    bone.tail.y = bone.tail.y + mean_length
            else:
                bone.tail.y = bone.tail.y + mean_length
            zero_area.add(i)
        bones.append(bone)
    for i, j in enumerate(joints):
        if j.parent < 0:
            continue
        bones[i].parent = bones[j.parent]
        has_loc = bool(data.position_channels(i))
        if (not has_loc and j.parent not in zero_area
                and Vector(tail_local[j.parent]) == Vector(offsets[i])):
            bones[i].use_connect = True
    return [b.name for b in bones]


def _key(action, obj, data_path, index, group, frames, values):
    fc = action_compat.new_fcurve(action, obj, data_path, index, group=group)
    action_compat.replace_keys(fc, frames, values)
    return fc


def armature_from_bvh(data: BvhData, name: str, *, frame_start: int = 1, step: float = 1.0, context=None):
    """A new armature object (linked to the active collection, selected and active) with an
    action keyed on every frame of ``data``.

    Parameters
    ----------
    data : BvhData
        The core reader's parse (``addon.core.bvh.read_bvh``): J joints, T frames.
    name : str
        Name of the object, its armature data and its action (Blender may shorten it).
    frame_start : int
        The scene frame of the file's first frame.
    step : float
        Scene frames per file frame (1: one frame per BVH frame; ``scene fps / file fps`` to
        play at the recorded speed).
    context : bpy.types.Context, optional
        Default ``bpy.context``.

    Returns
    -------
    bpy.types.Object
        The armature in OBJECT mode, its transform the identity (the file's own axes).

    Raises
    ------
    TypeError, ValueError
        ``data`` is not a BvhData with joints and frames, or ``frame_start`` is not a whole
        number.
    """
    if not isinstance(data, BvhData):
        raise TypeError(f"armature_from_bvh needs a BvhData, got {type(data).__name__}")
    if not data.joints or data.n_frames < 1:
        raise ValueError(f"{data.path or '<data>'}: no joints or no frames to build an armature from")
    if isinstance(frame_start, bool) or int(frame_start) != frame_start:
        raise ValueError(f"frame_start must be a whole number, got {frame_start!r}")
    frame_start = int(frame_start)
    context = context or bpy.context
    take = take_from_bvh(data, name=name)
    name = blender_name(str(name))
    n_frames = data.n_frames

    if context.object is not None and context.object.mode != "OBJECT":
        bpy.ops.object.mode_set(mode="OBJECT")
    for o in list(context.selected_objects):
        o.select_set(False)
    arm = bpy.data.armatures.new(name)
    obj = bpy.data.objects.new(name, arm)
    context.collection.objects.link(obj)
    obj.select_set(True)
    context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT", toggle=False)
    try:
        bone_names = _edit_bones(obj, data)
    finally:
        bpy.ops.object.mode_set(mode="OBJECT", toggle=False)

    pose_bones = obj.pose.bones
    for i, j in enumerate(data.joints):
        pose_bones[bone_names[i]].rotation_mode = native_rotation_mode(j.channels)

    action = action_compat.ensure_action(obj, name)
    frames = frame_start + float(step) * np.arange(n_frames, dtype=np.float64)
    for i, j in enumerate(data.joints):
        bname = bone_names[i]
        pb = pose_bones[bname]
        rest = np.array(arm.bones[bname].matrix_local, dtype=np.float64)[:3, :3]
        if data.position_channels(i):
            loc = (take.positions[:, i] - take.offsets[i]) @ rest  # R_rest^T @ v per frame
            path = pb.path_from_id("location")
            for axis in range(3):
                _key(action, obj, path, axis, bname, frames, loc[:, axis])
        if data.rotation_channels(i):
            q_rest = rotations.matrix_to_quat(rest)
            q = rotations.quat_multiply(rotations.quat_multiply(rotations.quat_conjugate(q_rest),
                                                                take.quats[:, i]), q_rest)
            euler = rotations.quat_to_euler(q, pb.rotation_mode, continuous=True)
            path = pb.path_from_id("rotation_euler")
            for axis in range(3):
                _key(action, obj, path, axis, bname, frames, euler[:, axis])
    context.view_layer.update()
    return obj


# BVH worlds are Y up, -Z forward; Blender's is Z up. The bones and the action keep the file's
# own axes (so the average's BVH matches the numpy path), and the object is turned upright.
VIEW_AXES = {"from_forward": "-Z", "from_up": "Y"}


def take_armature(data, name, *, upright=True, frame_start=1, step=1.0):
    """The armature object of one parsed BVH take (:func:`armature_from_bvh`), turned from the
    BVH's Y-up world to Blender's Z up (object transform only) when ``upright``."""
    obj = armature_from_bvh(data, name, frame_start=frame_start, step=step)
    if upright:
        from bpy_extras.io_utils import axis_conversion
        obj.matrix_world = axis_conversion(**VIEW_AXES).to_4x4() @ obj.matrix_world
    return obj
