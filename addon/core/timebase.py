"""Frame rates: takes recorded at different rates brought to one (:func:`common_rate`,
:func:`resample_to_rate`). Quaternions ``(w, x, y, z)``, time on axis 0."""

from __future__ import annotations

import math

import numpy as np

from .rotations import make_continuous
from .timemap import sample_at

#: Two rates closer than this (relative) are the same rate (files round their frame time).
RATE_TOLERANCE = 1e-4
_NTSC = 1000.0 / 1001.0


def frame_rate(value, what: str = "fps") -> float:
    """``value`` as frames per second (a positive finite number), or ValueError naming ``what``."""
    try:
        rate = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a number of frames per second, got {value!r}") from None
    if not (math.isfinite(rate) and rate > 0.0):
        raise ValueError(f"{what} must be a positive finite number of frames per second, got {value!r}")
    return rate


def nominal_rate(fps, tolerance: float = RATE_TOLERANCE) -> float:
    """The rate a file means: the whole number or NTSC rate ``n * 1000 / 1001`` within
    ``tolerance`` (relative) of ``fps`` (``Frame Time: 0.033333``, 30.00003 fps, means 30.0),
    else ``fps`` unchanged."""
    rate = frame_rate(fps, "fps")
    whole = float(round(rate))
    if whole > 0 and abs(rate - whole) <= tolerance * rate:
        return whole
    ntsc = round(rate / _NTSC) * _NTSC
    return ntsc if ntsc > 0 and abs(rate - ntsc) <= tolerance * rate else rate


def same_rate(a, b, tolerance: float = RATE_TOLERANCE) -> bool:
    """Whether two rates (frames per second) are equal within ``tolerance`` (relative)."""
    return abs(float(a) - float(b)) <= tolerance * max(float(a), float(b))


def common_rate(rates, resample_fps=None) -> float:
    """The rate every take of ``rates`` (frames per second, at least one) is brought to before
    averaging: ``resample_fps`` (the setting) when given, else the highest rate as
    :func:`nominal_rate` (resampling up keeps every take's detail)."""
    values = [frame_rate(r, f"the frame rate of take {k}") for k, r in enumerate(list(rates))]
    if resample_fps is not None:
        return frame_rate(resample_fps, "resample fps")
    if not values:
        raise ValueError("no takes: cannot choose a common frame rate")
    return nominal_rate(max(values))


def resampled_length(n_frames: int, fps_in, fps_out) -> int:
    """The frames of the same duration at ``fps_out``: ``round((n_frames - 1) * fps_out / fps_in) + 1``,
    ``n_frames`` for equal rates (:func:`same_rate`)."""
    if same_rate(fps_in, fps_out):
        return int(n_frames)
    return int(math.floor((int(n_frames) - 1) * float(fps_out) / float(fps_in) + 0.5)) + 1


def slerp(q0, q1, u) -> np.ndarray:
    """Spherical linear interpolation ``(..., 4)`` of unit quaternions ``q0, q1 (..., 4)`` at
    ``u (...)`` in [0, 1], broadcast, on the shorter arc (sign-continuous with ``q0``)."""
    q0, q1 = np.asarray(q0, dtype=np.float64), np.asarray(q1, dtype=np.float64)
    u = np.asarray(u, dtype=np.float64)[..., None]
    d = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(d < 0, -q1, q1)
    theta = np.arccos(np.clip(np.abs(d), 0.0, 1.0))
    sin_t = np.sin(theta)
    small = sin_t < 1e-9
    safe = np.where(small, 1.0, sin_t)
    w0 = np.where(small, 1.0 - u, np.sin((1.0 - u) * theta) / safe)
    w1 = np.where(small, u, np.sin(u * theta) / safe)
    out = w0 * q0 + w1 * q1
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def resample_to_rate(quats, positions, fps_in, fps_out):
    """A take at ``fps_in`` brought to ``fps_out`` (:func:`resampled_length` frames): ``quats
    (T, B, 4)`` by SLERP, sign-continuous, and ``positions (T, ...)`` or None linearly; output
    frame ``i`` is source frame ``i * fps_in / fps_out``, clamped to the last."""
    q = np.asarray(quats, dtype=np.float64)
    p = None if positions is None else np.asarray(positions, dtype=np.float64)
    n = q.shape[0]
    fps_in, fps_out = float(fps_in), float(fps_out)
    n_out = resampled_length(n, fps_in, fps_out)
    if same_rate(fps_in, fps_out) or n == 1:
        return q.copy(), None if p is None else p.copy()
    t = np.minimum(np.arange(n_out) * (fps_in / fps_out), n - 1)
    out_q, out_p = at_times(make_continuous(q, axis=0), t, p)
    return make_continuous(out_q, axis=0), out_p


def at_times(quats, t, positions=None):
    """``(quats, positions)`` at fractional frames ``t (N,)`` in ``[0, T - 1]``: ``quats (T, B, 4)``
    by SLERP between the two nearest frames, ``positions (T, ...)`` (or None) linearly."""
    n = len(quats)
    i0 = np.minimum(np.floor(t).astype(np.intp), n - 1)
    i1 = np.minimum(i0 + 1, n - 1)
    u = t - i0
    out_q = slerp(quats[i0], quats[i1], np.broadcast_to(u[:, None], (len(t), quats.shape[1])))
    return out_q, None if positions is None else sample_at(positions, t)


def runs(mask) -> list:
    """``[(start, end), ...]`` inclusive index ranges of the True runs of a 1-D bool array."""
    d = np.diff(np.concatenate([[False], np.asarray(mask, dtype=bool), [False]]).astype(np.int8))
    return list(zip(np.flatnonzero(d == 1).tolist(), (np.flatnonzero(d == -1) - 1).tolist()))
