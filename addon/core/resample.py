"""Nearest-neighbour resampling of takes to one length (the paper's section 2.4)."""

from __future__ import annotations

import numpy as np


def nearest_indices(n_source: int, n_target: int) -> np.ndarray:
    """``(n_target,)`` source frame of every target frame: target frame ``i`` sits at source
    time ``i * (n_source - 1) / (n_target - 1)`` and takes the nearest frame (halves up)."""
    if n_source < 1 or n_target < 1:
        raise ValueError(f"cannot resample {n_source} frames to {n_target}")
    if n_target == 1:
        return np.zeros(1, dtype=np.intp)
    t = np.arange(n_target) * ((n_source - 1) / (n_target - 1))
    return np.minimum(np.floor(t + 0.5).astype(np.intp), n_source - 1)


def resample_nearest(seq, length: int, axis: int = 0) -> np.ndarray:
    """``seq`` resampled along ``axis`` to ``length`` frames by picking the nearest frames
    (unit quaternions stay unit, nothing is blended across a sign flip)."""
    seq = np.asarray(seq)
    idx = nearest_indices(seq.shape[axis], int(length))
    return np.take(seq, idx, axis=axis)
