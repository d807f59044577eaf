"""The armatures a render shows: the average and its takes, the takes time-aligned to the average.

Each shown armature is a COPY of the input object (sharing its armature data) under an offset
empty; a take's copy plays a retimed COPY of the take's action, keyed on the average's frames
through the warping path, so the input objects and actions are never modified.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import bpy
import numpy as np

from mathutils import Vector

from .. import action_compat
from . import figure, stage


def frame_range(obj) -> tuple[int, int]:
    act = action_compat.active_action(obj)
    if act is None:
        s = bpy.context.scene
        return s.frame_start, s.frame_end
    a, b = act.frame_range
    return int(round(a)), int(round(b))


def aligned_take_frames(path, n_average: int, take_length: int, take_start: float):
    """For each average frame i, the take frame aligned to it: the mean of the path's j for i,
    mapped from the resampled index (0..n_average-1) onto the take's own frames."""
    n_average = max(int(n_average), 1)
    if path is None or len(path) == 0:
        j = np.arange(n_average, dtype=float)
    else:
        p = np.asarray(path, dtype=float).reshape(-1, 2)
        n_path = int(p[:, 0].max()) + 1
        sums = np.bincount(p[:, 0].astype(int), weights=p[:, 1], minlength=n_path)
        cnt = np.bincount(p[:, 0].astype(int), minlength=n_path)
        jm = np.where(cnt > 0, sums / np.maximum(cnt, 1), np.nan)
        idx = np.arange(n_path)
        ok = ~np.isnan(jm)
        jm = np.interp(idx, idx[ok], jm[ok])
        # the path indexes the average's frames; rescale if the baked average is longer/shorter
        j = np.interp(np.linspace(0, n_path - 1, n_average), idx, jm)
        n_res = max(int(p[:, 1].max()) + 1, n_path)
        j = j * (n_average - 1) / max(n_res - 1, 1)
    scale = (take_length - 1) / max(n_average - 1, 1)
    return take_start + j * scale


def retimed_action(take_obj, average_frames, take_frames, name):
    """A copy of ``take_obj``'s action whose key at average_frames[i] holds the take's value at
    take_frames[i] (fractional frames are interpolated by the original curves)."""
    src = action_compat.active_action(take_obj)
    if src is None:
        return None
    ident = action_compat.slot_identifier(take_obj)
    new = src.copy()
    new.name = name
    src_curves = {(fc.data_path, fc.array_index): fc for fc in action_compat.fcurves_for_slot(src, ident)}
    for fc in action_compat.fcurves_for_slot(new, ident):
        orig = src_curves.get((fc.data_path, fc.array_index), fc)
        values = [orig.evaluate(float(t)) for t in take_frames]
        action_compat.replace_keys(fc, average_frames, values)
    return new


@dataclass
class Actor:
    source: str
    armature: object
    offset: object
    figure: object = None
    base_offset: tuple = (0.0, 0.0, 0.0)


@dataclass
class Cast:
    average: Actor
    takes: list = field(default_factory=list)
    frames: tuple = (1, 1)
    row_spacing: float = 0.0

    @property
    def all(self):
        return [self.average, *self.takes]


def cast(scene, average_name: str, take_names=(), paths=None, take_lengths=None, *,
         layout: str = "overlay", take_starts=None):
    """Build the shown copies, their figures and layout; returns a ``Cast``. ``take_starts`` /
    ``take_lengths``: where each take's averaged part starts in the scene and the scene frames it
    spans plus one (default: its action's range)."""
    for name in [average_name, *take_names]:
        obj = bpy.data.objects.get(name)
        if obj is None or obj.type != "ARMATURE":
            raise ValueError(f"the file has no armature object named {name!r}")
    coll = stage.render_collection(scene)
    avg_src = bpy.data.objects[average_name]
    f0, f1 = frame_range(avg_src)
    n_avg = f1 - f0 + 1
    avg_frames = np.arange(f0, f1 + 1, dtype=float)

    def shown_copy(src, label):
        empty = bpy.data.objects.new(f"{label} offset", None)
        coll.objects.link(empty)
        cp = src.copy()
        cp.name = f"{label} shown"
        coll.objects.link(cp)
        basis = src.matrix_world.copy()
        cp.parent = empty
        cp.matrix_parent_inverse.identity()
        cp.matrix_basis = basis
        src.hide_render = True
        src.hide_viewport = True
        return cp, empty

    upright = bpy.data.objects.new("Average Actions upright", None)
    coll.objects.link(upright)

    a_cp, a_off = shown_copy(avg_src, "Average")
    average = Actor(average_name, a_cp, a_off)
    average.figure = figure.build_figure(a_cp, name="Average body", color=figure.AVERAGE_COLOR,
                                         collection=coll)
    takes = []
    for k, name in enumerate(take_names):
        src = bpy.data.objects[name]
        t0, t1 = frame_range(src)
        length = float(take_lengths[k]) if take_lengths and take_lengths[k] else t1 - t0 + 1
        start = float(take_starts[k]) if take_starts else t0
        path = paths[k] if paths is not None and k < len(paths) else None
        t_frames = aligned_take_frames(path, n_avg, length, start)
        cp, off = shown_copy(src, f"Take {k + 1}")
        act = retimed_action(src, avg_frames, t_frames, name=f"{src.name} aligned to average")
        if act is not None:
            action_compat.assign(cp, act, action_compat.slot_identifier(src))
        actor = Actor(name, cp, off)
        color = (figure.take_color(k) if layout == "overlay"  # ghosts, else a lighter colour
                 else (*(0.55 * c + 0.45 for c in figure.take_color(k)[:3]), 1.0))
        actor.figure = figure.build_figure(cp, name=f"Take {k + 1} body", color=color,
                                           collection=coll)
        takes.append(actor)
    result = Cast(average, takes, (f0, f1))
    for actor in result.all:
        actor.offset.parent = upright
    up = motion_up(scene, a_cp, range(f0, f1 + 1, max(1, n_avg // 12)))
    upright.rotation_mode = "QUATERNION"
    upright.rotation_quaternion = Vector(tuple(up)).rotation_difference(Vector((0, 0, 1)))
    bpy.context.view_layer.update()
    if takes:
        scene.frame_set(f0)
        ref = _root_xy(a_cp)
        for t in takes:
            d = ref - _root_xy(t.armature)
            t.offset.location = (d[0], d[1], 0.0)
    for actor in result.all:
        actor.base_offset = tuple(actor.offset.location)
    if layout == "row" and takes:
        lo, hi = stage.boxes(scene, average.figure, range(f0, f1 + 1, max(1, n_avg // 24)))
        if not travels(lo, hi):  # on one spot: the whole motion's box, else one frame's
            lo, hi = lo.min(0, keepdims=True), hi.max(0, keepdims=True)
        ext = (hi - lo).max(0)
        result.row_spacing = 1.15 * float(max(ext[0], ext[1], 0.3 * ext[2]))
        arrange_row(result, (1.0, 0.0))
    scene.frame_set(f0)
    return result


def travels(lo, hi) -> bool:
    """True when the middle of a figure's boxes ``(F, 3)`` travels more than its height."""
    from .framing import travel
    return travel(0.5 * (lo + hi)[:, :2]) > float(np.median(hi[:, 2] - lo[:, 2]))


def arrange_row(cast, axis_xy) -> None:
    """Put the actors side by side along the horizontal ``axis_xy``, the average in the middle."""
    if not cast.row_spacing:
        return
    a = np.array(axis_xy, float)
    a /= np.linalg.norm(a) or 1.0
    n = len(cast.all)
    slots = [(n - 1) // 2] + [i for i in range(n) if i != (n - 1) // 2]
    for slot, actor in zip(slots, cast.all):
        k = (slot - (n - 1) / 2) * cast.row_spacing
        bx, by, bz = actor.base_offset
        actor.offset.location = (bx + k * a[0], by + k * a[1], bz)
    bpy.context.view_layer.update()


def _root_xy(obj):
    bpy.context.view_layer.update()
    pb = next((pb for pb in obj.pose.bones if pb.parent is None), None)
    if pb is None:
        return np.array(tuple(obj.matrix_world.translation))[:2]
    return np.array(tuple(obj.matrix_world @ pb.head))[:2]


def motion_up(scene, arm_obj, frames) -> np.ndarray:
    """The body's up direction in world space over ``frames``: from the feet to the head (bones
    named so), snapped to the nearest world axis when within 25 degrees; +Z if unknown.
    Renders stand the figures on a Z-up ground whatever axes the importer was given."""
    names = [pb.name.lower() for pb in arm_obj.pose.bones]
    head = [i for i, n in enumerate(names) if "head" in n and "end" not in n]
    feet = [i for i, n in enumerate(names) if any(w in n for w in ("foot", "toe", "ankle"))]
    if not head or not feet:
        return np.array([0.0, 0.0, 1.0])
    v = np.zeros(3)
    bones = arm_obj.pose.bones
    for f in frames:
        scene.frame_set(int(f))
        mw = arm_obj.matrix_world
        hp = np.mean([tuple(mw @ bones[i].head) for i in head], axis=0)
        fp = np.mean([tuple(mw @ bones[i].head) for i in feet], axis=0)
        v += hp - fp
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
            heads[i, b] = tuple(mw @ pb.head)
            tails[i, b] = tuple(mw @ pb.tail)
    return [pb.name for pb in bones], heads, tails


def body_root(arm_obj, hidden=()) -> str | None:
    """The bone the figure hangs from: the first bone shown whose parent is a root or hidden
    (the hips under a static ``Root``)."""
    hidden = set(hidden)
    for pb in arm_obj.pose.bones:
        if pb.name not in hidden and (pb.parent is None or pb.parent.name in hidden):
            return pb.name
    return None


def effector_trajectories(scene, arm_obj, frames):
    """``(names, positions)``: world positions ``(F, E, 3)`` of the end effectors (tails of
    leaf bones) over frames."""
    names, _, tails = bone_trajectories(scene, arm_obj, frames)
    leaves = [b for b, pb in enumerate(arm_obj.pose.bones) if not pb.children]
    return [names[b] for b in leaves], tails[:, leaves]


def fastest_path_xy(scene, arm_obj, frames):
    """``(F, 2)`` horizontal path of the end effector moving fastest over ``frames`` (one
    frame's largest step), or None without effectors."""
    names, traj = effector_trajectories(scene, arm_obj, frames)
    if not names:
        return None
    return traj[:, int(np.argmax(np.linalg.norm(np.diff(traj, axis=0), axis=2).max(0))), :2]


def figure_motion(scene, cast, frames, samples: int = 60):
    """What the framing needs of the average over ``frames``: ``(root, lo, hi, picked)``:
    the world head ``(F, 3)`` of the bone its figure hangs from at every frame, and the
    figure's boxes ``(S, 3)`` at the ``picked`` indices into ``frames`` (at most about
    ``samples``)."""
    arm = cast.average.armature
    hidden = figure.hidden_of(cast.average.figure)
    name = body_root(arm, hidden)
    picked = sorted({*range(0, len(frames), max(1, len(frames) // samples)), len(frames) - 1})
    lo, hi = stage.boxes(scene, cast.average.figure, [frames[i] for i in picked])
    root = np.zeros((len(frames), 3))
    if name is not None:
        pb = arm.pose.bones[name]
        for i, f in enumerate(frames):
            scene.frame_set(int(f))
            root[i] = tuple(arm.matrix_world @ pb.head)
    return root, lo, hi, picked
