"""Read the active action of armatures as takes for the core: ``(T, B, 4)`` quaternions per take
plus the root bone's location, evaluated on every frame of each action's frame range.

Every bone is read in its own ``rotation_mode`` (QUATERNION, the six Euler orders, AXIS_ANGLE)
and converted with ``addon.core.rotations``. Channels without an F-curve keep the pose bone's
current (static) value, just like Blender evaluates them.
"""
from dataclasses import dataclass, field

import numpy as np

from ..core import rotations
from . import action_compat

from ..core.rotations import EULER_ORDERS  # noqa: F401  (re-exported)


class InputError(Exception):
    """Input that cannot be averaged; the message names the object, action or bone."""


@dataclass
class TakeInput:
    """One armature's take as read from Blender."""
    object_name: str
    action_name: str
    frame_start: int
    frame_end: int
    bone_names: list
    quats: np.ndarray           # (T, B, 4)
    root_location: np.ndarray   # (T, 3)


@dataclass
class Inputs:
    """Everything the core needs, read and validated."""
    takes: list                  # of TakeInput, bones in the common order
    bone_names: list             # common bones, in the first armature's order
    root_name: str
    root_index: int
    rotation_modes: dict         # bone name -> rotation_mode of the first armature
    warnings: list = field(default_factory=list)


def _rotation_path(mode):
    if mode == "QUATERNION":
        return "rotation_quaternion", 4
    if mode == "AXIS_ANGLE":
        return "rotation_axis_angle", 4
    return "rotation_euler", 3


def frame_range(action):
    """The integer frame range ``(start, end)`` (inclusive) of an action."""
    start, end = action.frame_range
    start, end = int(round(start)), int(round(end))
    return start, max(start, end)


def _evaluate_channels(fcurves, pbone, prop, count, frames):
    """``(T, count)`` values of ``pbone.<prop>`` evaluated on ``frames``."""
    static = getattr(pbone, prop)
    out = np.empty((len(frames), count), dtype=np.float64)
    path = pbone.path_from_id(prop)
    for i in range(count):
        fc = fcurves.get((path, i))
        if fc is None or fc.mute or not len(fc.keyframe_points):
            out[:, i] = static[i]
        else:
            ev = fc.evaluate
            out[:, i] = [ev(f) for f in frames]
    return out


def bone_quaternions(fcurves, pbone, frames):
    """``(T, 4)`` quaternions of a pose bone over ``frames``, read in its own rotation mode."""
    mode = pbone.rotation_mode
    prop, count = _rotation_path(mode)
    vals = _evaluate_channels(fcurves, pbone, prop, count, frames)
    if mode == "QUATERNION":
        n = np.linalg.norm(vals, axis=-1, keepdims=True)
        n[n == 0] = 1.0
        return vals / n
    if mode == "AXIS_ANGLE":
        return rotations.axis_angle_to_quat(vals)
    return rotations.euler_to_quat(vals, mode)


def root_bone_name(obj):
    """The first parentless bone of an armature (the root of the first hierarchy)."""
    for pb in obj.pose.bones:
        if pb.parent is None:
            return pb.name
    return None


def read_take(obj, bone_names, root_name=None):
    """Read ``obj``'s active action for ``bone_names``, with the location of bone ``root_name``
    (default: the armature's own root bone)."""
    action = action_compat.active_action(obj)
    start, end = frame_range(action)
    frames = np.arange(start, end + 1, dtype=np.float64)
    fcurves = action_compat.fcurve_map(obj)
    quats = np.empty((len(frames), len(bone_names), 4), dtype=np.float64)
    for b, name in enumerate(bone_names):
        quats[:, b] = bone_quaternions(fcurves, obj.pose.bones[name], frames)
    root = obj.pose.bones[root_name or root_bone_name(obj)]
    loc = _evaluate_channels(fcurves, root, "location", 3, frames)
    return TakeInput(obj.name, action.name, start, end, list(bone_names), quats, loc)


def _names(items):
    return ", ".join(f"'{n}'" for n in items)


def validate_objects(objects):
    """Raise InputError unless there are at least two armatures, each with a keyed action.
    Return the list of armatures (non-armatures are ignored)."""
    arms = [o for o in objects if o.type == "ARMATURE"]
    if len(arms) < 2:
        found = _names(o.name for o in arms) or "none"
        raise InputError(f"Select at least two armatures with actions (selected armatures: {found})")
    for o in arms:
        action = action_compat.active_action(o)
        if action is None:
            raise InputError(f"Armature '{o.name}' has no active action")
        if action_compat.keyframe_count(o) == 0:
            raise InputError(f"Action '{action.name}' of armature '{o.name}' has no keyframes")
    return arms


def common_bones(arms):
    """The bone names all armatures share, in the first armature's order, plus warnings.
    Raise InputError (naming what is missing where) when the first armature's root bone is not
    shared by all of them."""
    first = arms[0]
    first_names = [pb.name for pb in first.pose.bones]
    sets = [set(pb.name for pb in o.pose.bones) for o in arms]
    common = [n for n in first_names if all(n in s for s in sets)]
    problems = []
    for o, s in zip(arms[1:], sets[1:]):
        missing = [n for n in first_names if n not in s]
        extra = [pb.name for pb in o.pose.bones if pb.name not in sets[0]]
        if missing:
            problems.append(f"'{o.name}' lacks {_names(missing)} (present in '{first.name}')")
        if extra:
            problems.append(f"'{o.name}' has {_names(extra)} (missing in '{first.name}')")
    root = root_bone_name(first)
    warnings = []
    if problems:
        detail = "; ".join(problems)
        if root is None or root not in common:
            raise InputError(f"Bone names differ and the root bone '{root}' is not in every "
                             f"armature: {detail}")
        if not common:
            raise InputError(f"The armatures share no bones: {detail}")
        warnings.append(f"Bone names differ, averaging the {len(common)} common bones only: {detail}")
    return common, root, warnings


def read_inputs(objects, root_translation=True):
    """Validate the selected objects and read their takes. Raise InputError on bad input."""
    arms = validate_objects(objects)
    common, root, warnings = common_bones(arms)
    takes = [read_take(o, common, root) for o in arms]
    first = arms[0]
    modes = {n: first.pose.bones[n].rotation_mode for n in common}
    if any(not np.all(np.isfinite(t.quats)) for t in takes):
        bad = [t.object_name for t in takes if not np.all(np.isfinite(t.quats))]
        raise InputError(f"Non-finite rotations in {_names(bad)}")
    return Inputs(takes=takes, bone_names=common, root_name=root,
                  root_index=common.index(root), rotation_modes=modes, warnings=warnings)


def ordered_armatures(context_objects, active=None):
    """The selected armatures, the active one first, the others by name."""
    arms = [o for o in context_objects if o.type == "ARMATURE"]
    arms.sort(key=lambda o: o.name)
    if active is not None and active in arms:
        arms.remove(active)
        arms.insert(0, active)
    return arms
