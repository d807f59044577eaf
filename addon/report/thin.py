"""Fewer points for long plot lines, keeping their shape: Largest-Triangle-Three-Buckets.

LTTB (Steinarsson, *Downsampling Time Series for Visual Representation*, 2013) keeps the first
and the last point and, from each of ``m - 2`` equal buckets of the points between, the one that
makes the largest triangle with the point kept before it and the mean of the next bucket: peaks
and turns survive, straight stretches lose their points. It is the same in data and in pixel
units (scaling an axis scales every triangle alike), so it runs on the data.

Two properties of the plotted lines are kept:

- a line breaks where its data has a gap (a value that is not finite) or jumps by more than
  ``max_jump`` between neighbouring points; thinning works on each unbroken run separately and
  keeps the points on both sides of every break, so the breaks stay where they were;
- thinning adds no jump: where two kept neighbours differ by more than ``max_jump`` the points
  between them are put back (halving) until no step is larger. Every step of the data inside a
  run is at most ``max_jump``, so this always ends.
"""
from __future__ import annotations

import numpy as np


def lttb(x: np.ndarray, ys: np.ndarray, m: int) -> np.ndarray:
    """LTTB indices of several lines sampled at the same ``x``.

    Parameters
    ----------
    x : (n,) float
        The abscissae (increasing).
    ys : (N, n) float, finite
        N lines.
    m : int
        Points to keep per line, ``3 <= m < n``.

    Returns
    -------
    (N, m) int64
        Increasing indices into ``x`` for every line, first ``0`` and last ``n - 1``.
    """
    x = np.asarray(x, dtype=float)
    ys = np.asarray(ys, dtype=float)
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
    """``keep`` with points put back wherever two kept neighbours (not neighbours in the data)
    differ by more than ``max_jump``."""
    keep = [int(k) for k in keep]
    if max_jump is None:
        return np.asarray(keep, dtype=np.int64)
    i = 0
    while i < len(keep) - 1:
        a, b = keep[i], keep[i + 1]
        if b - a > 1 and abs(y[b] - y[a]) > max_jump:
            keep.insert(i + 1, (a + b) // 2)
            continue
        i += 1
    return np.asarray(keep, dtype=np.int64)


def _runs(y: np.ndarray, max_jump):
    """``[(start, stop)]`` of the unbroken runs of finite values of ``y``."""
    ok = np.isfinite(y)
    brk = ~ok[1:] | ~ok[:-1]
    if max_jump is not None:
        with np.errstate(invalid="ignore"):
            brk |= np.abs(np.diff(y)) > max_jump
    runs, start = [], 0
    for i in np.flatnonzero(brk):
        runs.append((start, i + 1))
        start = i + 1
    runs.append((start, len(y)))
    return [(a, b) for a, b in runs if ok[a]]


def thin_lines(x, ys, max_points: int, max_jump=None) -> list:
    """Indices to draw of every line of ``ys`` (N, n) at ``x`` (n,): all of them when
    ``n <= max_points``, else about ``max_points`` (see the module docstring).

    Returns a list of N increasing int arrays; the points of a line not in its array are left
    out of the drawing (a gap's non-finite values are kept, so the gap stays a break).
    """
    x = np.asarray(x, dtype=float)
    ys = np.asarray(ys, dtype=float)
    n_lines, n = ys.shape
    if n <= max_points:
        return [np.arange(n) for _ in range(n_lines)]
    m = max(3, int(max_points))
    clean = np.isfinite(ys).all(axis=1)
    if max_jump is not None:
        clean &= (np.abs(np.diff(ys, axis=1)) <= max_jump).all(axis=1)
    out = [None] * n_lines
    rows = np.flatnonzero(clean)
    if rows.size:
        for r, keep in zip(rows, lttb(x, ys[rows], m)):
            out[r] = _no_new_jumps(ys[r], keep, max_jump)
    for r in np.flatnonzero(~clean):
        y = ys[r]
        keep = [np.flatnonzero(~np.isfinite(y))]
        for a, b in _runs(y, max_jump):
            share = max(3, int(round(m * (b - a) / n)))
            if b - a <= share:
                keep.append(np.arange(a, b))
            else:
                keep.append(a + _no_new_jumps(y[a:b], lttb(x[a:b], y[None, a:b], share)[0],
                                              max_jump))
        out[r] = np.unique(np.concatenate(keep))
    return out
