"""Few keys within a stated error: per bone the frames to key and the Bezier handles.

The average is keyed per bone on a subset of its frames: every channel of one bone (rotation
and location) on the same frames, first and last frame and the given fixed frames (the starts
and ends of the feet's contacts) always among them. Every key gets one slope per channel (the
data's own derivative there, :func:`numpy.gradient`), and Bezier handles a third of the way to
the neighbouring keys along that slope: each segment is then the cubic Hermite curve of its
two ends, the handles of a key are collinear (Blender's ``ALIGNED`` keeps them) and the curve is
smooth through the key, so an animator can move a key and its tangent.

Frames are chosen greedily (from a key, the farthest next key whose segment stays within the
bounds). The bounds are checked on every original frame with Blender's own evaluation of a
Bezier F-curve (:func:`evaluate`: the values rounded to float32 as Blender stores them, ``x(t) =
frame`` solved on the cubic as Blender's ``findzero`` does, then ``y(t)``); a segment that fails
is split at its worst frame until none fails.

Errors: rotation, the angle between the evaluated (then normalized) rotation and the original;
location, the distance between the evaluated and the original location, in the channel's units.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .rotations import axis_angle_to_quat, euler_to_quat, normalize

_SMALL = -1.0e-10  # Blender's SMALL: the tolerance of a root of t in [0, 1]
_START_SPAN = 32  # candidate next keys examined at once (doubled while the farthest fits)


@dataclass
class BoneKeys:
    """The keys of one bone: ``index (n,)`` frame indices into the original frames, ``values
    (n, C)`` and ``slopes (n, C)`` (value per frame unit of ``x``) of its C channels."""

    index: np.ndarray
    values: np.ndarray
    slopes: np.ndarray

    def handles(self, x):
        """``(left, right)``: the ``(n, C, 2)`` (frame, value) handle positions of the keys at
        original frames ``x (L,)``: a third of the way to the neighbouring key along the slope
        (the first key's left and last key's right handles mirror their other one)."""
        kx = np.asarray(x, dtype=np.float64)[self.index]
        gap = np.diff(kx) / 3.0
        before = np.r_[gap[:1], gap] if len(gap) else np.ones(1)
        after = np.r_[gap, gap[-1:]] if len(gap) else np.ones(1)
        left = np.stack([np.broadcast_to((kx - before)[:, None], self.values.shape),
                         self.values - self.slopes * before[:, None]], axis=-1)
        right = np.stack([np.broadcast_to((kx + after)[:, None], self.values.shape),
                          self.values + self.slopes * after[:, None]], axis=-1)
        return left, right


def rotation_quats(values, mode) -> np.ndarray:
    """Unit quaternions ``(..., 4)`` of channel values in Blender rotation ``mode``
    (``"QUATERNION"`` (w, x, y, z), ``"AXIS_ANGLE"`` (angle, x, y, z) or an Euler order),
    normalized as Blender does before using them."""
    values = np.asarray(values, dtype=np.float64)
    if mode == "QUATERNION":
        return normalize(values)
    if mode == "AXIS_ANGLE":
        return axis_angle_to_quat(values)
    return euler_to_quat(values, mode)


def angle_deg(a, b) -> np.ndarray:
    """Degrees between unit quaternions ``a`` and ``b`` ``(..., 4)`` (either sign), accurate for
    small angles (``2 atan2(|a - b|, |a + b|)`` with b's sign matched to a)."""
    s = np.where(np.sum(a * b, axis=-1, keepdims=True) < 0, -1.0, 1.0)
    d = np.linalg.norm(a - s * b, axis=-1)
    p = np.linalg.norm(a + s * b, axis=-1)
    return np.degrees(2.0 * np.arctan2(d, p))


def _errors(fitted, rot, mode, loc):
    """``(deg (..., ), dist (..., ))`` of fitted channels ``(..., C)`` against the original
    rotations ``rot`` (quaternions ``(..., 4)``) and locations ``loc`` (``(..., 3)`` or None)."""
    r = 3 if mode not in ("QUATERNION", "AXIS_ANGLE") else 4
    deg = angle_deg(rotation_quats(fitted[..., :r], mode), rot) if rot is not None else 0.0
    dist = np.linalg.norm(fitted[..., r:] - loc, axis=-1) if loc is not None else 0.0
    return deg, dist


def _hermite(y0, m0, y1, m1, h, t):
    """Cubic Hermite values at ``t``: ends ``y0, y1``, slopes ``m0, m1`` over a span ``h``."""
    t2, t3 = t * t, t * t * t
    return ((2 * t3 - 3 * t2 + 1) * y0 + (t3 - 2 * t2 + t) * h * m0
            + (-2 * t3 + 3 * t2) * y1 + (t3 - t2) * h * m1)


def _farthest(x, y, m, quats, mode, loc, i, limit, error_deg, error_len):
    """The farthest ``j`` in ``(i, limit]`` whose segment ``i..j`` keeps every frame between
    within the bounds (``i + 1`` always does: it has no frame between)."""
    span = _START_SPAN
    while True:
        j = np.arange(i + 1, min(i + span, limit) + 1)  # candidate ends (S,)
        off = np.arange(1, span)  # interior offsets (S-1,)
        f = np.minimum(i + off, limit)  # interior frames, clipped
        inside = (i + off)[None, :] < j[:, None]  # (S, S-1)
        h = (x[j] - x[i])[:, None]
        t = np.where(inside, (x[f][None, :] - x[i]) / h, 0.0)[..., None]
        val = _hermite(y[i], m[i], y[j][:, None], m[j][:, None], h[..., None], t)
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
    roots = np.full(c0.shape + (3,), np.nan)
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
    """Blender's evaluation of Bezier F-curves at frames ``x (N,)``.

    Parameters
    ----------
    co : ``(n, C, 2)`` keys (frame, value) of C curves with keys on the same frames (sorted).
    left, right : ``(n, C, 2)`` their handles. Stored and computed in float32 as Blender does.

    Returns
    -------
    ``(N, C)`` float64 values: a key's own value at its frame, the end keys' values beyond
    them (constant extrapolation), else ``y(t)`` of the segment where ``x(t) = frame``.
    """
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
    flat = ((np.abs(v1[..., 1] - v4[..., 1]) < np.finfo(f32).eps)
            & (np.abs(v2[..., 1] - v3[..., 1]) < np.finfo(f32).eps)
            & (np.abs(v3[..., 1] - v4[..., 1]) < np.finfo(f32).eps))
    y = np.where(flat, v1[..., 1], y)
    y = np.where((x <= kx[0])[:, None], co[0, :, 1], y)
    y = np.where((x >= kx[-1])[:, None], co[-1, :, 1], y)
    at = np.clip(np.searchsorted(kx, x), 0, n - 1)
    exact = np.abs(kx[at] - x) < f32(1e-8)
    y = np.where(exact[:, None], co[at, :, 1], y)
    return y.astype(np.float64)


def curves(keys: BoneKeys, x):
    """``(co, left, right)``: ``(n, C, 2)`` keys and handles of ``keys`` at frames ``x (L,)``."""
    kx = np.asarray(x, dtype=np.float64)[keys.index]
    co = np.stack([np.broadcast_to(kx[:, None], keys.values.shape), keys.values], axis=-1)
    left, right = keys.handles(x)
    return co, left, right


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
    rot = None if rotation is None else np.asarray(rotation, dtype=np.float64)
    quats = rotation_quats(rot, mode) if rot is not None else None
    loc = None if location is None else np.asarray(location, dtype=np.float64)
    if rot is None:  # locations only: no rotation error to measure
        mode, quats = "QUATERNION", np.ones((n_l, 4)) * 0.5
        y = np.concatenate([np.full((n_l, 4), 0.5), y], axis=1)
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
    while True:  # check on Blender's evaluation, split failing segments at their worst frame
        keys = BoneKeys(index, y[index], m[index])
        deg, dist = _errors(evaluate(*curves(keys, x), x), quats, mode, loc)
        over = np.maximum(deg / error_deg, dist / error_len)
        worst = np.flatnonzero(over > 1.0)
        if not len(worst):
            break
        seg = np.searchsorted(index, worst, side="right") - 1
        split = [int(worst[seg == s][np.argmax(over[worst[seg == s]])]) for s in np.unique(seg)]
        index = np.union1d(index, split)
    if rotation is None:
        keys = BoneKeys(index, y[index, 4:], m[index, 4:])
    return keys


def count_keys(bone_keys) -> int:
    """Keyframe points summed over the F-curves (as Blender counts them): keys x channels."""
    return int(sum(k.values.shape[0] * k.values.shape[1] for k in bone_keys))


def centimetres(take) -> bool:
    """Whether ``take`` (a :class:`takes.Take`) is a centimetre skeleton: its hips stand more
    than 10 units above its lowest joint in the rest pose (Import Takes' rule)."""
    from . import heading

    try:
        up = heading.up_vector(heading.up_axis(take))
    except ValueError:  # no hips or legs to tell the up axis from
        up = heading.up_vector("Y")
    height = heading.rest_positions(take.parents, take.offsets) @ up
    hips = next((j for j, n in enumerate(take.bones) if n.lower() in ("hips", "pelvis")), 0)
    return bool(height[hips] - height.min() > 10.0)


def units_per_cm(take) -> float:
    """Length units of ``take``'s bones in one centimetre: 1 for a centimetre skeleton, else
    0.01 (metres)."""
    return 1.0 if centimetres(take) else 0.01


def contact_frames(result) -> list:
    """Frame indices of the output where the average's feet's contacts start and end
    (``result.feet``, seconds at ``result.fps``); none when the output is retimed (Tempo)."""
    feet = getattr(result, "feet", None) or {}
    spans = (feet.get("contacts") or {}).get("average") or {}
    if getattr(result, "played", None) is not None or not result.fps:
        return []
    return sorted({int(round(s * float(result.fps))) for runs in spans.values() for run in runs for s in run})
