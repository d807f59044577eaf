"""The kick-phase rule: start, rise, top speed, highest point, return and end of the fastest end
effector. Used by the comparison (:mod:`compare`, on joint positions) and by the renders' kick
frames (``blender/render/kick_frames.py``, on a Blender scene, in the render child). numpy only.
"""
from __future__ import annotations

import numpy as np

PHASES = ("start", "rise", "top speed", "highest point", "return", "end")


def kick_indices(traj, height):
    """``(e, frames)``: the fastest of the end effectors ``traj`` ``(L, E, 3)`` (L >= 3; speed
    averaged over ``L // 40`` frames) and, by its heights ``height`` ``(L, E)``, the frames
    ``{"rise", "top speed", "highest point", "return": index}``: its fastest and highest frames,
    the first frame up to then half way up from its start height, and the first frame after the
    highest below half way down to its end height."""
    traj = np.asarray(traj, dtype=np.float64)
    n_l = traj.shape[0]
    vel = np.linalg.norm(np.diff(traj, axis=0), axis=2)  # (L-1, E)
    k = max(1, n_l // 40)
    if k > 1:
        kern = np.ones(k) / k
        vel = np.stack([np.convolve(vel[:, e], kern, mode="same") for e in range(vel.shape[1])], 1)
    e = int(np.argmax(vel.max(axis=0)))
    z = np.asarray(height, dtype=np.float64)[:, e]
    high = int(np.argmax(z))
    rise = np.nonzero(z[:high + 1] >= z[0] + 0.5 * (z[high] - z[0]))[0]
    fall = np.nonzero(z[high:] < z[-1] + 0.5 * (z[high] - z[-1]))[0]
    return e, {"rise": int(rise[0]) if len(rise) else 0,
               "top speed": int(np.argmax(vel[:, e])) + 1, "highest point": high,
               "return": high + int(fall[0]) if len(fall) else n_l - 1}


def vertical(positions) -> tuple:
    """``(axis, sign)`` of the vertical in joint positions ``(L, B, 3)`` (bone 0 the root): the
    axis along which the body is tallest on average (a standing or kicking person is taller
    than wide), its sign putting most joints above the root."""
    p = np.asarray(positions, dtype=np.float64)
    axis = int(np.argmax((p.max(axis=1) - p.min(axis=1)).mean(axis=0)))
    return axis, 1.0 if np.median(p[:, 1:, axis] - p[:, :1, axis]) >= 0 else -1.0


def kick_phases(positions, parents, names=None) -> dict:
    """The kick's phases in joint positions ``(L, B, 3)`` (the leaf joints the effectors, the
    vertical :func:`vertical`, the rule :func:`kick_indices`): ``effector`` (name or index; None
    without leaves or with fewer than 3 frames), ``up`` ("+Y", ...), ``frames`` {phase: frame}."""
    p = np.asarray(positions, dtype=np.float64)
    n_l, n_b = p.shape[:2]
    par = np.asarray(parents, dtype=np.int64).reshape(-1)
    leaves = [b for b in range(n_b) if not np.any(par == b)]
    if n_l < 3 or not leaves:
        return {"effector": None, "up": None, "frames": {"start": 0, "end": max(n_l - 1, 0)}}
    axis, sign = vertical(p)
    e, frames = kick_indices(p[:, leaves], sign * p[:, leaves, axis])
    eff = leaves[e]
    return {"effector": str(names[eff]) if names is not None else int(eff),
            "up": ("+" if sign > 0 else "-") + "XYZ"[axis],
            "frames": {"start": 0, **frames, "end": n_l - 1}}
