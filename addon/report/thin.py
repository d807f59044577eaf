"""Fewer points for long plot lines, keeping their shape: Largest-Triangle-Three-Buckets
(Steinarsson 2013), each unbroken run alone and adding no step over ``max_jump``."""
from __future__ import annotations

import numpy as np


def lttb(x: np.ndarray, ys: np.ndarray, m: int) -> np.ndarray:
    """(N, m) int64 increasing LTTB indices (first 0, last n - 1) of the lines ``ys`` (N, n,
    finite) at ``x`` (n,) increasing, ``3 <= m < n``."""
    n_lines, n = ys.shape
    if not 3 <= m < n:
        raise ValueError(f"lttb needs 3 <= m < n, got m={m}, n={n}")
    every = (n - 2) / (m - 2)
    out = np.empty((n_lines, m), dtype=np.int64)
    out[:, 0], out[:, -1] = 0, n - 1
    rows = np.arange(n_lines)
    a = np.zeros(n_lines, dtype=np.int64)
    for i in range(m - 2):
        lo, hi = int(i * every) + 1, int((i + 1) * every) + 1
        nlo, nhi = hi, min(int((i + 2) * every) + 1, n)
        cx, cy = x[nlo:nhi].mean(), ys[:, nlo:nhi].mean(axis=1)
        ax, ay = x[a], ys[rows, a]
        area = np.abs((ax - cx)[:, None] * (ys[:, lo:hi] - ay[:, None])
                      - (ax[:, None] - x[None, lo:hi]) * (cy - ay)[:, None])
        a = lo + np.argmax(area, axis=1)
        out[:, i + 1] = a
    return out


def _no_new_jumps(y: np.ndarray, keep, max_jump) -> np.ndarray:
    """``keep`` with points put back where two kept neighbours differ by more than ``max_jump``."""
    keep, i = [int(k) for k in keep], 0
    while i < len(keep) - 1:
        a, b = keep[i], keep[i + 1]
        if b - a > 1 and abs(y[b] - y[a]) > max_jump:
            keep.insert(i + 1, (a + b) // 2)
        else:
            i += 1
    return np.asarray(keep, dtype=np.int64)


def unbroken(y: np.ndarray, max_jump) -> list:
    """``[(start, stop)]`` of the runs of finite values of ``y`` with no step over ``max_jump``."""
    ok = np.isfinite(y)
    with np.errstate(invalid="ignore"):
        cut = np.flatnonzero(~ok[1:] | ~ok[:-1] | (np.abs(np.diff(y)) > max_jump)) + 1
    edges = [0, *cut.tolist(), len(y)]
    return [(a, b) for a, b in zip(edges[:-1], edges[1:]) if ok[a]]


def thin_lines(x, ys, max_points: int, max_jump: float) -> list:
    """Indices to draw of every line of ``ys`` (N, n) at ``x`` (n,): all when ``n <= max_points``,
    else about ``max_points``; N increasing int arrays (non-finite values kept: gaps stay)."""
    x, ys = np.asarray(x, dtype=float), np.asarray(ys, dtype=float)
    n_lines, n = ys.shape
    if n <= max_points:
        return [np.arange(n) for _ in range(n_lines)]
    m = max(3, int(max_points))
    clean = np.isfinite(ys).all(axis=1) & (np.abs(np.diff(ys, axis=1)) <= max_jump).all(axis=1)
    out = [None] * n_lines
    rows = np.flatnonzero(clean)
    for r, keep in zip(rows, lttb(x, ys[rows], m)):
        out[r] = _no_new_jumps(ys[r], keep, max_jump)
    for r in np.flatnonzero(~clean):
        y = ys[r]
        keep = [np.flatnonzero(~np.isfinite(y))]
        for a, b in unbroken(y, max_jump):
            share = max(3, int(round(m * (b - a) / n)))
            if b - a <= share:
                keep.append(np.arange(a, b))
            else:
                keep.append(a + _no_new_jumps(y[a:b], lttb(x[a:b], y[None, a:b], share)[0],
                                              max_jump))
        out[r] = np.unique(np.concatenate(keep))
    return out
