"""Bones that never move, so that summaries can leave them out.

A 100-joint skeleton may have 30 or more joints (finger tips, face) that are exactly the same in
every frame of every take. Their distance to the average is zero, and a mean over all bones
then hides how well the moving bones are averaged. :func:`moving_bones` tells the moving bones
(``AverageResult.moving``; ``moving_mean_distance`` is the mean over them).

Conventions: quaternions ``(w, x, y, z)``; ``q`` and ``-q`` are the same rotation.
"""

from __future__ import annotations

import math

import numpy as np

from .rotations import quat_angle

#: A bone whose rotation never differs by more than this (degrees) is still.
STILL_THRESHOLD_DEG = 1.0


def bone_motion_deg(resampled) -> np.ndarray:
    """Largest angle (degrees) ``(B,)`` between any frame of any take and the first take's first frame.

    Parameters
    ----------
    resampled : array ``(K, L, B, 4)``
        The takes at one length (e.g. :attr:`AverageResult.resampled`), or any ``(K, T, B, 4)``.
    """
    q = np.asarray(resampled, dtype=np.float64)
    if q.ndim != 4 or q.shape[-1] != 4 or q.shape[0] < 1 or q.shape[1] < 1:
        raise ValueError(f"takes must be (takes, frames, bones, 4) quaternions, got shape {q.shape}")
    return np.degrees(quat_angle(q, q[None, None, 0, 0])).max(axis=(0, 1))


def moving_bones(resampled, threshold_deg: float = STILL_THRESHOLD_DEG) -> np.ndarray:
    """Which bones move, between takes or over time.

    Parameters
    ----------
    resampled : array ``(K, L, B, 4)``
        Every take's rotations (w, x, y, z) at one length.
    threshold_deg : float, >= 0
        The "still threshold" setting: a bone is still when none of its rotations, in any frame
        of any take, is more than this many degrees from its rotation in the first take's first
        frame (so any two of them are within twice the threshold).

    Returns
    -------
    ndarray of bool ``(B,)``
        True for the bones that move.
    """
    try:
        thr = float(threshold_deg)
    except (TypeError, ValueError):
        raise ValueError(f"still threshold must be a number of degrees, got {threshold_deg!r}") from None
    if not (math.isfinite(thr) and thr >= 0):
        raise ValueError(f"still threshold must be >= 0 degrees, got {threshold_deg!r}")
    return bone_motion_deg(resampled) > thr

