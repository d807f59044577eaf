"""Few keys within a stated error: per bone the frames to key and the Bezier handles.

All channels of a bone share keys: the ends, the fixed frames (the feet's contacts) and, greedily,
the farthest next key whose segment stays within the bounds (a constant channel gets one key).
Segments are cubic Beziers, handles a third of the way in time (``x(t)`` linear), values fitted
by least squares; the bounds (rotation angle, location distance) are checked on every frame with
Blender's float32 evaluation (:func:`evaluate`), a failing segment split at its worst frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .kinematics import rest_positions
from .rotations import axis_angle_to_quat, euler_to_quat, normalize

_SMALL = -1.0e-10  # Blender's SMALL: the tolerance of a root of t in [0, 1]
_START_SPAN = 32  # candidate next keys examined at once (doubled while the farthest fits)
_PULL = 1e-3  # how strongly a segment's handles are held towards the data's slopes


@dataclass
class BoneKeys:
    """One bone's keys: frame ``index (n,)``, ``values``, handle values ``left``, ``right`` (n, C)."""

    index: np.ndarray
    values: np.ndarray
    left: np.ndarray
    right: np.ndarray
    constant: np.ndarray  # (C,) bool: channels with one value on every frame


def rotation_quats(values, mode) -> np.ndarray:
    """Unit quaternions ``(..., 4)`` of channel values in Blender rotation ``mode``
    (``"QUATERNION"``, ``"AXIS_ANGLE"`` (angle, x, y, z) or an Euler order)."""
    values = np.asarray(values, dtype=np.float64)
    if mode == "QUATERNION":
        return normalize(values)
    if mode == "AXIS_ANGLE":
        return axis_angle_to_quat(values)
    return euler_to_quat(values, mode)


def angle_deg(a, b) -> np.ndarray:
    """Degrees between unit quaternions ``a``, ``b`` ``(..., 4)`` (either sign), accurate when small."""
    s = np.where(np.sum(a * b, axis=-1, keepdims=True) < 0, -1.0, 1.0)
    d = np.linalg.norm(a - s * b, axis=-1)
    p = np.linalg.norm(a + s * b, axis=-1)
    return np.degrees(2.0 * np.arctan2(d, p))


def _errors(fitted, rot, mode, loc):
    """``(deg (..., ), dist (..., ))`` of fitted channels ``(..., C)`` against the original
    rotations ``rot`` (quaternions ``(..., 4)``) and locations ``loc`` (``(..., 3)`` or None)."""
    r = 3 if mode not in ("QUATERNION", "AXIS_ANGLE") else 4
    deg = angle_deg(rotation_quats(fitted[..., :r], mode), rot)
    dist = np.linalg.norm(fitted[..., r:] - loc, axis=-1) if loc is not None else 0.0
    return deg, dist


def _segment(y0, y1, w1, w2, t, inner, inside):
    """``(p1, p2, fitted)``: least-squares handle values ``(..., C)`` of Bezier segments with
    ends ``y0, y1 (..., C)`` through ``inner (..., K, C)`` at ``t (..., K)`` where ``inside``,
    pulled lightly towards ``w1, w2``; ``fitted`` the curve at ``t``."""
    s = 1.0 - t
    b0, b1, b2, b3 = s ** 3, 3 * s * s * t, 3 * s * t * t, t ** 3
    b1m, b2m = b1 * inside, b2 * inside
    r = (inner - b0[..., None] * y0[..., None, :] - b3[..., None] * y1[..., None, :]) * inside[..., None]
    lam = _PULL
    a11, a12, a22 = (b1m * b1m).sum(-1) + lam, (b1m * b2m).sum(-1), (b2m * b2m).sum(-1) + lam
    r1 = (b1m[..., None] * r).sum(-2) + lam * w1
    r2 = (b2m[..., None] * r).sum(-2) + lam * w2
    det = (a11 * a22 - a12 * a12)[..., None]
    p1 = (a22[..., None] * r1 - a12[..., None] * r2) / det
    p2 = (a11[..., None] * r2 - a12[..., None] * r1) / det
    fitted = (b0[..., None] * y0[..., None, :] + b1[..., None] * p1[..., None, :]
              + b2[..., None] * p2[..., None, :] + b3[..., None] * y1[..., None, :])
    return p1, p2, fitted


def _farthest(x, y, m, quats, mode, loc, i, limit, error_deg, error_len):
    """The farthest ``j`` in ``(i, limit]`` whose segment ``i..j`` stays within the bounds."""
    span = _START_SPAN
    while True:
        j = np.arange(i + 1, min(i + span, limit) + 1)  # candidate ends (S,)
        off = np.arange(1, span)  # interior offsets (S-1,)
        f = np.minimum(i + off, limit)  # interior frames, clipped
        inside = (i + off)[None, :] < j[:, None]  # (S, S-1)
        h = (x[j] - x[i])[:, None]
        t = np.where(inside, (x[f][None, :] - x[i]) / h, 0.0)
        y0 = np.broadcast_to(y[i], y[j].shape)
        _p1, _p2, val = _segment(y0, y[j], y0 + m[i] * h / 3, y[j] - m[j] * h / 3, t,
                                 np.broadcast_to(y[f][None], inside.shape + y.shape[1:]), inside)
        deg, dist = _errors(val, quats[f][None], mode, None if loc is None else loc[f][None])
        bad = ((deg > error_deg) | (dist > error_len)) & inside
        ok = ~bad.any(axis=1)
        best = int(j[np.flatnonzero(ok)[-1]])
        if best < i + span or i + span >= limit:
            return best
        span *= 2


def _solve_x(q0, q1, q2, q3, x):
    """Blender's ``findzero``: the parameter ``t`` (float32) of the root of ``x(t) = x`` of the
    cubic with control x-values ``q0..q3`` (float32 arrays), the first in ``[SMALL, 1.000001]``;
    NaN when there is none (Blender then gives 0)."""
    f32 = np.float32
    c0 = (q0 - x).astype(np.float64)
    c1 = (f32(3) * (q1 - q0)).astype(np.float64)
    c2 = (f32(3) * (q0 - f32(2) * q1 + q2)).astype(np.float64)
    c3 = (q3 - q0 + f32(3) * (q1 - q2)).astype(np.float64)
    with np.errstate(all="ignore"):
        cub = c3 != 0.0
        a = np.where(cub, c2 / np.where(cub, c3, 1.0), 0.0) / 3.0
        b = np.where(cub, c1 / np.where(cub, c3, 1.0), 0.0)
        c = np.where(cub, c0 / np.where(cub, c3, 1.0), 0.0)
        p = b / 3.0 - a * a
        q = (2.0 * a * a * a - a * b + c) / 2.0
        d = q * q + p * p * p
        sq = np.sqrt(np.maximum(d, 0.0))
        one = np.cbrt(-q + sq) + np.cbrt(-q - sq) - a
        t0 = np.cbrt(-q)
        phi = np.arccos(-q / np.sqrt(-(p * p * p)))
        tt = np.sqrt(-p)
        pc = np.cos(phi / 3.0)
        qc = np.sqrt(3.0 - 3.0 * pc * pc)
        three = np.stack([2 * tt * pc - a, -tt * (pc + qc) - a, -tt * (pc - qc) - a], axis=-1)
        two = np.stack([2 * t0 - a, -t0 - a, np.full_like(a, np.nan)], axis=-1)
        cubic = np.where((d > 0)[..., None], np.stack([one, one * np.nan, one * np.nan], -1),
                         np.where((d == 0)[..., None], two, three))
        # quadratic and linear (c3 == 0)
        disc = c1 * c1 - 4.0 * c2 * c0
        sd = np.sqrt(np.maximum(disc, 0.0))
        quad = np.where((disc > 0)[..., None],
                        np.stack([(-c1 - sd) / (2 * c2), (-c1 + sd) / (2 * c2), c0 * np.nan], -1),
                        np.where((disc == 0)[..., None],
                                 np.stack([-c1 / (2 * c2), c0 * np.nan, c0 * np.nan], -1), np.nan))
        lin = np.stack([-c0 / c1, c0 * np.nan, c0 * np.nan], -1)
        const = np.where((c0 == 0.0)[..., None], np.stack([0 * c0, c0 * np.nan, c0 * np.nan], -1),
                         np.nan)
        lower = np.where((c2 != 0)[..., None], quad, np.where((c1 != 0)[..., None], lin, const))
        roots = np.where(cub[..., None], cubic, lower).astype(np.float32)
        good = (roots >= np.float32(_SMALL)) & (roots <= np.float32(1.000001))
    first = np.argmax(good, axis=-1)
    t = np.take_along_axis(roots, first[..., None], axis=-1)[..., 0]
    return np.where(good.any(axis=-1), t, np.float32(np.nan))


def evaluate(co, left, right, x) -> np.ndarray:
    """``(N, C)`` Blender's float32 evaluation at frames ``x (N,)`` of C Bezier F-curves keyed on
    the same sorted frames: keys ``co``, handles ``left``, ``right`` ``(n, C, 2)`` (frame, value)."""
    f32 = np.float32
    co, left, right = (np.asarray(a, dtype=f32) for a in (co, left, right))
    x = np.asarray(x, dtype=f32)
    kx = co[:, 0, 0]
    n = len(kx)
    seg = np.clip(np.searchsorted(kx, x, side="right") - 1, 0, max(n - 2, 0))
    if n == 1:
        return np.repeat(co[:1, :, 1].astype(np.float64), len(x), axis=0)
    a, b = seg, seg + 1
    v1, v2, v3, v4 = co[a], right[a], left[b], co[b]  # (N, C, 2)
    xx = np.broadcast_to(x[:, None], v1.shape[:2])
    t = _solve_x(v1[..., 0], v2[..., 0], v3[..., 0], v4[..., 0], xx)
    c0 = v1[..., 1]
    c1 = f32(3) * (v2[..., 1] - v1[..., 1])
    c2 = f32(3) * (v1[..., 1] - f32(2) * v2[..., 1] + v3[..., 1])
    c3 = v4[..., 1] - v1[..., 1] + f32(3) * (v2[..., 1] - v3[..., 1])
    y = np.where(np.isnan(t), f32(0), c0 + t * c1 + t * t * c2 + t * t * t * c3)
    flat = np.all(np.abs(np.stack([v1 - v4, v2 - v3, v3 - v4])[..., 1]) < np.finfo(f32).eps, axis=0)
    y = np.where(flat, v1[..., 1], y)
    y = np.where((x <= kx[0])[:, None], co[0, :, 1], y)
    y = np.where((x >= kx[-1])[:, None], co[-1, :, 1], y)
    at = np.clip(np.searchsorted(kx, x), 0, n - 1)
    exact = np.abs(kx[at] - x) < f32(1e-8)
    y = np.where(exact[:, None], co[at, :, 1], y)
    return y.astype(np.float64)


def curves(keys: BoneKeys, x):
    """``(co, left, right)``: ``(n, C, 2)`` (frame, value) keys and handles of ``keys`` on frames ``x (L,)``."""
    kx = np.asarray(x, dtype=np.float64)[keys.index]
    gap = np.diff(kx) / 3.0
    before = np.r_[gap[:1], gap] if len(gap) else np.ones(1)
    after = np.r_[gap, gap[-1:]] if len(gap) else np.ones(1)
    shape = keys.values.shape
    return (np.stack([np.broadcast_to(kx[:, None], shape), keys.values], axis=-1),
            np.stack([np.broadcast_to((kx - before)[:, None], shape), keys.left], axis=-1),
            np.stack([np.broadcast_to((kx + after)[:, None], shape), keys.right], axis=-1))


def channel_curves(keys: BoneKeys, x) -> list:
    """Per channel ``(co, left, right)``, ``(n_c, 2)`` each: the keys of :func:`curves`, or one
    key for a constant channel (Blender holds it on every frame)."""
    co, left, right = curves(keys, x)
    return [(co[:1, c], left[:1, c], right[:1, c]) if keys.constant[c] else (co[:, c], left[:, c], right[:, c])
            for c in range(co.shape[1])]


def fit_bone(x, rotation, mode="QUATERNION", location=None, fixed=(), error_deg=0.5,
             error_len=0.005) -> BoneKeys:
    """The keys of one bone.

    Parameters
    ----------
    x : ``(L,)`` increasing frames the channels are sampled on (the scene frames of the keys).
    rotation : ``(L, R)`` rotation channel values in ``mode`` (R = 4 for ``"QUATERNION"`` and
        ``"AXIS_ANGLE"``, 3 for an Euler order), or None for a bone without rotation keys.
    location : ``(L, 3)`` location channel values, optional.
    fixed : frame indices that keep their keys (the starts and ends of the feet's contacts).
    error_deg : the largest rotation error in degrees; error_len : the largest location error.

    Returns
    -------
    BoneKeys, channels in the order rotation then location; on every frame of ``x``,
    :func:`evaluate` of :func:`curves` stays within both bounds.
    """
    x = np.asarray(x, dtype=np.float64)
    parts = [np.asarray(p, dtype=np.float64) for p in (rotation, location) if p is not None]
    y = np.concatenate(parts, axis=1)
    n_l = len(x)
    loc = None if location is None else np.asarray(location, dtype=np.float64)
    if rotation is None:  # locations only: no rotation error to measure
        mode, quats = "QUATERNION", np.ones((n_l, 4)) * 0.5
        y = np.concatenate([np.full((n_l, 4), 0.5), y], axis=1)
    else:
        quats = rotation_quats(rotation, mode)
    m = np.gradient(y, x, axis=0) if n_l > 1 else np.zeros_like(y)
    stops = np.unique(np.r_[0, n_l - 1, np.asarray(list(fixed), dtype=np.int64)])
    stops = stops[(stops >= 0) & (stops < n_l)]
    index = [0]
    for i0, limit in zip(stops[:-1], stops[1:]):
        i = int(i0)
        while i < limit:
            i = _farthest(x, y, m, quats, mode, loc, i, int(limit), error_deg, error_len)
            index.append(i)
    index = np.asarray(index, dtype=np.int64)
    constant = np.all(y == y[:1], axis=0)
    while True:  # check on Blender's evaluation, split failing segments at their worst frame
        left, right = y[index] - 0.0, y[index] + 0.0
        for s in range(len(index) - 1):
            i, j = int(index[s]), int(index[s + 1])
            h = x[j] - x[i]
            right[s], left[s + 1], _ = _segment(y[i], y[j], y[i] + m[i] * h / 3, y[j] - m[j] * h / 3,
                                                (x[i + 1:j] - x[i]) / h, y[i + 1:j], np.ones(j - i - 1, dtype=bool))
        if len(index) > 1:  # the outer handles mirror the inner ones
            left[0], right[-1] = 2 * y[index[0]] - right[0], 2 * y[index[-1]] - left[-1]
        keys = BoneKeys(index, y[index], left, right, constant)
        deg, dist = _errors(evaluate(*curves(keys, x), x), quats, mode, loc)
        over = np.maximum(deg / error_deg, dist / error_len)
        worst = np.flatnonzero(over > 1.0)
        if not len(worst):
            break
        seg = np.searchsorted(index, worst, side="right") - 1
        split = [int(worst[seg == s][np.argmax(over[worst[seg == s]])]) for s in np.unique(seg)]
        index = np.union1d(index, split)
    if rotation is None:
        keys = BoneKeys(index, keys.values[:, 4:], keys.left[:, 4:], keys.right[:, 4:],
                        keys.constant[4:])
    return keys


def centimetres(take) -> bool:
    """Whether ``take`` is a centimetre skeleton: in the rest pose its feet (else its farthest
    joint) are more than 10 units from its hips (along no axis: rest poses need not stand up)."""
    from .feet import foot_joints

    rest = rest_positions(take.parents, take.offsets)
    hips = next((j for j, n in enumerate(take.bones) if n.lower() in ("hips", "pelvis")), 0)
    feet = foot_joints(take.bones) or list(range(len(take.bones)))
    return bool(np.linalg.norm(rest[feet] - rest[hips], axis=-1).max() > 10.0)


def units_per_cm(take) -> float:
    """Length units of ``take``'s bones in one centimetre: 1 (centimetres) or 0.01 (metres)."""
    return 1.0 if centimetres(take) else 0.01


def contact_frames(result) -> dict:
    """``{bone name: frame indices}`` where each foot's contacts start and end, for the foot and
    its parents below :func:`feet.hips_joint`; empty when retimed (Tempo) or without a skeleton."""
    from .feet import hips_joint

    spans = ((result.feet or {}).get("contacts") or {}).get("average") or {}
    parents = result.parents
    if result.played is not None or not result.fps or parents is None:
        return {}
    names = list(result.bone_names)
    feet = [names.index(n) for n in spans if n in names]
    hips = hips_joint(names, parents, feet)
    out = {}
    for f in feet:
        frames = {int(round(t * float(result.fps))) for run in spans[names[f]] for t in run}
        j = f
        while j >= 0 and j != hips:
            out.setdefault(names[j], set()).update(frames)
            j = int(parents[j])
    return {name: sorted(v) for name, v in out.items() if v}
