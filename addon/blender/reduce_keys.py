"""Reduced keys on an averaged armature: its every-frame keys replaced by :mod:`core.keys`' fit.

Used by the sidebar's bake and by the batch's ``average.blend`` (Keys: Reduced), so both get
the same curves. Every bone's rotation and location channels are fitted together (keyed on
the same frames; a channel that never changes gets one key) and written as Bezier keys with
``FREE`` handles.
"""
import numpy as np

from ..core import keys as core_keys
from . import action_compat

_ROTATION = {"QUATERNION": ("rotation_quaternion", 4), "AXIS_ANGLE": ("rotation_axis_angle", 4)}


def _enum(prop, name):
    import bpy
    return bpy.types.Keyframe.bl_rna.properties[prop].enum_items[name].value


def _values(fcurves, frames):
    """``(L, n)`` values of ``fcurves`` at ``frames`` (their keys' values when keyed there)."""
    out = np.empty((len(frames), len(fcurves)))
    for c, fc in enumerate(fcurves):
        kp = fc.keyframe_points
        co = np.empty(2 * len(kp), dtype=np.float32)
        kp.foreach_get("co", co)
        if len(kp) == len(frames) and np.array_equal(co[0::2], frames.astype(np.float32)):
            out[:, c] = co[1::2]
        else:
            out[:, c] = [fc.evaluate(float(f)) for f in frames]
    return out


def write_curve(fc, co, left, right) -> None:
    """Replace the keys of ``fc`` by Bezier keys ``co (n, 2)`` with handles ``left, right
    (n, 2)`` (``FREE``: Blender keeps them where they are)."""
    kp = fc.keyframe_points
    kp.clear()
    n = len(co)
    kp.add(n)
    for name, arr in (("co", co), ("handle_left", left), ("handle_right", right)):
        kp.foreach_set(name, np.ascontiguousarray(arr, dtype=np.float32).ravel())
    kp.foreach_set("interpolation", [_enum("interpolation", "BEZIER")] * n)
    free = [_enum("handle_left_type", "FREE")] * n
    kp.foreach_set("handle_left_type", free)
    kp.foreach_set("handle_right_type", free)
    fc.update()


def reduce_keys(obj, error_deg, error_len, fixed=None) -> int:
    """Replace the keys of every bone of ``obj`` (an armature keyed on every frame) by the
    fewest keys :func:`core.keys.fit_bone` finds within ``error_deg`` (rotation) and
    ``error_len`` (location, in the bones' units) on every keyed frame.

    ``fixed``: ``{bone name: indices of its keyed frames that keep their keys}`` (the legs at
    the feet's contacts, :func:`core.keys.contact_frames`).
    Returns the keyframe points over the object's F-curves afterwards (as Blender counts them).
    """
    curves = action_compat.fcurve_map(obj)
    for pb in obj.pose.bones:
        prop, n_rot = _ROTATION.get(pb.rotation_mode, ("rotation_euler", 3))
        rot = [curves.get((pb.path_from_id(prop), i)) for i in range(n_rot)]
        loc = [curves.get((pb.path_from_id("location"), i)) for i in range(3)]
        keyed = [fc for fc in rot + loc if fc is not None]
        if not keyed:
            continue
        frames = np.empty(2 * len(keyed[0].keyframe_points), dtype=np.float32)
        keyed[0].keyframe_points.foreach_get("co", frames)
        frames = frames[0::2].astype(np.float64)
        if len(frames) < 3:
            continue
        rot_values = loc_values = None
        if any(fc is not None for fc in rot):
            current = np.asarray(getattr(pb, prop), dtype=np.float64)
            rot_values = np.repeat(current[None], len(frames), axis=0)
            present = [i for i, fc in enumerate(rot) if fc is not None]
            rot_values[:, present] = _values([rot[i] for i in present], frames)
        if any(fc is not None for fc in loc):
            loc_values = np.repeat(np.asarray(pb.location, dtype=np.float64)[None], len(frames), axis=0)
            present = [i for i, fc in enumerate(loc) if fc is not None]
            loc_values[:, present] = _values([loc[i] for i in present], frames)
        fit = core_keys.fit_bone(frames, rot_values, pb.rotation_mode, loc_values,
                                 fixed=(fixed or {}).get(pb.name, ()),
                                 error_deg=error_deg, error_len=error_len)
        channels = (rot if rot_values is not None else []) + (loc if loc_values is not None else [])
        for fc, curve in zip(channels, core_keys.channel_curves(fit, frames)):
            if fc is not None:
                write_curve(fc, *curve)
    return action_compat.keyframe_count(obj)


def apply(obj, result, lead, options) -> int | None:
    """Keys: Reduced of ``options`` on the averaged ``obj`` of ``result`` (``lead``: the lead
    take, a core ``Take``, for the length unit); None (nothing changed) for Keys: Every Frame."""
    if options is None or getattr(options, "keys", "every") != "reduced":
        return None
    unit = core_keys.units_per_cm(lead)
    return reduce_keys(obj, options.key_error_deg, options.key_error_cm * unit,
                       core_keys.contact_frames(result))
