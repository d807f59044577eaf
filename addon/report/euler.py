"""Euler-angle curves (degrees) for the report's per-bone plots: every curve continuous in time
(``core.reference.euler_curves``), each take's and the raw average's on the Euler solution and
whole turn nearest the smoothed average's (``core.reference.euler_near``), so two takes that
differ only in that choice (the paper's signals 9 and 10) are drawn together."""
from __future__ import annotations

import numpy as np

from ..core.reference import euler_curves, euler_near
from ..core.rotations import EULER_ORDERS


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
    return [o.upper() if isinstance(o, str) and o.upper() in EULER_ORDERS else "XYZ" for o in orders]


def curves(smoothed, raw, resampled, orders) -> dict:
    """``{"smoothed", "raw": (L, B, 3), "takes": (K, L, B, 3), "orders"}`` degrees of the quaternions
    ``smoothed`` and ``raw`` (L, B, 4) and ``resampled`` (K, L, B, 4); ``orders``: one a bone."""
    raw, takes = np.asarray(raw, dtype=float), np.asarray(resampled, dtype=float)
    s = euler_curves(smoothed, orders)
    out_r, out_t = np.zeros_like(s), np.zeros(takes.shape[:3] + (3,))
    for order in sorted(set(orders)):
        idx = [b for b, o in enumerate(orders) if o == order]
        out_r[:, idx] = euler_near(raw[:, idx], s[:, idx], order)
        t = np.moveaxis(takes[:, :, idx], 1, 0)  # every take and bone of the order at once, (L, K, nb, 4)
        ref = np.broadcast_to(s[:, idx][:, None], t.shape[:-1] + (3,))
        out_t[:, :, idx] = np.moveaxis(euler_near(t, ref, order), 1, 0)
    return {"smoothed": np.degrees(s), "raw": np.degrees(out_r),
            "takes": np.degrees(out_t), "orders": list(orders)}
