"""The numpy DTW backend, the reference: one anti-diagonal at a time for every problem at once.

Diagonal ``d = i + j`` needs only diagonals ``d - 1`` and ``d - 2``: a few element-wise operations
over its cells of all problems (problems last). Local costs are made a block of diagonals at a
time; steps are kept as ``int8`` in an ``(L + T - 1) x W`` layout (``W`` the widest diagonal).
Step codes (as in :mod:`dtw_kernels`): 0 diagonal, 2 left (from ``(i, j-1)``), 1 or 3 up (from
``(i-1, j)``); ties go to the diagonal, then to the step along ``y``, as in tslearn's ``dtw_path``.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np

LEFT = 2
# cells of a diagonal (rows x problems) a thread needs at least to be worth one
THREAD_MIN_CELLS = 2**16


def numpy_dtw(x, y, use_abs, lo, hi, out, paths, chunk_bytes, check, n_threads):
    """The numpy backend of :func:`dtw.dtw`, arguments as for :func:`dtw_backends.numba_dtw`;
    chunks of problems within ``chunk_bytes``, in a thread pool when long enough."""
    n_p, n_x, n_ch = x.shape[:3]
    n_y = y.shape[1]
    lo_d, hi_d = diagonal_ranges(lo, hi, n_y)
    width = int((hi_d - lo_d).max()) + 1
    # one problem: steps, frames (reversed, padded), recursion state; cost blocks on top
    per_problem = ((n_x + n_y - 1) * width if paths else 0) + 32 * n_ch * (n_y + 3 * n_x) + 48 * (n_x + 1)
    workers = max(1, min(n_threads, n_p, (n_x * n_p) // THREAD_MIN_CELLS))
    budget = chunk_bytes // workers
    per_chunk = max(1, budget // per_problem)
    if workers > 1:
        per_chunk = min(per_chunk, -(-n_p // workers))
    block_bytes = max(64 * 1024, min(4 * 1024 * 1024, budget // 8))

    def run(start):
        part = slice(start, min(n_p, start + per_chunk))
        out[part], steps = accumulate(x[part], y[part], use_abs, lo_d, hi_d, bool(paths), check, block_bytes)
        for whole, got in zip(paths or (), backtrack(steps, n_x, lo_d) if paths else ()):
            whole[:, part] = got

    starts = range(0, n_p, per_chunk)
    if workers > 1 and len(starts) > 1:
        with ThreadPoolExecutor(max_workers=workers) as pool:
            for f in [pool.submit(run, s) for s in starts]:
                f.result()
    else:
        for s in starts:
            run(s)


def diagonal_ranges(lo, hi, n_y: int):
    """``(L + T - 1,)`` first and last row of every anti-diagonal inside the band ``lo, hi (L,)``
    (both bounds grow with the row, so the rows form one range)."""
    rows = np.arange(lo.shape[0])
    d = np.arange(lo.shape[0] + n_y - 1)
    return np.searchsorted(rows + hi, d, side="left"), np.searchsorted(rows + lo, d, side="right") - 1


class _DiagonalCosts:
    """Local costs of blocks of anti-diagonals: ``block[k, r, p] = C[p, r0 + r, d0 + k - r0 - r]``,
    a strided view of the reversed, zero-padded ``y`` times ``x`` (cells outside are never read)."""

    def __init__(self, x, y, use_abs):
        self.n_x, self.n_y, self.n_ch, self.use_abs = x.shape[1], y.shape[1], x.shape[2], use_abs
        self.xt = np.ascontiguousarray(x.transpose(1, 2, 3, 0))  # (L, B, 4, P)
        yt = y.transpose(1, 2, 3, 0)[::-1]  # (T, B, 4, P), reversed in time
        self.yrp = np.zeros((self.n_y + 2 * self.n_x,) + yt.shape[1:])
        self.yrp[self.n_x : self.n_x + self.n_y] = yt  # yrp[T - 1 + L - j] = y[j]

    def block(self, d0: int, d1: int, r0: int, r1: int) -> np.ndarray:
        nb, nr = d1 - d0, r1 - r0 + 1
        src = self.yrp[self.n_y - 1 + self.n_x - (d1 - 1) + r0 :]
        st = src.strides
        windows = np.lib.stride_tricks.as_strided(
            src, shape=(nb, nr) + src.shape[1:], strides=(st[0], st[0]) + st[1:], writeable=False
        )[::-1]  # windows[k, r] = y[d0 + k - (r0 + r)]
        xs = self.xt[r0 : r1 + 1]
        acc = None
        for b in range(self.n_ch):
            dots = np.einsum("krcp,rcp->krp", windows[:, :, b], xs[:, b])
            if self.use_abs:
                np.abs(dots, out=dots)
            acc = dots if acc is None else np.add(acc, dots, out=acc)
        return np.subtract(float(self.n_ch), acc, out=acc)


def accumulate(x, y, use_abs, lo_d, hi_d, with_steps, check, block_bytes=4 * 1024 * 1024):
    """Costs ``(P,)`` of ``x (P, L, B, 4)``, ``y (P, T, B, 4)`` in the band ``lo_d, hi_d``
    (:func:`diagonal_ranges`) and, ``with_steps``, int8 codes ``(L + T - 1, W, P)`` (row
    ``lo_d[d] + r`` of diagonal ``d`` at ``[d, r]``), else None."""
    n_p, n_x = x.shape[:2]
    n_d = lo_d.shape[0]
    costs = _DiagonalCosts(x, y, use_abs)
    per_block = max(1, int(block_bytes // (8 * n_p * n_x)))  # diagonals per cost block (in cache)
    steps = np.zeros((n_d, int((hi_d - lo_d).max()) + 1, n_p), dtype=np.int8) if with_steps else None
    # D of the last three diagonals, indexed by row i + 1 (index 0 stands for row -1)
    d2, d1, d0 = (np.full((n_x + 1, n_p), np.inf) for _ in range(3))
    d2[0] = 0.0  # D(-1, -1) = 0 starts the recursion at (0, 0)
    best = np.empty((n_x, n_p))
    take_up = np.empty((n_x, n_p), dtype=bool)
    take_left = np.empty((n_x, n_p), dtype=bool)
    check_every = max(1, n_d // 16)
    block = None
    for d in range(n_d):
        if check is not None and d % check_every == 0:
            check()
        lo, hi = int(lo_d[d]), int(hi_d[d])
        n = hi - lo + 1
        if block is None or d - d_start >= block.shape[0]:
            d_start, d_end = d, min(n_d, d + per_block)
            r_start = int(lo_d[d_start:d_end].min())
            block = costs.block(d_start, d_end, r_start, int(hi_d[d_start:d_end].max()))
        # the cells (i - 1, j - 1), (i - 1, j) and (i, j - 1) of every cell (i, j) of diagonal d
        diag, above, left = d2[lo : hi + 1], d1[lo : hi + 1], d1[lo + 1 : hi + 2]
        m = best[:n]
        np.minimum(diag, left, out=m)
        if steps is not None:
            np.greater(diag, left, out=take_left[:n])
            np.less(above, m, out=take_up[:n])
        np.minimum(m, above, out=m)
        np.add(block[d - d_start, lo - r_start : hi - r_start + 1], m, out=d0[lo + 1 : hi + 2])
        d0[lo] = np.inf
        if hi + 2 <= n_x:
            d0[hi + 2] = np.inf
        if steps is not None:
            np.multiply(take_left[:n], LEFT, out=steps[d, :n], casting="unsafe")
            steps[d, :n] += take_up[:n]
        d2, d1, d0 = d1, d0, d2
    return d1[n_x].copy(), steps


def backtrack(steps, n_x: int, lo_d):
    """``path_i``, ``path_j``, ``path_valid`` ``(L + T - 1, P)`` from the end, of :func:`accumulate`'s codes."""
    n_d, width, n_p = steps.shape
    out_i, out_j = np.zeros((2, n_d, n_p), dtype=np.int32)
    valid = np.zeros((n_d, n_p), dtype=bool)
    i = np.full(n_p, n_x - 1, dtype=np.intp)
    j = np.full(n_p, n_d - n_x, dtype=np.intp)
    active = np.ones(n_p, dtype=bool)
    problems = np.arange(n_p)
    flat = steps.reshape(-1)
    for s in range(n_d):
        out_i[s], out_j[s], valid[s] = i, j, active
        active &= ~((i == 0) & (j == 0))
        if not active.any():
            break
        d = i + j
        code = flat[(d * width + i - lo_d[d]) * n_p + problems]
        i = i - (active & (code != LEFT))
        j = j - (active & ((code & 1) == 0))
    return out_i, out_j, valid


def numpy_path_costs(x, y, problems, i, j, use_abs, n_p: int) -> np.ndarray:
    """``(P,)`` sums of the local costs of the cells ``(problems, i, j)`` (flat arrays)."""
    d = np.sum(x[problems, i] * y[problems, j], axis=-1)  # (n, B)
    if use_abs:
        d = np.abs(d)
    return np.bincount(problems, weights=np.sum(1.0 - d, axis=-1), minlength=n_p)
