"""The schedules of a DBA run: coarse-to-fine stages (windows of smoothing) and coarse levels
(rounds on every 4th and 2nd frame, the average carried up to full length)."""

from __future__ import annotations

import numpy as np

from .rotations import make_continuous
from .timebase import at_times

# coarse-to-fine: smoothing windows of the coarse stages as fractions of the length, and the
# share of the iterations each coarse stage gets (the rest run on the takes themselves)
COARSE_FRACTIONS = (1 / 7, 1 / 14, 1 / 28)
COARSE_SHARE = 0.15
COARSE_MAX_WINDOW = 100
# a coarse level keeps at least this many frames: takes of a few hundred frames (the karate
# takes at 100 Hz) run at full length only, where coarse levels were not better (PERFORMANCE.md)
MIN_LEVEL_FRAMES = 128


def coarse_to_fine_stages(iterations: int, n_frames: int) -> list:
    """The coarse stages ``[(window, iterations), ...]`` of a coarse-to-fine DBA run.

    Windows of ``COARSE_FRACTIONS`` of the length (at least 3 frames), ``COARSE_SHARE`` of the
    iterations each, so that the first rounds see no fine detail to settle in a poor fixed point.
    """
    per = int(iterations * COARSE_SHARE)
    if per < 1:
        return []
    windows = (min(COARSE_MAX_WINDOW, int(round(n_frames * f))) for f in COARSE_FRACTIONS)
    return [(w, per) for w in windows if w >= 3]


def level_factors(levels: int, n_frames: int) -> list:
    """The shortening factors of the coarse levels, coarsest first (``levels=3``: ``[4, 2]``),
    leaving out those that would keep fewer than ``MIN_LEVEL_FRAMES`` frames."""
    return [f for f in (2 ** e for e in range(int(levels) - 1, 0, -1)) if -(-n_frames // f) >= MIN_LEVEL_FRAMES]


def carry_up(average, n_frames: int, factor: int = 2) -> np.ndarray:
    """An average ``(L, B, 4)`` of takes shortened to every ``factor``-th frame brought to the
    ``n_frames`` frames of the longer takes: frame ``t`` is the slerp at ``t / factor``."""
    a = make_continuous(np.asarray(average, dtype=np.float64), axis=0)
    return at_times(a, np.minimum(np.arange(n_frames) / factor, len(a) - 1))[0]
