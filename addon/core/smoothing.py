"""Gaussian smoothing of quaternion signals (the paper's section 2.3) and of positions.

Every frame becomes Markley's average of a centred window of ``W`` frames (the ends padded with
the end frames) with Gaussian weights over -2 to +2 standard deviations. An even ``W`` has
``W + 1`` taps, the two end ones at half weight (no half-frame lag); ``W`` 0 or 1: no smoothing.
"""

from __future__ import annotations

import numpy as np

from .markley import average_from_matrices, outer_products

CHUNK_VALUES = 2**15  # values per chunk of frames (256 kB of float64: the sums stay in the cache)


def gaussian_window(window: int):
    """Offsets (int frames) and normalised weights of the smoothing window."""
    window = int(window)
    if window < 0:
        raise ValueError(f"smoothing window must be >= 0 frames, got {window}")
    if window <= 1:
        return np.zeros(1, dtype=np.intp), np.ones(1)
    half = window // 2
    offsets = np.arange(-half, half + 1)
    ends = np.ones(offsets.size)
    if window % 2 == 0:
        ends[0] = ends[-1] = 0.5
    sigma = 2 * half / 4.0  # the span of the offsets over 4
    w = np.exp(-0.5 * (offsets / sigma) ** 2) * ends
    return offsets, w / w.sum()


def _weighted_taps(signal, offsets, w, chunk_frames=None):
    """``sum_k w[k] * signal[clip(t + offsets[k])]`` for every frame of ``signal`` ``(T, ...)``,
    over chunks of ``chunk_frames`` frames (default about ``CHUNK_VALUES`` values; same sums)."""
    n = signal.shape[0]
    half = int(np.abs(offsets).max())
    padded = np.concatenate([np.repeat(signal[:1], half, axis=0), signal, np.repeat(signal[-1:], half, axis=0)])
    if chunk_frames is None:
        chunk_frames = CHUNK_VALUES // max(1, signal[0].size)
    chunk_frames = max(1, int(chunk_frames))
    out = np.zeros(signal.shape)
    for s in range(0, n, chunk_frames):
        e = min(n, s + chunk_frames)
        acc, tap = out[s:e], np.empty((e - s,) + signal.shape[1:])
        for o, wk in zip(offsets, w):
            np.multiply(padded[s + o + half:e + o + half], wk, out=tap)
            acc += tap
    return out


def smooth_quaternions(q, window: int = 10, *, chunk_frames: int | None = None) -> np.ndarray:
    """Smoothed copy of a quaternion signal ``(T, ..., 4)`` (the result does not depend on the chunking)."""
    q = np.asarray(q, dtype=np.float64)
    offsets, w = gaussian_window(window)
    if offsets.size == 1 or q.shape[0] < 2:
        return q.copy()
    return average_from_matrices(_weighted_taps(outer_products(q), offsets, w, chunk_frames), reference=q)


def smooth_positions(p, window: int = 10, *, chunk_frames: int | None = None) -> np.ndarray:
    """Smoothed copy of a position signal ``(T, ...)`` with the same Gaussian window."""
    p = np.asarray(p, dtype=np.float64)
    offsets, w = gaussian_window(window)
    if offsets.size == 1 or p.shape[0] < 2:
        return p.copy()
    return _weighted_taps(p, offsets, w, chunk_frames)
