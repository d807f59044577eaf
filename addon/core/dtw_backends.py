"""Which DTW backend runs, loading and reporting the compiled one (on first use, only when numba
imports; the reason is kept when it does not), and driving its kernels. :mod:`dtw` is the API."""

from __future__ import annotations

import contextlib
import importlib
import operator
import os
import threading

import numpy as np

from .options import BACKENDS

# with a stop callback: cell-channels per thread of one kernel call (the callback runs between)
NUMBA_CALL_CELLS = 2**25

# the kernel's path arguments when only costs are asked for
_NO_PATHS = (np.zeros((0, 0), np.int32), np.zeros((0, 0), np.int32), np.zeros((0, 0), bool))
_kernel_lock = threading.Lock()
_kernel_state: dict = {}  # "module" (dtw_kernels or None), "update" (dba_kernels), "reason"


def load_kernels():
    """The compiled kernels' module, or None when numba cannot be used (the reason is kept)."""
    with _kernel_lock:
        if "module" not in _kernel_state:
            module = None
            try:
                kernels = importlib.import_module(__package__ + ".dtw_kernels")
                _kernel_state["update"] = importlib.import_module(__package__ + ".dba_kernels")
                module, _kernel_state["reason"] = kernels, ""
            except Exception as exc:  # numba missing, or too old/new for this numpy, or broken
                detail = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
                _kernel_state["reason"] = detail if isinstance(exc, ImportError) else f"{type(exc).__name__}: {detail}"
            _kernel_state["module"] = module
    return _kernel_state["module"]


def update_kernels():
    """The compiled DBA update's module (:mod:`dba_kernels`), or None without numba."""
    return _kernel_state.get("update") if load_kernels() is not None else None


def resolve_backend(backend: str = "auto") -> str:
    """``"numba"`` or ``"numpy"``, the backend that runs for ``backend`` (``"auto"``: numba when
    its kernels load); ValueError for ``"numba"`` when they do not, with the reason."""
    if backend not in BACKENDS:
        raise ValueError(f"backend: unknown DTW backend {backend!r}; expected one of {', '.join(BACKENDS)}")
    if backend == "numpy":
        return "numpy"
    if load_kernels() is not None:
        return "numba"
    if backend == "numba":
        raise ValueError(f"backend: numba is not available ({_kernel_state['reason']})")
    return "numpy"


def backend_status() -> dict:
    """``available`` (the kernels load), ``version`` (numba's, or None), ``reason`` (why not
    available, or "") and ``compiled`` (every kernel compiled or loaded in this process)."""
    module = load_kernels()
    try:
        import numba

        version = str(numba.__version__)
    except Exception:
        version = None
    kernels = [] if module is None else [module.dtw_kernel, module.path_cost_kernel,
                                         _kernel_state["update"].update_kernel]
    return {"available": module is not None, "version": version, "reason": _kernel_state["reason"],
            "compiled": bool(kernels) and all(k.signatures for k in kernels)}


@contextlib.contextmanager
def compile_events(started):
    """Calls ``started()`` inside when numba starts a compile."""
    from numba.core import event

    class Listener(event.Listener):
        def on_start(self, ev):
            started()

        def on_end(self, ev):
            pass

    with event.install_listener("numba:compile", Listener()):
        yield


@contextlib.contextmanager
def numba_threads(n: int):
    """Runs numba's parallel loops on ``n`` threads (and chunks of one iteration) inside."""
    import numba

    previous = numba.get_num_threads()
    old_chunk = numba.set_parallel_chunksize(1)
    numba.set_num_threads(max(1, min(n, numba.config.NUMBA_NUM_THREADS)))
    try:
        yield
    finally:
        numba.set_num_threads(previous)
        numba.set_parallel_chunksize(old_chunk)


def resolve_threads(threads=0) -> int:
    """``threads`` as a count >= 1 (0: every core this process may use); ValueError otherwise."""
    try:
        n = operator.index(threads)
    except TypeError:
        raise ValueError(f"threads must be a whole number >= 0, got {threads!r}") from None
    if n < 0:
        raise ValueError(f"threads must be a whole number >= 0, got {n}")
    if n > 0:
        return n
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def _kernel_input(a: np.ndarray) -> np.ndarray:
    """``a`` C-contiguous and writable; a problem axis of stride 0 (broadcast) becomes one problem."""
    if a.shape[0] > 1 and a.strides[0] == 0:
        a = a[:1]
    if not a.flags.c_contiguous or not a.flags.writeable:
        a = np.array(a, dtype=np.float64, order="C")
    return a


def numba_dtw(x, y, use_abs, lo, hi, out, paths, chunk_bytes, check, n_threads, limit=None, bound=None):
    """The compiled backend of :func:`dtw.dtw` (arguments checked there): ``lo, hi (L,)`` every
    row's band columns; ``out (P,)`` and ``paths`` (three zeroed ``(L + T - 1, P)`` or None) get
    the results; ``check()`` runs between calls of :data:`NUMBA_CALL_CELLS` per thread."""
    import numba

    kern = load_kernels()
    lanes = kern.LANES
    n_p, n_x, n_ch = x.shape[:3]
    n_y = y.shape[1]
    row_start = np.zeros(n_x + 1, dtype=np.int64)
    np.cumsum((hi - lo + 4) // 4, out=row_start[1:])
    xk, yk = _kernel_input(x), _kernel_input(y)
    frames = (n_x if xk.shape[0] > 1 else -(-n_x // lanes)) + (n_y if yk.shape[0] > 1 else -(-n_y // lanes))
    # one block in flight: packed steps, frame copies, row arrays
    per_block = lanes * ((int(row_start[-1]) if paths else 0) + 8 * (n_ch * 4 * frames + 4 * (n_y + kern.ROW_PAD)))
    threads = max(1, min(n_threads, numba.config.NUMBA_NUM_THREADS, chunk_bytes // per_block))
    # blocks: full blocks of LANES problems, or smaller ones so that every thread gets work
    n_blocks = -(-n_p // lanes)
    n_blocks = min(n_p, -(-n_blocks // threads) * threads)
    per_call = n_blocks
    if check is not None:
        cells = int(np.sum(hi - lo + 1))
        per_call = max(threads, (NUMBA_CALL_CELLS * threads) // max(1, cells * n_ch * lanes))
        per_call = min(n_blocks, -(-per_call // threads) * threads)
    edges = (np.arange(n_blocks + 1, dtype=np.int64) * n_p) // n_blocks
    use_limit, use_bound = limit is not None, bound is not None
    lim = limit if use_limit else np.zeros(1)
    ub = np.zeros(1) if not use_bound else np.minimum(bound, lim) if use_limit else bound
    retry = np.zeros(n_p, dtype=bool)
    with numba_threads(threads):
        for b0 in range(0, n_blocks, per_call):
            if check is not None and b0 > 0:
                check()
            blocks = np.ascontiguousarray(edges[b0 : min(n_blocks, b0 + per_call) + 1])
            kern.dtw_kernel(xk, yk, lo, hi, row_start, use_abs, blocks, lim, use_limit, ub, use_bound, out,
                            bool(paths), *(paths or _NO_PATHS), retry)
    if use_bound and not paths:  # a cost above its bound but within the limit
        retry = np.isinf(out) & (bound < (lim if use_limit else np.inf))
    if retry.any():  # bounds below a problem's cost (not the cost of a path): those run in full
        idx = np.flatnonzero(retry)
        again = np.empty(idx.size)
        again_paths = paths and tuple(np.zeros((a.shape[0], idx.size), a.dtype) for a in paths)
        numba_dtw(x[idx], y[idx], use_abs, lo, hi, again, again_paths, chunk_bytes, check, n_threads,
                  limit[idx] if use_limit else None)
        out[idx] = again
        for whole, part in zip(paths or (), again_paths or ()):
            whole[:, idx] = part


def numba_path_costs(x, y, path_i, path_j, path_valid, use_abs) -> np.ndarray:
    """``(P,)`` the cost of every problem's path ``(S, P)`` for ``x``, ``y`` as in :func:`numba_dtw`."""
    out = np.empty(path_i.shape[1])
    load_kernels().path_cost_kernel(_kernel_input(x), _kernel_input(y), path_i, path_j, path_valid, use_abs, out)
    return out
