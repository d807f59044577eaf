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
from .smoothing import smooth_quaternions

MODES = ("per-bone", "whole-body")
INITS = ("medoid", "longest", "first", "random")
SCHEDULES = ("coarse-to-fine", "plain")
# coarse-to-fine: smoothing windows of the coarse stages as fractions of the length, and the
# share of the iterations each coarse stage gets (the rest run on the takes themselves)
COARSE_FRACTIONS = (1 / 7, 1 / 14, 1 / 28)
COARSE_SHARE = 0.15
COARSE_MAX_WINDOW = 100
_EMPTY = np.zeros(0, dtype=np.intp)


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
    stages: list = field(default_factory=list)  # (smoothing window, iterations); 0 = the takes
    history_window: list = field(default_factory=list)  # smoothing window of every history entry


def _check_mode(mode: str) -> str:
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}; expected one of {', '.join(MODES)}")
    return mode


def align(average, takes, *, mode="per-bone", cost="abs", band=None, should_stop=None,
          chunk_bytes=_dtw.DEFAULT_CHUNK_BYTES, paths=True) -> Alignment:
    """Align every take ``(K, T, B, 4)`` to ``average`` ``(L, B, 4)``.

    With ``paths=False`` only the costs are computed (the path fields are empty).
    """
    _check_mode(mode)
    takes = np.asarray(takes, dtype=np.float64)
    average = np.asarray(average, dtype=np.float64)
    n_k, n_t, n_b = takes.shape[:3]
    n_l = average.shape[0]
    if mode == "per-bone":
        # problem p = b * K + k: bone b of take k against bone b of the average
        x = np.broadcast_to(average.transpose(1, 0, 2)[:, None], (n_b, n_k, n_l, 4)).reshape(n_b * n_k, n_l, 4)
        y = takes.transpose(2, 0, 1, 3).reshape(n_b * n_k, n_t, 4)
        res = _dtw.dtw(x, y, cost=cost, band=band, should_stop=should_stop, chunk_bytes=chunk_bytes,
                       return_paths=paths)
        costs = res.cost.reshape(n_b, n_k).T.copy()
        if not paths:
            return Alignment(costs, float(costs.sum()), _EMPTY, _EMPTY, _EMPTY, _EMPTY)
        p, i, j = res.pairs()
        return Alignment(costs, float(costs.sum()), p % n_k, p // n_k, i, j)
    x = np.broadcast_to(average[None], (n_k, n_l, n_b, 4))
    res = _dtw.dtw(x, takes, cost=cost, band=band, should_stop=should_stop, chunk_bytes=chunk_bytes,
                   return_paths=paths)
    if not paths:
        return Alignment(res.cost.copy(), float(res.cost.sum()), _EMPTY, None, _EMPTY, _EMPTY)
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


def coarse_to_fine_stages(iterations: int, n_frames: int) -> list:
    """The coarse stages ``[(window, iterations), ...]`` of a coarse-to-fine DBA run.

    DBA is a local descent: from a given start, small differences in the first alignments can
    settle in a worse fixed point. Aligning first to Gaussian-smoothed takes (windows of 1/7,
    1/14 and 1/28 of the length, 15 % of the iterations each) removes the fine detail that
    creates those poor fixed points; the remaining iterations then refine on the takes
    themselves. It is a heuristic too: it can also settle in a worse fixed point than plain DBA,
    for example when a fast movement comes out compressed in time. Runs with fewer than 7 iterations, or takes too short for a 3-frame window,
    have no coarse stages.
    """
    per = int(iterations * COARSE_SHARE)
    stages = []
    if per < 1:
        return stages
    for f in COARSE_FRACTIONS:
        w = min(COARSE_MAX_WINDOW, int(round(n_frames * f)))
        if w >= 3:
            stages.append((w, per))
    return stages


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
    schedule: str = "plain",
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
        shared paths (whole-body mode) of the returned average: the plain mean of the positions
        aligned to each frame.
    schedule : ``"plain"`` (default) or ``"coarse-to-fine"``
        ``plain`` is the paper's DBA: every iteration aligns the takes to the average.
        ``coarse-to-fine`` first aligns to Gaussian-smoothed takes for a share of the
        iterations (see :func:`coarse_to_fine_stages`), which reaches lower costs from the same
        start on some motions (e.g. ShoriunRiu_1/mae_geri_right) and higher on others (a fast
        kick snap can come out compressed in time: sample_bvh/). ``cost_history`` entries of a coarse stage are costs against that stage's
        smoothed takes (``history_window`` gives the window of every entry, 0 for the takes
        themselves); the tolerance applies to the last stage, on the takes themselves.
    progress : callable ``(iteration, iterations, total_cost)``, optional
    should_stop : callable returning bool, optional; True raises :class:`dtw.Cancelled`.

    Returns
    -------
    DBAResult with the average of the lowest total cost against the takes seen (DBA's cost
    usually falls at every iteration but is not guaranteed to; every coarse stage's best average
    is measured against the takes too), ``cost_history[k]`` the total cost after ``k`` updates
    and ``best_iteration`` the number of updates that made the returned average.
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
    if schedule not in SCHEDULES:
        raise ValueError(f"unknown DBA schedule {schedule!r}; expected one of {', '.join(SCHEDULES)}")
    roots = None if root_positions is None else np.asarray(root_positions, dtype=np.float64)
    stages = coarse_to_fine_stages(iterations, n_l) if schedule == "coarse-to-fine" else []
    stages.append((0, iterations - sum(n for _, n in stages)))
    al = align(average, takes, **kw)
    history = [al.total]
    history_window = [0]
    best = (al.total, average, None, 0)
    converged = False
    done = 0
    for window, n_iter in stages:
        if n_iter <= 0:
            continue
        if window:
            target = np.stack([smooth_quaternions(t, window) for t in takes])
            target_al = align(average, target, **kw)
            stage_best = (target_al.total, average, None, done)
        else:
            target, target_al = takes, al
        updater = _Updater(target)
        for _ in range(n_iter):
            if should_stop is not None and should_stop():
                raise _dtw.Cancelled()
            new_average = updater.average(target_al, n_l, reference=average)
            producing = target_al  # the alignment the new frames were collected along
            done += 1
            target_al = align(new_average, target, **kw)
            history.append(target_al.total)
            history_window.append(window)
            if progress is not None:
                progress(done, iterations, target_al.total)
            if window:
                if target_al.total < stage_best[0]:
                    stage_best = (target_al.total, new_average, producing, done)
                average = new_average
                continue
            if target_al.total < best[0]:
                best = (target_al.total, new_average, producing, done)
            previous = al.total
            average, al = new_average, target_al
            if tolerance > 0:
                if previous <= 0 or (previous - al.total) < tolerance * previous:
                    converged = True
                    break
        if window:
            # the next stage starts from this stage's best average, measured on the takes
            average = stage_best[1]
            al = align(average, takes, **kw)
            if al.total < best[0]:
                best = (al.total, average, stage_best[2], stage_best[3])
    best_average, producing = best[1], best[2]
    root = None
    if roots is not None:
        # the root's positions are collected along the same alignment as the rotations of the
        # returned average (for an average from a coarse stage: the alignment to the smoothed
        # takes, whose frames are the takes' own frames)
        if best[3] == 0:
            root = roots[start].copy() if start >= 0 else _Updater(takes, roots, root_index).root_average(
                align(best_average, takes, **kw), n_l)
        else:
            root = _Updater(takes, roots, root_index).root_average(producing, n_l)
    return DBAResult(best_average, root, done, converged, history, start, best[3], stages, history_window)
