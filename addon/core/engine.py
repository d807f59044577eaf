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

    def dtw(self, x, y, *, cost="abs", band=None, return_paths=True, abandon=None) -> _dtw.DTWResult:
        """:func:`dtw.dtw` with this engine's settings."""
        kw = dict(cost=cost, band=band, return_paths=return_paths, chunk_bytes=self.chunk_bytes,
                  should_stop=self.should_stop)
        if _HAS_BACKENDS:
            kw.update(backend=self.backend, threads=self.threads, abandon=abandon)
        return _dtw.dtw(x, y, **kw)

    def check(self) -> None:
        """Raise :class:`dtw.Cancelled` when asked to stop."""
        if self.should_stop is not None and self.should_stop():
            raise _dtw.Cancelled()

    def name(self) -> str:
        """The backend that runs: ``"numba"`` or ``"numpy"``."""
        resolve = getattr(_dtw, "resolve_backend", None)
        return resolve(self.backend) if resolve is not None else "numpy"


def _accepts_backend() -> bool:
    import inspect

    return "backend" in inspect.signature(_dtw.dtw).parameters


_HAS_BACKENDS = _accepts_backend()
