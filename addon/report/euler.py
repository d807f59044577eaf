"""Euler-angle curves (degrees) for the report's per-bone plots, unwrapped consistently.

Every curve is continuous along time (``quat_to_euler(..., continuous=True)``); each take's and
the raw average's curve then takes, of the two Euler solutions of its rotations ``(a, b, c)``
and ``(a + 180, 180 - b, c + 180)``, the one nearer the smoothed average (two takes that differ
only in that choice, as the paper's signals 9 and 10, are drawn together), and every component
is shifted by the multiple of 360 degrees that puts it nearest the average's.
"""
from __future__ import annotations

import warnings

import numpy as np

from ..core.rotations import quat_to_euler

ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
_AXIS = {"X": 0, "Y": 1, "Z": 2}


def bone_orders(orders, bone_names) -> list:
    """The Euler order of every bone from ``orders`` (one string, a list per bone or a dict
    bone -> order); "XYZ" where missing or not one of the six orders (QUATERNION, ...)."""
    n = len(bone_names)
    if isinstance(orders, str):
        orders = [orders] * n
    elif isinstance(orders, dict):
        orders = [orders.get(name, "XYZ") for name in bone_names]
    elif not (isinstance(orders, (list, tuple)) and len(orders) == n):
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


def _near(curve: np.ndarray, ref: np.ndarray) -> tuple:
    """``curve`` (L, ..., 3) with each component shifted by 2*pi*n next to ``ref`` (by the median
    of their finite differences), and the mean absolute gap of every curve to ``ref`` over frames
    and components (inf: none finite)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a component with no finite value
        diff = curve - ref
        diff[~np.isfinite(diff)] = np.nan
        curve = curve - 2 * np.pi * np.round(np.nan_to_num(np.nanmedian(diff, axis=0)) / (2 * np.pi))
        gap = np.abs(curve - ref)
        gap[~np.isfinite(gap)] = np.nan
        gap = np.nanmean(np.moveaxis(gap, 0, -2).reshape(gap.shape[1:-1] + (-1,)), axis=-1)
    return curve, np.where(np.isnan(gap), np.inf, gap)


def _consistent(curve: np.ndarray, ref: np.ndarray, order: str) -> np.ndarray:
    """Of every curve (L, ..., 3) and its alternative solution (each shifted next to ``ref``),
    the nearer; only a clear gain (0.5 degree mean) switches, so ordinary takes keep theirs."""
    a, gap_a = _near(curve, ref)
    b, gap_b = _near(_alternative(curve, order), ref)
    return np.where((gap_b < gap_a - np.radians(0.5))[None, ..., None], b, a)


def _unwrap(e: np.ndarray) -> np.ndarray:
    """Plain per-component unwrap along axis 0 (a guard on top of the core's continuity)."""
    if e.shape[0] < 2 or not np.isfinite(e).all():
        return e
    return np.unwrap(e, axis=0)


def curves(smoothed, raw, resampled, orders) -> dict:
    """``{"smoothed", "raw": (L, B, 3), "takes": (K, L, B, 3), "orders"}`` degrees of the quaternions
    ``smoothed`` and ``raw`` (L, B, 4) and ``resampled`` (K, L, B, 4); ``orders``: one a bone."""
    smoothed = np.asarray(smoothed, dtype=float)
    raw = np.asarray(raw, dtype=float)
    takes = np.asarray(resampled, dtype=float)
    L, B = smoothed.shape[:2]
    K = takes.shape[0] if takes.ndim == 4 else 0
    out_s, out_r, out_t = np.zeros((L, B, 3)), np.zeros((L, B, 3)), np.zeros((K, L, B, 3))
    for order in sorted(set(orders)):
        idx = [b for b in range(B) if orders[b] == order]
        s = out_s[:, idx] = _unwrap(quat_to_euler(smoothed[:, idx], order))
        out_r[:, idx] = _consistent(_unwrap(quat_to_euler(raw[:, idx], order)), s, order)
        if K:  # every take and bone of the order at once, time first: (L, K, nb, 3)
            t = _unwrap(quat_to_euler(np.moveaxis(takes[:, :, idx], 1, 0), order))
            out_t[:, :, idx] = np.moveaxis(_consistent(t, np.broadcast_to(s[:, None], t.shape), order), 1, 0)
    return {"smoothed": np.degrees(out_s), "raw": np.degrees(out_r),
            "takes": np.degrees(out_t), "orders": list(orders)}
