"""Keys: Reduced, evaluated by Blender: on every original frame and bone the F-curves Blender
evaluates (``fcurve.evaluate``) stay within the angle and distance bounds of the every-frame
average, with at least 5 x fewer keyframe points, and the feet's contacts keep their keys."""
from pathlib import Path

import numpy as np
import pytest

from tests.data_paths import import_or_require  # noqa: E402

bpy = import_or_require("bpy", "BPY")

import blender_helpers as H  # noqa: E402
from addon.blender import action_compat, import_ui, run  # noqa: E402
from addon.core import keys  # noqa: E402
from addon.core.options import AverageOptions  # noqa: E402
from addon.core.prepare import average_recordings  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
_PROPS = {"QUATERNION": ("rotation_quaternion", 4), "AXIS_ANGLE": ("rotation_axis_angle", 4)}


def _bone_curves(obj, pb):
    """``(frames (L,), rotation fcurves, location fcurves)`` of one pose bone."""
    curves = action_compat.fcurve_map(obj)
    prop, n = _PROPS.get(pb.rotation_mode, ("rotation_euler", 3))
    rot = [curves.get((pb.path_from_id(prop), i)) for i in range(n)]
    loc = [curves.get((pb.path_from_id("location"), i)) for i in range(3)]
    return rot, loc


def _evaluated(fcs, frames, rest):
    return np.array([[fc.evaluate(float(f)) if fc is not None else r for fc, r in zip(fcs, rest)]
                     for f in frames])


def worst_errors(every, reduced):
    """Largest ``(degrees, distance)`` over every keyed frame of ``every`` and every bone, of
    ``reduced``'s F-curves (Blender's evaluation) against ``every``'s."""
    deg = dist = 0.0
    for pb in every.pose.bones:
        rot, loc = _bone_curves(every, pb)
        rot2, loc2 = _bone_curves(reduced, reduced.pose.bones[pb.name])
        keyed = [fc for fc in rot + loc if fc is not None]
        if not keyed:
            continue
        frames = [k.co[0] for k in keyed[0].keyframe_points]
        if any(fc is not None for fc in rot):
            rest = list(getattr(pb, _PROPS.get(pb.rotation_mode, ("rotation_euler",))[0]))
            a = keys.rotation_quats(_evaluated(rot, frames, rest), pb.rotation_mode)
            b = keys.rotation_quats(_evaluated(rot2, frames, rest), pb.rotation_mode)
            deg = max(deg, float(keys.angle_deg(a, b).max()))
        if any(fc is not None for fc in loc):
            rest = list(pb.location)
            d = _evaluated(loc, frames, rest) - _evaluated(loc2, frames, rest)
            dist = max(dist, float(np.linalg.norm(d, axis=1).max()))
    return deg, dist


def _both(context, objs, **kw):
    """The every-frame and the reduced average of one computation."""
    opts = AverageOptions(iterations=3, **kw)
    arms, inputs = run.read(context, objs)
    computed = average_recordings(inputs.takes, opts)
    every = run.finish(context, arms, inputs, computed, options=opts).object
    reduced = run.finish(context, arms, inputs, computed, options=opts.replace(keys="reduced")).object
    return every, reduced, computed[1], inputs


def test_reduced_keys_of_the_sample_kick_stay_within_the_bound(clean):
    paths = sorted((ROOT / "sample_bvh").glob("take_0[0-2].bvh"))
    objs, problems, _note = import_ui.import_takes(clean, [str(p) for p in paths])
    assert not problems
    every, reduced, result, inputs = _both(clean, objs)
    n_every, n_reduced = action_compat.keyframe_count(every), action_compat.keyframe_count(reduced)
    assert n_reduced * 5 <= n_every, (n_reduced, n_every)
    bound = 0.5 * keys.units_per_cm(inputs.takes[0])  # Import Takes' rule for centimetres
    deg, dist = worst_errors(every, reduced)
    assert deg <= 0.5 and dist <= bound, (deg, dist, bound)
    assert dist > 0  # the root slides: its location keys were reduced too
    assert deg > 0.05  # keys were really left out where the curve bends
    # every bone's channels are keyed on the same frames, Bezier with free handles
    for pb in reduced.pose.bones:
        rot, loc = _bone_curves(reduced, pb)
        keyed = [fc for fc in rot + loc if fc is not None]
        frames = {tuple(k.co[0] for k in fc.keyframe_points) for fc in keyed}
        assert len(frames - {(keyed[0].keyframe_points[0].co[0],)}) <= 1, pb.name  # or held
        assert all(k.interpolation == "BEZIER" and k.handle_left_type == "FREE"
                   for fc in keyed for k in fc.keyframe_points)
    # the starts and ends of the feet's contacts keep their keys on the legs' bones
    contacts = keys.contact_frames(result)
    assert "LeftFoot" in contacts and "SpineLow" not in contacts and "Hips" not in contacts
    first = [k.co[0] for k in next(iter(action_compat.iter_fcurves(every))).keyframe_points]
    for name, frames in contacts.items():
        rot, loc = _bone_curves(reduced, reduced.pose.bones[name])
        for fc in (fc for fc in rot + loc if fc is not None and len(fc.keyframe_points) > 1):
            kept = {round(k.co[0], 3) for k in fc.keyframe_points}
            assert {round(first[i], 3) for i in frames} <= kept, fc.data_path


def test_reduced_quaternion_keys_with_a_moving_root(clean):
    a = H.make_armature("TakeA", rotation_mode="QUATERNION")
    q = H.smooth_motion(90, len(H.BONES), seed=3)
    loc = np.stack([np.linspace(0, 1.5, 90), 0.1 * np.sin(np.linspace(0, 6, 90)), np.zeros(90)], -1)
    H.key_take(a, q, loc, name="ActA")
    b = H.copy_take(a, "TakeB")
    every, reduced, _result, inputs = _both(clean, [a, b])
    assert not keys.centimetres(inputs.takes[0])  # metres: 0.5 cm = 0.005 units
    deg, dist = worst_errors(every, reduced)
    assert deg <= 0.5 and dist <= 0.005, (deg, dist)
    assert action_compat.keyframe_count(reduced) * 5 <= action_compat.keyframe_count(every)
    assert bpy.context.scene.average_actions.has_result


def test_the_batch_average_blend_gets_the_same_reduced_curves(clean, tmp_path):
    from addon.blender import batch
    from addon.blender.reference_store import RESULT_TAG

    inputs = sorted((ROOT / "sample_bvh").glob("take_0[0-1].bvh"))
    opts = AverageOptions(iterations=1)
    for name, o in (("every", opts), ("reduced", opts.replace(keys="reduced"))):
        assert batch.run_batch(inputs, tmp_path / name, o, quiet=True) == 0
    bpy.ops.wm.open_mainfile(filepath=str(tmp_path / "reduced" / "average.blend"))
    reduced = next(o for o in bpy.data.objects if RESULT_TAG in o.keys())
    with bpy.data.libraries.load(str(tmp_path / "every" / "average.blend")) as (src, dst):
        dst.objects = [reduced.name]
    every = dst.objects[0]
    assert action_compat.keyframe_count(reduced) * 5 <= action_compat.keyframe_count(every)
    from addon.core import bvh, takes
    bound = 0.5 * keys.units_per_cm(takes.take_from_bvh(bvh.read_bvh(str(inputs[0]))))
    deg, dist = worst_errors(every, reduced)
    assert deg <= 0.5 and dist <= bound, (deg, dist, bound)
