"""Nearest-neighbour resampling of takes to one length (the paper's section 2.4)."""

from __future__ import annotations

import numpy as np


def nearest_indices(n_source: int, n_target: int) -> np.ndarray:
    """Source frame index for every target frame, nearest neighbour, ends kept.

    Target frame ``i`` sits at source time ``i * (n_source - 1) / (n_target - 1)``; it takes the
    nearest source frame (halves round up). Frame 0 maps to 0 and the last to the last.
    """
    if n_source < 1 or n_target < 1:
        raise ValueError(f"cannot resample {n_source} frames to {n_target}")
    if n_target == 1:
        return np.zeros(1, dtype=np.intp)
    t = np.arange(n_target) * ((n_source - 1) / (n_target - 1))
    return np.minimum(np.floor(t + 0.5).astype(np.intp), n_source - 1)


def resample_nearest(seq, length: int, axis: int = 0) -> np.ndarray:
    """``seq`` resampled along ``axis`` to ``length`` frames by nearest-neighbour interpolation.

    Picking frames (rather than blending them) keeps unit quaternions unit and never blends a
    rotation with its neighbour across a sign flip.
    """
    seq = np.asarray(seq)
    idx = nearest_indices(seq.shape[axis], int(length))
    return np.take(seq, idx, axis=axis)
