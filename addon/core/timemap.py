"""Translations averaged along every take's time map, so the average's path has no steps.

A take's time map is the take time at which it reaches each average frame: from its warping
path (a line through the middles of the runs on one take frame), smoothed by a Gaussian of
:data:`SIGMA_SECONDS`. Each take's translations are sampled there linearly and averaged."""

from __future__ import annotations

import numpy as np

from .smoothing import gaussian_window

#: Standard deviation of the time map's Gaussian smoothing in seconds (4.5 frames at 30 fps).
SIGMA_SECONDS = 0.15

__all__ = ["SIGMA_SECONDS", "time_map_window", "time_map", "sample_at", "take_time_maps",
           "average_along_time_maps"]


def time_map_window(fps) -> int:
    """The time map's Gaussian window in frames at ``fps`` (default 100): 4 standard deviations."""
    return int(round(4.0 * SIGMA_SECONDS * float(fps or 100.0)))


def time_map(i, j, n_avg: int) -> np.ndarray:
    """``(n_avg,)`` take frame (float) reached at every average frame, non-decreasing.

    ``i, j (n,)`` one warping path (average frame ``i[s]`` to take frame ``j[s]``, visiting
    every average frame): the mean ``j`` per ``i``, plateaus replaced by a line through their
    middles."""
    i = np.asarray(i, dtype=np.intp)
    j = np.asarray(j, dtype=np.float64)
    count = np.bincount(i, minlength=n_avg).astype(np.float64)
    if np.any(count == 0):
        raise ValueError("a warping path must visit every frame of the average")
    m = np.bincount(i, weights=j, minlength=n_avg) / count
    starts = np.flatnonzero(np.r_[True, np.diff(m) != 0])
    ends = np.r_[starts[1:], n_avg]
    anchor_i = 0.5 * (starts + ends - 1)
    return np.interp(np.arange(n_avg, dtype=np.float64), anchor_i, m[starts])


def sample_at(values, t) -> np.ndarray:
    """``values (T, ...)`` linearly interpolated at the fractional frames ``t (n,)`` in [0, T-1]."""
    values = np.asarray(values, dtype=np.float64)
    t = np.clip(np.asarray(t, dtype=np.float64), 0.0, values.shape[0] - 1)
    lo = np.floor(t).astype(np.intp)
    hi = np.minimum(lo + 1, values.shape[0] - 1)
    f = (t - lo).reshape((-1,) + (1,) * (values.ndim - 1))
    return values[lo] * (1.0 - f) + values[hi] * f


def take_time_maps(alignment, n_k: int, n_l: int, window: int = 0, bones=None) -> np.ndarray:
    """``(K, n_l)`` every take's time map (:func:`time_map`) in its resampled frames, smoothed
    by the Gaussian ``window`` (:func:`time_map_window`) padded along its slope.

    ``alignment`` dba.Alignment of the resampled takes; ``bones`` per-bone alignments: the bones
    whose maps are averaged (default every bone)."""
    take, bone, i, j = alignment.take, alignment.bone, alignment.i, alignment.j
    chosen = [None] if bone is None else np.unique(bone) if bones is None or len(bones) == 0 else bones
    offsets, w = gaussian_window(window)
    out = np.empty((n_k, n_l))
    for k in range(n_k):
        on = [(take == k) if b is None else (take == k) & (bone == b) for b in chosen]
        tau = np.mean([time_map(i[s], j[s], n_l) for s in on], axis=0)
        if offsets.size > 1 and tau.size > 1:  # padded along the slope: a straight map stays
            steps = np.arange(1, int(offsets[-1]) + 1) * ((tau[-1] - tau[0]) / (tau.size - 1))
            padded = np.concatenate([tau[0] - steps[::-1], tau, tau[-1] + steps])
            # the maximum guards exact monotonicity against rounding
            tau = np.maximum.accumulate(np.convolve(padded, w[::-1], mode="valid"))
        out[k] = tau
    return out


def average_along_time_maps(time_maps, positions) -> np.ndarray:
    """``(n_l, P, 3)`` the mean of the takes' ``positions`` (K ``(T_k, P, 3)`` on their own
    frames) sampled at ``time_maps (K, n_l)`` (:func:`take_time_maps`) scaled to those frames."""
    n_l = len(time_maps[0])
    return sum(sample_at(pos, tau * ((pos.shape[0] - 1) / max(n_l - 1, 1)))
               for tau, pos in zip(time_maps, positions)) / len(positions)
