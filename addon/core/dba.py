"""DTW barycenter averaging (DBA) of quaternion sequences (the paper's section 2.2).

Every round aligns every take to the average with DTW (``"per-bone"``: a warping path per bone,
the paper; ``"whole-body"``: one path per take from the cost summed over the bones) and replaces
every frame of the average by Markley's average of the take frames aligned to it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from . import dtw as _dtw
from .engine import Engine
from .euclidean import ROUNDS as EUCLIDEAN_ROUNDS, euclidean_dba
from .markley import average_from_matrices, outer_products, scatter_sum
from .medoid import diagonal_costs, initial_take, pairwise_costs  # noqa: F401  (pairwise_costs: public here too)
from .options import MODES, AverageOptions
from .progress import ProgressEvent, emit
from .schedules import carry_up, coarse_to_fine_stages, level_factors  # noqa: F401  (public here too)
from .smoothing import smooth_quaternions
from .timebase import at_times, slerp

AUTO_STARTS = 10  # the most starts --starts auto tries
STEP_GROWTH = 1.3  # a bone's update step grows by this factor every round its fit improves
ROUNDING = 1e-14  # an update moving no quaternion component of a bone further is rounding
_EMPTY = np.zeros(0, dtype=np.intp)


class Alignment:
    """All takes aligned to one average.

    ``cost``: ``(K, B)`` per-bone or ``(K,)`` whole-body DTW costs; ``total``: their sum;
    ``take``, ``bone`` (``None`` whole-body), ``i`` (average frame), ``j`` (take frame): one entry
    per path step, unpacked on first use from ``paths`` (:class:`dtw.DTWResult`, problem
    ``b * K + k`` per bone). ``cells``: frame pairs times bones computed (0 for reused ones).
    """

    def __init__(self, cost, total, take=None, bone=None, i=None, j=None, *, paths=None, per_bone=False,
                 cells=0):
        self.cost = cost
        self.cells = int(cells)
        self.total = total
        self.paths = paths
        self.per_bone = per_bone if paths is not None else bone is not None
        self._pairs = None if paths is not None else (take, bone, i, j)

    def _unpacked(self):
        if self._pairs is None:
            p, i, j = self.paths.pairs()
            n_k = self.cost.shape[0]
            self._pairs = (p % n_k, p // n_k, i, j) if self.per_bone else (p, None, i, j)
        return self._pairs

    take = property(lambda self: self._unpacked()[0])
    bone = property(lambda self: self._unpacked()[1])
    i = property(lambda self: self._unpacked()[2])
    j = property(lambda self: self._unpacked()[3])


@dataclass
class DBAResult:
    average: np.ndarray  # (L, B, 4)
    positions: np.ndarray | None  # (L, P, 3) the position joints' translations
    iterations: int
    converged: bool
    cost_history: list = field(default_factory=list)
    initial_take: int = 0
    best_iteration: int = 0
    stages: list = field(default_factory=list)  # (smoothing window, iterations); 0 = the takes
    history_window: list = field(default_factory=list)  # smoothing window of every history entry
    position_joints: list = field(default_factory=list)  # bone index of every position column
    stop_reason: str = "iterations"  # "tolerance", "unchanged" (a fixed point), "cycle", "iterations"
    start_seconds: float = 0.0  # choosing the starting take (the medoid search)
    cells: int = 0  # work of the rounds: frame pairs x bones aligned (see Alignment.cells)
    levels: list = field(default_factory=list)  # (shortening factor, rounds) of the coarse levels
    alignment: Alignment | None = None  # of ``average`` to the takes (None: several runs combined)
    runs: int = 1  # the runs combined (several starts or schedules)


def align(average, takes, *, mode="per-bone", cost="abs", band=None, engine: Engine | None = None,
          paths=True, previous: Alignment | None = None, unchanged=None) -> Alignment:
    """Align every take ``(K, T, B, 4)`` to ``average`` ``(L, B, 4)``.

    ``paths=False``: costs only. ``previous``: last round's alignment of the same takes and mode;
    its paths' costs bound the new ones (the compiled backend skips cells, same results).
    ``unchanged`` ``(B,)`` (per-bone, with ``previous``): bones whose average is the one
    ``previous`` aligned to; their costs and paths are reused.
    """
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}; expected one of {', '.join(MODES)}")
    engine = engine or Engine()
    takes = np.asarray(takes, dtype=np.float64)
    average = np.asarray(average, dtype=np.float64)
    n_k, n_t, n_b = takes.shape[:3]
    n_l = average.shape[0]
    cells = n_k * n_b * n_l * n_t
    if mode == "per-bone" and paths and previous is not None and previous.paths is not None \
            and unchanged is not None and np.any(unchanged):
        return _align_changed(average, takes, np.asarray(unchanged, dtype=bool), cost, band, engine, previous)
    per_bone = mode == "per-bone"
    if per_bone:
        # problem p = b * K + k: bone b of take k against bone b of the average
        x = np.broadcast_to(average.transpose(1, 0, 2)[:, None], (n_b, n_k, n_l, 4)).reshape(n_b * n_k, n_l, 4)
        y = takes.transpose(2, 0, 1, 3).reshape(n_b * n_k, n_t, 4)
    else:
        x, y = np.broadcast_to(average[None], (n_k, n_l, n_b, 4)), takes
    res = engine.dtw(x, y, cost=cost, band=band, return_paths=paths, upper=_bounds(x, y, previous, cost, engine))
    costs = res.cost.reshape(n_b, n_k).T.copy() if per_bone else res.cost.copy()
    if not paths:
        return Alignment(costs, float(costs.sum()), _EMPTY, _EMPTY if per_bone else None, _EMPTY, _EMPTY, cells=cells)
    return Alignment(costs, float(costs.sum()), paths=res, per_bone=per_bone, cells=cells)


def _align_changed(average, takes, unchanged, cost, band, engine, previous: Alignment) -> Alignment:
    """Per-bone :func:`align` of the bones not ``unchanged``; the others are ``previous``'s."""
    n_k = takes.shape[0]
    changed = np.flatnonzero(~unchanged)
    old = previous.paths
    costs = previous.cost.copy()
    path_i, path_j, path_valid = old.path_i.copy(), old.path_j.copy(), old.path_valid.copy()
    cells = 0
    if changed.size:
        sub_prev = Alignment(previous.cost[:, changed], 0.0, paths=_dtw.DTWResult(
            old.cost.reshape(-1, n_k)[changed].ravel(),
            *(a.reshape(a.shape[0], -1, n_k)[:, changed].reshape(a.shape[0], -1)
              for a in (old.path_i, old.path_j, old.path_valid))), per_bone=True)
        sub = align(average[:, changed], takes[:, :, changed], mode="per-bone", cost=cost, band=band,
                    engine=engine, previous=sub_prev)
        costs[:, changed] = sub.cost
        cells = sub.cells
        cols = (changed[:, None] * n_k + np.arange(n_k)[None]).ravel()
        path_i[:, cols], path_j[:, cols], path_valid[:, cols] = (sub.paths.path_i, sub.paths.path_j,
                                                                  sub.paths.path_valid)
    res = _dtw.DTWResult(costs.T.ravel().copy(), path_i, path_j, path_valid)
    return Alignment(costs, float(costs.sum()), paths=res, per_bone=True, cells=cells)


def _bounds(x, y, previous: Alignment | None, cost: str, engine: Engine):
    """Upper bounds on the DTW costs of ``x`` and ``y``: the costs of ``previous``'s paths."""
    if previous is None or previous.paths is None or engine.name() != "numba":
        return None
    if previous.paths.path_i.shape != (x.shape[1] + y.shape[1] - 1, x.shape[0]):
        return None
    return engine.path_costs(x, y, previous.paths, cost=cost)


def pair_weights(al: Alignment, n_l: int, n_k: int, weighting: str) -> np.ndarray | None:
    """Weight of every aligned pair of ``al``: None for ``"per-pair"`` (all 1, the paper), for
    ``"per-take"`` one over the frames of the same take (and bone) aligned to the same frame."""
    if weighting == "per-pair":
        return None
    key = al.take * n_l + al.i
    size = n_k * n_l
    if al.bone is not None:
        key = key + al.bone * size
        size *= int(al.bone.max()) + 1 if al.bone.size else 1
    counts = np.bincount(key, minlength=size)
    return 1.0 / counts[key]


class _Updater:
    """Turns an alignment into the next average (:mod:`dba_kernels` under numba, else numpy)."""

    def __init__(self, takes, positions=None, position_joints=(), weighting="per-pair", engine=None):
        self.takes = takes
        self.shape = takes.shape[:3]  # (K, T, B)
        self._outer = None
        self.positions = positions  # (K, T, P, 3) or None
        self.position_joints = list(position_joints)
        self.weighting = weighting
        self.engine = engine or Engine()

    @property
    def outer(self):
        if self._outer is None:
            self._outer = outer_products(self.takes).reshape(*self.shape, 16)
        return self._outer

    def average(self, al: Alignment, n_l: int, reference=None):
        n_k, n_t, n_b = self.shape
        kernels = self.engine.update_kernels() if al.paths is not None else None
        if kernels is not None:
            out = np.empty((n_l, n_b, 4))
            use_ref = reference is not None
            ref = np.ascontiguousarray(reference, dtype=np.float64) if use_ref else out
            with _dtw.numba_threads(self.engine.thread_count()):
                kernels.update_kernel(np.ascontiguousarray(self.takes, dtype=np.float64), al.paths.path_i,
                                      al.paths.path_j, al.paths.path_valid, n_l, al.per_bone,
                                      self.weighting == "per-take", ref, use_ref, out)
            return out
        w = pair_weights(al, n_l, n_k, self.weighting)
        if al.bone is not None:
            vals = self.outer[al.take, al.j, al.bone]  # (n, 16)
            if w is not None:
                vals = vals * w[:, None]
            m = scatter_sum(al.bone * n_l + al.i, vals, n_b * n_l).reshape(n_b, n_l, 4, 4)
            m = m.transpose(1, 0, 2, 3)
        else:
            vals = self.outer[al.take, al.j].reshape(-1, n_b * 16)
            if w is not None:
                vals = vals * w[:, None]
            m = scatter_sum(al.i, vals, n_l).reshape(n_l, n_b, 4, 4)
        return average_from_matrices(m, reference=reference)

    def position_average(self, al: Alignment, n_l: int):
        """``(L, P, 3)``: every position joint's mean along its bone's (or the shared) paths."""
        if self.positions is None:
            return None
        n_k = self.shape[0]
        out = np.empty((n_l, len(self.position_joints), 3))
        for c, joint in enumerate(self.position_joints):
            if al.bone is not None:
                sel = al.bone == joint
                take, i, j = al.take[sel], al.i[sel], al.j[sel]
            else:
                take, i, j = al.take, al.i, al.j
            w = pair_weights(Alignment(al.cost, al.total, take, None, i, j), n_l, n_k, self.weighting)
            if w is None:
                w = np.ones(len(i))
            sums = scatter_sum(i, self.positions[take, j, c] * w[:, None], n_l)
            total = np.bincount(i, weights=w, minlength=n_l)
            out[:, c] = sums / total[:, None]
        return out


@dataclass
class _Best:
    """The lowest-cost average seen, the alignment that produced it (None: the start), its rounds,
    and its own alignment to the takes (``aligned``; None in a coarse stage)."""

    total: float
    average: np.ndarray
    producing: Alignment | None
    rounds: int
    aligned: Alignment | None = None


def _stepped(average, update, step) -> np.ndarray:
    """Every frame of ``average`` ``(L, B, 4)`` moved ``step`` (a number or one per bone ``(B,)``)
    times as far as ``update`` moves it, along the same arc (over-relaxation); frames the update
    leaves stay bit for bit."""
    out = slerp(average, update, np.broadcast_to(np.asarray(step, dtype=np.float64), update.shape[:-1]))
    same = np.all(update == average, axis=-1)
    out[same] = average[same]
    return out


def start_takes(takes, first: int, count: int, cost: str = "abs") -> list:
    """``count`` starting takes: ``first``, then those of least diagonal (unwarped) cost to the others."""
    if count <= 1 or len(takes) < 2:
        return [first]
    order = np.argsort(diagonal_costs(takes, cost=cost).sum(axis=1), kind="stable")
    return [first] + [int(k) for k in order if int(k) != first][:count - 1]


def _best_of_runs(takes, opts, *, lengths, positions, position_joints, initial_average, progress,
                  engine, take_names=None, smoothing=0) -> DBAResult:
    """DBA from ``opts.starts`` starts (auto: within ``opts.budget``, the second run from the first
    start's Euclidean barycenter, :mod:`euclidean`), each with ``opts.schedule`` or both schedules
    (``"best"``; auto: ``opts.schedule`` first); per-bone mode keeps every bone's least-cost run,
    every run put on the first run's timeline first (bones from several starts would keep their
    starts' timings), whole-body the best run, the costs those of the averages smoothed by
    ``smoothing`` frames (the result's). The history and the stop are the first run's, then the
    combination's cost."""
    takes = np.asarray(takes, dtype=np.float64)
    auto = opts.starts is None
    schedules = ("plain", "coarse-to-fine") if opts.schedule == "best" or auto else (opts.schedule,)
    if auto and opts.schedule == "coarse-to-fine":
        schedules = schedules[::-1]
    n_starts = min(AUTO_STARTS, len(takes)) if auto else max(1, int(opts.starts))
    n_runs = len(schedules) * n_starts if not auto else int(np.ceil(1 + opts.budget))

    def run(k, schedule, init, iterations):
        lo, hi = min(k, n_runs - 1) / n_runs, min(k + 1, n_runs) / n_runs

        def relay(event):
            if progress is not None and event.stage == "average":
                progress(ProgressEvent(event.stage, lo + (hi - lo) * event.fraction,
                                       f"run {k + 1}{'' if auto else f' of {n_runs}'} ({schedule}): "
                                       f"{event.message}", event.step, event.steps, event.cost))
            elif progress is not None:
                progress(event)
        return dba(takes, opts.replace(schedule=schedule, starts=1, iterations=iterations),
                   lengths=lengths, positions=positions, position_joints=position_joints,
                   initial_average=init, progress=relay, engine=engine, take_names=take_names)

    runs = [run(0, schedules[0], initial_average, opts.iterations)]
    first = runs[0].initial_take
    starts = [first] + (start_takes(takes, first, n_starts, opts.cost)[1:] if first >= 0 else [])
    # automatic starts: the further runs share opts.budget times the first run's work, each
    # stopped after the rounds that still fit (work in aligned cells: the same on every machine)
    left = opts.budget * runs[0].cells
    n_k, n_l, n_b = takes.shape[:3]
    round_cells = n_k * n_l * n_l * n_b * (1 + sum(1 / f ** 2 for f in level_factors(opts.levels, n_l)))
    first_average = initial_average if first < 0 else takes[first]
    # auto: first the first start's Euclidean barycenter (tslearn's DBA), then the other starts
    later = ([("euclidean", "plain")] if auto else []) + [(s, sched) for s in range(len(starts))
                                                          for sched in schedules][1:]
    for s_index, sched in later:  # after the first
        rounds = int(opts.iterations)
        if auto:  # the first alignment, then rounds (after the Euclidean ones)
            rounds = min(rounds, int(left // round_cells) - 1 - (EUCLIDEAN_ROUNDS if s_index == "euclidean" else 0))
            if rounds < 1 and s_index == "euclidean":
                continue  # a start from a take may still fit
            if rounds < 1:
                break
        if s_index == "euclidean":
            emit(progress, "average", 1 / n_runs, f"run {len(runs) + 1}: Euclidean barycenter")
            init, cells = euclidean_dba(takes, first_average, EUCLIDEAN_ROUNDS, mode=opts.mode, band=opts.band,
                                        engine=engine)
            runs.append(run(len(runs), sched, init, rounds))
            runs[-1].cells += cells
        else:
            init = first_average if s_index == 0 else takes[starts[s_index]]
            runs.append(run(len(runs), sched, init, rounds))
        left -= runs[-1].cells
    kw = dict(cost=opts.cost, band=opts.band, engine=engine)
    head = runs[0]
    if opts.mode == "per-bone":
        # every run's average on the first run's timeline, so that bones picked from several
        # runs stay in step; then every bone keeps its least-cost run (the first of equals)
        moved = [(head.average, head.positions)] + [
            at_times(r.average, _timeline(head.average, r.average, opts.cost, engine), r.positions) for r in runs[1:]]
        averages = np.stack([q for q, _p in moved])
        costs = np.stack([align(_smoothed(a, smoothing), takes, mode="per-bone", paths=False, **kw).cost.sum(axis=0)
                          for a in averages])  # (R, B)
        pick = np.argmin(costs, axis=0)
        bones = np.arange(pick.size)
        average = averages[pick, :, bones].transpose(1, 0, 2)
        pos = None
        if head.positions is not None:
            cols = np.array([int(pick[j]) for j in head.position_joints], dtype=np.intp)
            pos = np.stack([p for _q, p in moved])[cols, :, np.arange(cols.size)].transpose(1, 0, 2)
        total = float(costs[pick, bones].sum())
    else:
        totals = [align(_smoothed(r.average, smoothing), takes, mode="whole-body", paths=False, **kw).total
                  for r in runs]
        chosen = runs[int(np.argmin(totals))]
        average, pos, total = chosen.average, chosen.positions, float(min(totals))
    if smoothing:  # the history's costs are of unsmoothed averages
        total = align(average, takes, mode=opts.mode, paths=False, **kw).total
    history = list(head.cost_history) + [total]
    return DBAResult(average, pos, sum(r.iterations for r in runs), head.converged,
                     history, head.initial_take, head.best_iteration, [st for r in runs for st in r.stages],
                     list(head.history_window) + [0], head.position_joints, head.stop_reason,
                     head.start_seconds, sum(r.cells for r in runs), head.levels, runs=len(runs))


def _smoothed(average, window: int):
    """``average`` as the result reports it: smoothed over ``window`` frames (0: as it is)."""
    return smooth_quaternions(average, window) if window else average


def _timeline(lead, average, cost: str, engine: Engine) -> np.ndarray:
    """``(L,)`` the time (a fractional frame) of ``average`` ``(L, B, 4)`` at every frame of
    ``lead``: the mean of the frames a whole-body alignment of the two gives it."""
    i, j = engine.dtw(lead[None], average[None], cost=cost).paths()[0].T
    return np.bincount(i, weights=j, minlength=len(lead)) / np.bincount(i, minlength=len(lead))


def _start(takes, opts, lengths, progress, kw, take_names=None):
    """``(index, seconds)``: the starting take by ``opts.init`` and the time its search took
    (the progress names it by ``take_names``, else by its number from 1)."""
    emit(progress, "start", 0.0, f"comparing {len(takes)} takes" if opts.init == "medoid" else "")
    t0 = time.perf_counter()
    start = initial_take(takes, opts.init, lengths=lengths, seed=opts.seed, **kw)
    seconds = time.perf_counter() - t0
    emit(progress, "start", 1.0, f"take {start + 1}" if take_names is None else str(take_names[start]))
    return start, seconds


def _by_levels(takes, opts, *, lengths, positions, position_joints, initial_average, progress,
               engine, take_names=None) -> DBAResult:
    """DBA on the takes at every 4th, then 2nd frame (``opts.levels`` levels with full length),
    each starting from the one before's average carried up; the result is the full-length one's."""
    takes = np.asarray(takes, dtype=np.float64)
    kw = dict(mode=opts.mode, cost=opts.cost, band=opts.band, engine=engine)
    factors = level_factors(opts.levels, takes.shape[1])
    plain = opts.replace(levels=1)
    start, start_seconds = -1, 0.0
    if initial_average is None:  # the medoid of the takes the first rounds align
        start, start_seconds = _start(takes[:, ::factors[0]] if factors else takes, opts, lengths, progress, kw,
                                      take_names)
        initial_average = takes[start]
    average = np.asarray(initial_average, dtype=np.float64)
    if average.shape != takes.shape[1:]:
        raise ValueError(f"initial average must be {takes.shape[1:]}, got {average.shape}")
    average = average[::factors[0]] if factors else average
    weights = [1.0 / f ** 2 for f in factors] + [1.0]
    edges = np.concatenate([[0.0], np.cumsum(weights) / sum(weights)])
    done, cells = [], 0

    def relay(level):
        def forward(event):
            if progress is not None and event.stage == "average":
                lo, hi = edges[level], edges[level + 1]
                f = factors[level] if level < len(factors) else 1
                note = f"1/{f} of the frames: " if f > 1 else ""
                progress(ProgressEvent(event.stage, lo + (hi - lo) * event.fraction, note + event.message,
                                       event.step, event.steps, event.cost))
        return forward

    for level, f in enumerate(factors):
        res = dba(takes[:, ::f], plain, initial_average=average, progress=relay(level), engine=engine)
        done.append((f, res.iterations))
        cells += res.cells
        average = carry_up(res.average, -(-takes.shape[1] // (f // 2)), 2)
    res = dba(takes, plain, lengths=lengths, positions=positions, position_joints=position_joints,
              initial_average=average, progress=relay(len(factors)), engine=engine)
    res.initial_take, res.start_seconds, res.cells, res.levels = start, start_seconds, res.cells + cells, done
    return res


def dba(
    takes,
    options: AverageOptions | None = None,
    *,
    lengths=None,
    positions=None,
    position_joints=(),
    initial_average=None,
    progress=None,
    engine: Engine | None = None,
    take_names=None,
    smoothing: int = 0,
    **settings,
) -> DBAResult:
    """DBA of takes already resampled to one length.

    Parameters
    ----------
    takes : array ``(K, L, B, 4)``
        Unit quaternions, every take's signs continuous along time.
    options : AverageOptions, optional
        Stops after ``iterations`` rounds or a relative fall of the total cost below ``tolerance``.
    lengths : list of int, optional
        Every take's original length (for ``init="longest"``).
    positions, position_joints : array ``(K, L, P, 3)``, list of ``P`` bone indices, optional
        Translations of those joints, averaged along the paths.
    initial_average : array ``(L, B, 4)``, optional
        An explicit start instead of ``options.init``.
    progress : callable, optional
        Receives :class:`progress.ProgressEvent` objects (stages ``start`` and ``average``).
    engine : Engine, optional
        Backend, threads, memory and cancellation of the alignments.
    take_names : list of str, optional
        The takes' names, for the progress message naming the start.
    smoothing : int, optional
        Frames of the smoothing the result gets afterwards: several runs (starts, schedules) are
        compared smoothed by it, as the result's distances are measured (0: unsmoothed).
    **settings
        Fields of :class:`options.AverageOptions` overriding ``options`` (``iterations=12``).

    Returns
    -------
    DBAResult
        The average of least total cost seen; ``cost_history[k]``: the cost after ``k`` updates
        (coarse stages: against their smoothed takes, ``history_window``).
    """
    opts = (options or AverageOptions()).replace(**settings).validated()
    engine = engine or Engine()
    if opts.schedule == "best" or opts.starts is None or opts.starts > 1:
        return _best_of_runs(takes, opts, lengths=lengths, positions=positions,
                             position_joints=position_joints, initial_average=initial_average,
                             progress=progress, engine=engine, take_names=take_names, smoothing=smoothing)
    if opts.levels > 1:
        return _by_levels(takes, opts, lengths=lengths, positions=positions, position_joints=position_joints,
                          initial_average=initial_average, progress=progress, engine=engine, take_names=take_names)
    mode, iterations, tolerance = opts.mode, int(opts.iterations), float(opts.tolerance)
    takes = np.asarray(takes, dtype=np.float64)
    if takes.ndim != 4 or takes.shape[-1] != 4:
        raise ValueError(f"takes must be (K, L, B, 4), got {takes.shape}")
    n_l = takes.shape[1]
    kw = dict(mode=mode, cost=opts.cost, band=opts.band, engine=engine)
    if initial_average is None:
        start, start_seconds = _start(takes, opts, lengths, progress, kw, take_names)
        average = takes[start].copy()
    else:
        start, start_seconds = -1, 0.0
        average = np.asarray(initial_average, dtype=np.float64).copy()
        if average.shape != takes.shape[1:]:
            raise ValueError(f"initial average must be {takes.shape[1:]}, got {average.shape}")
    pos = None if positions is None else np.asarray(positions, dtype=np.float64)
    position_joints = list(position_joints)
    if pos is not None and (pos.ndim != 4 or pos.shape[:2] != takes.shape[:2] or pos.shape[2] != len(position_joints)):
        raise ValueError(f"positions must be (K, L, {len(position_joints)}, 3), got {pos.shape}")
    stages = coarse_to_fine_stages(iterations, n_l) if opts.schedule == "coarse-to-fine" else []
    stages.append((0, iterations - sum(n for _, n in stages)))
    al = align(average, takes, **kw)
    cells = al.cells
    history = [al.total]
    history_window = [0]
    best = _Best(al.total, average, None, 0, al)
    converged = False
    stop_reason = "iterations"
    done = 0
    settle = bool(opts.settle) and mode == "per-bone" and tolerance > 0  # tolerance 0: every round
    settled = np.zeros(takes.shape[2], dtype=bool)  # bones that keep their average and alignment
    # every bone's update step (over-relaxation): 1 (the paper's update) at first and after a
    # round its cost rose, growing by STEP_GROWTH, up to opts.step, every round its cost fell
    steps = np.ones(takes.shape[2])
    for window, n_iter in stages:
        if n_iter <= 0:
            continue
        if window:
            target = np.stack([smooth_quaternions(t, window) for t in takes])
            target_al = align(average, target, **kw)
            stage_best = _Best(target_al.total, average, None, done)
        else:
            target, target_al = takes, al
        updater = _Updater(target, weighting=opts.weighting, engine=engine)
        for _ in range(n_iter):
            engine.check()
            new_average = updater.average(target_al, n_l, reference=average)
            if np.any(steps != 1.0):
                new_average = _stepped(average, new_average, steps)
            if settled.any():
                new_average[:, settled] = average[:, settled]
            producing = target_al  # the alignment the new frames were collected along
            done += 1
            # bones moved by rounding only (the backends round differently) keep their alignment
            unchanged = np.all(np.abs(new_average - average) <= ROUNDING, axis=(0, 2)) if mode == "per-bone" else None
            target_al = align(new_average, target, previous=producing, unchanged=unchanged, **kw)
            cells += target_al.cells
            old, new = producing.cost.sum(axis=0), target_al.cost.sum(axis=0)  # per bone (whole body: total)
            fell_back = (new > old) & (steps != 1.0)  # overshot: the plain update from here, no stop
            steps = np.where(new < old, np.minimum(steps * STEP_GROWTH, opts.step), 1.0)
            history.append(target_al.total)
            history_window.append(window)
            emit(progress, "average", done / max(iterations, 1), f"round {done} of {iterations}",
                 step=done, steps=iterations, cost=target_al.total)
            if window:
                if target_al.total < stage_best.total:
                    stage_best = _Best(target_al.total, new_average, producing, done)
                average = new_average
                continue
            if target_al.total < best.total:
                best = _Best(target_al.total, new_average, producing, done, target_al)
            previous = al.total
            average, al = new_average, target_al
            scale = max(abs(previous), 1e-300)
            if abs(previous - al.total) <= 1e-12 * scale:
                converged, stop_reason = True, "unchanged"  # a fixed point: more rounds cannot help
                break
            if len(history) >= 3 and abs(history[-3] - al.total) <= 1e-12 * scale:
                # the alignments alternate between two assignments: more rounds cannot help
                converged, stop_reason = True, "cycle"
                break
            if tolerance > 0 and not fell_back.any() and (previous <= 0 or (previous - al.total) < tolerance * previous):
                converged, stop_reason = True, "tolerance"
                break
            if settle:
                # a bone whose own cost fell by no more than the tolerance (or rose) has settled
                settled |= ((old - new) <= tolerance * old) & ~fell_back
                if settled.all():
                    converged, stop_reason = True, "tolerance"
                    break
        if window:
            # the next stage starts from this stage's best average, measured on the takes
            average = stage_best.average
            al = align(average, takes, **kw)
            if al.total < best.total:
                best = _Best(al.total, average, stage_best.producing, stage_best.rounds, al)
    emit(progress, "average", 1.0, f"{done} round{'s' if done != 1 else ''}", step=done, steps=done)
    joints = None
    if pos is not None:
        # collected along the alignment that produced the returned rotations (coarse stage: to the
        # smoothed takes, whose frames are the takes' own)
        if best.rounds == 0 and start >= 0:
            joints = pos[start].copy()
        else:
            producing = best.producing if best.rounds else best.aligned
            joints = _Updater(takes, pos, position_joints, opts.weighting).position_average(producing, n_l)
    return DBAResult(best.average, joints, done, converged, history, start, best.rounds, stages,
                     history_window, position_joints, stop_reason, start_seconds, cells, alignment=best.aligned)
