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

It is computed one anti-diagonal at a time for every problem at once: the cells of the
anti-diagonal ``d = i + j`` depend only on the diagonals ``d - 1`` and ``d - 2``, so a diagonal
is a handful of element-wise operations over all its cells of all problems, with the problems on
the last (contiguous) axis. No Python loop runs over cells.

Memory stays bounded: problems are processed in chunks, the local costs are computed a block of
a few diagonals at a time (never stored whole), and the steps are stored as ``int8`` (one byte
per cell, on every diagonal only as many cells as the widest diagonal inside the band holds) for
backtracking. 10 takes x 19 bones x 4000 frames fit in well under 2 GB.

Two backends compute the same thing (costs equal to rounding, the same paths with the same
tie-breaking):

- ``"numba"``: compiled kernels (:mod:`dtw_kernels`), row by row, several problems per thread,
  threads over problems; the steps of the band's cells only, two bits each. Needs numba; the
  kernels compile once per machine (cached beside the module, or in numba's user cache).
- ``"numpy"``: the anti-diagonal code below, always available, the reference.

``"auto"`` (the default) takes numba when it imports and numpy otherwise; see
:func:`resolve_backend`, :func:`backend_status` and :func:`warm_up`.
"""

from __future__ import annotations

import importlib
import operator
import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

DIAG, UP, LEFT = 0, 1, 2
COSTS = ("abs", "dot")
BACKENDS = ("auto", "numba", "numpy")
DEFAULT_CHUNK_BYTES = 256 * 1024 * 1024
COMPILE_MESSAGE = "compiling the alignment kernel (once)"
# numba backend with a stop callback: cell-channels per thread of one kernel call (polled between)
NUMBA_CALL_CELLS = 2**25
# numpy backend: cells of a diagonal (rows x problems) a thread needs at least to be worth one
NUMPY_THREAD_MIN_CELLS = 2**16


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


def dtw(
    x,
    y,
    *,
    cost: str = "abs",
    band: float | None = None,
    return_paths: bool = True,
    chunk_bytes: int = DEFAULT_CHUNK_BYTES,
    should_stop=None,
    backend: str = "auto",
    threads: int = 0,
    abandon=None,
    upper=None,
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
        Also backtrack the warping paths.
    chunk_bytes : int
        Upper bound on the working memory in flight. numpy: one chunk of problems, their int8
        steps (one byte per cell of an ``(L + T - 1) x W`` layout, ``W`` the widest
        anti-diagonal inside the band: ``min(L, T)`` without one) and frame copies; the local
        costs are never stored whole, only in blocks of a few anti-diagonals of at most
        ``chunk_bytes / 8`` (and 4 MiB) each; with several threads every chunk gets its share.
        numba: the blocks of problems in flight (one per thread), each its packed steps (a
        quarter byte per cell of the band, per problem) and frame copies; fewer threads run
        when the blocks would not fit. A single problem (block) is always processed.
    should_stop : callable, optional
        Polled between chunks (and, numpy, row blocks); returning True raises
        :class:`Cancelled`.
    backend : ``"auto"``, ``"numba"`` or ``"numpy"``
        See :func:`resolve_backend`. Both give the same costs (to rounding) and paths.
    threads : int
        Threads to use, 0 for all cores. numba runs its blocks of problems on them; numpy runs
        chunks of problems in a thread pool when every chunk's diagonals hold at least
        :data:`NUMPY_THREAD_MIN_CELLS` cells (numpy releases the GIL in its loops; shorter
        operations run faster on one thread).
    abandon : float or array ``(P,)``, optional
        Only with ``return_paths=False``. A problem whose cost exceeds its ``abandon`` value
        gets ``+inf`` instead; the numba backend stops it as soon as a row's least accumulated
        cost exceeds the value (every path crosses every row and costs only grow along it).
    upper : float or array ``(P,)``, optional
        An upper bound on every problem's cost, such as the cost of any path of it
        (:func:`path_costs`, e.g. of last round's paths against this round's average, or the
        diagonal of two takes of one length).
        The numba backend then skips the cells whose accumulated cost exceeds it (none of them
        can be on the optimal path), with the same costs and paths as without it; a bound
        below a problem's cost only costs the time of a second, full alignment of it. The
        numpy backend ignores it.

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
    name = resolve_backend(backend)
    n_threads = resolve_threads(threads)
    chunk_bytes = int(chunk_bytes)
    if chunk_bytes < 1:
        raise ValueError(f"chunk_bytes must be >= 1, got {chunk_bytes}")
    n_problems, n_x, n_y = x.shape[0], x.shape[1], y.shape[1]
    limit = None
    if abandon is not None:
        if return_paths:
            raise ValueError("abandon needs return_paths=False (it leaves costs unfinished)")
        limit = np.asarray(abandon, dtype=np.float64)
        if limit.shape not in ((), (1,), (n_problems,)):
            raise ValueError(f"abandon must be one number or one per problem ({n_problems}), got shape {limit.shape}")
        limit = np.array(np.broadcast_to(limit, (n_problems,)))
        if np.isnan(limit).any():
            raise ValueError("abandon must be numbers (or +inf), not NaN")
    bound = None
    if upper is not None:
        bound = np.asarray(upper, dtype=np.float64)
        if bound.shape not in ((), (1,), (n_problems,)):
            raise ValueError(f"upper must be one number or one per problem ({n_problems}), got shape {bound.shape}")
        if np.isnan(bound).any():
            raise ValueError("upper must be numbers (or +inf), not NaN")
        # a margin for the rounding of a bound summed in another order than the recursion
        bound = np.broadcast_to(bound, (n_problems,)) * (1.0 + 1e-9) + 1e-9
    limits = _band_limits(n_x, n_y, band_radius(n_x, n_y, band))
    if should_stop is not None and should_stop():
        raise Cancelled()
    if n_problems == 0:
        empty = np.zeros((n_x + n_y - 1, 0), dtype=np.int32)
        if not return_paths:
            return DTWResult(np.zeros(0))
        return DTWResult(np.zeros(0), empty, empty.copy(), np.zeros(empty.shape, dtype=bool))
    if name == "numba":
        res = _dtw_numba(x, y, cost, limits, return_paths, chunk_bytes, should_stop, n_threads, limit, bound)
    else:
        res = _dtw_numpy(x, y, cost, limits, return_paths, chunk_bytes, should_stop, n_threads)
    if limit is not None:
        res.cost[res.cost > limit] = np.inf
    return res


def path_costs(x, y, res: DTWResult, *, cost: str = "abs", backend: str = "auto") -> np.ndarray:
    """``(P,)`` the cost of every problem's path in ``res`` (with paths) for the sequences ``x``
    and ``y`` (shapes as in :func:`dtw`): an upper bound on their DTW costs for ``upper``."""
    x = _as_problems(x, "x")
    y = _as_problems(y, "y")
    if res.path_i is None:
        raise ValueError("paths were not computed (return_paths=False)")
    if cost not in COSTS:
        raise ValueError(f"unknown DTW cost {cost!r}; expected one of {', '.join(COSTS)}")
    if resolve_backend(backend) == "numba":
        out = np.empty(res.path_i.shape[1])
        _load_kernels().path_cost_kernel(_kernel_input(x), _kernel_input(y), res.path_i, res.path_j,
                                         res.path_valid, cost == "abs", out)
        return out
    p, i, j = res.pairs()
    d = np.sum(x[p, i] * y[p, j], axis=-1)  # (n, B)
    if cost == "abs":
        d = np.abs(d)
    return np.bincount(p, weights=np.sum(1.0 - d, axis=-1), minlength=res.path_i.shape[1])


# ---------------------------------------------------------------------------------------------
# backends


_kernel_lock = threading.Lock()
_kernel_state: dict = {}  # "module" (dtw_kernels) or "reason" (why it failed), once tried


def _load_kernels():
    """The compiled kernels' module, or None when numba cannot be used (the reason is kept)."""
    if "module" in _kernel_state:
        return _kernel_state["module"]
    with _kernel_lock:
        if "module" not in _kernel_state:
            try:
                package = __name__.rsplit(".", 1)[0]
                dtw_kernels = importlib.import_module(package + ".dtw_kernels")
                _kernel_state["update"] = importlib.import_module(package + ".dba_kernels")
                _kernel_state["reason"] = ""
                _kernel_state["module"] = dtw_kernels
            except Exception as exc:  # numba missing, or too old/new for this numpy, or broken
                text = str(exc).strip().splitlines()
                detail = text[0] if text else type(exc).__name__
                if not isinstance(exc, ImportError):
                    detail = f"{type(exc).__name__}: {detail}"
                _kernel_state["reason"] = detail
                _kernel_state["module"] = None
    return _kernel_state["module"]


def update_kernels():
    """The compiled DBA update's module (:mod:`dba_kernels`), or None without numba."""
    return _kernel_state.get("update") if _load_kernels() is not None else None


class numba_threads:
    """Runs numba's parallel loops on ``n`` threads (and chunks of one iteration) inside."""

    def __init__(self, n: int):
        self.n = n

    def __enter__(self):
        import numba

        self.previous = numba.get_num_threads()
        set_chunk = getattr(numba, "set_parallel_chunksize", None)
        self.reset_chunk = set_chunk
        self.old_chunk = set_chunk(1) if set_chunk is not None else None
        numba.set_num_threads(max(1, min(self.n, numba.config.NUMBA_NUM_THREADS)))
        return self

    def __exit__(self, *exc):
        import numba

        numba.set_num_threads(self.previous)
        if self.reset_chunk is not None:
            self.reset_chunk(self.old_chunk)
        return False


def resolve_backend(backend: str = "auto") -> str:
    """The backend that runs for ``backend``: ``"numba"`` or ``"numpy"``.

    ``"auto"`` gives ``"numba"`` when numba imports (and the kernels load) and ``"numpy"``
    otherwise. ``"numba"`` raises ``ValueError("backend: numba is not available (<reason>)")``
    when it does not load.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend: unknown DTW backend {backend!r}; expected one of {', '.join(BACKENDS)}")
    if backend == "numpy":
        return "numpy"
    if _load_kernels() is not None:
        return "numba"
    if backend == "numba":
        raise ValueError(f"backend: numba is not available ({_kernel_state['reason']})")
    return "numpy"


def backend_status() -> dict:
    """What the numba backend can do here.

    Returns
    -------
    dict
        ``available`` (bool): the kernels load; ``version`` (str or None): numba's version when
        it imports; ``reason`` (str): why numba is not available ("" when it is); ``compiled``
        (bool): the kernels are compiled (or loaded from the cache) in this process.
    """
    module = _load_kernels()
    version = None
    try:
        import numba

        version = str(numba.__version__)
    except Exception:
        pass
    update = _kernel_state.get("update")
    compiled = bool(module is not None and module.paths_kernel.signatures and module.cost_kernel.signatures
                    and module.path_cost_kernel.signatures and update is not None
                    and update.update_kernel.signatures)
    return {"available": module is not None, "version": version, "reason": _kernel_state["reason"],
            "compiled": compiled}


def warm_up(progress=None) -> float:
    """Compile the numba kernels, or load them from numba's cache; seconds spent.

    ``progress(message)`` is called with :data:`COMPILE_MESSAGE` just before a real compile (not
    when the kernels come from the cache). Without numba there is nothing to do (0 seconds).
    """
    t0 = time.perf_counter()
    module = _load_kernels()
    if module is None or backend_status()["compiled"]:
        return time.perf_counter() - t0
    told = []

    def started():
        if progress is not None and not told:
            told.append(True)
            progress(COMPILE_MESSAGE)

    with _compile_events(started):
        rng = np.random.default_rng(0)
        q = rng.normal(size=(2, 3, 1, 4))
        q /= np.linalg.norm(q, axis=-1, keepdims=True)
        dtw(q, q[::-1], backend="numba", threads=1)
        dtw(q, q[::-1], backend="numba", threads=1, return_paths=False, abandon=np.inf)
        dtw(q, q[::-1], backend="numba", threads=1, return_paths=False, upper=np.inf)
        res = dtw(q[:, :, 0], q[::-1, :, 0], backend="numba", threads=1)
        dtw(q[:, :, 0], q[::-1, :, 0], backend="numba", threads=1, upper=path_costs(q[:, :, 0], q[::-1, :, 0], res))
        out = np.empty((3, 1, 4))  # the update of two takes (K=2, T=3, B=1) along those paths
        _kernel_state["update"].update_kernel(np.ascontiguousarray(q), res.path_i, res.path_j, res.path_valid, 3, True, False,
                                              out, False, out)
    return time.perf_counter() - t0


class _compile_events:
    """Calls ``started()`` when numba starts compiling something (its event API), if it has one."""

    def __init__(self, started):
        self.started = started
        self.context = None

    def __enter__(self):
        try:
            from numba.core import event

            outer = self

            class _Listener(event.Listener):
                def on_start(self, ev):
                    outer.started()

                def on_end(self, ev):
                    pass

            self.context = event.install_listener("numba:compile", _Listener())
            self.context.__enter__()
        except Exception:
            self.context = None
            self.started()  # cannot tell a compile from a cache load: say it may compile
        return self

    def __exit__(self, *exc):
        if self.context is not None:
            return self.context.__exit__(*exc)
        return False


def resolve_threads(threads=0) -> int:
    """``threads`` as a count >= 1 (0: every core this process may use); ValueError otherwise."""
    try:
        n = operator.index(threads)
    except TypeError:
        raise ValueError(f"threads must be a whole number >= 0, got {threads!r}") from None
    if n < 0:
        raise ValueError(f"threads must be a whole number >= 0, got {n}")
    return n if n > 0 else _cores()


def _cores() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def _row_limits(n_x: int, n_y: int, limits):
    """The band's inclusive columns ``lo, hi`` (int64) of every row; every column without band."""
    if limits is None:
        return np.zeros(n_x, dtype=np.int64), np.full(n_x, n_y - 1, dtype=np.int64)
    lo, hi = limits
    if np.any(hi < lo):
        raise ValueError("the DTW band leaves no path")
    return lo.astype(np.int64), hi.astype(np.int64)


def _kernel_input(a: np.ndarray) -> np.ndarray:
    """``a`` as the kernels take it: C-contiguous, writable float64; a problem axis of stride 0
    (one sequence broadcast to every problem) becomes a single problem."""
    if a.shape[0] > 1 and a.strides[0] == 0:
        a = a[:1]
    if not a.flags.c_contiguous or not a.flags.writeable:
        a = np.array(a, dtype=np.float64, order="C")
    return a


def _block_bounds(first: int, n_problems: int, n_blocks: int) -> np.ndarray:
    """``n_blocks + 1`` problem indices splitting ``first .. first + n_problems`` evenly."""
    return (first + (np.arange(n_blocks + 1, dtype=np.int64) * n_problems) // n_blocks).astype(np.int64)


def _dtw_numba(x, y, cost, limits, return_paths, chunk_bytes, should_stop, n_threads, limit,
               upper=None) -> DTWResult:
    import numba

    kern = _load_kernels()
    lanes = kern.LANES
    n_p, n_x, n_ch = x.shape[0], x.shape[1], x.shape[2]
    n_y = y.shape[1]
    lo, hi = _row_limits(n_x, n_y, limits)
    row_start = np.zeros(n_x + 1, dtype=np.int64)
    np.cumsum((hi - lo + 4) // 4, out=row_start[1:])
    # memory of one block in flight: packed steps, frame copies, row arrays
    xk = _kernel_input(x)
    yk = _kernel_input(y)
    frames = (n_x if xk.shape[0] > 1 else -(-n_x // lanes)) + (n_y if yk.shape[0] > 1 else -(-n_y // lanes))
    per_block = lanes * ((int(row_start[-1]) if return_paths else 0)
                         + 8 * (n_ch * 4 * frames + 4 * (n_y + kern.ROW_PAD)))
    threads = max(1, min(n_threads, numba.config.NUMBA_NUM_THREADS, chunk_bytes // per_block))
    # blocks: full blocks of LANES problems, or smaller ones so that every thread gets work
    n_blocks = -(-n_p // lanes)
    n_blocks = min(n_p, -(-n_blocks // threads) * threads)
    cells = int(np.sum(hi - lo + 1))
    # with a stop callback the blocks run in calls of about NUMBA_CALL_CELLS per thread
    per_call = n_blocks
    if should_stop is not None and n_blocks > 0:
        per_call = max(threads, (NUMBA_CALL_CELLS * threads) // max(1, cells * n_ch * lanes))
        per_call = min(n_blocks, -(-per_call // threads) * threads)
    bounds = _block_bounds(0, n_p, max(n_blocks, 1))
    use_abs = cost == "abs"
    costs = np.empty(n_p)
    if return_paths:
        n_steps = n_x + n_y - 1
        path_i = np.zeros((n_steps, n_p), dtype=np.int32)
        path_j = np.zeros((n_steps, n_p), dtype=np.int32)
        path_valid = np.zeros((n_steps, n_p), dtype=bool)
    use_limit = limit is not None
    lim = limit if use_limit else np.zeros(1)
    use_upper = upper is not None
    up = np.ascontiguousarray(upper, dtype=np.float64) if use_upper else np.zeros(1)
    retry = np.zeros(n_p if use_upper else 1, dtype=bool)
    if use_upper and not return_paths and use_limit:
        up = np.minimum(up, lim)  # one bound: the cells above either cannot matter
    with numba_threads(threads):
        for b0 in range(0, n_blocks, per_call):
            if should_stop is not None and b0 > 0 and should_stop():
                raise Cancelled()
            b = np.ascontiguousarray(bounds[b0 : min(n_blocks, b0 + per_call) + 1])
            if return_paths:
                kern.paths_kernel(xk, yk, lo, hi, row_start, use_abs, b, up, use_upper, costs, path_i, path_j,
                                  path_valid, retry)
            else:
                kern.cost_kernel(xk, yk, lo, hi, use_abs, b, lim, use_limit, up, use_upper, costs)
    if not return_paths:
        if use_upper:
            # a cost above its bound but within the limit: the bound was below the cost
            retry = np.isinf(costs) & (upper < (lim if use_limit else np.inf))
            if retry.any():
                idx = np.flatnonzero(retry)
                again = _dtw_numba(x[idx], y[idx], cost, limits, False, chunk_bytes, should_stop, n_threads,
                                   lim[idx] if use_limit else None, None)
                costs[idx] = again.cost
        return DTWResult(costs)
    if use_upper and retry.any():
        # bounds below a problem's cost (not the cost of a path): those run in full
        idx = np.flatnonzero(retry)
        again = _dtw_numba(x[idx], y[idx], cost, limits, True, chunk_bytes, should_stop, n_threads, None, None)
        costs[idx] = again.cost
        path_i[:, idx], path_j[:, idx], path_valid[:, idx] = again.path_i, again.path_j, again.path_valid
    return DTWResult(costs, path_i, path_j, path_valid)


def _dtw_numpy(x, y, cost, limits, return_paths, chunk_bytes, should_stop, n_threads) -> DTWResult:
    n_problems, n_x, n_y = x.shape[0], x.shape[1], y.shape[1]
    # Working memory of one problem: its int8 steps (one per cell of the n_x + n_y - 1 diagonals
    # times the widest one's cells in the band, only with paths), its copies of the frames
    # (float64, time-reversed and padded) and the recursion state. Cost blocks come on top: at
    # most 3 x block_bytes.
    n_ch = x.shape[2]
    lo_all, hi_all = _diagonal_ranges(n_x, n_y, limits)
    cells = (n_x + n_y - 1) * (int((hi_all - lo_all).max()) + 1)
    per_problem = (cells if return_paths else 0) + 32 * n_ch * (n_y + 3 * n_x) + 48 * (n_x + 1)
    # chunks in a thread pool only when every chunk's operations on a diagonal (about its rows
    # times its problems) are long: shorter ones mostly wait for the GIL and get slower
    workers = max(1, min(n_threads, n_problems, (n_x * n_problems) // NUMPY_THREAD_MIN_CELLS))
    budget = chunk_bytes // workers  # every chunk in flight gets its share
    per_chunk = max(1, int(budget // per_problem))
    if workers > 1:
        per_chunk = min(per_chunk, -(-n_problems // workers))
    block_bytes = max(64 * 1024, min(4 * 1024 * 1024, int(budget) // 8))
    costs = np.empty(n_problems)
    if return_paths:
        n_steps = n_x + n_y - 1
        path_i = np.zeros((n_steps, n_problems), dtype=np.int32)
        path_j = np.zeros((n_steps, n_problems), dtype=np.int32)
        path_valid = np.zeros((n_steps, n_problems), dtype=bool)

    stop_now = should_stop
    if should_stop is not None and workers > 1:
        asked = threading.Event()

        def stop_now():  # once one chunk is told to stop, the others stop without asking again
            if asked.is_set() or should_stop():
                asked.set()
                return True
            return False

    def run(start):
        stop = min(n_problems, start + per_chunk)
        c, steps = _accumulate(x[start:stop], y[start:stop], cost, limits, return_paths, stop_now,
                                block_bytes)
        costs[start:stop] = c
        if return_paths:
            i, j, v = _backtrack(steps, n_x, lo_all)
            path_i[:, start:stop] = i
            path_j[:, start:stop] = j
            path_valid[:, start:stop] = v

    starts = range(0, n_problems, per_chunk)
    if workers > 1 and len(starts) > 1:
        with ThreadPoolExecutor(max_workers=workers) as pool:
            for f in [pool.submit(run, s) for s in starts]:
                f.result()
    else:
        for s in starts:
            run(s)
    if not return_paths:
        return DTWResult(costs)
    return DTWResult(costs, path_i, path_j, path_valid)


class _DiagonalCosts:
    """Local costs of blocks of anti-diagonals, problems last: ``block[k, r, p] = C[p, i, j]``
    for the cell ``(i, j) = (r0 + r, d0 + k - i)`` of diagonal ``d0 + k``.

    Along an anti-diagonal the frames ``y[d - i]`` run backwards, so over the reversed,
    zero-padded ``y`` every diagonal of a block is a contiguous window: a block is a strided view
    times ``x``, computed a few diagonals at a time so that it stays in cache. Cells outside the
    matrix get meaningless values and are never read.
    """

    def __init__(self, x, y, cost):
        n_p, n_x, n_ch = x.shape[0], x.shape[1], x.shape[2]
        n_y = y.shape[1]
        self.n_x, self.n_y, self.n_ch, self.cost = n_x, n_y, n_ch, cost
        self.xt = np.ascontiguousarray(x.transpose(1, 2, 3, 0))  # (L, B, 4, P)
        yt = y.transpose(1, 2, 3, 0)[::-1]  # (T, B, 4, P), reversed in time
        self.yrp = np.zeros((n_y + 2 * n_x,) + yt.shape[1:])
        self.yrp[n_x : n_x + n_y] = yt  # yrp[T - 1 + L - j] = y[j]

    def block(self, d0: int, d1: int, r0: int, r1: int) -> np.ndarray:
        nb, nr = d1 - d0, r1 - r0 + 1
        base = self.n_y - 1 + self.n_x - (d1 - 1) + r0
        src = self.yrp[base:]
        st = src.strides
        windows = np.lib.stride_tricks.as_strided(
            src, shape=(nb, nr) + src.shape[1:], strides=(st[0], st[0]) + st[1:], writeable=False
        )[::-1]  # windows[k, r] = yrp[base + nb - 1 - k + r] = y[d0 + k - (r0 + r)]
        xs = self.xt[r0 : r1 + 1]
        acc = None
        for b in range(self.n_ch):
            dots = np.einsum("krcp,rcp->krp", windows[:, :, b], xs[:, b])
            if self.cost == "abs":
                np.abs(dots, out=dots)
            acc = dots if acc is None else np.add(acc, dots, out=acc)
        return np.subtract(float(self.n_ch), acc, out=acc)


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


def _accumulate(x, y, cost, limits, return_paths, should_stop, block_bytes=4 * 1024 * 1024):
    """Accumulated costs and step codes, one anti-diagonal at a time for every problem.

    Cells of anti-diagonal ``d = i + j`` depend only on diagonals ``d - 1`` and ``d - 2``, so each
    diagonal is a handful of element-wise operations over all problems at once. Step codes:
    0 diagonal, 2 left (from ``(i, j-1)``), 1 or 3 up (from ``(i-1, j)``). Ties go to the
    diagonal, then to the step along ``y`` (the take), as in tslearn's ``dtw_path``.
    Returns the costs ``(P,)`` and the steps ``(n_d, W, P)`` (or None): ``steps[d, r]`` is the
    code of the cell of row ``lo_d + r`` on diagonal ``d``, where ``lo_d`` is the diagonal's
    first row in the band (:func:`_diagonal_ranges`) and ``W`` the widest diagonal's cells
    (``min(L, T)`` without band; about the band's half-width with one).
    """
    if should_stop is not None and should_stop():
        raise Cancelled()
    n_p, n_x, n_y = x.shape[0], x.shape[1], y.shape[1]
    n_d = n_x + n_y - 1
    inf = np.inf
    costs = _DiagonalCosts(x, y, cost)
    lo_all, hi_all = _diagonal_ranges(n_x, n_y, limits)
    if np.any(hi_all < lo_all):
        raise ValueError("the DTW band leaves no path")
    # diagonals per cost block: about block_bytes of float64 per block (it stays in cache)
    per_block = max(1, int(block_bytes // (8 * n_p * n_x)))
    width = int((hi_all - lo_all).max()) + 1
    steps = np.zeros((n_d, width, n_p), dtype=np.int8) if return_paths else None
    # D of the last three diagonals, indexed by row i + 1 (index 0 stands for row -1).
    d2 = np.full((n_x + 1, n_p), inf)
    d1 = np.full((n_x + 1, n_p), inf)
    d0 = np.full((n_x + 1, n_p), inf)
    d2[0] = 0.0  # D(-1, -1) = 0 starts the recursion at (0, 0)
    mn = np.empty((n_x, n_p))
    up = np.empty((n_x, n_p), dtype=bool)
    left = np.empty((n_x, n_p), dtype=bool)
    check_every = max(1, n_d // 16)
    block = None
    d_start = r_start = 0
    for d in range(n_d):
        if should_stop is not None and d % check_every == 0 and should_stop():
            raise Cancelled()
        lo = int(lo_all[d])
        hi = int(hi_all[d])
        n = hi - lo + 1
        if block is None or d - d_start >= block.shape[0]:
            d_start, d_end = d, min(n_d, d + per_block)
            r_start = int(lo_all[d_start:d_end].min())
            block = costs.block(d_start, d_end, r_start, int(hi_all[d_start:d_end].max()))
        local = block[d - d_start, lo - r_start : hi - r_start + 1]
        diag = d2[lo : hi + 1]
        upper = d1[lo : hi + 1]
        lft = d1[lo + 1 : hi + 2]
        m = mn[:n]
        np.minimum(diag, lft, out=m)
        if steps is not None:
            u = up[:n]
            lf = left[:n]
            np.greater(diag, lft, out=lf)
            np.less(upper, m, out=u)
        np.minimum(m, upper, out=m)
        np.add(local, m, out=d0[lo + 1 : hi + 2])
        d0[lo] = inf
        if hi + 2 <= n_x:
            d0[hi + 2] = inf
        if steps is not None:
            row = steps[d, :n]
            np.multiply(lf, LEFT, out=row, casting="unsafe")
            row += u
        d2, d1, d0 = d1, d0, d2
    return d1[n_x].copy(), steps


def _backtrack(steps, n_x, lo_all):
    """Paths from the step codes of :func:`_accumulate` (``lo_all``: every diagonal's first row)."""
    n_d, width, n_p = steps.shape
    out_i = np.zeros((n_d, n_p), dtype=np.int32)
    out_j = np.zeros((n_d, n_p), dtype=np.int32)
    valid = np.zeros((n_d, n_p), dtype=bool)
    n_y = n_d - n_x + 1
    i = np.full(n_p, n_x - 1, dtype=np.intp)
    j = np.full(n_p, n_y - 1, dtype=np.intp)
    active = np.ones(n_p, dtype=bool)
    problems = np.arange(n_p)
    flat = steps.reshape(-1)
    for s in range(n_d):
        out_i[s] = i
        out_j[s] = j
        valid[s] = active
        active &= ~((i == 0) & (j == 0))
        if not active.any():
            break
        d = i + j
        code = flat[(d * width + i - lo_all[d]) * n_p + problems]
        move_i = active & (code != LEFT)
        move_j = active & ((code & 1) == 0)
        i = i - move_i
        j = j - move_j
    return out_i, out_j, valid


def normalized_distance(cost, n_x: int, n_y) -> np.ndarray:
    """DTW cost divided by the sum of the two lengths (the paper's normalized distance)."""
    return np.asarray(cost, dtype=np.float64) / (n_x + np.asarray(n_y, dtype=np.float64))
