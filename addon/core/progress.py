"""One progress event that every stage emits and every front end shows (the command line as a
bar or plain lines, the panel and the status bar); :class:`Tracker` turns the events into an
overall fraction and an estimate of the time left."""

from __future__ import annotations

import time
from dataclasses import dataclass

# stage -> (label, weight): the weights share the overall bar among a typical run's stages
STAGES = {
    "read": ("Reading takes", 0.05),
    "compile": ("Compiling the alignment kernel (once)", 0.05),
    "start": ("Choosing the starting take", 0.05),
    "average": ("Averaging", 0.65),
    "measure": ("Measuring", 0.10),
    "import": ("Importing takes", 0.05),
    "bake": ("Keying the result", 0.03),
    "write": ("Writing the results", 0.02),
    "render": ("Rendering", 0.0),
}


@dataclass(frozen=True)
class ProgressEvent:
    """Where a run is: ``stage`` (a key of :data:`STAGES`), ``fraction`` of that stage done
    (0..1), a short ``message`` for people, and for averaging rounds ``step`` / ``steps``."""

    stage: str
    fraction: float
    message: str = ""
    step: int | None = None
    steps: int | None = None
    cost: float | None = None  # averaging rounds: the total alignment cost after the round

    @property
    def label(self) -> str:
        return STAGES.get(self.stage, (self.stage.capitalize(), 0))[0]

    def text(self) -> str:
        """``"Averaging: round 12 of 100"`` style text."""
        return f"{self.label}: {self.message}" if self.message else self.label


def emit(callback, stage: str, fraction: float, message: str = "", step=None, steps=None,
         cost=None) -> None:
    """Send one event to ``callback`` (which may be None)."""
    if callback is not None:
        callback(ProgressEvent(stage, min(1.0, max(0.0, float(fraction))), message, step, steps,
                               None if cost is None else float(cost)))


class Tracker:
    """Overall fraction and time left of a run through ``stages`` (in order, weighted by
    :data:`STAGES`) from its events."""

    def __init__(self, stages=("read", "start", "average", "measure", "write"), clock=time.monotonic):
        weights = [max(STAGES.get(s, ("", 0.05))[1], 0.01) for s in stages]
        total = sum(weights)
        self._order = list(stages)
        self._weight = {s: w / total for s, w in zip(stages, weights)}
        self._clock = clock
        self._stage = None
        self._stage_start = clock()
        self.start = clock()
        self.last = None

    def update(self, event: ProgressEvent) -> None:
        if event.stage != self._stage:
            self._stage = event.stage
            self._stage_start = self._clock()
        self.last = event

    @property
    def fraction(self) -> float:
        """Overall fraction done, 0..1."""
        if self.last is None:
            return 0.0
        st = self.last.stage
        if st not in self._weight:
            return self.last.fraction
        i = self._order.index(st)
        before = sum(self._weight[s] for s in self._order[:i])
        return min(1.0, before + self._weight[st] * self.last.fraction)

    def seconds_left(self) -> float | None:
        """Seconds left in the current stage from its elapsed time and fraction; None before
        2 % of it or half a second."""
        if self.last is None:
            return None
        f = self.last.fraction
        spent = self._clock() - self._stage_start
        if f < 0.02 or spent < 0.5 or f >= 1.0:
            return None
        return spent * (1.0 - f) / f

    def elapsed(self) -> float:
        return self._clock() - self.start


def format_seconds(s: float | None) -> str:
    """``"45 s"``, ``"3 min 5 s"``; empty for None."""
    if s is None:
        return ""
    s = int(round(s))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60} s"
    return f"{s // 3600} h {s % 3600 // 60} min"
