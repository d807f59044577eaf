"""The take the average starts from (the medoid by default: the take closest to all others)."""

from __future__ import annotations

import numpy as np

from .engine import Engine
from .options import INITS, MODES


def pairwise_costs(takes, *, mode="per-bone", cost="abs", band=None, engine: Engine | None = None) -> np.ndarray:
    """Symmetric ``(K, K)`` matrix of total DTW costs between takes ``(K, T, B, 4)``, summed
    over bones (per-bone mode: every bone aligned on its own)."""
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}; expected one of {', '.join(MODES)}")
    engine = engine or Engine()
    takes = np.asarray(takes, dtype=np.float64)
    n_k, n_t, n_b = takes.shape[:3]
    a, b = np.triu_indices(n_k, k=1)
    out = np.zeros((n_k, n_k))
    if a.size == 0:
        return out
    if mode == "per-bone":
        x = takes[a].transpose(0, 2, 1, 3).reshape(-1, n_t, 4)
        y = takes[b].transpose(0, 2, 1, 3).reshape(-1, n_t, 4)
        res = engine.dtw(x, y, cost=cost, band=band, return_paths=False)
        c = res.cost.reshape(a.size, n_b).sum(axis=1)
    else:
        res = engine.dtw(takes[a], takes[b], cost=cost, band=band, return_paths=False)
        c = res.cost
    out[a, b] = c
    out[b, a] = c
    return out


def initial_take(takes, init="medoid", *, lengths=None, seed=0, mode="per-bone", cost="abs",
                 band=None, engine: Engine | None = None) -> int:
    """Index of the take the average starts from.

    ``medoid``: the take with the least total DTW cost to the others; ``longest``: the take with
    the most original frames (``lengths``; the first of equals); ``first``: take 0; ``random``: a
    take drawn with ``numpy.random.default_rng(seed)``.
    """
    n_k = len(takes)
    if init not in INITS:
        raise ValueError(f"unknown initial average {init!r}; expected one of {', '.join(INITS)}")
    if init == "first" or n_k == 1:
        return 0
    if init == "longest":
        lens = np.asarray(lengths if lengths is not None else [len(t) for t in takes])
        return int(np.argmax(lens))
    if init == "random":
        return int(np.random.default_rng(seed).integers(n_k))
    costs = pairwise_costs(takes, mode=mode, cost=cost, band=band, engine=engine)
    return int(np.argmin(costs.sum(axis=1)))
