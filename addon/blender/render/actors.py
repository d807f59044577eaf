"""The armatures a render shows: copies of the average and its takes under offset empties, the
takes' actions copied and retimed onto the average's frames; the inputs are never modified."""
from __future__ import annotations

from dataclasses import dataclass, field

import bpy
import numpy as np
from mathutils import Vector

from .. import action_compat
from . import figure, framing, stage
from .body import frame_range


def aligned_take_frames(path, n_average: int, take_length: int, take_start: float):
    """``(n_average,)`` the take frame aligned to each average frame (mean of the path's j)."""
    n_average = max(int(n_average), 1)
    j = np.arange(n_average, dtype=float)
    if path is not None and len(path):
        p = np.asarray(path, dtype=float).reshape(-1, 2)
        i = p[:, 0].astype(int)
        n_path = i.max() + 1
        cnt = np.bincount(i, minlength=n_path)
        ok = cnt > 0
        idx = np.arange(n_path)
        jm = np.interp(idx, idx[ok], np.bincount(i, weights=p[:, 1], minlength=n_path)[ok] / cnt[ok])
        # the path indexes the average's frames; rescale if the baked average is longer/shorter
        j = np.interp(np.linspace(0, n_path - 1, n_average), idx, jm)
        j = j * (n_average - 1) / max(max(int(p[:, 1].max()) + 1, n_path) - 1, 1)
    return take_start + j * (take_length - 1) / max(n_average - 1, 1)


def retimed_action(take_obj, average_frames, take_frames, name):
    """A copy of ``take_obj``'s action whose key at average_frames[i] holds the take's value at
    take_frames[i] (fractional frames are interpolated by the original curves)."""
    src = action_compat.active_action(take_obj)
    if src is None:
        return None
    ident = action_compat.slot_identifier(take_obj)
    new = src.copy()
    new.name = name
    src_curves = {(fc.data_path, fc.array_index): fc
                  for fc in action_compat.fcurves_for_slot(src, ident)}
    for fc in action_compat.fcurves_for_slot(new, ident):
        orig = src_curves.get((fc.data_path, fc.array_index), fc)
        action_compat.replace_keys(fc, average_frames, [orig.evaluate(float(t)) for t in take_frames])
    return new


@dataclass
class Actor:
    source: str
    armature: object
    offset: object
    figure: object = None


@dataclass
class Cast:
    average: Actor
    takes: list = field(default_factory=list)
    frames: tuple = (1, 1)

    @property
    def all(self):
        return [self.average, *self.takes]


def cast(scene, average_name: str, take_names=(), paths=None, take_lengths=None, *,
         layout: str = "overlay", take_starts=None):
    """The ``Cast`` of shown copies and figures, the takes' roots on the average's;
    ``take_starts``/``take_lengths``: each take's averaged part (default: its action's range)."""
    for name in [average_name, *take_names]:
        obj = bpy.data.objects.get(name)
        if obj is None or obj.type != "ARMATURE":
            raise ValueError(f"the file has no armature object named {name!r}")
    coll = stage.render_collection(scene)
    upright = bpy.data.objects.new("Average Actions upright", None)
    coll.objects.link(upright)

    def actor(name, label, color, action=None):
        src = bpy.data.objects[name]
        empty = bpy.data.objects.new(f"{label} offset", None)
        empty.parent = upright
        cp = src.copy()
        cp.name = f"{label} shown"
        for o in (empty, cp):
            coll.objects.link(o)
        cp.parent = empty
        cp.matrix_parent_inverse.identity()
        cp.matrix_basis = src.matrix_world.copy()
        src.hide_render = True
        src.hide_viewport = True
        if action is not None:
            action_compat.assign(cp, action, action_compat.slot_identifier(src))
        return Actor(name, cp, empty, figure.build_figure(
            cp, name=f"{label} body", color=color, collection=coll))

    f0, f1 = frame_range(bpy.data.objects[average_name])
    n_avg = f1 - f0 + 1
    result = Cast(actor(average_name, "Average", figure.AVERAGE_COLOR), frames=(f0, f1))
    for k, name in enumerate(take_names):
        src = bpy.data.objects[name]
        t0, t1 = frame_range(src)
        length = float(take_lengths[k]) if take_lengths and take_lengths[k] else t1 - t0 + 1
        start = float(take_starts[k]) if take_starts else t0
        path = paths[k] if paths is not None and k < len(paths) else None
        color = (*figure.TAKE_COLORS[k % len(figure.TAKE_COLORS)], figure.GHOST_ALPHA)
        if layout != "overlay":  # side by side: a lighter colour, not a ghost
            color = (*(0.55 * c + 0.45 for c in color[:3]), 1.0)
        act = retimed_action(src, np.arange(f0, f1 + 1, dtype=float),
                             aligned_take_frames(path, n_avg, length, start),
                             name=f"{src.name} aligned to average")
        result.takes.append(actor(name, f"Take {k + 1}", color, act))
    up = motion_up(scene, result.average.armature, range(f0, f1 + 1, max(1, n_avg // 12)))
    upright.rotation_mode = "QUATERNION"
    upright.rotation_quaternion = Vector(tuple(up)).rotation_difference(Vector((0, 0, 1)))
    scene.frame_set(f0)
    ref = _root_xy(result.average.armature)
    for t in result.takes:
        t.offset.location = (*(ref - _root_xy(t.armature)), 0.0)
    return result


def arrange_row(scene, cast, axis_xy) -> None:
    """Put the actors side by side along the horizontal ``axis_xy``, the average in the middle,
    spaced by the width of the average's motion (on one spot) or of one of its frames."""
    if not cast.takes:
        return
    f0, f1 = cast.frames
    c = stage.corners(scene, [cast.average.figure], range(f0, f1 + 1, max(1, (f1 - f0 + 1) // 24)))
    lo, hi = c.min(1), c.max(1)
    if framing.travel(0.5 * (lo + hi)[:, :2]) <= float(np.median(hi[:, 2] - lo[:, 2])):
        lo, hi = lo.min(0, keepdims=True), hi.max(0, keepdims=True)
    ext = (hi - lo).max(0)
    spacing = 1.15 * float(max(ext[0], ext[1], 0.3 * ext[2]))
    a = np.array(axis_xy, float) / (np.linalg.norm(axis_xy) or 1.0)
    n = len(cast.all)
    slots = [(n - 1) // 2] + [i for i in range(n) if i != (n - 1) // 2]
    for slot, actor in zip(slots, cast.all):
        actor.offset.location += Vector((*((slot - (n - 1) / 2) * spacing * a), 0.0))
    bpy.context.view_layer.update()


def _root_xy(obj):
    bpy.context.view_layer.update()
    pb = next((pb for pb in obj.pose.bones if pb.parent is None), None)
    return np.array(obj.matrix_world @ (pb.head if pb else Vector()))[:2]


def motion_up(scene, arm_obj, frames) -> np.ndarray:
    """The body's world up over ``frames``, feet to head (bones named so), snapped to a world
    axis within 25 degrees; +Z if unknown."""
    names = [n.lower() for n in arm_obj.pose.bones.keys()]
    head = [i for i, n in enumerate(names) if "head" in n and "end" not in n]
    feet = [i for i, n in enumerate(names) if any(w in n for w in ("foot", "toe", "ankle"))]
    if not head or not feet:
        return np.array([0.0, 0.0, 1.0])
    heads = bone_trajectories(scene, arm_obj, frames)[1]
    v = (heads[:, head].mean(1) - heads[:, feet].mean(1)).sum(0)
    n = np.linalg.norm(v)
    if n < 1e-9:
        return np.array([0.0, 0.0, 1.0])
    v /= n
    axis = np.zeros(3)
    k = int(np.argmax(np.abs(v)))
    axis[k] = np.sign(v[k])
    return axis if v @ axis > np.cos(np.radians(25)) else v


def bone_trajectories(scene, arm_obj, frames):
    """``(names, heads, tails)``: world positions ``(F, B, 3)`` of every bone's head and tail."""
    bones = list(arm_obj.pose.bones)
    heads = np.zeros((len(frames), len(bones), 3))
    tails = np.zeros_like(heads)
    for i, f in enumerate(frames):
        scene.frame_set(int(f))
        mw = arm_obj.matrix_world
        for b, pb in enumerate(bones):
            heads[i, b] = mw @ pb.head
            tails[i, b] = mw @ pb.tail
    return [pb.name for pb in bones], heads, tails


def body_root(arm_obj, hidden=()) -> str | None:
    """The first bone shown whose parent is a root or hidden (the hips under a static Root)."""
    return next((pb.name for pb in arm_obj.pose.bones if pb.name not in hidden
                 and (pb.parent is None or pb.parent.name in hidden)), None)


def effectors(arm_obj, tails):
    """``(names, positions (F, E, 3))`` of the end effectors, the tails of the leaf bones."""
    leaves = [b for b, pb in enumerate(arm_obj.pose.bones) if not pb.children]
    return [arm_obj.pose.bones[b].name for b in leaves], tails[:, leaves]


def fastest_path_xy(arm_obj, tails):
    """``(F, 2)`` horizontal path of the end effector moving fastest (one frame's largest
    step), or None without effectors; ``tails`` from ``bone_trajectories``."""
    names, traj = effectors(arm_obj, tails)
    if not names:
        return None
    return traj[:, int(np.argmax(np.linalg.norm(np.diff(traj, axis=0), axis=2).max(0))), :2]


def figure_motion(scene, cast, frames, samples: int = 60):
    """``(root (F, 3), lo (S, 3), hi (S, 3), picked)``: the average's body root per frame and its
    figure's boxes at the ``picked`` indices (about ``samples``) into ``frames``."""
    arm = cast.average.armature
    name = body_root(arm, figure.hidden_of(cast.average.figure))
    picked = sorted({*range(0, len(frames), max(1, len(frames) // samples)), len(frames) - 1})
    c = stage.corners(scene, [cast.average.figure], [frames[i] for i in picked])
    root = (np.zeros((len(frames), 3)) if name is None else
            bone_trajectories(scene, arm, frames)[1][:, arm.pose.bones.find(name)])
    return root, c.min(1), c.max(1), picked
