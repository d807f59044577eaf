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

Two backends compute it with the same costs (to rounding) and the same paths (the same
tie-breaking): ``"numba"``, compiled kernels row by row, threads over problems
(:mod:`dtw_kernels`, driven by :mod:`dtw_backends`; they compile once per machine), and
``"numpy"``, anti-diagonals over all problems at once (:mod:`dtw_diagonals`), always available, the
reference. ``"auto"`` (the default) takes numba when it imports; see :func:`resolve_backend`,
:func:`backend_status` and :func:`warm_up`. Memory stays bounded by ``chunk_bytes``: 10 takes
x 19 bones x 4000 frames fit in well under 2 GB.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .dtw_backends import (backend_status, compile_events, numba_dtw, numba_path_costs, numba_threads,
                           resolve_backend, resolve_threads, update_kernels)
from .dtw_diagonals import numpy_dtw, numpy_path_costs
from .options import BACKENDS, COSTS

__all__ = ["BACKENDS", "COSTS", "COMPILE_MESSAGE", "DEFAULT_CHUNK_BYTES", "Cancelled", "DTWResult", "backend_status",
           "band_radius", "dtw", "normalized_distance", "numba_threads", "path_costs", "resolve_backend",
           "resolve_threads", "update_kernels", "warm_up"]

DEFAULT_CHUNK_BYTES = 256 * 1024 * 1024
COMPILE_MESSAGE = "compiling the alignment kernel (once)"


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
        self._need_paths()
        return [np.stack([self.path_i[v, k], self.path_j[v, k]], axis=1)[::-1].copy()
                for k, v in enumerate(self.path_valid.T)]

    def pairs(self):
        """``(problem, i, j)`` flat index arrays of every step of every path (in no fixed order)."""
        self._need_paths()
        s, p = np.nonzero(self.path_valid)
        return p, self.path_i[s, p], self.path_j[s, p]

    def _need_paths(self):
        if self.path_i is None:
            raise ValueError("paths were not computed (return_paths=False)")


def band_radius(n_x: int, n_y: int, band: float | None) -> float | None:
    """Sakoe-Chiba band half-width in frames for a band given as a fraction of the length.

    The band follows the diagonal from (0, 0) to (L-1, T-1); it is widened so that a path always
    exists. ``None`` or a fraction >= 1 means no band (``None``).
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
    """``lo, hi`` int64 ``(L,)``: the inclusive columns allowed on every row (all without band)."""
    if radius is None:
        return np.zeros(n_x, dtype=np.int64), np.full(n_x, n_y - 1, dtype=np.int64)
    centre = np.arange(n_x) * ((n_y - 1) / max(n_x - 1, 1))
    lo = np.clip(np.ceil(centre - radius - 1e-9), 0, n_y - 1).astype(np.int64)
    hi = np.clip(np.floor(centre + radius + 1e-9), 0, n_y - 1).astype(np.int64)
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


def _use_abs(cost: str) -> bool:
    if cost not in COSTS:
        raise ValueError(f"unknown DTW cost {cost!r}; expected one of {', '.join(COSTS)}")
    return cost == "abs"


def _per_problem(value, name: str, n_p: int) -> np.ndarray:
    a = np.asarray(value, dtype=np.float64)
    if a.shape not in ((), (1,), (n_p,)):
        raise ValueError(f"{name} must be one number or one per problem ({n_p}), got shape {a.shape}")
    if np.isnan(a).any():
        raise ValueError(f"{name} must be numbers (or +inf), not NaN")
    return np.array(np.broadcast_to(a, (n_p,)))


def dtw(x, y, *, cost: str = "abs", band: float | None = None, return_paths: bool = True,
        chunk_bytes: int = DEFAULT_CHUNK_BYTES, should_stop=None, backend: str = "auto", threads: int = 0,
        abandon=None, upper=None) -> DTWResult:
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
        Also backtrack the warping paths.
    chunk_bytes : int
        Upper bound on the working memory in flight (numpy: chunks of problems, see
        :func:`dtw_diagonals.numpy_dtw`; numba: blocks of problems, fewer threads when they would
        not fit, see :func:`dtw_backends.numba_dtw`). A single problem is always processed.
    should_stop : callable, optional
        Polled between chunks (and, numpy, blocks of diagonals); returning True raises
        :class:`Cancelled` (and every later poll of this call raises without asking again).
    backend : ``"auto"``, ``"numba"`` or ``"numpy"``
        See :func:`resolve_backend`.
    threads : int
        Threads to use, 0 for all cores. numba runs its blocks of problems on them; numpy runs
        chunks of problems in a thread pool when they are long enough to gain from it.
    abandon : float or array ``(P,)``, optional
        Only with ``return_paths=False``. A problem whose cost exceeds its ``abandon`` value
        gets ``+inf`` instead (on both backends); the numba backend stops it as soon as a row's
        least accumulated cost exceeds the value.
    upper : float or array ``(P,)``, optional
        An upper bound on every problem's cost, such as the cost of any path of it
        (:func:`path_costs`). It changes no result, only the work: the numba backend skips the
        cells whose accumulated cost exceeds it (none of them can be on the optimal path), and
        a bound below a problem's cost costs the time of a second, full alignment of it. The
        numpy backend computes every cell of a diagonal for all problems at once, where pruning
        would save nothing, so it does not take the bound.

    Returns
    -------
    DTWResult
        Costs ``(P,)``; with paths, ``path_i``, ``path_j``, ``path_valid`` ``(L + T - 1, P)``.
    """
    x, y = _as_problems(x, "x"), _as_problems(y, "y")
    if x.shape[0] != y.shape[0] or x.shape[2] != y.shape[2]:
        raise ValueError(f"x {x.shape} and y {y.shape} must have the same problems and channels")
    use_abs = _use_abs(cost)
    name = resolve_backend(backend)
    n_threads = resolve_threads(threads)
    chunk_bytes = int(chunk_bytes)
    if chunk_bytes < 1:
        raise ValueError(f"chunk_bytes must be >= 1, got {chunk_bytes}")
    n_p, n_x, n_y = x.shape[0], x.shape[1], y.shape[1]
    if abandon is not None and return_paths:
        raise ValueError("abandon needs return_paths=False (it leaves costs unfinished)")
    limit = None if abandon is None else _per_problem(abandon, "abandon", n_p)
    bound = None
    if upper is not None:  # a margin for a bound summed in another order than the recursion
        bound = _per_problem(upper, "upper", n_p) * (1.0 + 1e-9) + 1e-9
    lo, hi = _band_limits(n_x, n_y, band_radius(n_x, n_y, band))
    check = None
    if should_stop is not None:
        stopped = []

        def check():  # once told to stop, every chunk (thread) stops without asking again
            if stopped or should_stop():
                stopped.append(True)
                raise Cancelled()

        check()
    res = DTWResult(np.zeros(n_p))
    if return_paths:
        shape = (n_x + n_y - 1, n_p)
        res = DTWResult(res.cost, np.zeros(shape, np.int32), np.zeros(shape, np.int32), np.zeros(shape, bool))
    paths = (res.path_i, res.path_j, res.path_valid) if return_paths else None
    if n_p and name == "numba":
        numba_dtw(x, y, use_abs, lo, hi, res.cost, paths, chunk_bytes, check, n_threads, limit, bound)
    elif n_p:
        numpy_dtw(x, y, use_abs, lo, hi, res.cost, paths, chunk_bytes, check, n_threads)
    if limit is not None:
        res.cost[res.cost > limit] = np.inf
    return res


def path_costs(x, y, res: DTWResult, *, cost: str = "abs", backend: str = "auto") -> np.ndarray:
    """``(P,)`` the cost of every problem's path in ``res`` (with paths) for the sequences ``x``
    and ``y`` (shapes as in :func:`dtw`): an upper bound on their DTW costs for ``upper``."""
    x, y = _as_problems(x, "x"), _as_problems(y, "y")
    res._need_paths()
    use_abs = _use_abs(cost)
    if resolve_backend(backend) == "numba":
        return numba_path_costs(x, y, res.path_i, res.path_j, res.path_valid, use_abs)
    return numpy_path_costs(x, y, *res.pairs(), use_abs, len(res.cost))


def normalized_distance(cost, n_x: int, n_y) -> np.ndarray:
    """DTW cost divided by the sum of the two lengths (the paper's normalized distance)."""
    return np.asarray(cost, dtype=np.float64) / (n_x + np.asarray(n_y, dtype=np.float64))


def warm_up(progress=None) -> float:
    """Compile the numba kernels, or load them from numba's cache; seconds spent.

    ``progress(message)`` is called with :data:`COMPILE_MESSAGE` just before a real compile (not
    when the kernels come from the cache). Without numba there is nothing to do (0 seconds).
    """
    t0 = time.perf_counter()
    status = backend_status()
    if not status["available"] or status["compiled"]:
        return time.perf_counter() - t0
    told = []

    def started():
        if progress is not None and not told:
            told.append(True)
            progress(COMPILE_MESSAGE)

    with compile_events(started):
        rng = np.random.default_rng(0)
        q = rng.normal(size=(2, 3, 1, 4))
        q /= np.linalg.norm(q, axis=-1, keepdims=True)
        res = dtw(q, q[::-1], backend="numba", threads=1)
        dtw(q, q[::-1], backend="numba", threads=1, return_paths=False, abandon=np.inf, upper=np.inf)
        path_costs(q, q[::-1], res, backend="numba")
        out = np.empty((3, 1, 4))  # the update of two takes (K=2, T=3, B=1) along those paths
        update_kernels().update_kernel(np.ascontiguousarray(q), res.path_i, res.path_j, res.path_valid, 3, True,
                                       False, out, False, out)
    return time.perf_counter() - t0
