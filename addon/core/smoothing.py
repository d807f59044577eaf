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


def smooth_quaternions(q, window: int = 10, *, chunk_frames: int | None = None) -> np.ndarray:
    """Smoothed copy of a quaternion signal ``(T, ..., 4)`` (the result does not depend on the chunking)."""
    q = np.asarray(q, dtype=np.float64)
    if gaussian_window(window)[0].size == 1 or q.shape[0] < 2:
        return q.copy()
    return average_from_matrices(smooth_positions(outer_products(q), window, chunk_frames=chunk_frames), reference=q)


def smooth_positions(p, window: int = 10, *, chunk_frames: int | None = None) -> np.ndarray:
    """Smoothed copy of a signal ``(T, ...)``: ``sum_k w[k] p[clip(t + offsets[k])]`` over chunks
    of ``chunk_frames`` frames (default about ``CHUNK_VALUES`` values; the same sums)."""
    p = np.asarray(p, dtype=np.float64)
    offsets, w = gaussian_window(window)
    n = p.shape[0]
    if offsets.size == 1 or n < 2:
        return p.copy()
    half = int(np.abs(offsets).max())
    padded = np.concatenate([np.repeat(p[:1], half, axis=0), p, np.repeat(p[-1:], half, axis=0)])
    chunk_frames = max(1, int(CHUNK_VALUES // max(1, p[0].size) if chunk_frames is None else chunk_frames))
    out = np.zeros(p.shape)
    for s in range(0, n, chunk_frames):
        e = min(n, s + chunk_frames)
        acc, tap = out[s:e], np.empty((e - s,) + p.shape[1:])
        for o, wk in zip(offsets, w):
            np.multiply(padded[s + o + half:e + o + half], wk, out=tap)
            acc += tap
    return out
