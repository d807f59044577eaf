"""Compiled DTW kernels (numba): the recursion of :mod:`dtw` row by row, several problems at once.

Blocks of up to :data:`LANES` problems run one per thread, frames last: ``X (LANES, B, 4, L)``,
``Y (LANES, B, 4, T)``. A row is three passes: local costs ``C[j]`` (channels summed in the numpy
order: the same floats) and ``A[j] = C[j] + min(D[i-1, j-1], D[i-1, j])``; the serial scan
``D[i, j] = min(A[j], C[j] + D[i, j-1])`` (the usual recursion, rounding being monotone), the
lanes interleaved; with paths, the step codes of :mod:`dtw_diagonals` (0 diagonal, 2 left, 1 or 3
up; ties to the diagonal, then along ``y``), four to a byte, every row from a byte, band cells only.
"""

from __future__ import annotations

import os
import tempfile

import numpy as np
from numba import njit, prange
from numba.core import config as _numba_config

LANES = 4
ROW_PAD = 8  # rows of D have T + ROW_PAD entries: index j + 1 is column j, 0 is column -1


def _writable(path) -> bool:
    """numba's own test: the folder can be made and a file written in it."""
    try:
        os.makedirs(path, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
        return True
    except OSError:
        return False


def _user_cache_dir():
    try:
        from numba.misc.appdirs import AppDirs

        return AppDirs(appname="numba", appauthor=False).user_cache_dir
    except Exception:
        return None


def prepare_cache(here: str = os.path.dirname(os.path.abspath(__file__)), config=_numba_config) -> bool:
    """Let numba cache the kernels (False: it cannot) in ``NUMBA_CACHE_DIR``, ``__pycache__`` here or
    numba's user cache when writable, else (unless the user chose a folder) the temporary directory."""
    if config.CACHE_DIR and _writable(config.CACHE_DIR):
        return True
    if _writable(os.path.join(here, "__pycache__")):
        return True
    user = _user_cache_dir()
    if user and _writable(user):
        return True
    if config.CACHE_DIR:
        return False  # the user chose a folder; do not override it
    uid = os.getuid() if hasattr(os, "getuid") else os.environ.get("USERNAME", "user")
    fallback = os.path.join(tempfile.gettempdir(), f"average-actions-numba-{uid}")
    if not _writable(fallback):
        return False
    config.CACHE_DIR = fallback
    os.environ.setdefault("NUMBA_CACHE_DIR", fallback)
    return True


CACHED = prepare_cache()
_OPTS = dict(cache=CACHED, nogil=True, boundscheck=False)


@njit(**_OPTS)
def _frames_last(a, p0, nl):
    """The frames of problems ``p0 .. p0 + nl - 1`` of ``a (1 or P, N, B, 4)`` frame last,
    ``(LANES, B, 4, N)`` (one lane only of a sequence shared by every problem)."""
    out = np.zeros((LANES if a.shape[0] > 1 else 1, a.shape[2], 4, a.shape[1]))
    for w in range(min(nl, out.shape[0])):
        out[w] = a[p0 + w if a.shape[0] > 1 else 0].transpose(1, 2, 0)
    return out


@njit(**_OPTS)
def _row_costs(X, Y, nl, i, a, b, use_abs, prev, C, A):
    """Pass 1 of row ``i`` over columns ``a .. b``: ``C`` local costs, ``A = C + min(diag, up)``."""
    n_ch = X.shape[1]
    n = b - a + 1
    f_ch = float(n_ch)
    for w in range(nl):
        xw = w if X.shape[0] > 1 else 0
        yw = w if Y.shape[0] > 1 else 0
        cw = C[w, a:b + 1]
        aw = A[w, a:b + 1]
        pd = prev[w, a:b + 1]
        pu = prev[w, a + 1:b + 2]
        for c in range(n_ch):
            x0 = X[xw, c, 0, i]
            x1 = X[xw, c, 1, i]
            x2 = X[xw, c, 2, i]
            x3 = X[xw, c, 3, i]
            y0 = Y[yw, c, 0, a:b + 1]
            y1 = Y[yw, c, 1, a:b + 1]
            y2 = Y[yw, c, 2, a:b + 1]
            y3 = Y[yw, c, 3, a:b + 1]
            for k in range(n):
                d = x0 * y0[k] + x1 * y1[k] + x2 * y2[k] + x3 * y3[k]
                d = abs(d) if use_abs else d
                cw[k] = d if c == 0 else cw[k] + d
        for k in range(n):
            ck = f_ch - cw[k]
            cw[k] = ck
            aw[k] = ck + min(pd[k], pu[k])


@njit(**_OPTS)
def _scan(C, A, cur, a, b, low, track):
    """Pass 2: ``cur[j + 1] = D[i, j]`` for ``j = a .. b``, the four lanes interleaved; with
    ``track``, ``low (LANES,)`` gets every lane's least ``D[i, j]`` of the row (else infinity)."""
    n = b - a + 1
    inf = np.inf
    c0 = C[0, a:b + 1]
    c1 = C[1, a:b + 1]
    c2 = C[2, a:b + 1]
    c3 = C[3, a:b + 1]
    a0 = A[0, a:b + 1]
    a1 = A[1, a:b + 1]
    a2 = A[2, a:b + 1]
    a3 = A[3, a:b + 1]
    r0 = cur[0, a + 1:b + 2]
    r1 = cur[1, a + 1:b + 2]
    r2 = cur[2, a + 1:b + 2]
    r3 = cur[3, a + 1:b + 2]
    l0 = inf
    l1 = inf
    l2 = inf
    l3 = inf
    m0 = inf
    m1 = inf
    m2 = inf
    m3 = inf
    for k in range(n):
        l0 = min(a0[k], c0[k] + l0)
        l1 = min(a1[k], c1[k] + l1)
        l2 = min(a2[k], c2[k] + l2)
        l3 = min(a3[k], c3[k] + l3)
        r0[k] = l0
        r1[k] = l1
        r2[k] = l2
        r3[k] = l3
        if track:
            m0 = min(m0, l0)
            m1 = min(m1, l1)
            m2 = min(m2, l2)
            m3 = min(m3, l3)
    low[0] = m0
    low[1] = m1
    low[2] = m2
    low[3] = m3


@njit(**_OPTS)
def _codes(prev, cur, steps, nl, a, b, start):
    """Pass 3: the row's step codes, four to a byte from ``steps[w, start]`` on (up to three
    cells past the row's end fill the last byte, never read back)."""
    nq = (b - a + 4) // 4
    for w in range(nl):
        sw = steps[w, start:start + nq]
        dg = prev[w, a:a + 4 * nq]
        up = prev[w, a + 1:a + 1 + 4 * nq]
        lf = cur[w, a:a + 4 * nq]
        for q in range(nq):
            byte = 0
            for r in range(4):
                k = 4 * q + r
                byte |= ((lf[k] < dg[k]) * 2 + (up[k] < min(dg[k], lf[k]))) << (2 * r)
            sw[q] = np.uint8(byte)


@njit(inline="always", **_OPTS)
def _row(X, Y, nl, i, a, b, use_abs, prev, cur, C, A, low, track):
    """Passes 1 and 2 of row ``i`` over the columns ``a .. b`` (none when ``b < a``; ``low``
    and ``track`` as in :func:`_scan`); column ``a - 1`` of the row is closed (infinite)."""
    for w in range(LANES):
        cur[w, a] = np.inf
    if b >= a:
        _row_costs(X, Y, nl, i, a, b, use_abs, prev, C, A)
        _scan(C, A, cur, a, b, low, track)


@njit(**_OPTS)
def _extend(X, Y, nl, i, j0, hi_i, use_abs, cur, ub):
    """Row ``i`` from column ``j0`` by steps along it, ``D[i, j] = C[i, j] + D[i, j-1]``, while
    some problem's ``D[i, j-1]`` is within its bound; returns the last column computed."""
    n_ch = X.shape[1]
    j = j0
    while j <= hi_i:
        go = False
        for w in range(nl):
            if cur[w, j] <= ub[w]:
                go = True
        if not go:
            break
        for w in range(nl):
            xw = w if X.shape[0] > 1 else 0
            yw = w if Y.shape[0] > 1 else 0
            c = 0.0
            for ch in range(n_ch):
                d = (X[xw, ch, 0, i] * Y[yw, ch, 0, j] + X[xw, ch, 1, i] * Y[yw, ch, 1, j]
                     + X[xw, ch, 2, i] * Y[yw, ch, 2, j] + X[xw, ch, 3, i] * Y[yw, ch, 3, j])
                c += abs(d) if use_abs else d
            cur[w, j + 1] = (float(n_ch) - c) + cur[w, j]
        j += 1
    return j - 1


@njit(**_OPTS)
def _live(cur, nl, a, t, ub):
    """First and last column of ``a .. t`` where some problem's ``D`` is within its bound
    (``(-1, -1)`` for none)."""
    first = -1
    last = -1
    for j in range(a, t + 1):
        for w in range(nl):
            if cur[w, j + 1] <= ub[w]:
                if first < 0:
                    first = j
                last = j
                break
    return first, last


@njit(parallel=True, **_OPTS)
def dtw_kernel(x, y, lo, hi, row_start, use_abs, bounds, limit, use_limit, upper, use_upper, out_cost, paths,
               out_i, out_j, out_v, out_retry):
    """Costs, and with ``paths`` the paths, of the problems of every block ``bounds[k] .. bounds[k+1] - 1``.

    ``x (1 or P, L, B, 4)``, ``y (1 or P, T, B, 4)``; ``lo``, ``hi`` ``(L,)`` the band;
    ``row_start (L + 1,)`` every row's first byte of codes; ``out_cost (P,)`` and ``out_i``,
    ``out_j``, ``out_v`` ``(L + T - 1, P)`` (zeroed) get the costs and paths from the end. A
    problem gets ``+inf`` once a row's least cost exceeds ``limit[p]`` (``use_limit``, costs
    only). With ``use_upper``, rows skip the cells above ``upper (P,)`` (PrunedDTW, Silva and
    Batista 2016: same costs and paths); a cost above it is ``+inf``, and with paths its block is
    marked in ``out_retry``.
    """
    n_x = x.shape[1]
    n_y = y.shape[1]
    for blk in prange(bounds.shape[0] - 1):
        p0 = bounds[blk]
        nl = bounds[blk + 1] - p0
        X = _frames_last(x, p0, nl)
        Y = _frames_last(y, p0, nl)
        prev = np.full((LANES, n_y + ROW_PAD), np.inf)  # row i - 1 (first row -1)
        prev[:, 0] = 0.0  # D(-1, -1) = 0 starts the recursion at (0, 0)
        cur = np.full((LANES, n_y + ROW_PAD), np.inf)  # row i
        C = np.zeros((LANES, n_y + ROW_PAD))  # the passes' local costs and A
        A = np.zeros((LANES, n_y + ROW_PAD))
        ub = np.full(LANES, np.inf)  # the bounds, infinite without use_upper
        if use_upper:
            ub[:nl] = upper[p0:p0 + nl]
        low = np.zeros(LANES)  # every lane's least cost of the row
        steps = np.empty((LANES, row_start[n_x] if paths else 0), np.uint8)
        alive = np.zeros(LANES, np.bool_)
        alive[:nl] = True
        n_alive = nl
        first = 0  # first column of the previous row within a bound (row -1: column -1)
        last = -1  # its last such column
        t = -1  # its last computed column
        for i in range(n_x):
            if use_upper:
                t_prev = t
                # pruned by ub: the previous row's live columns and the next, then steps along the row
                a = max(lo[i], first)
                b = min(hi[i], last + 1)
                _row(X, Y, nl, i, a, b, use_abs, prev, cur, C, A, low, False)
                t = _extend(X, Y, nl, i, max(b + 1, a), hi[i], use_abs, cur, ub)
                for w in range(LANES):
                    cur[w, t + 2] = np.inf
                first, last = _live(cur, nl, a, t, ub)  # -1 for none
                if first < 0:
                    n_alive = 0
                    break
                if paths:
                    # the previous row beyond what it computed is out of every bound: the step
                    # codes of this row's extension read it
                    for w in range(LANES):
                        for j in range(t_prev + 1, min(t + 4, n_y + ROW_PAD - 2)):
                            prev[w, j + 1] = np.inf
                    # codes are packed four to a byte from the band's first column on
                    a4 = lo[i] + ((a - lo[i]) & ~3)
                    _codes(prev, cur, steps, nl, a4, t, row_start[i] + ((a4 - lo[i]) >> 2))
            else:
                _row(X, Y, nl, i, lo[i], hi[i], use_abs, prev, cur, C, A, low, use_limit)
                for w in range(LANES):  # columns past the row that the next row reads are closed
                    for j in range(hi[i] + 1, (hi[i + 1] if i + 1 < n_x else hi[i]) + 1):
                        cur[w, j + 1] = np.inf
                if paths:
                    _codes(prev, cur, steps, nl, lo[i], hi[i], row_start[i])
                for w in range(nl):
                    if use_limit and alive[w] and low[w] > limit[p0 + w]:
                        alive[w] = False
                        n_alive -= 1
            if i == 0:  # column -1 of row -1 is closed once the codes of row 0 are made
                prev[:, 0] = np.inf
            prev, cur = cur, prev
            if n_alive == 0:
                break
        failed = False
        for w in range(nl):
            done = alive[w] and n_alive > 0 and (not use_upper or (t == n_y - 1 and prev[w, n_y] <= ub[w]))
            out_cost[p0 + w] = prev[w, n_y] if done else np.inf
            failed = failed or not done
        if failed and paths:
            out_retry[p0:p0 + nl] = True
        if failed or not paths:
            continue
        for w in range(nl):
            p = p0 + w
            i = n_x - 1
            j = n_y - 1
            s = 0
            while True:
                out_i[s, p] = i
                out_j[s, p] = j
                out_v[s, p] = True
                if i == 0 and j == 0:
                    break
                k = j - lo[i]
                code = (steps[w, row_start[i] + (k >> 2)] >> ((k & 3) * 2)) & 3
                if code != 2:
                    i -= 1
                if (code & 1) == 0:
                    j -= 1
                s += 1


@njit(parallel=True, **_OPTS)
def path_cost_kernel(x, y, path_i, path_j, path_valid, use_abs, out):
    """``out (P,)``: the cost of every problem's path ``(S, P)``; ``x``, ``y`` as in :func:`dtw_kernel`."""
    for p in prange(path_i.shape[1]):
        out[p] = _path_cost(x, y, path_i, path_j, path_valid, use_abs, np.int64(p))


@njit(**_OPTS)
def _path_cost(x, y, path_i, path_j, path_valid, use_abs, p):
    n_ch = x.shape[2]
    px = p if x.shape[0] > 1 else 0
    py = p if y.shape[0] > 1 else 0
    total = 0.0
    for s in range(path_i.shape[0]):
        if not path_valid[s, p]:
            break
        i = path_i[s, p]
        j = path_j[s, p]
        c = 0.0
        for ch in range(n_ch):
            d = (x[px, i, ch, 0] * y[py, j, ch, 0] + x[px, i, ch, 1] * y[py, j, ch, 1]
                 + x[px, i, ch, 2] * y[py, j, ch, 2] + x[px, i, ch, 3] * y[py, j, ch, 3])
            c += abs(d) if use_abs else d
        total += float(n_ch) - c
    return total
