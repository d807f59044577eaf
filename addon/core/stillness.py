"""Bones that never move, so that summaries can leave them out.

A 100-joint skeleton may have 30 or more joints (finger tips, face) that are the same in every
frame of every take; their distance to the average is zero and would hide, in a mean over all
bones, how well the moving bones are averaged (``AverageResult.moving_mean_distance``).
Quaternions ``(w, x, y, z)``; ``q`` and ``-q`` are the same rotation.
"""

from __future__ import annotations

import numpy as np

from .rotations import quat_angle

#: A bone whose rotation never differs by more than this (degrees) is still.
STILL_THRESHOLD_DEG = 1.0


def moving_bones(resampled, threshold_deg: float = STILL_THRESHOLD_DEG) -> np.ndarray:
    """``(B,)`` bool, True for the bones of the takes ``(K, L, B, 4)`` that move: some rotation,
    in some frame of some take, more than ``threshold_deg`` from the first take's first frame."""
    q = np.asarray(resampled, dtype=np.float64)
    return np.degrees(quat_angle(q, q[None, None, 0, 0])).max(axis=(0, 1)) > float(threshold_deg)
