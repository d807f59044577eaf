"""Retiming the average to the takes' mean duration (``tempo="mean"``).

DBA keeps the longest take's length, so the average moves at the slowest take's pace.
:func:`retime_to_mean` plays it at the takes' mean tempo: average frame ``i`` is at the mean
over the takes of the take time aligned to it (whole-body paths), and the average is resampled
(SLERP, positions linearly) at whole frames of that clock. The measures stay the DBA average's.
"""

from __future__ import annotations

import numpy as np

from .timebase import slerp


def mean_clock(paths, take_lengths, n_frames: int) -> np.ndarray:
    """``(L,)``: for every average frame, the mean over the takes of the (original) take frame
    aligned to it. ``paths``: K arrays ``(n, 2)`` of [average frame, resampled take frame]."""
    n_l = int(n_frames)
    scale_to = max(n_l - 1, 1)
    clocks = []
    for path, length in zip(paths, take_lengths):
        p = np.asarray(path, dtype=np.float64).reshape(-1, 2)
        sums = np.bincount(p[:, 0].astype(np.intp), weights=p[:, 1], minlength=n_l)
        counts = np.bincount(p[:, 0].astype(np.intp), minlength=n_l)
        j = sums / np.maximum(counts, 1)
        clocks.append(j * (float(length) - 1.0) / scale_to)
    return np.mean(clocks, axis=0)


def retime_to_mean(quats, positions, paths, take_lengths):
    """The average ``quats (L, B, 4)`` (and ``positions (L, P, 3)`` or None) at the takes' mean
    tempo: ``(quats (D, B, 4), positions (D, P, 3) or None, source frame (D,))`` with
    ``D = round(mean(take_lengths))``; ``source frame`` is the fractional average frame each
    output frame plays."""
    q = np.asarray(quats, dtype=np.float64)
    n_l = q.shape[0]
    clock = mean_clock(paths, take_lengths, n_l)
    n_out = max(1, int(round(float(np.mean(take_lengths)))))
    # a clock that stands still (several average frames at one take time) still maps one way
    clock = clock + np.arange(n_l) * 1e-9
    clock = (clock - clock[0]) / max(clock[-1] - clock[0], 1e-12) * (n_out - 1)
    src = np.interp(np.arange(n_out, dtype=np.float64), clock, np.arange(n_l, dtype=np.float64))
    lo = np.clip(np.floor(src).astype(np.intp), 0, n_l - 1)
    hi = np.clip(lo + 1, 0, n_l - 1)
    u = src - lo
    out_q = slerp(q[lo], q[hi], np.broadcast_to(u[:, None], q[lo].shape[:-1]))
    out_p = None
    if positions is not None:
        p = np.asarray(positions, dtype=np.float64)
        out_p = p[lo] + (p[hi] - p[lo]) * u[:, None, None]
    return out_q, out_p, src
