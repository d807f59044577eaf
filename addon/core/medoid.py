"""The take the average starts from (the medoid by default: the take closest to all others).

The medoid needs the DTW cost of every pair of takes, ``K (K - 1) / 2`` alignments, costs only.
The numpy backend computes them in one batch (the reference). The compiled backend searches
the takes in the order of their diagonal (unwarped) costs: the first one's total is the best so
far; every candidate's known pair costs bound its total from below, and a candidate whose bound
exceeds the best (by a relative ``TIE_MARGIN``) is out. Pairs of two candidates out are skipped,
or abandoned inside the alignment once their cost rules both out. Same take as the batch.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .dtw import resolve_threads
from .engine import Engine
from .options import INITS, MODES

START_FRAMES = 256  # takes longer than this (or more than START_TAKES of them): a cheaper start
START_TAKES = 16
START_CANDIDATES = 3  # ... exact among the takes closest to the others on the shortened takes
SHORT_FRAMES = 128  # about how many frames the shortened takes keep
TIE_MARGIN = 1e-9  # relative: a bound rules a candidate out only beyond this above the best
SEARCH_BATCH_CELLS = 2e6  # cells per thread in one batch of the search (at least 64 problems)


def _engine(engine: Engine | None, backend, threads) -> Engine:
    engine = engine or Engine()
    changes = {} if backend is None else {"backend": backend}
    if threads is not None:
        changes["threads"] = int(threads)
    return dataclasses.replace(engine, **changes) if changes else engine


def _check(takes, mode):
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}; expected one of {', '.join(MODES)}")
    takes = np.asarray(takes, dtype=np.float64)
    if takes.ndim != 4 or takes.shape[-1] != 4:
        raise ValueError(f"takes must be (K, T, B, 4), got {takes.shape}")
    return takes


def _align_pairs(takes, a, b, mode, cost, band, engine, limit=None):
    """Total DTW cost of every pair ``(a[q], b[q])`` (``+inf`` above ``limit[q]``, if given),
    aligned in groups whose frame copies stay within half the engine's ``chunk_bytes``."""
    n_t, n_b = takes.shape[1], takes.shape[2]
    per_pair = 2 * 8 * 4 * n_t * n_b  # the x and y copies of one pair
    group = max(1, int(engine.chunk_bytes // 2 // per_pair))
    per = n_b if mode == "per-bone" else 1
    out = np.empty(a.size)
    for s in range(0, a.size, group):
        e = min(a.size, s + group)
        x, y = takes[a[s:e]], takes[b[s:e]]
        if mode == "per-bone":  # (Q * B, T, 4), pair-major
            x, y = (z.transpose(0, 2, 1, 3).reshape(-1, n_t, 4) for z in (x, y))
        abandon = None if limit is None else np.repeat(limit[s:e], per)
        res = engine.dtw(x, y, cost=cost, band=band, return_paths=False, abandon=abandon,
                         upper=_diagonal_bounds(x, y, cost) if engine.name() == "numba" else None)
        out[s:e] = res.cost.reshape(e - s, -1).sum(axis=1) if mode == "per-bone" else res.cost
    return out


def _diagonal_bounds(x, y, cost):
    """Every problem's cost along the diagonal (takes of one length): an upper bound of its DTW cost."""
    d = np.einsum("...c,...c->...", x, y)
    if cost == "abs":
        np.abs(d, out=d)
    return np.sum(1.0 - d, axis=tuple(range(1, d.ndim)))


def pairwise_costs(takes, *, mode="per-bone", cost="abs", band=None, engine: Engine | None = None,
                   backend: str | None = None, threads: int | None = None) -> np.ndarray:
    """Symmetric ``(K, K)`` matrix of total DTW costs between takes ``(K, T, B, 4)``, summed
    over bones (per-bone mode: every bone aligned on its own).

    ``backend`` and ``threads``, when given, replace the engine's (see :mod:`dtw`).
    """
    takes = _check(takes, mode)
    engine = _engine(engine, backend, threads)
    n_k = takes.shape[0]
    a, b = np.triu_indices(n_k, k=1)
    out = np.zeros((n_k, n_k))
    if a.size == 0:
        return out
    c = _align_pairs(takes, a, b, mode, cost, band, engine)
    out[a, b] = out[b, a] = c
    return out


def diagonal_costs(takes, *, cost="abs") -> np.ndarray:
    """``(K, K)`` costs of matching the takes frame by frame (no warping): every pair's cost
    along the diagonal path, an upper bound of its DTW cost. Takes of equal length."""
    takes = np.asarray(takes, dtype=np.float64)
    return np.stack([_diagonal_bounds(np.broadcast_to(takes[k], takes.shape), takes, cost)
                     for k in range(takes.shape[0])])


def shortlist(takes, count: int, shorten: int, *, mode="per-bone", cost="abs", band=None,
              engine: Engine | None = None) -> np.ndarray:
    """The ``count`` takes of the least total DTW cost to the others on the takes shortened to
    every ``shorten``-th frame, closest first (the first of equals first)."""
    short = np.ascontiguousarray(_check(takes, mode)[:, ::max(1, int(shorten))])
    totals = pairwise_costs(short, mode=mode, cost=cost, band=band, engine=engine or Engine()).sum(axis=1)
    return np.argsort(totals, kind="stable")[:count]


def medoid(takes, *, mode="per-bone", cost="abs", band=None, engine: Engine | None = None,
           backend: str | None = None, threads: int | None = None, stats: dict | None = None,
           candidates=None) -> int:
    """Index of the take with the least total DTW cost to the others (the first of equals).

    ``candidates``: only these takes can be the medoid (the first is tried first). ``stats``
    receives ``pairs``, ``computed`` (aligned, some abandoned part way), ``skipped``, ``abandoned``.
    """
    takes = _check(takes, mode)
    engine = _engine(engine, backend, threads)
    n_k = takes.shape[0]
    n_pairs = n_k * (n_k - 1) // 2
    if n_k <= 2 or (engine.name() != "numba" and candidates is None):
        if stats is not None:
            stats.update(pairs=n_pairs, computed=n_pairs, skipped=0, abandoned=0)
        return 0 if n_k <= 2 else int(np.argmin(pairwise_costs(takes, mode=mode, cost=cost, band=band,
                                                               engine=engine).sum(axis=1)))
    chosen = np.arange(n_k) if candidates is None else np.asarray(candidates, dtype=np.intp).ravel()
    if engine.name() != "numba":
        rows = np.sort(chosen)
        a = np.repeat(rows, n_k - 1)
        b = np.concatenate([np.delete(np.arange(n_k), r) for r in rows])
        full = np.zeros((rows.size, n_k))  # the rows of the pairwise matrix, summed as it is
        full[np.repeat(np.arange(rows.size), n_k - 1), b] = _align_pairs(
            takes, np.minimum(a, b), np.maximum(a, b), mode, cost, band, engine)
        if stats is not None:
            computed = rows.size * (n_k - 1) - rows.size * (rows.size - 1) // 2
            stats.update(pairs=n_pairs, computed=computed, skipped=0, abandoned=0)
        return int(rows[np.argmin(full.sum(axis=1))])
    n_t, n_b = takes.shape[1], takes.shape[2]
    per_pair = n_b if mode == "per-bone" else 1
    matrix = np.full((n_k, n_k), np.nan)
    np.fill_diagonal(matrix, 0.0)
    if candidates is None:
        order = np.argsort(diagonal_costs(takes, cost=cost).sum(axis=1), kind="stable")
    else:
        order = np.concatenate([chosen, np.setdiff1d(np.arange(n_k), chosen)])
    first = int(order[0])
    others = np.array([k for k in range(n_k) if k != first])
    # 1. the first candidate against everybody, in full: the first best total
    lo = np.minimum(first, others)
    hi = np.maximum(first, others)  # pairs are always aligned lower take first, as the batch does
    c = _align_pairs(takes, lo, hi, mode, cost, band, engine)
    matrix[lo, hi] = matrix[hi, lo] = c
    best_k, best = first, float(matrix[first].sum())
    bound = matrix[:, first].copy()
    known = np.ones(n_k, dtype=np.intp)  # pairs known exactly, per candidate
    known[first] = n_k - 1
    dead = np.zeros(n_k, dtype=bool)
    dead[order[len(chosen):]] = True  # not candidates
    # 2. the other pairs, candidate by candidate in the order of step 1, in batches
    rank = np.empty(n_k, dtype=np.intp)
    rank[order] = np.arange(n_k)
    rest = [(int(u), int(v)) for i, u in enumerate(order[1:], 1) for v in order[i + 1:]]
    cells_per_problem = float(n_t) * n_t * (n_b if mode == "whole-body" else 1)
    batch = max(1, int(-(-max(64, SEARCH_BATCH_CELLS * resolve_threads(engine.threads) / cells_per_problem) // per_pair)))
    computed, skipped, abandoned = others.size, 0, 0

    def margin():
        return best + TIE_MARGIN * abs(best)

    pos = 0
    while pos < len(rest):
        engine.check()
        todo = []
        while pos < len(rest) and len(todo) < batch:
            u, v = rest[pos]
            pos += 1
            if dead[u] and dead[v]:
                skipped += 1
                continue
            todo.append((min(u, v), max(u, v)))
        if not todo:
            break
        a, b = np.array(todo).T
        # a pair may stop once its cost alone rules out both of its takes (those still in the race)
        limit = margin() - np.minimum(np.where(dead[a], np.inf, bound[a]), np.where(dead[b], np.inf, bound[b]))
        c = _align_pairs(takes, a, b, mode, cost, band, engine, limit)
        computed += a.size
        for q in range(a.size):
            u, v = int(a[q]), int(b[q])
            if not np.isfinite(c[q]):
                abandoned += 1
                dead[u] = dead[v] = True  # its cost exceeds what either could still afford
                continue
            matrix[u, v] = matrix[v, u] = c[q]
            bound[u] += c[q]
            bound[v] += c[q]
            known[u] += 1
            known[v] += 1
        dead |= bound > margin()
        for k in sorted({int(k) for pair in todo for k in pair}, key=lambda k: rank[k]):
            total = float(matrix[k].sum())
            if not dead[k] and known[k] == n_k - 1 and (total < best or (total == best and k < best_k)):
                best_k, best = k, total
        dead |= bound > margin()
    if stats is not None:
        stats.update(pairs=n_pairs, computed=computed, skipped=skipped, abandoned=abandoned)
    return int(best_k)


def initial_take(takes, init="medoid", *, lengths=None, seed=0, mode="per-bone", cost="abs",
                 band=None, engine: Engine | None = None, backend: str | None = None,
                 threads: int | None = None, start_band: float | None = None) -> int:
    """Index of the take the average starts from.

    ``medoid``: :func:`medoid` (many or long takes: among the :func:`shortlist` of
    ``START_CANDIDATES``); ``longest``: most ``lengths``; ``first``: take 0; ``random``:
    ``numpy.random.default_rng(seed)``. ``start_band``: the band of the medoid search only.
    """
    n_k = len(takes)
    if init not in INITS:
        raise ValueError(f"unknown initial average {init!r}; expected one of {', '.join(INITS)}")
    if init == "first" or n_k == 1:
        return 0
    if init == "longest":
        return int(np.argmax(lengths if lengths is not None else [len(t) for t in takes]))
    if init == "random":
        return int(np.random.default_rng(seed).integers(n_k))
    band = band if start_band is None else start_band
    engine = _engine(engine, backend, threads)
    takes = _check(takes, mode)
    candidates = None
    n_t = takes.shape[1]
    if n_k > START_CANDIDATES and (n_t > START_FRAMES or n_k > START_TAKES):
        candidates = shortlist(takes, START_CANDIDATES, max(1, n_t // SHORT_FRAMES), mode=mode, cost=cost,
                               band=band, engine=engine)
    return medoid(takes, mode=mode, cost=cost, band=band, engine=engine, candidates=candidates)
