"""Translations averaged along every take's time map, so the average's path has no steps.

The paper averages rotations only. Averaging a joint's translation as the mean of the take frames
aligned to an average frame (what DBA does for rotations) makes the path jump: where a take stays
on one frame for a stretch of the warp, its positions along the stretch average to the middle,
and the next average frame takes the next one. Here every take gets a **time map**: the take
time at which it reaches each average frame, from its warping path (the middle of every run
where the path stays on one frame, linearly in between; per bone, the mean over the moving
bones), smoothed by a Gaussian of :data:`SIGMA_SECONDS` (a positive kernel keeps it
non-decreasing). Each take's translations are sampled there (linearly, on the take's own frames
before resampling) and averaged over the takes. Smoothing the time map retimes; it does not blur
the path, whose shape is every take's own."""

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
    """The take time ``(n_avg,)`` at which a take reaches every average frame, non-decreasing.

    Parameters
    ----------
    i, j : int arrays ``(n,)``
        One warping path: average frame ``i[s]`` aligned to take frame ``j[s]`` (both
        non-decreasing, every average frame present).
    n_avg : int
        Frames of the average.

    Returns
    -------
    ndarray ``(n_avg,)`` float64
        In the take's frame units: the mean take frame of every average frame, the plateaus
        (average frames on one take frame) replaced by a line through their middles.
    """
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


def _smooth(tau, window: int) -> np.ndarray:
    """``tau`` smoothed by the Gaussian ``window`` (:func:`smoothing.gaussian_window`), padded at
    both ends along its overall slope: a straight map (identical takes) stays exactly itself,
    and a steep end of the path (a take that runs on past the average's end) is flattened."""
    offsets, w = gaussian_window(window)
    if offsets.size == 1 or tau.size < 2:
        return tau
    half = int(offsets[-1])
    slope = (tau[-1] - tau[0]) / (tau.size - 1)
    steps = np.arange(1, half + 1) * slope
    padded = np.concatenate([tau[0] - steps[::-1], tau, tau[-1] + steps])
    # the maximum guards exact monotonicity against rounding
    return np.maximum.accumulate(np.convolve(padded, w[::-1], mode="valid"))


def take_time_maps(alignment, n_k: int, n_l: int, window: int = 0, bones=None) -> np.ndarray:
    """Every take's time map ``(K, n_l)`` in its resampled frames (see :func:`time_map`).

    Parameters
    ----------
    alignment : dba.Alignment
        The takes (resampled to ``n_l`` frames) aligned to the average, per bone or whole body.
    n_k, n_l : takes and frames of the average.
    window : the Gaussian window in frames (:func:`time_map_window`; 0 or 1: none).
    bones : int indices, optional
        Per-bone alignments: the bones whose time maps are averaged into the take's (default:
        every bone). A bone that barely moves has an arbitrary path; the mean over the moving
        bones is the take's consensus timing, non-decreasing as each of them is.
    """
    take, bone, i, j = alignment.take, alignment.bone, alignment.i, alignment.j
    out = np.empty((n_k, n_l))
    for k in range(n_k):
        on_take = take == k
        if bone is None:
            tau = time_map(i[on_take], j[on_take], n_l)
        else:
            chosen = np.unique(bone) if bones is None or len(bones) == 0 else np.asarray(bones)
            tau = np.mean([time_map(i[on_take & (bone == b)], j[on_take & (bone == b)], n_l)
                           for b in chosen], axis=0)
        out[k] = _smooth(tau, window)
    return out


def average_along_time_maps(time_maps, positions) -> np.ndarray:
    """Translations ``(n_l, P, 3)`` averaged over the takes along their time maps.

    Parameters
    ----------
    time_maps : array ``(K, n_l)``
        :func:`take_time_maps`, in the takes' frames resampled to ``n_l``.
    positions : list of K arrays ``(T_k, P, 3)``
        Every take's translations on its own frames (before resampling); each is sampled
        linearly at its time map, scaled from the resampled frames to its own.
    """
    time_maps = np.asarray(time_maps, dtype=np.float64)
    n_l = time_maps.shape[1]
    total = 0.0
    for tau, pos in zip(time_maps, positions):
        total = total + sample_at(pos, tau * ((pos.shape[0] - 1) / max(n_l - 1, 1)))
    return total / len(positions)
