"""Dynamic time warping of quaternion sequences, batched over many problems.

A *problem* is one pair of sequences ``x (L, B, 4)`` and ``y (T, B, 4)`` of unit quaternions
over ``B`` channels (one bone, or every bone of a body). The local cost of matching frame ``i``
of ``x`` with frame ``j`` of ``y`` is summed over the channels:

- ``cost="abs"`` (default): ``sum_b 1 - |x_ib . y_jb|``, which is the same for ``q`` and ``-q``
  (the same rotation), and is ``1 - cos(angle / 2)`` for the angle between the rotations;
- ``cost="dot"``: ``sum_b 1 - x_ib . y_jb``, the paper's literal Eq. (1), which needs the inputs'
  signs aligned beforehand.

The accumulated cost follows the usual recursion with steps (1, 1), (1, 0) and (0, 1)::

    D[i, j] = C[i, j] + min(D[i-1, j-1], D[i-1, j], D[i, j-1])

It is computed one row at a time for every problem at once: within a row the dependency on the
left neighbour is a min-plus prefix scan, ``D[i, j] = S[j] + min_{k<=j}(m[k] - S[k])`` with ``S``
the running sum of the row's costs and ``m`` the best of the diagonal and upper predecessors, so
the row is one ``numpy.minimum.accumulate``. No Python loop runs over cells.

Memory stays bounded: problems are processed in chunks, the local cost is built a block of rows
at a time, and the steps are stored as ``int8`` (one byte per cell of a chunk) for backtracking.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DIAG, UP, LEFT = 0, 1, 2
COSTS = ("abs", "dot")
DEFAULT_CHUNK_BYTES = 256 * 1024 * 1024


class Cancelled(Exception):
    """Raised when a ``should_stop`` callback asks a running computation to stop."""


@dataclass
class DTWResult:
    """Accumulated costs and warping paths of ``P`` problems.

    ``cost``: ``(P,)`` accumulated cost ``D[L-1, T-1]`` of every problem.
    ``path_i``, ``path_j``: ``(S, P)`` frame indices of ``x`` and ``y`` along every path, from the
    end ``(L-1, T-1)`` back to ``(0, 0)``; ``path_valid`` ``(S, P)`` marks the steps that belong to
    the path (paths have different lengths). ``None`` when paths were not asked for.
    """

    cost: np.ndarray
    path_i: np.ndarray | None = None
    path_j: np.ndarray | None = None
    path_valid: np.ndarray | None = None

    def paths(self) -> list:
        """Every path as an ``(n, 2)`` int array of ``[i, j]`` pairs, from ``(0, 0)`` forwards."""
        if self.path_i is None:
            raise ValueError("paths were not computed (return_paths=False)")
        out = []
        for p in range(self.cost.shape[0]):
            v = self.path_valid[:, p]
            out.append(np.stack([self.path_i[v, p], self.path_j[v, p]], axis=1)[::-1].copy())
        return out

    def pairs(self):
        """``(problem, i, j)`` flat index arrays of every step of every path (in no fixed order)."""
        if self.path_i is None:
            raise ValueError("paths were not computed (return_paths=False)")
        s, p = np.nonzero(self.path_valid)
        return p, self.path_i[s, p], self.path_j[s, p]


def band_radius(n_x: int, n_y: int, band: float | None) -> float | None:
    """Sakoe-Chiba band half-width in frames for a band given as a fraction of the length.

    The band follows the diagonal from (0, 0) to (L-1, T-1); it is widened to at least one frame
    so that a path always exists. ``None`` or a fraction >= 1 means no band.
    """
    if band is None:
        return None
    band = float(band)
    if not np.isfinite(band) or band <= 0:
        raise ValueError(f"band must be a fraction of the length in (0, 1], got {band}")
    if band >= 1 or n_x < 2:
        return None  # a single row: every cell of it is on the path anyway
    # consecutive rows' ranges must touch: 2 * radius >= slope + 1
    slope = (n_y - 1) / (n_x - 1)
    return max(1.0, band * max(n_x, n_y), (slope + 1.0) / 2.0)


def _band_limits(n_x: int, n_y: int, radius: float | None):
    """Inclusive column range ``[lo_i, hi_i]`` allowed on every row ``i``."""
    if radius is None:
        return None
    centre = np.arange(n_x) * ((n_y - 1) / max(n_x - 1, 1))
    lo = np.clip(np.ceil(centre - radius - 1e-9), 0, n_y - 1).astype(np.intp)
    hi = np.clip(np.floor(centre + radius + 1e-9), 0, n_y - 1).astype(np.intp)
    return lo, hi


def _as_problems(a, name: str) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    if a.ndim == 3:  # (P, N, 4): one channel per problem
        a = a[:, :, None, :]
    if a.ndim != 4 or a.shape[-1] != 4:
        raise ValueError(f"{name} must be (P, frames, 4) or (P, frames, channels, 4), got {a.shape}")
    if a.shape[1] == 0:
        raise ValueError(f"{name} has no frames")
    return a


def local_cost(x, y, cost: str = "abs", rows: slice | None = None) -> np.ndarray:
    """Local cost matrices ``(P, L, T)`` (or the rows ``rows`` of them) of problems ``x``, ``y``."""
    if cost not in COSTS:
        raise ValueError(f"unknown DTW cost {cost!r}; expected one of {', '.join(COSTS)}")
    x = _as_problems(x, "x")
    y = _as_problems(y, "y")
    if rows is not None:
        x = x[:, rows]
    n_channels = x.shape[2]
    yt = np.swapaxes(y, 1, 3)  # (P, 4, B, T)
    acc = None
    for b in range(n_channels):
        d = np.matmul(x[:, :, b, :], yt[:, :, b, :])  # (P, L, T) dot products
        if cost == "abs":
            np.abs(d, out=d)
        acc = d if acc is None else np.add(acc, d, out=acc)
    return np.subtract(float(n_channels), acc, out=acc)


def dtw(
    x,
    y,
    *,
    cost: str = "abs",
    band: float | None = None,
    return_paths: bool = True,
    chunk_bytes: int = DEFAULT_CHUNK_BYTES,
    should_stop=None,
) -> DTWResult:
    """DTW of ``P`` problems at once.

    Parameters
    ----------
    x : array ``(P, L, 4)`` or ``(P, L, B, 4)``
        First sequences (e.g. the average), unit quaternions (w, x, y, z).
    y : array ``(P, T, 4)`` or ``(P, T, B, 4)``
        Second sequences (e.g. the takes), same ``P`` and ``B``.
    cost : ``"abs"`` or ``"dot"``
        Local cost, see the module docstring.
    band : float, optional
        Sakoe-Chiba band as a fraction of the longer length (e.g. 0.1); ``None`` for none.
    return_paths : bool
        Also backtrack the warping paths (needs one byte per cell of a chunk).
    chunk_bytes : int
        Upper bound on the working memory (skewed costs and steps) of one chunk of problems
        (a single problem is always processed, however large).
    should_stop : callable, optional
        Polled between chunks and row blocks; returning True raises :class:`Cancelled`.

    Returns
    -------
    DTWResult
    """
    x = _as_problems(x, "x")
    y = _as_problems(y, "y")
    if x.shape[0] != y.shape[0] or x.shape[2] != y.shape[2]:
        raise ValueError(f"x {x.shape} and y {y.shape} must have the same problems and channels")
    if cost not in COSTS:
        raise ValueError(f"unknown DTW cost {cost!r}; expected one of {', '.join(COSTS)}")
    n_problems, n_x, n_y = x.shape[0], x.shape[1], y.shape[1]
    limits = _band_limits(n_x, n_y, band_radius(n_x, n_y, band))
    # Working memory of one problem: its skewed float64 cost (n_x by n_x + n_y - 1) and, with
    # paths, its int8 steps (the same shape).
    cells = n_x * (n_x + n_y - 1)
    per_chunk = max(1, int(chunk_bytes // (cells * (8 + (1 if return_paths else 0)))))
    costs = np.empty(n_problems)
    if return_paths:
        n_steps = n_x + n_y - 1
        path_i = np.zeros((n_steps, n_problems), dtype=np.int32)
        path_j = np.zeros((n_steps, n_problems), dtype=np.int32)
        path_valid = np.zeros((n_steps, n_problems), dtype=bool)
    for start in range(0, n_problems, per_chunk):
        stop = min(n_problems, start + per_chunk)
        c, steps = _accumulate(x[start:stop], y[start:stop], cost, limits, return_paths, should_stop)
        costs[start:stop] = c
        if return_paths:
            i, j, v = _backtrack(steps)
            path_i[:, start:stop] = i
            path_j[:, start:stop] = j
            path_valid[:, start:stop] = v
    if not return_paths:
        return DTWResult(costs)
    return DTWResult(costs, path_i, path_j, path_valid)


def _skewed_cost(x, y, cost):
    """Local costs with every row shifted by its index: ``out[p, i, i + j] = C[p, i, j]``.

    Anti-diagonal ``d`` of the cost matrix is then the column ``out[p, :, d]``, so the recursion
    reads one strided column per diagonal while the rows are written as contiguous blocks.
    Cells outside the matrix are never read.
    """
    n_p, n_x, n_y = x.shape[0], x.shape[1], y.shape[1]
    n_d = n_x + n_y - 1
    out = np.empty((n_p, n_x, n_d))
    item = out.itemsize
    rows_view = np.lib.stride_tricks.as_strided(
        out, shape=(n_p, n_x, n_y), strides=(out.strides[0], (n_d + 1) * item, item), writeable=True
    )
    block = max(1, min(n_x, int(32 * 1024 * 1024 // (8 * max(n_p * n_y, 1)))))
    for b0 in range(0, n_x, block):
        b1 = min(n_x, b0 + block)
        rows_view[:, b0:b1, :] = local_cost(x, y, cost, slice(b0, b1))
    return out


def _diagonal_ranges(n_x: int, n_y: int, limits):
    """First and last row of every anti-diagonal inside the matrix (and the band, if any)."""
    d = np.arange(n_x + n_y - 1)
    lo = np.maximum(0, d - n_y + 1)
    hi = np.minimum(d, n_x - 1)
    if limits is not None:
        rows = np.arange(n_x)
        band_lo, band_hi = limits
        # cell (i, d - i) is in the band when i + band_lo[i] <= d <= i + band_hi[i]; both bounds
        # increase with i, so the rows in the band form one range per diagonal
        lo = np.maximum(lo, np.searchsorted(rows + band_hi, d, side="left"))
        hi = np.minimum(hi, np.searchsorted(rows + band_lo, d, side="right") - 1)
    return lo, hi


def _accumulate(x, y, cost, limits, return_paths, should_stop):
    """Accumulated costs and step codes, one anti-diagonal at a time for every problem.

    Cells of anti-diagonal ``d = i + j`` depend only on diagonals ``d - 1`` and ``d - 2``, so each
    diagonal is a handful of element-wise operations over all problems. Step codes:
    0 diagonal, 1 up (from ``(i-1, j)``), 2 or 3 left (from ``(i, j-1)``).
    """
    if should_stop is not None and should_stop():
        raise Cancelled()
    n_p, n_x, n_y = x.shape[0], x.shape[1], y.shape[1]
    n_d = n_x + n_y - 1
    inf = np.inf
    skew = _skewed_cost(x, y, cost)
    lo_all, hi_all = _diagonal_ranges(n_x, n_y, limits)
    steps = np.zeros((n_p, n_d, n_x), dtype=np.int8) if return_paths else None
    # D of the last three diagonals, indexed by row i + 1 (index 0 stands for row -1).
    d2 = np.full((n_p, n_x + 1), inf)
    d1 = np.full((n_p, n_x + 1), inf)
    d0 = np.full((n_p, n_x + 1), inf)
    d2[:, 0] = 0.0  # D(-1, -1) = 0 starts the recursion at (0, 0)
    mn = np.empty((n_p, n_x))
    up = np.empty((n_p, n_x), dtype=bool)
    left = np.empty((n_p, n_x), dtype=bool)
    check_every = max(1, n_d // 16)
    for d in range(n_d):
        if should_stop is not None and d % check_every == 0 and should_stop():
            raise Cancelled()
        lo = int(lo_all[d])
        hi = int(hi_all[d])
        n = hi - lo + 1
        if n <= 0:
            raise ValueError("the DTW band leaves no path")
        diag = d2[:, lo : hi + 1]
        upper = d1[:, lo : hi + 1]
        lft = d1[:, lo + 1 : hi + 2]
        m = mn[:, :n]
        np.minimum(diag, upper, out=m)
        if steps is not None:
            u = up[:, :n]
            lf = left[:, :n]
            np.greater(diag, upper, out=u)
        if steps is not None:
            np.less(lft, m, out=lf)
        np.minimum(m, lft, out=m)
        np.add(skew[:, lo : hi + 1, d], m, out=d0[:, lo + 1 : hi + 2])
        d0[:, lo] = inf
        if hi + 2 <= n_x:
            d0[:, hi + 2] = inf
        if steps is not None:
            row = steps[:, d, lo : hi + 1]
            np.multiply(lf, LEFT, out=row, casting="unsafe")
            row += u
        d2, d1, d0 = d1, d0, d2
    return d1[:, n_x].copy(), steps


def _backtrack(steps):
    n_p, n_d, n_x = steps.shape
    out_i = np.zeros((n_d, n_p), dtype=np.int32)
    out_j = np.zeros((n_d, n_p), dtype=np.int32)
    valid = np.zeros((n_d, n_p), dtype=bool)
    n_y = n_d - n_x + 1
    i = np.full(n_p, n_x - 1, dtype=np.intp)
    j = np.full(n_p, n_y - 1, dtype=np.intp)
    active = np.ones(n_p, dtype=bool)
    problems = np.arange(n_p)
    flat = steps.reshape(n_p, -1)
    for s in range(n_d):
        out_i[s] = i
        out_j[s] = j
        valid[s] = active
        active &= ~((i == 0) & (j == 0))
        if not active.any():
            break
        code = flat[problems, (i + j) * n_x + i]
        move_i = active & (code < LEFT)
        move_j = active & (code != UP)
        i = i - move_i
        j = j - move_j
    return out_i, out_j, valid


def normalized_distance(cost, n_x: int, n_y) -> np.ndarray:
    """DTW cost divided by the sum of the two lengths (the paper's normalized distance)."""
    return np.asarray(cost, dtype=np.float64) / (n_x + np.asarray(n_y, dtype=np.float64))
