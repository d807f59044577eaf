"""DTW barycenter averaging (DBA) of quaternion sequences (the paper's section 2.2).

Every iteration aligns every take to the current average with DTW, collects for every frame of
the average the take frames aligned to it, and replaces the frame by Markley's average of what
it collected. Two ways to align:

- ``"per-bone"`` (the paper): every bone of every take gets its own warping path;
- ``"whole-body"``: one warping path per take from the cost summed over all bones, so all bones
  of a take share one timing (the motion stays coordinated across the body).

The collection step never loops over frames: the outer products ``q q^T`` of every take frame are
computed once, gathered along all paths at once and summed per average frame with ``bincount``;
the new average is one batched ``eigh``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import dtw as _dtw
from .markley import average_from_matrices, outer_products

MODES = ("per-bone", "whole-body")
INITS = ("medoid", "longest", "first", "random")


@dataclass
class Alignment:
    """All takes aligned to one average.

    ``cost``: ``(K, B)`` per-bone accumulated DTW costs in per-bone mode, or ``(K,)`` whole-body
    costs; ``total``: their sum; ``take``, ``bone`` (``None`` in whole-body mode), ``i`` (average
    frame) and ``j`` (take frame): one entry per step of every warping path.
    """

    cost: np.ndarray
    total: float
    take: np.ndarray
    bone: np.ndarray | None
    i: np.ndarray
    j: np.ndarray


@dataclass
class DBAResult:
    average: np.ndarray  # (L, B, 4)
    root: np.ndarray | None  # (L, 3)
    iterations: int
    converged: bool
    cost_history: list = field(default_factory=list)
    initial_take: int = 0
    best_iteration: int = 0


def _check_mode(mode: str) -> str:
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}; expected one of {', '.join(MODES)}")
    return mode


def align(average, takes, *, mode="per-bone", cost="abs", band=None, should_stop=None,
          chunk_bytes=_dtw.DEFAULT_CHUNK_BYTES) -> Alignment:
    """Align every take ``(K, T, B, 4)`` to ``average`` ``(L, B, 4)``."""
    _check_mode(mode)
    takes = np.asarray(takes, dtype=np.float64)
    average = np.asarray(average, dtype=np.float64)
    n_k, n_t, n_b = takes.shape[:3]
    n_l = average.shape[0]
    if mode == "per-bone":
        # problem p = b * K + k: bone b of take k against bone b of the average
        x = np.broadcast_to(average.transpose(1, 0, 2)[:, None], (n_b, n_k, n_l, 4)).reshape(n_b * n_k, n_l, 4)
        y = takes.transpose(2, 0, 1, 3).reshape(n_b * n_k, n_t, 4)
        res = _dtw.dtw(x, y, cost=cost, band=band, should_stop=should_stop, chunk_bytes=chunk_bytes)
        p, i, j = res.pairs()
        costs = res.cost.reshape(n_b, n_k).T.copy()
        return Alignment(costs, float(costs.sum()), p % n_k, p // n_k, i, j)
    x = np.broadcast_to(average[None], (n_k, n_l, n_b, 4))
    res = _dtw.dtw(x, takes, cost=cost, band=band, should_stop=should_stop, chunk_bytes=chunk_bytes)
    p, i, j = res.pairs()
    return Alignment(res.cost.copy(), float(res.cost.sum()), p, None, i, j)


def _scatter_sum(index, values, size):
    """Sum of the rows of ``values`` ``(n, F)`` per ``index`` in ``[0, size)``: ``(size, F)``."""
    out = np.empty((size, values.shape[1]))
    for f in range(values.shape[1]):
        out[:, f] = np.bincount(index, weights=values[:, f], minlength=size)
    return out


class _Updater:
    """Turns an alignment into the next average; the takes' outer products are computed once."""

    def __init__(self, takes, root_positions=None, root_index=0):
        self.takes = takes
        n_k, n_t, n_b = takes.shape[:3]
        self.shape = (n_k, n_t, n_b)
        self.outer = outer_products(takes).reshape(n_k, n_t, n_b, 16)
        self.root = root_positions
        self.root_index = root_index

    def average(self, al: Alignment, n_l: int, reference=None):
        n_k, n_t, n_b = self.shape
        if al.bone is not None:
            vals = self.outer[al.take, al.j, al.bone]  # (n, 16)
            m = _scatter_sum(al.bone * n_l + al.i, vals, n_b * n_l).reshape(n_b, n_l, 4, 4)
            m = m.transpose(1, 0, 2, 3)
        else:
            vals = self.outer[al.take, al.j].reshape(-1, n_b * 16)
            m = _scatter_sum(al.i, vals, n_l).reshape(n_l, n_b, 4, 4)
        return average_from_matrices(m, reference=reference)

    def root_average(self, al: Alignment, n_l: int):
        if self.root is None:
            return None
        if al.bone is not None:
            sel = al.bone == self.root_index
            take, i, j = al.take[sel], al.i[sel], al.j[sel]
        else:
            take, i, j = al.take, al.i, al.j
        sums = _scatter_sum(i, self.root[take, j], n_l)
        counts = np.bincount(i, minlength=n_l)
        return sums / counts[:, None]


def pairwise_costs(takes, *, mode="per-bone", cost="abs", band=None, should_stop=None,
                   chunk_bytes=_dtw.DEFAULT_CHUNK_BYTES) -> np.ndarray:
    """Symmetric ``(K, K)`` matrix of total DTW costs between takes (summed over bones)."""
    _check_mode(mode)
    takes = np.asarray(takes, dtype=np.float64)
    n_k, n_t, n_b = takes.shape[:3]
    a, b = np.triu_indices(n_k, k=1)
    out = np.zeros((n_k, n_k))
    if a.size == 0:
        return out
    if mode == "per-bone":
        x = takes[a].transpose(0, 2, 1, 3).reshape(-1, n_t, 4)
        y = takes[b].transpose(0, 2, 1, 3).reshape(-1, n_t, 4)
        res = _dtw.dtw(x, y, cost=cost, band=band, return_paths=False, should_stop=should_stop,
                       chunk_bytes=chunk_bytes)
        c = res.cost.reshape(a.size, n_b).sum(axis=1)
    else:
        res = _dtw.dtw(takes[a], takes[b], cost=cost, band=band, return_paths=False,
                       should_stop=should_stop, chunk_bytes=chunk_bytes)
        c = res.cost
    out[a, b] = c
    out[b, a] = c
    return out


def initial_take(takes, init="medoid", *, lengths=None, seed=0, mode="per-bone", cost="abs",
                 band=None, should_stop=None, chunk_bytes=_dtw.DEFAULT_CHUNK_BYTES) -> int:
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
    costs = pairwise_costs(takes, mode=mode, cost=cost, band=band, should_stop=should_stop,
                           chunk_bytes=chunk_bytes)
    return int(np.argmin(costs.sum(axis=1)))


def dba(
    takes,
    *,
    mode: str = "per-bone",
    iterations: int = 100,
    tolerance: float = 1e-5,
    init="medoid",
    lengths=None,
    seed: int = 0,
    band: float | None = None,
    cost: str = "abs",
    root_positions=None,
    root_index: int = 0,
    progress=None,
    should_stop=None,
    chunk_bytes: int = _dtw.DEFAULT_CHUNK_BYTES,
) -> DBAResult:
    """DBA of takes already resampled to one length.

    Parameters
    ----------
    takes : array ``(K, L, B, 4)``
        Unit quaternions, every take's signs continuous along time.
    mode : ``"per-bone"`` or ``"whole-body"``
    iterations : int
        Most updates of the average (the paper runs 100).
    tolerance : float
        Stop when the total DTW cost (all takes, all bones) falls by less than this fraction
        from one iteration to the next (including when it rises); ``0`` runs every iteration.
    init : str or array ``(L, B, 4)``
        ``"medoid"``, ``"longest"``, ``"first"``, ``"random"`` (see :func:`initial_take`), or an
        explicit initial average.
    root_positions : array ``(K, L, 3)``, optional
        Root positions, averaged along the root bone's warping paths (per-bone mode) or the
        shared paths (whole-body mode): the plain mean of the positions aligned to each frame.
    progress : callable ``(iteration, iterations, total_cost)``, optional
    should_stop : callable returning bool, optional; True raises :class:`dtw.Cancelled`.

    Returns
    -------
    DBAResult with the average of the lowest total cost seen (DBA's cost usually falls at every
    iteration but is not guaranteed to), ``cost_history[k]`` the total cost after ``k`` updates.
    """
    _check_mode(mode)
    takes = np.asarray(takes, dtype=np.float64)
    if takes.ndim != 4 or takes.shape[-1] != 4:
        raise ValueError(f"takes must be (K, L, B, 4), got {takes.shape}")
    iterations = int(iterations)
    if iterations < 0:
        raise ValueError(f"iterations must be >= 0, got {iterations}")
    tolerance = float(tolerance)
    if not np.isfinite(tolerance) or tolerance < 0:
        raise ValueError(f"tolerance must be >= 0, got {tolerance}")
    n_l = takes.shape[1]
    kw = dict(mode=mode, cost=cost, band=band, should_stop=should_stop, chunk_bytes=chunk_bytes)
    if isinstance(init, str):
        start = initial_take(takes, init, lengths=lengths, seed=seed, **kw)
        average = takes[start].copy()
    else:
        start = -1
        average = np.asarray(init, dtype=np.float64).copy()
        if average.shape != takes.shape[1:]:
            raise ValueError(f"initial average must be {takes.shape[1:]}, got {average.shape}")
    roots = None if root_positions is None else np.asarray(root_positions, dtype=np.float64)
    updater = _Updater(takes, roots, root_index)
    al = align(average, takes, **kw)
    root = roots[start].copy() if (roots is not None and start >= 0) else updater.root_average(al, n_l)
    history = [al.total]
    best = (al.total, average, root, 0)
    converged = False
    done = 0
    while done < iterations:
        if should_stop is not None and should_stop():
            raise _dtw.Cancelled()
        new_average = updater.average(al, n_l, reference=average)
        new_root = updater.root_average(al, n_l)
        done += 1
        new_al = align(new_average, takes, **kw)
        history.append(new_al.total)
        if progress is not None:
            progress(done, iterations, new_al.total)
        if new_al.total < best[0]:
            best = (new_al.total, new_average, new_root, done)
        previous = al.total
        average, root, al = new_average, new_root, new_al
        if tolerance > 0:
            if previous <= 0 or (previous - new_al.total) < tolerance * previous:
                converged = True
                break
    return DBAResult(best[1], best[2], done, converged, history, start, best[3])
