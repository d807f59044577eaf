"""Where the camera looks (numpy only): ``fixed`` (the whole motion), ``follow`` (along the
hips' smoothed path), ``path`` (across the root's travel), ``auto`` (``follow`` when the root
travels farther than the figure is tall, else ``fixed``)."""
from __future__ import annotations

import math

import numpy as np

FIGURE_SHARE = 2.0 / 3.0   # follow: the figure's height over the picture's height
SMOOTH_SECONDS = 0.5       # follow: sigma of the Gaussian that smooths the hips' path


def travel(root_xy) -> float:
    """The root's horizontal travel: the diagonal of its path's box. ``root_xy`` is ``(F, 2)``."""
    p = np.asarray(root_xy, float).reshape(-1, 2)
    return float(np.linalg.norm(np.ptp(p, axis=0))) if len(p) else 0.0


def choose(framing: str, root_xy, figure_height: float) -> str:
    """``framing``, or for ``auto`` the framing that the root's travel ``(F, 2)`` asks for."""
    if framing and framing != "auto":
        return framing
    return "follow" if travel(root_xy) > figure_height else "fixed"


def follow_track(root, figure_lo, figure_hi, fps: float) -> np.ndarray:
    """``(F, 3)`` the hips' path ``root (F, 3)`` smoothed by a Gaussian of ``SMOOTH_SECONDS``
    (ends odd-reflected), at the boxes' median middle height."""
    out = np.array(root, float)
    sigma = max(SMOOTH_SECONDS * float(fps), 1e-6)
    r = int(min(math.ceil(3 * sigma), len(out) - 1))
    if r >= 1:
        k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
        padded = np.pad(out[:, :2], ((r, r), (0, 0)), mode="reflect", reflect_type="odd")
        out[:, :2] = np.apply_along_axis(np.convolve, 0, padded, k / k.sum(), mode="valid")
    mid = 0.5 * (np.asarray(figure_lo, float)[:, 2] + np.asarray(figure_hi, float)[:, 2])
    out[:, 2] = float(np.median(mid))
    return out


def per_frame(lo, hi, picked):
    """Boxes ``lo``/``hi`` ``(S, 3)`` at frames ``picked`` interpolated to ``(F, 3)`` each."""
    idx = np.arange(int(picked[-1]) + 1)
    return tuple(np.stack([np.interp(idx, picked, np.asarray(a)[:, k]) for k in range(3)], 1)
                 for a in (lo, hi))


def half_tangents(fov: float, aspect: float):
    """``(tan x, tan y)`` of half the view angles; ``fov`` spans the larger side."""
    t = math.tan(fov / 2)
    return (t, t / aspect) if aspect >= 1 else (t * aspect, t)


def follow_distance(fov: float, aspect: float, figure_height: float) -> float:
    """Distance at which ``figure_height`` fills ``FIGURE_SHARE`` of the picture's height."""
    return float(figure_height) / (2.0 * FIGURE_SHARE * half_tangents(fov, aspect)[1])


def _azimuth(xy, toward, turn: float, fallback: float) -> float:
    """Degrees of the main direction of ``xy (F, 2)`` plus ``turn``, else ``fallback``."""
    if xy is None:
        return float(fallback)
    p = np.asarray(xy, float).reshape(-1, 2)
    p = p - p.mean(0)
    if len(p) < 2 or not np.any(p):
        return float(fallback)
    a = np.linalg.svd(p, full_matrices=False)[2][0]
    if toward(p) @ a < 0:
        a = -a
    return math.degrees(math.atan2(a[1], a[0])) + turn


def motion_azimuth(xy) -> float:
    """Azimuth (degrees) 60 off the main motion ``xy (F, 2)``; -60 without motion."""
    return _azimuth(xy, lambda p: p[int(np.argmax(np.linalg.norm(p, axis=1)))], 60.0, -60.0)


def across_azimuth(root_xy, fallback: float) -> float:
    """Azimuth (degrees) across the root's travel ``(F, 2)``, else ``fallback``."""
    return _azimuth(root_xy, lambda p: p[-1] - p[0], 90.0, fallback)
