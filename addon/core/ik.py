"""Analytic two-bone IK for a leg (thigh, shin): world positions ``(T, 3)``; rotations ``(T, 3,
3)`` applied on the left of the joints' world rotations."""

from __future__ import annotations

import numpy as np

#: Soft IK: a leg straightens smoothly over the last 2 % of its reach (no knee snapping straight)
SOFT = 0.02


def unit(v):
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-300)


def basis(e1, n):
    """``(T, 3, 3)`` with columns ``e1``, ``n`` (made orthogonal to ``e1``) and ``e1 x n``."""
    n = unit(n - np.sum(n * e1, axis=-1, keepdims=True) * e1)
    return np.stack([e1, n, np.cross(e1, n)], axis=-1)


def soft_reach(hip, knee, ankle, soft: float = SOFT) -> np.ndarray:
    """``(T,)`` the distance from the hip reached exactly: ``r (1 - soft)`` or, if more, the
    ankle's now (at most the reach ``r``)."""
    reach = np.linalg.norm(knee - hip, axis=-1) + np.linalg.norm(ankle - knee, axis=-1)
    return np.minimum(np.maximum(reach * (1.0 - soft), np.linalg.norm(ankle - hip, axis=-1)), reach)


def two_bone_ik(hip, knee, ankle, target, normal, soft: float = SOFT):
    """``thigh, shin (T, 3, 3)`` (left-multiplying the hip's and knee's world rotations) and
    ``reached (T, 3)``: the ankle moved towards ``target (T, 3)``, the hip fixed.

    The knee bends in the plane through hip and target closest to ``normal`` (:func:`bend_normals`);
    a target beyond ``a =`` :func:`soft_reach` is met at ``r - s exp(-(d - a) / s)``, ``s = r - a``.
    """
    l1 = np.linalg.norm(knee - hip, axis=-1)
    l2 = np.linalg.norm(ankle - knee, axis=-1)
    to = target - hip
    d = np.linalg.norm(to, axis=-1)
    if soft > 0:
        start = soft_reach(hip, knee, ankle, soft)
        s = l1 + l2 - start
        d = np.where(d > start, l1 + l2 - s * np.exp(-(d - start) / np.maximum(s, 1e-300)), d)
    d = np.clip(d, np.abs(l1 - l2) + 1e-12, l1 + l2)
    u = unit(to)
    n_new = unit(normal - np.sum(normal * u, axis=-1, keepdims=True) * u)
    a = (l1 ** 2 - l2 ** 2 + d ** 2) / (2.0 * d)
    h = np.sqrt(np.maximum(l1 ** 2 - a ** 2, 0.0))
    new_knee = hip + a[:, None] * u + h[:, None] * np.cross(n_new, u)
    reached = hip + d[:, None] * u
    thigh = basis(unit(new_knee - hip), n_new) @ np.swapaxes(basis(unit(knee - hip), normal), -1, -2)
    shin = basis(unit(reached - new_knee), n_new) @ np.swapaxes(basis(unit(ankle - knee), normal), -1, -2)
    return thigh, shin, reached


def bend_normals(hip, knee, ankle, thigh_rot):
    """``(T, 3)`` unit ``(ankle - hip) x (knee - hip)`` on the side the knee bends to in the
    thigh's frame ``thigh_rot (T, 3, 3)`` (mean over the bent frames; a straight leg takes it)."""
    n = np.cross(ankle - hip, knee - hip)
    size = np.linalg.norm(n, axis=-1)
    sine = size / np.maximum(np.linalg.norm(ankle - hip, axis=-1) * np.linalg.norm(knee - hip, axis=-1), 1e-300)
    n = n / np.maximum(size, 1e-300)[:, None]
    local = np.einsum("tji,tj->ti", thigh_rot, n)  # in the thigh's frame
    bent = sine > 0.05
    axis = unit(local[bent].mean(axis=0)) if np.any(bent) else np.array([1.0, 0.0, 0.0])
    side = np.einsum("tij,j->ti", thigh_rot, axis)
    n = n * np.where(np.sum(n * side, axis=-1) < 0, -1.0, 1.0)[:, None]
    return np.where((sine > 1e-3)[:, None], n, side)


def hip_drop(hip, target, reach, up_vec):
    """``(T,)`` how far the hip must come down (along ``-up``) so ``target`` is within ``reach``."""
    v = target - hip
    b = v @ up_vec
    c = np.sum(v * v, axis=-1) - reach ** 2
    disc = b * b - c
    drop = np.where(disc >= 0, -b - np.sqrt(np.maximum(disc, 0.0)), -b)
    return np.where(c > 0, np.maximum(drop, 0.0), 0.0)
