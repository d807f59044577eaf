"""Forward kinematics: world positions and rotations of every joint per frame.

As in :class:`takes.Take`: quaternions ``(w, x, y, z)``, rotations and translations in the
parent's frame (a root's in the world)."""

from __future__ import annotations

import numpy as np

from .rotations import quat_multiply, quat_to_matrix

__all__ = ["forward_kinematics", "local_translations", "world_positions", "rest_positions"]


def forward_kinematics(parents, quats, positions):
    """World positions ``(T, J, 3)`` and rotations ``(T, J, 4)`` of every joint.

    ``parents (J,)`` (-1: a root; parents before children), ``quats (T, J, 4)`` local rotations,
    ``positions (T, J, 3)`` or ``(J, 3)`` local translations.
    """
    q = np.asarray(quats, dtype=np.float64)
    if q.ndim != 3 or q.shape[-1] != 4:
        raise ValueError(f"quats must be (frames, joints, 4), got shape {q.shape}")
    n_t, n_j = q.shape[:2]
    p = np.asarray(positions, dtype=np.float64)
    if p.ndim == 2:
        p = np.broadcast_to(p, (n_t,) + p.shape)
    if p.shape != (n_t, n_j, 3):
        raise ValueError(f"positions must be ({n_t}, {n_j}, 3) or ({n_j}, 3), got shape {p.shape}")
    parents = [int(x) for x in parents]
    if len(parents) != n_j:
        raise ValueError(f"{len(parents)} parents for {n_j} joints")
    world_p = np.empty((n_t, n_j, 3))
    world_q = np.empty((n_t, n_j, 4))
    for j, par in enumerate(parents):
        if par < 0:
            world_q[:, j] = q[:, j]
            world_p[:, j] = p[:, j]
        elif par >= j:
            raise ValueError(f"joint {j}'s parent {par} does not come before it")
        else:
            world_q[:, j] = quat_multiply(world_q[:, par], q[:, j])
            m = quat_to_matrix(world_q[:, par])
            world_p[:, j] = world_p[:, par] + np.einsum("tij,tj->ti", m, p[:, j])
    return world_p, world_q


def local_translations(take) -> np.ndarray:
    """``(T, J, 3)`` the take's local translations: its positions, else its offsets."""
    if take.positions is not None:
        return np.asarray(take.positions, dtype=np.float64)
    if take.offsets is not None:
        return np.broadcast_to(np.asarray(take.offsets, dtype=np.float64), take.quats.shape[:2] + (3,))
    raise ValueError(f"take {take.name!r} has neither positions nor offsets")


def world_positions(take, frames=None) -> np.ndarray:
    """World positions ``(T', J, 3)`` of a :class:`takes.Take`'s joints at ``frames`` (default: all)."""
    frames = slice(None) if frames is None else frames
    return forward_kinematics(take.parents, np.asarray(take.quats, dtype=np.float64)[frames], local_translations(take)[frames])[0]


def rest_positions(parents, offsets) -> np.ndarray:
    """World positions ``(J, 3)`` of the rest pose (every rotation the identity) from the offsets."""
    offsets = np.asarray(offsets, dtype=np.float64).reshape(-1, 3)
    ident = np.broadcast_to([1.0, 0.0, 0.0, 0.0], (1, offsets.shape[0], 4))
    return forward_kinematics(parents, ident, offsets)[0][0]
