"""Feet on the floor: contacts, the skating measure, and planting the average's feet.

Lengths are scaled so the hips stand :data:`HIPS_HEIGHT_M` above the feet (median); a foot joint
is in contact in a frame pair when it is under :data:`CONTACT_M` above its floor (the
:data:`FLOOR_PERCENTILE` th percentile of its height) in both, and skates there when its
horizontal speed exceeds :data:`SKATE_M_S`. World positions ``(T, J, 3)``; ``up`` "Y" or "Z".
"""

from __future__ import annotations

import numpy as np

from . import ik
from .heading import up_axis
from .kinematics import forward_kinematics
from .resample import nearest_indices
from .rotations import (axis_angle_to_quat, make_continuous, matrix_to_quat, quat_conjugate,
                        quat_multiply, quat_to_matrix)
from .smoothing import smooth_positions
from .timebase import runs

__all__ = ["FOOT_WORDS", "foot_joints", "hips_joint", "Ground", "ground_of", "skating",
           "contacts", "intervals", "average_contacts", "lock_feet", "limit_knees", "knee_angles", "legs"]

FOOT_WORDS = ("foot", "toe", "ankle", "heel")
HIPS_HEIGHT_M = 0.95
FLOOR_PERCENTILE = 5.0
CONTACT_M = 0.05
SKATE_M_S = 0.5
MIN_CONTACT_S = 0.05
HYSTERESIS = 1.5  # a contact ends when height or speed exceed this many times the thresholds
JITTER = 3.0  # carrying the feet, the hips step at most this many times SKATE_M_S (or their own)
BLEND_S = 0.1
DISTANCE_BUDGET = 0.02  # the legs turn at most as far as the mean distance grows by this share


def foot_joints(names, given=None) -> list:
    """Indices of the joints named in ``given`` (comma-separated or a list), else of every joint
    whose name contains a :data:`FOOT_WORDS` word (any case)."""
    names = [str(n) for n in names]
    if given:
        wanted = [w.strip() for w in (given.split(",") if isinstance(given, str) else given)]
        for w in (w for w in wanted if w and w not in names):
            raise ValueError(f"foot-joints: no joint named {w!r}")
        return sorted({names.index(w) for w in wanted if w})
    return [j for j, n in enumerate(names) if any(w in n.lower() for w in FOOT_WORDS)]


def hips_joint(names, parents, feet) -> int:
    """The deepest common ancestor of the foot joints (the root without one)."""
    def line(j):  # j and its ancestors (parents come before their children)
        return {j} | (line(int(parents[j])) if int(parents[j]) >= 0 else set())
    common = max(set.intersection(*(line(int(f)) for f in feet)) if feet else (), default=0)
    return common if common not in feet else int(parents[common])


class Ground:
    """How ``world (T, J, 3)`` stands: ``axis`` (index of up), ``scale`` (file units ->
    metres), ``floor (F,)`` every foot joint's floor (file units)."""

    def __init__(self, world, feet, hips, up):
        self.axis = "XYZ".index(str(up).upper())
        self.feet = list(feet)
        h = world[:, :, self.axis]
        lift = np.median(h[:, hips] - h[:, self.feet].min(axis=1)) if self.feet else 0.0
        self.scale = HIPS_HEIGHT_M / lift if lift > 1e-12 else 1.0
        self.floor = np.percentile(h[:, self.feet], FLOOR_PERCENTILE, axis=0) if self.feet else np.zeros(0)

    def heights(self, world) -> np.ndarray:
        """``(T, F)`` heights above the floors in metres."""
        return (world[:, self.feet, self.axis] - self.floor) * self.scale

    def horizontal(self, world) -> np.ndarray:
        """``(T, F, 2)`` ground positions in metres."""
        keep = [a for a in range(3) if a != self.axis]
        return world[:, self.feet][:, :, keep] * self.scale


def ground_of(world, names, parents, up, given=None) -> Ground:
    feet = foot_joints(names, given)
    return Ground(world, feet, hips_joint(names, parents, feet), up)


def skating(world, ground: Ground, fps: float) -> dict:
    """``{"ratio": frame pairs where a foot skates / frame pairs, "slide": mean horizontal
    travel (m) per contact pair, "contact_pairs"}`` of ``world (T, J, 3)``."""
    h = ground.heights(world)
    g = ground.horizontal(world)
    if h.shape[0] < 2 or not ground.feet:
        return {"ratio": 0.0, "slide": 0.0, "contact_pairs": 0}
    contact = (h[1:] < CONTACT_M) & (h[:-1] < CONTACT_M)  # (T-1, F)
    travel = np.linalg.norm(np.diff(g, axis=0), axis=-1)
    skate = contact & (travel * fps > SKATE_M_S)
    n = int(contact.sum())
    return {"ratio": float(np.mean(np.any(skate, axis=1))),
            "slide": float(travel[contact].sum() / n) if n else 0.0, "contact_pairs": n}


def _kept_runs(mask, fps: float, seeds=None):
    """``mask (T, F)`` without its runs shorter than :data:`MIN_CONTACT_S` (or holding no
    ``seeds (T, F)``)."""
    frames = max(1, int(np.ceil(MIN_CONTACT_S * fps - 1e-9)))
    out = np.zeros_like(mask)
    for f in range(mask.shape[1]):
        for s, e in runs(mask[:, f]):
            out[s:e + 1, f] = e - s + 1 >= frames and (seeds is None or seeds[s:e + 1, f].any())
    return out


def contacts(world, ground: Ground, fps: float, carried=None) -> np.ndarray:
    """``(T, F)`` bool contacts: the runs where height and horizontal speed stay under
    :data:`HYSTERESIS` times :data:`CONTACT_M` and :data:`SKATE_M_S` that hold a frame under
    both and last :data:`MIN_CONTACT_S`; where ``carried (T, F)`` is, the height suffices."""
    h = ground.heights(world)
    g = ground.horizontal(world)
    speed = np.linalg.norm(np.gradient(g, axis=0), axis=-1) * fps if len(h) > 1 else np.zeros_like(h)
    enter = (h < CONTACT_M) & (speed < SKATE_M_S)
    stay = (h < HYSTERESIS * CONTACT_M) & (speed < HYSTERESIS * SKATE_M_S)
    if carried is not None:  # the takes' contacts hold through the average's jitter
        held = carried & (h < HYSTERESIS * CONTACT_M)
        enter, stay = enter | held, stay | held
    return _kept_runs(stay, fps, enter)


def intervals(mask, fps: float) -> list:
    """``[[start, end], ...]`` in seconds (frame / fps) of the runs of ``mask (T,)``."""
    return [[round(s / fps, 6), round(e / fps, 6)] for s, e in runs(mask)]


def average_contacts(take_contacts, alignment, feet, lengths, n_l: int, fps: float) -> np.ndarray:
    """``(n_l, F)`` where over half the takes (``take_contacts`` K bool ``(T_k, F)``, ``lengths
    (K,)``) have half their frames aligned by ``alignment`` (dba.Alignment) in contact."""
    take, bone, i, j = alignment.take, alignment.bone, alignment.i, alignment.j
    votes = np.zeros((n_l, len(feet)))
    for k, c in enumerate(take_contacts):
        own = nearest_indices(int(lengths[k]), n_l)  # resampled frame -> the take's frame
        for f, joint in enumerate(feet):
            sel = (take == k) if bone is None else (take == k) & (bone == joint)
            hit = c[own[j[sel]], f].astype(np.float64)
            share = np.bincount(i[sel], weights=hit, minlength=n_l) / np.maximum(
                np.bincount(i[sel], minlength=n_l), 1)
            votes[:, f] += share >= 0.5
    return _kept_runs(votes > 0.5 * len(take_contacts), fps)


def legs(parents, feet) -> list:
    """``[(hip, knee, ankle, [ankle, its first foot joint below]), ...]``: every leg whose topmost
    foot joint (the ankle) hangs from a knee that hangs from a hip."""
    feet = sorted(set(int(f) for f in feet))
    out = []
    for a in (f for f in feet if int(parents[f]) not in feet):  # the topmost foot joints
        knee = int(parents[a])
        hip = int(parents[knee]) if knee >= 0 else -1
        if knee >= 0 and hip >= 0:
            out.append((hip, knee, a, [a] + [f for f in feet if int(parents[f]) == a][:1]))
    return out


def knee_angles(world, leg_list) -> np.ndarray:
    """``(T, legs)`` every knee's angle (radians) between thigh and shin."""
    hip, knee, ankle = (np.array([leg[n] for leg in leg_list], dtype=np.intp) for n in range(3))
    u = world[:, hip] - world[:, knee]
    v = world[:, ankle] - world[:, knee]
    c = np.sum(u * v, axis=-1) / np.maximum(np.linalg.norm(u, axis=-1) * np.linalg.norm(v, axis=-1), 1e-300)
    return np.arccos(np.clip(c, -1.0, 1.0))


def _targets(x, mask, blend, rotation=False, share=None):
    """``(weight, goal, inner)`` of ``x (T, 3)`` (or rotations ``(T, 4)``): ``goal (T, D)`` each run
    of ``mask (T,)`` its mean. ``weight (T,)`` is the run's ``share (T,)`` (1 without) on the run,
    smoothstepped to 0 over ``blend`` frames each side of it; ``inner (T,)`` smoothsteps over
    ``blend`` frames inside it (0 at its ends), for heights: a lifting foot is never held low
    beside its contact."""
    weight, inner = np.zeros(len(mask)), np.zeros(len(mask))
    goal = np.zeros_like(x)
    t = np.arange(len(mask), dtype=np.float64)

    def smoothstep(v):
        v = np.clip(v, 0.0, 1.0)
        return v * v * (3.0 - 2.0 * v)

    for s, e in runs(mask):
        a = 1.0 if share is None else float(share[s])
        if blend > 0:
            w = a * smoothstep(np.minimum((t - (s - blend)) / blend, ((e + blend) - t) / blend))
            inner = np.maximum(inner, a * smoothstep(np.minimum(t - s, e - t) / blend))
        else:
            w = a * ((t >= s) & (t <= e)).astype(np.float64)
            inner = np.maximum(inner, w)
        better = w > weight
        weight[better] = w[better]
        if rotation:
            q = np.sum(x[s:e + 1] * np.where(x[s:e + 1] @ x[s] < 0, -1.0, 1.0)[:, None], axis=0)
            goal[better] = q / np.linalg.norm(q)
        else:
            ends = np.clip(np.arange(len(mask)), s, e)  # each frame's nearest frame of the interval
            goal[better] = (x + x[s:e + 1].mean(axis=0) - x[ends])[better]
    return weight, goal, inner


def _plans(world, wq, parents, foot_contacts, feet, blend, share, axis):
    """Per leg with a locked joint: ``(hip, knee, ankle, desired (L, 3), weight (L,), reach (L,),
    planted rotation or None, (moves (L, 3), locked (L,)))``, the locked joints' steps;
    ``share (L, F)`` how far each contact interval is locked."""
    column = {int(f): c for c, f in enumerate(feet)}
    plans = []
    for hip, knee, ankle, members in legs(parents, feet):
        desired = world[:, ankle].copy()
        remaining = np.ones((len(world), 3))
        moves, free = np.zeros((len(world), 3)), np.ones(len(world))  # pairs of frames
        for f in members:  # the ankle first, then the joints below it where it is not locked
            c = column[f]
            w_f, goal, inner = _targets(world[:, f], foot_contacts[:, c], blend, share=share[:, c])
            w_f = np.repeat(w_f[:, None], 3, axis=1)  # (L, 3): heights by the inner weight
            w_f[:, axis] = inner
            implied = goal - (world[:, f] - world[:, ankle])  # the foot's world rotation kept
            desired += w_f * remaining * (implied - world[:, ankle])
            remaining *= 1.0 - w_f
            pair = foot_contacts[1:, c] & foot_contacts[:-1, c]
            moves[1:] += (share[1:, c] * pair * free[1:])[:, None] * np.diff(world[:, f], axis=0)
            free[1:] *= ~pair
        if np.any(remaining < 1.0):
            reach = ik.soft_reach(world[:, hip], world[:, knee], world[:, ankle])
            planted = None if ankle not in column else _targets(
                wq[:, ankle], foot_contacts[:, column[ankle]], blend, True, share[:, column[ankle]])
            plans.append((hip, knee, ankle, desired, (1.0 - remaining).max(axis=1), reach, planted,
                          (moves, 1.0 - free)))
    return plans


def lock_feet(quats, translations, parents, foot_contacts, feet, up, fps: float, root_moves=True,
              turn=True, strength=1.0, carry_limit=None):
    """New local ``quats (L, B, 4)``, ``translations (L, B, 3)``, feet planted ``strength`` of
    the way where ``foot_contacts (L, F)`` (joints ``feet``) are, fading over :data:`BLEND_S`;
    ``strength``: one share for all, or ``(L, F)`` each contact interval's (read at its start).

    If ``root_moves`` the roots carry the locked joints' ground motion (at most ``carry_limit``
    file units a frame) and come down where a leg is short; if ``turn`` the legs turn by IK.
    """
    q = np.array(quats, dtype=np.float64, copy=True)
    tr = np.array(translations, dtype=np.float64, copy=True)
    world, wq = forward_kinematics(parents, q, tr)
    axis = "XYZ".index(str(up).upper())
    up_vec = np.eye(3)[axis]
    blend = int(round(BLEND_S * fps))
    share = np.broadcast_to(np.asarray(strength, dtype=np.float64), np.shape(foot_contacts))
    plans = _plans(world, wq, parents, foot_contacts, feet, blend, share, axis)
    if not plans:
        return q, tr
    drop = np.zeros(len(q))
    roots = [j for j, p in enumerate(parents) if p < 0]
    if root_moves:
        count = np.sum([plan[7][1] for plan in plans], axis=0)  # legs locked in a pair of frames
        step = -np.sum([plan[7][0] for plan in plans], axis=0) / np.maximum(count, 1.0)[:, None]
        step -= (step @ up_vec)[:, None] * up_vec
        if carry_limit is not None:  # the hips step at most so far (or as far as they did)
            pelvis = world[:, parents[plans[0][0]]]
            b = np.diff(pelvis, axis=0, prepend=pelvis[:1])
            bb, bc, cc = np.sum(b * b, axis=-1), np.sum(b * step, axis=-1), np.sum(step * step, axis=-1)
            most = np.maximum(max(carry_limit, float(np.sqrt(bb.max()))) ** 2, bb)
            fit = (np.sqrt(np.maximum(bc * bc - cc * (bb - most), 0.0)) - bc) / np.maximum(cc, 1e-300)
            step *= np.clip(fit, 0.0, 1.0)[:, None]
        tr[:, roots] += np.cumsum(step, axis=0)[:, None]
        if not turn:
            return q, tr
        world, wq = forward_kinematics(parents, q, tr)  # the targets where the carried feet are
        plans = _plans(world, wq, parents, foot_contacts, feet, blend, share, axis)
        for hip, _knee, _ankle, desired, _w, reach, _planted, _m in plans:
            drop = np.maximum(drop, ik.hip_drop(world[:, hip], desired, reach, up_vec))
        if np.any(drop > 0):
            # a running maximum over the blend, then a Gaussian inside it: smooth, never less
            half = max(blend, 1)
            held_drop = np.lib.stride_tricks.sliding_window_view(
                np.pad(drop, half, mode="edge"), 2 * half + 1).max(axis=1)
            drop = np.maximum(smooth_positions(held_drop[:, None], 2 * half)[:, 0], drop)
            tr[:, roots] -= drop[:, None, None] * up_vec
            world = world - drop[:, None, None] * up_vec
    for hip, knee, ankle, desired, weight, _reach, planted, _moves in (plans if turn else []):
        frames = np.flatnonzero((weight > 0) | (drop > 0))
        normal = ik.bend_normals(world[:, hip], world[:, knee], world[:, ankle], quat_to_matrix(wq[:, hip]))[frames]
        thigh, shin, _ = ik.two_bone_ik(world[frames, hip], world[frames, knee], world[frames, ankle],
                                        desired[frames], normal)
        hip_w = quat_multiply(matrix_to_quat(thigh), wq[frames, hip])
        knee_w = quat_multiply(matrix_to_quat(shin), wq[frames, knee])
        ankle_w = wq[frames, ankle]
        if planted is not None:  # the foot's world rotation planted with the ankle
            w_r, goal = planted[0][frames], planted[1][frames]
            goal = goal * np.where(np.sum(goal * ankle_w, axis=-1) < 0, -1.0, 1.0)[:, None]
            ankle_w = (1.0 - w_r)[:, None] * ankle_w + w_r[:, None] * goal
            ankle_w /= np.linalg.norm(ankle_w, axis=-1, keepdims=True)
        q[frames, hip] = hip_w if parents[hip] < 0 else quat_multiply(quat_conjugate(wq[frames, parents[hip]]), hip_w)
        q[frames, knee] = quat_multiply(quat_conjugate(hip_w), knee_w)
        q[frames, ankle] = quat_multiply(quat_conjugate(knee_w), ankle_w)
    return make_continuous(q, axis=0), tr


def limit_knees(quats, translations, parents, leg_list, limit: float, distance=None) -> np.ndarray:
    """``quats (L, B, 4)`` with no knee angle step over ``limit`` (radians), only the knees
    turned (in their bending plane): each knee's angles clipped to the limit frame by frame
    forwards, backwards, or the mean of the two, whichever ``distance`` (as in
    :func:`feet_of_run`) finds closest to the takes (the mean without it)."""
    q = np.array(quats, dtype=np.float64, copy=True)
    world, wq = forward_kinematics(parents, q, translations)
    angles = knee_angles(world, leg_list)
    ahead, back = angles.copy(), angles.copy()
    for t in range(1, len(q)):
        ahead[t] = np.clip(ahead[t], ahead[t - 1] - limit, ahead[t - 1] + limit)
        back[-1 - t] = np.clip(back[-1 - t], back[-t] - limit, back[-t] + limit)
    turns = np.stack([0.5 * (ahead + back), ahead, back]) - angles  # a mean of limited steps is limited
    for n, (hip, knee, ankle, _members) in enumerate(leg_list):
        frames = np.flatnonzero(np.abs(turns[:, :, n]).max(axis=0) > 1e-12)
        if frames.size == 0:
            continue
        side = ik.bend_normals(world[:, hip], world[:, knee], world[:, ankle], quat_to_matrix(wq[:, hip]))[frames]
        u, v = world[frames, hip] - world[frames, knee], world[frames, ankle] - world[frames, knee]
        # the shin turned about u x v opens the knee; a straight knee bends to its side
        flip = np.sum(side * np.cross(u, v), axis=-1) < -1e-3 * np.linalg.norm(u, axis=-1) * np.linalg.norm(v, axis=-1)
        axis = np.broadcast_to(side * np.where(flip, -1.0, 1.0)[:, None], (3,) + side.shape)
        spin = axis_angle_to_quat(np.concatenate([turns[:, frames, n, None], axis], axis=-1))  # (3, F, 4)
        options = np.repeat(q[None, :, knee], 3, axis=0)
        options[:, frames] = quat_multiply(quat_conjugate(wq[frames, hip]), quat_multiply(spin, wq[frames, knee]))
        q[:, knee] = options[0] if distance is None else min(options, key=lambda o: distance(o[:, None], [knee]).sum())
    return make_continuous(q, axis=0)


def _shares(locked_with, average, distance, locked, slide, rounds: int = 8) -> np.ndarray:
    """``(L, F)`` how far each contact interval of ``locked (L, F)`` is locked, keeping the
    distance within :data:`DISTANCE_BUDGET` of ``average``'s: all fully if they fit; else each
    interval's share in proportion to the slide it removes (``slide (L, F)``, per frame) over
    the distance it adds alone, at the largest scale that fits (bisected ``rounds`` times).

    The distance grows about as the square of the shares, so these shares remove the most
    slide for the budget; the few intervals that slide most for their cost are locked fully."""
    ones = locked.astype(np.float64)
    full = locked_with(ones)
    bones = np.flatnonzero(np.any(np.abs(full[0] - average) > 1e-12, axis=(0, 2)))
    if bones.size == 0 or distance is None:
        return ones
    base = distance(average, np.arange(average.shape[1]))  # (K, B)
    here, limit = base[:, bones].sum(), DISTANCE_BUDGET * base.sum()

    def growth(share):
        return distance((full if share is ones else locked_with(share))[0][:, bones], bones).sum() - here

    if growth(ones) <= limit:
        return ones
    units = [(c, s, e) for c in range(locked.shape[1]) for s, e in runs(locked[:, c])]

    def at(scale):  # every interval's share at this scale
        share = np.zeros_like(ones)
        for (c, s, e), r in ratio.items():
            share[s:e + 1, c] = min(1.0, scale * r)
        return share

    ratio = {}
    for c, s, e in units:
        alone = np.zeros_like(ones)
        alone[s:e + 1, c] = 1.0
        ratio[(c, s, e)] = float(slide[s:e + 1, c].sum()) / max(growth(alone), 1e-300)
    useful = [r for r in ratio.values() if r > 0]
    if not useful:
        return np.zeros_like(ones)
    lo, hi = 0.0, 1.0 / max(useful)  # hi: the best interval locked fully
    while hi * min(useful) < 1.0 and growth(at(hi)) <= limit:
        lo, hi = hi, 2.0 * hi
    for _ in range(rounds):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if growth(at(mid)) <= limit else (lo, mid)
    return at(lo)


def _local(offsets, n_t, positions=None, joints=()):
    out = np.repeat(np.asarray(offsets, dtype=np.float64)[None], n_t, axis=0)
    if positions is not None:
        out[:, list(joints)] = positions
    return out


def feet_of_run(takes, positions, joints, average, average_positions, alignment, *, parents,
                offsets, names, take_names, fps, up="auto", given=None, lock=False, distance=None):
    """``average (L, B, 4)``, ``average_positions (L, P, 3)`` or None (locked if ``lock``) and
    the feet's ``metrics.json`` entry (None without feet).

    ``takes`` K ``(T_k, B, 4)``, ``positions`` K ``(T_k, P, 3)`` or None of joints ``(P,)``;
    ``distance`` optional ``(average (L, b, 4), bones (b,)) -> (K, b)``.
    """
    feet = foot_joints(names, given)
    if not feet:
        return average, average_positions, None
    fps = float(fps or 100.0)
    worlds = [forward_kinematics(parents, q, _local(offsets, len(q), None if positions is None else positions[k], joints))[0]
              for k, q in enumerate(takes)]
    up = up_axis(np.asarray(offsets), worlds[0][: max(1, int(round(0.1 * fps)))], parents=parents,
                 names=names, up=up)
    hips = hips_joint(names, parents, feet)
    grounds = [Ground(w, feet, hips, up) for w in worlds]
    take_contacts = [contacts(w, g, fps) for w, g in zip(worlds, grounds)]
    n_l = average.shape[0]
    local = _local(offsets, n_l, average_positions, joints)
    before = forward_kinematics(parents, average, local)[0]
    # the average's own contacts and those carried along the paths where its foot is low and slow
    carried = average_contacts(take_contacts, alignment, feet, [len(q) for q in takes], n_l, fps)
    avg_contacts = contacts(before, Ground(before, feet, hips, up), fps, carried)
    locked, strength = np.zeros_like(avg_contacts), 0.0
    if lock:
        locked, limit = avg_contacts, None
        root_moves = all(r in joints for r, p in enumerate(parents) if p < 0)
        if root_moves:  # the hips carry the locked feet first: no rotation changes
            limit = JITTER * SKATE_M_S / fps / Ground(before, feet, hips, up).scale
            average, local = lock_feet(average, local, parents, locked, feet, up, fps, turn=False,
                                       carry_limit=limit)
        leg_list = legs(parents, feet)
        # no knee angle step larger than the largest of any take
        knee_limit = max(np.abs(np.diff(knee_angles(w, leg_list), axis=0)).max(initial=0.0) for w in worlds)

        def locked_with(share):
            q_a, local_a = lock_feet(average, local, parents, locked, feet, up, fps, root_moves, strength=share,
                                     carry_limit=limit)
            return limit_knees(q_a, local_a, parents, leg_list, knee_limit, distance), local_a

        placed = forward_kinematics(parents, average, local)[0]  # each foot's slide per frame
        ground = Ground(placed, feet, hips, up).horizontal(placed)
        slide = np.linalg.norm(np.diff(ground, axis=0, prepend=ground[:1]), axis=-1)
        share = _shares(locked_with, average, distance, locked, slide)
        strength = float(share[locked].mean()) if locked.any() else 0.0
        average, local = locked_with(share)
        if average_positions is not None:
            average_positions = local[:, list(joints)]
    world = forward_kinematics(parents, average, local)[0]
    measured = [skating(w, g, fps) for w, g in zip(worlds, grounds)]
    own = skating(world, Ground(world, feet, hips, up), fps)
    foot_names = [names[f] for f in feet]

    def named(c):
        return {foot_names[f]: intervals(c[:, f], fps) for f in range(len(feet))}

    info = {
        "joints": foot_names, "up": up, "legs_turned": round(float(strength), 6),
        "contacts": {"takes": {n: named(c) for n, c in zip(take_names, take_contacts)},
                     "average": named(avg_contacts), "locked": named(locked)},
        **{key: {"takes": {n: m[k] for n, m in zip(take_names, measured)}, "average": own[k]}
           for key, k in (("skating_ratio", "ratio"), ("slide_m_per_contact_frame", "slide"))},
    }
    return average, average_positions, info
