"""Armatures as :class:`addon.core.takes.Take` in armature axes: rotations ``R_rest q R_rest^-1``,
translations ``offset + R_rest @ location``; keys on the object move the root."""
import hashlib
import os
import warnings
from collections import namedtuple

import numpy as np

from ..core import rotations
from ..core.takes import Take
from . import action_compat

FPS_PROP = "average_actions_fps"  # the rate of the file a take was imported from
SOURCE_PROP = "average_actions_source"  # the file a take was imported from
KEYS_PROP = "average_actions_keys"  # digest of its keys and its file as imported


class InputError(Exception):
    """Input that cannot be averaged; the message names the object, action or bone."""


# where a take's frames are in the scene: frame ``k`` is at ``start + k * step``
Source = namedtuple("Source", "start step")
# the armatures read: ``takes`` (bones in hierarchy order, the lead's), their Sources, warnings
Inputs = namedtuple("Inputs", "takes sources warnings")


def rotation_path(mode):
    """``(property, channels)`` of a pose bone's or object's rotation in ``mode``."""
    return {"QUATERNION": ("rotation_quaternion", 4),
            "AXIS_ANGLE": ("rotation_axis_angle", 4)}.get(mode, ("rotation_euler", 3))


def scene_fps(scene) -> float:
    return scene.render.fps / scene.render.fps_base


def quoted(items):
    return ", ".join(f"'{n}'" for n in items)


def take_rate(obj, scene_fps: float) -> float:
    """The take's own frame rate: the imported file's where recorded, else the scene's."""
    return float(obj.get(FPS_PROP) or scene_fps)


def sample_times(obj, scene_fps: float):
    """``(times (T,), step)``: the scene frames of the take's own frames (its keys' times when
    imported at a recorded rate, else every scene frame of its action)."""
    start, end = (float(v) for v in action_compat.active_action(obj).frame_range)
    step = float(scene_fps) / take_rate(obj, scene_fps)
    if obj.get(FPS_PROP):
        keys = [key_points(fc)[:, 0] for fc in action_compat.iter_fcurves(obj)]
        times = np.unique(np.round(np.concatenate(keys + [[start]]), 4))
        return times, float(np.median(np.diff(times))) if len(times) > 1 else step
    n = int(np.floor(max(end - start, 0.0) + 1e-6)) + 1
    return start + np.arange(n), 1.0


def key_points(fc, dtype=np.float64):
    """``(K, 2)`` frames and values of the keys of ``fc``."""
    co = np.empty(2 * len(fc.keyframe_points), dtype=dtype)
    fc.keyframe_points.foreach_get("co", co)
    return co.reshape(-1, 2)


def _channels(fcurves, path, static, count, times):
    """``((T, count) values, keyed)`` of the property at ``path`` on ``times``."""
    out = np.empty((len(times), count), dtype=np.float64)
    keyed = False
    for i in range(count):
        fc = fcurves.get((path, i))
        if fc is None or fc.mute or not len(fc.keyframe_points):
            out[:, i] = static[i]
        else:
            ev = fc.evaluate
            out[:, i] = [ev(t) for t in times]
            keyed = True
    return out, keyed


def _as_quats(values, mode):
    if mode == "QUATERNION":
        n = np.linalg.norm(values, axis=-1, keepdims=True)
        return values / np.where(n == 0, 1.0, n)
    if mode == "AXIS_ANGLE":
        return rotations.axis_angle_to_quat(values)
    return rotations.euler_to_quat(values, mode)


def bone_quaternions(fcurves, pbone, times):
    """``(T, 4)`` quaternions of a pose bone over ``times``, read in its own rotation mode."""
    prop, count = rotation_path(pbone.rotation_mode)
    vals, _ = _channels(fcurves, pbone.path_from_id(prop), getattr(pbone, prop), count, times)
    return _as_quats(vals, pbone.rotation_mode)


def pose_rotations(obj, names, scene_fps: float):
    """``(quats (T, B, 4), first frame)``: the pose-bone rotations of ``names`` at the take's
    own frames."""
    times, _ = sample_times(obj, scene_fps)
    fcurves = action_compat.fcurve_map(obj)
    quats = [bone_quaternions(fcurves, obj.pose.bones[n], times) for n in names]
    return np.stack(quats, axis=1), float(times[0])


def hierarchy_order(obj, names):
    """``(names, parents)``: ``names`` depth first, each bone's parent its nearest ancestor
    among them (-1: a root)."""
    keep = set(names)
    bones = obj.data.bones

    def up(bone):
        p = bone.parent
        while p is not None and p.name not in keep:
            p = p.parent
        return p

    children = {}
    for n in names:
        p = up(bones[n])
        children.setdefault(None if p is None else p.name, []).append(n)
    order, stack = [], list(reversed(children.get(None, [])))
    while stack:
        n = stack.pop()
        order.append(n)
        stack.extend(reversed(children.get(n, [])))
    index = {n: k for k, n in enumerate(order)}
    parents = [-1 if up(bones[n]) is None else index[up(bones[n]).name] for n in order]
    return order, parents


def rest(obj, names, parents):
    """``(q_rest (B, 4), R_rest (B, 3, 3), offsets (B, 3))`` of the bones in armature space."""
    bones = obj.data.bones
    mats = np.array([np.array(bones[n].matrix_local, dtype=np.float64) for n in names]).reshape(-1, 4, 4)
    heads, parents = mats[:, :3, 3], np.asarray(parents)
    offsets = heads - np.where(parents[:, None] < 0, 0.0, heads[np.maximum(parents, 0)])
    rot = mats[:, :3, :3]
    rot = rot / np.linalg.norm(rot, axis=1, keepdims=True)  # bone rest matrices carry no scale
    return rotations.matrix_to_quat(rot), rot, offsets


def bvh_pose(obj, names, parents, quats, positions=None):
    """Pose-bone values ``R^-1 q R`` and ``R^T (position - offset)`` of joint rotations
    ``(L, B, 4)`` and translations ``(L, B, 3)``."""
    q_rest, rot, offsets = rest(obj, names, parents)
    pose = rotations.quat_multiply(rotations.quat_multiply(rotations.quat_conjugate(q_rest), quats), q_rest)
    loc = None if positions is None else np.einsum("bji,tbj->tbi", rot, positions - offsets)
    return pose, loc


def _object_motion(fcurves, obj, times):
    """``(rotation (T, 4), translation (T, 3))`` of the object's keyed motion from its first
    place, in its own axes and units; None when not keyed."""
    prop, count = rotation_path(obj.rotation_mode)
    vals, rot_keyed = _channels(fcurves, prop, getattr(obj, prop), count, times)
    loc, loc_keyed = _channels(fcurves, "location", obj.location, 3, times)
    if not (rot_keyed or loc_keyed):
        return None
    q = _as_quats(vals, obj.rotation_mode)
    q0 = rotations.quat_conjugate(q[:1])
    rel = rotations.quat_multiply(np.repeat(q0, len(times), axis=0), q)
    step = rotations.quat_to_matrix(q0[0]) @ (loc - loc[0]).T
    return rel, step.T / float(np.mean(np.abs(obj.scale)) or 1.0)


def keys_digest(obj) -> str:
    """A digest of ``obj``'s keys and of the file it was imported from (size, time)."""
    h = hashlib.sha1()
    for fc in sorted(action_compat.iter_fcurves(obj), key=lambda c: (c.data_path, c.array_index)):
        h.update(f"{fc.data_path}[{fc.array_index}]{fc.mute}".encode() + key_points(fc, np.float32).tobytes())
    try:
        st = os.stat(obj.get(SOURCE_PROP, ""))
        h.update(f"{st.st_size}:{st.st_mtime_ns}".encode())
    except OSError:
        return ""
    return h.hexdigest()


def _as_imported(obj, names, label):
    """The take read again from its file (64-bit values) when Import Takes made ``obj`` and its
    keys and file are unchanged, else None."""
    if not obj.get(KEYS_PROP) or len(names) != len(obj.data.bones) or keys_digest(obj) != obj[KEYS_PROP]:
        return None
    from ..core.bvh import read_bvh
    from ..core.takes import take_from_bvh
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        take = take_from_bvh(read_bvh(obj[SOURCE_PROP]), name=label or obj.name)
    index = {b.name: j for j, b in enumerate(obj.data.bones)}  # built in joint order
    order = [index[n] for n in names]
    if order != sorted(order):
        return None
    take.bones = list(names)
    return take


def read_take(obj, names, scene_fps: float, label=None):
    """``(Take, Source)`` of ``obj``'s active action for the bones ``names``."""
    names, parents = hierarchy_order(obj, names)
    times, step = sample_times(obj, scene_fps)
    imported = _as_imported(obj, names, label)
    if imported is not None:
        return imported, Source(float(times[0]), step)
    fcurves = action_compat.fcurve_map(obj)
    n_t, n_b = len(times), len(names)
    quats, loc, joints = np.empty((n_t, n_b, 4)), np.empty((n_t, n_b, 3)), []
    for b, name in enumerate(names):
        pb = obj.pose.bones[name]
        quats[:, b] = bone_quaternions(fcurves, pb, times)
        loc[:, b], keyed = _channels(fcurves, pb.path_from_id("location"), pb.location, 3, times)
        if keyed:
            joints.append(b)
    q_rest, rot, offsets = rest(obj, names, parents)
    quats = rotations.quat_multiply(rotations.quat_multiply(q_rest, quats), rotations.quat_conjugate(q_rest))
    positions = offsets + np.einsum("bij,tbj->tbi", rot, loc)
    moved = _object_motion(fcurves, obj, times)
    if moved is not None:  # the object's own keys move the root
        rel, shift = moved
        quats[:, 0] = rotations.quat_multiply(rel, quats[:, 0])
        positions[:, 0] = shift + np.einsum("tij,tj->ti", rotations.quat_to_matrix(rel), positions[:, 0])
        joints = sorted(set(joints) | {0})
    if not (np.all(np.isfinite(quats)) and np.all(np.isfinite(positions))):
        raise InputError(f"Non-finite rotations or locations in '{obj.name}'")
    orders = [m if m in rotations.EULER_ORDERS else "XYZ"
              for m in (obj.pose.bones[n].rotation_mode for n in names)]
    take = Take(label or obj.name, list(names), parents, rotations.make_continuous(quats, axis=0),
                positions[:, 0].copy() if 0 in joints else None, take_rate(obj, scene_fps), orders,
                positions=positions, position_joints=joints, offsets=offsets)
    return take, Source(float(times[0]), step)


def keyed_action(obj):
    """The active action of ``obj``; InputError naming them when there is none or no keys."""
    action = action_compat.active_action(obj)
    if action is None:
        raise InputError(f"Armature '{obj.name}' has no active action")
    if action_compat.keyframe_count(obj) == 0:
        raise InputError(f"Action '{action.name}' of armature '{obj.name}' has no keyframes")
    return action


def validate_objects(objects):
    """The armatures of ``objects``; InputError unless there are two or more, each keyed."""
    arms = [o for o in objects if o.type == "ARMATURE"]
    if len(arms) < 2:
        found = quoted(o.name for o in arms) or "none"
        raise InputError(f"Select at least two armatures with actions (selected armatures: {found})")
    for o in arms:
        keyed_action(o)
    return arms


def common_bones(arms):
    """``(names, warnings)``: the bones all armatures share, in the first's order."""
    first = arms[0]
    first_names = [pb.name for pb in first.pose.bones]
    sets = [set(o.pose.bones.keys()) for o in arms]
    common = [n for n in first_names if all(n in s for s in sets)]
    problems = []
    for o, s in zip(arms[1:], sets[1:]):
        missing = [n for n in first_names if n not in s]
        extra = [pb.name for pb in o.pose.bones if pb.name not in sets[0]]
        if missing:
            problems.append(f"'{o.name}' lacks {quoted(missing)} (present in '{first.name}')")
        if extra:
            problems.append(f"'{o.name}' has {quoted(extra)} (missing in '{first.name}')")
    root = next((pb.name for pb in first.pose.bones if pb.parent is None), None)
    warnings = []
    if problems:
        detail = "; ".join(problems)
        if root is None or root not in common:
            raise InputError(f"Bone names differ and the root bone '{root}' is not in every "
                             f"armature: {detail}")
        if not common:
            raise InputError(f"The armatures share no bones: {detail}")
        warnings.append(f"Bone names differ, averaging the {len(common)} common bones only: {detail}")
    return common, warnings


def read_inputs(objects, scene_fps: float, labels=None):
    """Validate the armatures and read their takes (the lead first); ``labels``: their names."""
    arms = validate_objects(objects)
    common, warnings = common_bones(arms)
    read = [read_take(o, common, scene_fps, None if labels is None else labels[k])
            for k, o in enumerate(arms)]
    return Inputs([t for t, _ in read], [s for _, s in read], warnings)
