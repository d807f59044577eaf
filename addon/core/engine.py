"""How alignments are computed: the DTW backend, threads, memory per chunk and cancellation.

Every stage that aligns sequences (the starting take, each averaging round, the measures) gets
one :class:`Engine` instead of repeating these keywords.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from . import dtw as _dtw


@dataclass(frozen=True)
class Engine:
    """``backend``: ``"auto"``, ``"numba"`` or ``"numpy"`` (see :mod:`dtw`); ``threads``: 0 for
    all cores; ``chunk_bytes``: working memory of one chunk of problems; ``should_stop``: polled
    while aligning, True raises :class:`dtw.Cancelled`."""

    backend: str = "auto"
    threads: int = 0
    chunk_bytes: int = _dtw.DEFAULT_CHUNK_BYTES
    should_stop: Callable[[], bool] | None = None

    @classmethod
    def from_options(cls, options, should_stop=None, chunk_bytes=_dtw.DEFAULT_CHUNK_BYTES) -> "Engine":
        return cls(options.backend, int(options.threads), int(chunk_bytes), should_stop)

    def dtw(self, x, y, *, cost="abs", band=None, return_paths=True, abandon=None, upper=None) -> _dtw.DTWResult:
        """:func:`dtw.dtw` with this engine's settings."""
        return _dtw.dtw(x, y, cost=cost, band=band, return_paths=return_paths, chunk_bytes=self.chunk_bytes,
                        should_stop=self.should_stop, backend=self.backend, threads=self.threads,
                        abandon=abandon, upper=upper)

    def path_costs(self, x, y, res, *, cost="abs"):
        """:func:`dtw.path_costs` on this engine's backend and threads."""
        if self.name() != "numba":
            return _dtw.path_costs(x, y, res, cost=cost, backend="numpy")
        with _dtw.numba_threads(self.thread_count()):
            return _dtw.path_costs(x, y, res, cost=cost, backend="numba")

    def update_kernels(self):
        """The compiled DBA update (:mod:`dba_kernels`) when this engine runs numba, else None."""
        return _dtw.update_kernels() if self.name() == "numba" else None

    def thread_count(self) -> int:
        """The threads this engine uses (``threads``, or every core for 0)."""
        return _dtw.resolve_threads(self.threads)

    def check(self) -> None:
        """Raise :class:`dtw.Cancelled` when asked to stop."""
        if self.should_stop is not None and self.should_stop():
            raise _dtw.Cancelled()

    def name(self) -> str:
        """The backend that runs: ``"numba"`` or ``"numpy"``."""
        return _dtw.resolve_backend(self.backend)
