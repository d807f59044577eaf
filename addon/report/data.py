"""What the report shows, read once from an ``AverageResult``: :class:`ReportData`. Distances,
costs and times are those of ``result.to_metrics()`` (the ``metrics.json`` numbers)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.pipeline import AverageResult
from ..core.rotations import EULER_ORDERS
from .format import finite
from .groups import group_bones

WORST_COUNT = 3


@dataclass(frozen=True)
class ReportData:
    """The report's view of one run: K takes, L frames, B bones; NaN where a value is missing."""

    bones: list  # B bone names
    takes: list  # K take names
    K: int
    B: int
    lengths: list  # K original frame counts
    mode: str
    iterations: int
    converged: bool
    frames: int  # L
    nd: np.ndarray  # (K, B) normalized distance of the smoothed average
    bone_mean: np.ndarray  # (B,)
    bone_std: np.ndarray  # (B,)
    whole: np.ndarray  # (K,) whole-body distance
    mean_distance: float
    cost: list  # total DTW cost per iteration
    history_window: list  # per cost entry, the smoothing window it was measured against (0: takes)
    seconds: dict  # stage -> seconds
    settings: dict
    orders: list  # B Euler orders for the plots
    worst: list  # bone indices marked worst, worst first
    smoothed: np.ndarray  # (L, B, 4)
    raw: np.ndarray  # (L, B, 4)
    resampled: np.ndarray  # (K, L, B, 4)
    spread_deg: np.ndarray  # (L, B)
    bone_deviation: np.ndarray  # (B,) mean of spread_deg over the frames
    mean_deviation: float | None  # mean of spread_deg over frames and bones
    warnings: tuple = ()  # the run's warnings (pose frames, rates, headings, outlier takes, ...)
    outliers: tuple = ()  # indices of takes far from the others
    groups: tuple = ()  # (body part, [bone indices]) in groups.GROUPS order, every bone once
    feet: dict | None = None  # metrics.json "feet": contacts and skating (None: not measured)

    @classmethod
    def from_result(cls, result: AverageResult, orders=None) -> "ReportData":
        """The view of ``result``; ``orders``: one Euler order a bone ("XYZ" for anything else).
        TypeError for anything but an ``AverageResult``, ValueError naming a misshapen field."""
        if not isinstance(result, AverageResult):
            raise TypeError(f"report: expected an AverageResult, got {type(result).__name__}")
        bones = [str(b) for b in result.bone_names]
        takes = [str(t) for t in result.take_names]
        k, b, n = len(takes), len(bones), int(result.frames)
        for name, want in (("normalized_distance", (k, b)), ("bone_mean", (b,)), ("bone_std", (b,)),
                           ("whole_body_distance", (k,)), ("smoothed", (n, b, 4)),
                           ("raw", (n, b, 4)), ("resampled", (k, n, b, 4)), ("spread_deg", (n, b)),
                           ("take_lengths", (k,))):
            if np.shape(getattr(result, name)) != want:
                raise ValueError(f"report: result.{name} has shape "
                                 f"{tuple(np.shape(getattr(result, name)))}, expected {want}")
        m = result.to_metrics()  # its numbers as float arrays: a null is NaN
        cost = np.array(m["cost_history"], float).tolist()
        windows = list(m["cost_history_window"])
        upper = ["XYZ"] * b if orders is None or len(orders) != b else [str(o).upper() for o in orders]
        spread = np.asarray(result.spread_deg, dtype=float)
        bone_mean = np.array(m["bone_mean"], float)
        bone_dev, mean_dev = deviations(spread)
        # marked worst: the highest finite means, at most WORST_COUNT and never every bone
        ranked = sorted((j for j in range(b) if finite(bone_mean[j])), key=lambda j: -bone_mean[j])
        return cls(
            bones=bones, takes=takes, K=k, B=b, lengths=[int(v) for v in result.take_lengths],
            mode=str(m["mode"]), iterations=int(m["iterations"]), converged=bool(m["converged"]),
            frames=int(m["frames"]), nd=np.array(m["normalized_distance"], float).reshape(k, b),
            bone_mean=bone_mean, bone_std=np.array(m["bone_std"], float),
            whole=np.array(m["whole_body_distance"], float),
            mean_distance=float(np.array(m["mean_distance"], float)),
            cost=cost, history_window=windows if len(windows) == len(cost) else [0] * len(cost),
            seconds=dict(m["seconds"]), settings=dict(result.settings),
            orders=[o if o in EULER_ORDERS else "XYZ" for o in upper],
            worst=ranked[: max(min(WORST_COUNT, b - 1), 0)],
            smoothed=np.asarray(result.smoothed, dtype=float), raw=np.asarray(result.raw, dtype=float),
            resampled=np.asarray(result.resampled, dtype=float),
            spread_deg=spread, bone_deviation=bone_dev, mean_deviation=mean_dev,
            warnings=tuple(str(w) for w in result.warnings),
            outliers=tuple(int(k) for k in result.outlier_takes),
            groups=tuple(group_bones(bones, result.parents)),
            feet=m.get("feet"),
        )


def deviations(spread_deg: np.ndarray) -> tuple:
    """``(per bone (B,), overall)`` means of the finite values of ``spread_deg`` (L, B), over the
    frames and over frames and bones; NaN / None where no value is finite."""
    ok = np.isfinite(spread_deg)
    vals, count = np.where(ok, spread_deg, 0.0), ok.sum(axis=0)
    per_bone = np.where(count > 0, vals.sum(axis=0) / np.maximum(count, 1), np.nan)
    return per_bone, (float(vals.sum() / ok.sum()) if ok.any() else None)
