"""Markley's weighted quaternion average, batched.

The average of unit quaternions ``q_i`` with weights ``w_i`` is the eigenvector of the largest
eigenvalue of ``M = sum_i w_i q_i q_i^T`` (Markley, Cheng, Crassidis and Oshman, 2007): the
rotation minimising the weighted squared chordal distances, whatever the inputs' signs.
"""

from __future__ import annotations

import numpy as np

from .rotations import canonical_sign


def scatter_sum(index, values, size) -> np.ndarray:
    """Sum of the rows of ``values`` ``(n, F)`` per ``index`` in ``[0, size)``: ``(size, F)`` (the
    sums of aligned frames that averages are made of)."""
    out = np.empty((size, values.shape[1]))
    for f in range(values.shape[1]):
        out[:, f] = np.bincount(index, weights=values[:, f], minlength=size)
    return out


def outer_products(q) -> np.ndarray:
    """``q q^T`` for every quaternion: ``(..., 4)`` -> ``(..., 4, 4)``."""
    q = np.asarray(q, dtype=np.float64)
    return q[..., :, None] * q[..., None, :]


def average_from_matrices(m, reference=None) -> np.ndarray:
    """Dominant unit eigenvectors ``(..., 4)`` of symmetric matrices ``(..., 4, 4)``, signed to
    a non-negative dot product with ``reference`` ``(..., 4)`` when given, else ``w > 0``."""
    m = np.asarray(m, dtype=np.float64)
    _, vecs = np.linalg.eigh(m)
    q = canonical_sign(vecs[..., :, -1])
    if reference is not None:
        d = np.sum(q * np.asarray(reference, dtype=np.float64), axis=-1, keepdims=True)
        q = np.where(d < 0, -q, q)
    return q


def markley_mean(q, weights=None, axis: int = -2, reference=None) -> np.ndarray:
    """The weighted Markley average ``q.shape`` without ``axis`` of unit quaternions ``q``
    ``(..., N, ..., 4)`` along ``axis`` (default: the one before the quaternion axis).

    ``weights``: broadcastable to ``q.shape[:-1]``, non-negative, not summing to zero (default
    ones); ``reference``: quaternions the result's sign agrees with (:func:`average_from_matrices`).
    """
    q = np.asarray(q, dtype=np.float64)
    if q.shape[-1:] != (4,):
        raise ValueError(f"quaternions must have a last axis of 4, got shape {q.shape}")
    ax = axis if axis >= 0 else q.ndim + axis
    if ax >= q.ndim - 1:
        raise ValueError("the averaging axis cannot be the quaternion axis")
    if weights is None:
        w = np.ones(q.shape[:-1])
    else:
        w = np.broadcast_to(np.asarray(weights, dtype=np.float64), q.shape[:-1])
        if np.any(w < 0) or not np.all(np.isfinite(w)):
            raise ValueError("quaternion weights must be finite and non-negative")
    total = w.sum(axis=ax)
    if np.any(total <= 0):
        raise ValueError("quaternion weights sum to zero: there is nothing to average")
    m = np.sum(outer_products(q) * w[..., None, None], axis=ax)
    return average_from_matrices(m / total[..., None, None], reference=reference)
