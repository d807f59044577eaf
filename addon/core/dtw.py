"""Dynamic time warping of quaternion sequences, batched over many problems.

A problem is a pair ``x (L, B, 4)``, ``y (T, B, 4)`` of unit quaternions over ``B`` channels; the
local cost of frames ``i`` and ``j`` is ``sum_b 1 - |x_ib . y_jb|`` (``cost="abs"``, the same for
``q`` and ``-q``) or ``sum_b 1 - x_ib . y_jb`` (``"dot"``, the paper's Eq. (1), signs aligned
beforehand), accumulated as ``D[i, j] = C[i, j] + min(D[i-1, j-1], D[i-1, j], D[i, j-1])``.
Backends, same costs (to rounding) and paths: ``"numba"`` (:mod:`dtw_kernels`, rows, threads over
problems) and ``"numpy"`` (:mod:`dtw_diagonals`, anti-diagonals, the reference); ``"auto"`` takes
numba when it imports (:func:`resolve_backend`).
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
    """``cost (P,)``: every problem's ``D[L-1, T-1]``; ``path_i``, ``path_j`` ``(S, P)``: frames of
    ``x`` and ``y`` along every path from ``(L-1, T-1)`` back to ``(0, 0)``, ``path_valid (S, P)``
    the steps on it (None without paths)."""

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
    """Sakoe-Chiba half-width in frames for ``band`` (fraction of the length), widened so a path
    exists; None for no band (``None`` or >= 1)."""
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
    x, y : arrays ``(P, L, B, 4)`` and ``(P, T, B, 4)`` (or without ``B``)
        Unit quaternions (w, x, y, z), e.g. the average and the takes.
    cost : ``"abs"`` or ``"dot"``
        Local cost, see the module docstring.
    band : float, optional
        Sakoe-Chiba band as a fraction of the longer length (e.g. 0.1).
    chunk_bytes : int
        Bound on the working memory in flight (a single problem always runs).
    should_stop : callable, optional
        Polled between chunks; returning True raises :class:`Cancelled`.
    backend, threads
        See :func:`resolve_backend` and :func:`resolve_threads`.
    abandon : float or array ``(P,)``, optional
        Only with ``return_paths=False``: a cost above it is ``+inf`` (numba stops early).
    upper : float or array ``(P,)``, optional
        A bound on every cost (e.g. :func:`path_costs`): numba skips cells above it, same results.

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
    radius = band_radius(n_x, n_y, band)
    lo, hi = np.zeros(n_x, dtype=np.int64), np.full(n_x, n_y - 1, dtype=np.int64)  # every row's columns
    if radius is not None:
        centre = np.arange(n_x) * ((n_y - 1) / max(n_x - 1, 1))
        lo = np.clip(np.ceil(centre - radius - 1e-9), 0, n_y - 1).astype(np.int64)
        hi = np.clip(np.floor(centre + radius + 1e-9), 0, n_y - 1).astype(np.int64)
    check = None
    if should_stop is not None:
        stopped = []

        def check():  # once told to stop, every chunk (thread) stops without asking again
            if stopped or should_stop():
                stopped.append(True)
                raise Cancelled()

        check()
    paths = tuple(np.zeros((n_x + n_y - 1, n_p), t) for t in (np.int32, np.int32, bool)) if return_paths else None
    res = DTWResult(np.zeros(n_p), *(paths or ()))
    if n_p and name == "numba":
        numba_dtw(x, y, use_abs, lo, hi, res.cost, paths, chunk_bytes, check, n_threads, limit, bound)
    elif n_p:
        numpy_dtw(x, y, use_abs, lo, hi, res.cost, paths, chunk_bytes, check, n_threads)
    if limit is not None:
        res.cost[res.cost > limit] = np.inf
    return res


def path_costs(x, y, res: DTWResult, *, cost: str = "abs", backend: str = "auto") -> np.ndarray:
    """``(P,)`` the cost of every path in ``res`` for ``x``, ``y`` (as in :func:`dtw`): a bound for ``upper``."""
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
    """Compile the numba kernels or load them from the cache; seconds spent. ``progress`` gets
    :data:`COMPILE_MESSAGE` once, before a real compile (not for a cache load)."""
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
