"""Euler-angle curves for the report's per-bone plots, unwrapped consistently.

For every bone, the smoothed average, the raw DBA average and every (resampled) take are turned
into Euler angles (degrees) with the core's ``quat_to_euler(q, order, continuous=True)``: each
curve is continuous along time. Then every other curve is brought next to the smoothed
average's curve:

1. of the two Euler solutions of a rotation, ``(a, b, c)`` and ``(a + 180, 180 - b, c + 180)``
   (first, middle, last axis of the order), the whole curve takes the one that lies nearer the
   average (the same rotations, so two takes that differ only in that choice, as the paper's
   signals 9 and 10 in Figs. 2 and 4, are drawn together);
2. each component is shifted by the multiple of 360 degrees that puts it nearest to the
   average's component.

So a +-180 wrap inside a take never draws a vertical line, and takes are never drawn a full
turn away from the average. Plots additionally break a line wherever two neighbouring points
would still differ by more than 180 degrees.
"""
from __future__ import annotations

import warnings

import numpy as np

from ..core.rotations import quat_to_euler

ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
_AXIS = {"X": 0, "Y": 1, "Z": 2}


def bone_orders(settings, bone_names) -> list:
    """The Euler order of every bone from ``result.settings`` (``orders``, ``rotation_orders``
    or ``euler_orders``: one string, a list per bone, or a dict bone -> order); "XYZ" default.
    Anything that is not one of the six orders (QUATERNION, AXIS_ANGLE, ...) is "XYZ"."""
    n = len(bone_names)
    found = None
    if isinstance(settings, dict):
        for key in ("orders", "rotation_orders", "euler_orders", "rotation_modes"):
            if settings.get(key) is not None:
                found = settings[key]
                break
    if isinstance(found, str):
        orders = [found] * n
    elif isinstance(found, dict):
        orders = [found.get(name, "XYZ") for name in bone_names]
    elif isinstance(found, (list, tuple)) and len(found) == n:
        orders = list(found)
    else:
        orders = ["XYZ"] * n
    return [o.upper() if isinstance(o, str) and o.upper() in ORDERS else "XYZ" for o in orders]


def _alternative(e: np.ndarray, order: str) -> np.ndarray:
    """The other Euler solution of the same rotations (radians, components X, Y, Z)."""
    i, j, k = (_AXIS[c] for c in order)
    alt = e.copy()
    alt[..., i] = e[..., i] + np.pi
    alt[..., j] = np.pi - e[..., j]
    alt[..., k] = e[..., k] + np.pi
    return alt


def _near(curve: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """``curve`` (L, ..., 3) with each component of every curve shifted by 2*pi*n to lie
    nearest ``ref`` (the same shape), by the median of their finite differences."""
    diff = curve - ref
    diff[~np.isfinite(diff)] = np.nan
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a component with no finite value
        mid = np.nanmedian(diff, axis=0)
    return curve - 2 * np.pi * np.round(np.nan_to_num(mid) / (2 * np.pi))


def _mean_gap(a: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Mean absolute difference of every curve (over frames and components; inf: none finite)."""
    d = np.abs(a - ref)
    d[~np.isfinite(d)] = np.nan
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        m = np.nanmean(np.moveaxis(d, 0, -2).reshape(d.shape[1:-1] + (-1,)), axis=-1)
    return np.where(np.isnan(m), np.inf, m)


def _consistent(curve: np.ndarray, ref: np.ndarray, order: str) -> np.ndarray:
    """Of every curve (L, ..., 3) and its alternative solution (each shifted next to ``ref``),
    the nearer."""
    a = _near(curve, ref)
    b = _near(_alternative(curve, order), ref)
    # Only switch for a clear gain (0.5 degree mean), so ordinary takes keep their own angles.
    switch = _mean_gap(b, ref) < _mean_gap(a, ref) - np.radians(0.5)
    return np.where(switch[None, ..., None], b, a)


def _unwrap(e: np.ndarray) -> np.ndarray:
    """Plain per-component unwrap along axis 0 (a guard on top of the core's continuity)."""
    if e.shape[0] < 2 or not np.isfinite(e).all():
        return e
    return np.unwrap(e, axis=0)


def euler_curves(result, orders=None) -> dict:
    """Degrees for every bone of an ``AverageResult``: ``smoothed`` (L, B, 3), ``raw``
    (L, B, 3) and ``takes`` (K, L, B, 3), consistently unwrapped (see the module docstring),
    and ``orders``. Default orders: from ``result.settings`` (:func:`bone_orders`)."""
    if orders is None:
        orders = bone_orders(result.settings, list(result.bone_names))
    return curves(result.smoothed, result.raw, result.resampled, orders)


def curves(smoothed, raw, resampled, orders) -> dict:
    """:func:`euler_curves` of the arrays: ``smoothed`` and ``raw`` (L, B, 4), ``resampled``
    (K, L, B, 4) quaternions, ``orders`` one Euler order per bone."""
    smoothed = np.asarray(smoothed, dtype=float)
    raw = np.asarray(raw, dtype=float)
    takes = np.asarray(resampled, dtype=float)
    L, B = smoothed.shape[:2]
    K = takes.shape[0] if takes.ndim == 4 else 0

    out_s = np.zeros((L, B, 3))
    out_r = np.zeros((L, B, 3))
    out_t = np.zeros((K, L, B, 3))
    for order in sorted(set(orders)):
        idx = [b for b in range(B) if orders[b] == order]
        s = _unwrap(quat_to_euler(smoothed[:, idx], order, continuous=True))
        r = _unwrap(quat_to_euler(raw[:, idx], order, continuous=True))
        if K:
            # time first for the continuity along axis 0: (L, K, nb, 4)
            t = quat_to_euler(np.moveaxis(takes[:, :, idx], 1, 0), order, continuous=True)
            t = _unwrap(t)
        out_s[:, idx] = s
        out_r[:, idx] = _consistent(r, s, order)
        if K:  # every take and bone of the order at once
            out_t[:, :, idx] = np.moveaxis(_consistent(t, np.broadcast_to(s[:, None], t.shape), order), 1, 0)
    return {"smoothed": np.degrees(out_s), "raw": np.degrees(out_r),
            "takes": np.degrees(out_t), "orders": list(orders)}
