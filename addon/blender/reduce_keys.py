"""Keys: Reduced: an average's every-frame keys replaced by :mod:`core.keys`' fit, written as
Bezier keys with ``FREE`` handles."""
import bpy
import numpy as np

from ..core import keys as core_keys
from . import action_compat
from .read_actions import key_points, rotation_path


def _enum(prop, name):
    return bpy.types.Keyframe.bl_rna.properties[prop].enum_items[name].value


def _values(curves, static, frames):
    """``(L, n)`` values of the channels ``curves`` (None: ``static``) at ``frames``, or None
    when none is keyed."""
    if all(fc is None for fc in curves):
        return None
    out = np.repeat(np.asarray(static, dtype=np.float64)[None], len(frames), axis=0)
    for c, fc in enumerate(curves):
        co = key_points(fc, np.float32) if fc is not None else None
        if co is not None and np.array_equal(co[:, 0], frames.astype(np.float32)):
            out[:, c] = co[:, 1]
        elif fc is not None:
            out[:, c] = [fc.evaluate(float(f)) for f in frames]
    return out


def reduce_keys(obj, error_deg, error_len, fixed=None) -> int:
    """Replace every bone's keys on ``obj`` by :func:`core.keys.fit_bone`'s within ``error_deg``
    and ``error_len``; ``fixed``: ``{bone: keyed frame indices kept}``; the key count after."""
    curves = action_compat.fcurve_map(obj)
    for pb in obj.pose.bones:
        prop, n_rot = rotation_path(pb.rotation_mode)
        rot = [curves.get((pb.path_from_id(prop), i)) for i in range(n_rot)]
        loc = [curves.get((pb.path_from_id("location"), i)) for i in range(3)]
        keyed = [fc for fc in rot + loc if fc is not None]
        if not keyed or len(keyed[0].keyframe_points) < 3:
            continue
        frames = key_points(keyed[0], np.float32)[:, 0].astype(np.float64)
        rot_values, loc_values = _values(rot, getattr(pb, prop), frames), _values(loc, pb.location, frames)
        fit = core_keys.fit_bone(frames, rot_values, pb.rotation_mode, loc_values,
                                 fixed=(fixed or {}).get(pb.name, ()),
                                 error_deg=error_deg, error_len=error_len)
        channels = (rot if rot_values is not None else []) + (loc if loc_values is not None else [])
        for fc, (co, left, right) in zip(channels, core_keys.channel_curves(fit, frames)):
            if fc is None:
                continue
            kp = fc.keyframe_points  # Bezier keys co (n, 2), FREE handles left, right (n, 2)
            kp.clear()
            kp.add(len(co))
            for name, arr in (("co", co), ("handle_left", left), ("handle_right", right)):
                kp.foreach_set(name, np.ascontiguousarray(arr, dtype=np.float32).ravel())
            kp.foreach_set("interpolation", [_enum("interpolation", "BEZIER")] * len(co))
            for side in ("handle_left_type", "handle_right_type"):
                kp.foreach_set(side, [_enum(side, "FREE")] * len(co))
            fc.update()
    return action_compat.keyframe_count(obj)


def apply(obj, result, lead, options) -> int | None:
    """Keys: Reduced of ``options`` on the averaged ``obj`` of ``result`` (``lead``: the lead
    take, for the length unit); None (nothing changed) for Keys: Every Frame."""
    if options is None or getattr(options, "keys", "every") != "reduced":
        return None
    return reduce_keys(obj, options.key_error_deg, options.key_error_cm * core_keys.units_per_cm(lead),
                       core_keys.contact_frames(result))
