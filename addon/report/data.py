"""What the report shows, read once from an ``AverageResult``: :class:`ReportData`. Distances,
costs and times are those of ``result.to_metrics()`` (the ``metrics.json`` numbers)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.pipeline import AverageResult
from .euler import bone_orders
from .format import finite
from .groups import group_bones

WORST_COUNT = 3


def _floats(values) -> np.ndarray:
    """metrics.json numbers as a float array, NaN where missing (null)."""
    return np.array(values, dtype=float)


@dataclass(frozen=True)
class ReportData:
    """The report's view of one run: K takes, L frames, B bones; NaN where a value is missing."""

    bones: list  # B bone names
    takes: list  # K take names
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

    @property
    def K(self) -> int:
        return len(self.takes)

    @property
    def B(self) -> int:
        return len(self.bones)

    @classmethod
    def from_result(cls, result: AverageResult, orders=None) -> "ReportData":
        """The view of ``result``; ``orders``: the Euler order of every bone for the plots (see
        :func:`euler.bone_orders`), default ``result.settings["orders"]``.

        Raises TypeError when ``result`` is not an ``AverageResult``, ValueError (naming the
        field) when its arrays do not agree with its take and bone names.
        """
        if not isinstance(result, AverageResult):
            raise TypeError(f"report: expected an AverageResult, got {type(result).__name__}")
        bones = [str(b) for b in result.bone_names]
        takes = [str(t) for t in result.take_names]
        k, b, n = len(takes), len(bones), int(result.frames)
        for name, want in (("normalized_distance", (k, b)), ("bone_mean", (b,)), ("bone_std", (b,)),
                           ("whole_body_distance", (k,)), ("smoothed", (n, b, 4)),
                           ("raw", (n, b, 4)), ("resampled", (k, n, b, 4)), ("spread_deg", (n, b))):
            if np.shape(getattr(result, name)) != want:
                raise ValueError(f"report: result.{name} has shape "
                                 f"{tuple(np.shape(getattr(result, name)))}, expected {want}")
        if len(result.take_lengths) != k:
            raise ValueError(f"report: result.take_lengths has {len(result.take_lengths)} "
                             f"entries for {k} takes")
        m = result.to_metrics()
        cost = _floats(m["cost_history"]).tolist()
        windows = list(m["cost_history_window"])
        settings = dict(result.settings)
        spread = np.asarray(result.spread_deg, dtype=float)
        bone_mean = _floats(m["bone_mean"])
        bone_dev, mean_dev = deviations(spread)
        return cls(
            bones=bones, takes=takes, lengths=[int(v) for v in result.take_lengths],
            mode=str(m["mode"]), iterations=int(m["iterations"]), converged=bool(m["converged"]),
            frames=int(m["frames"]), nd=_floats(m["normalized_distance"]).reshape(k, b),
            bone_mean=bone_mean, bone_std=_floats(m["bone_std"]),
            whole=_floats(m["whole_body_distance"]), mean_distance=float(_floats(m["mean_distance"])),
            cost=cost, history_window=windows if len(windows) == len(cost) else [0] * len(cost),
            seconds=dict(m["seconds"]), settings=settings,
            orders=bone_orders(settings.get("orders") if orders is None else orders, bones),
            worst=worst_bones(bone_mean), smoothed=np.asarray(result.smoothed, dtype=float),
            raw=np.asarray(result.raw, dtype=float),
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
    vals = np.where(ok, spread_deg, 0.0)
    count = ok.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        per_bone = np.where(count > 0, vals.sum(axis=0) / np.maximum(count, 1), np.nan)
    overall = float(vals.sum() / ok.sum()) if ok.any() else None
    return per_bone, overall


def worst_bones(means) -> list:
    """Indices of the bones marked worst: the highest finite means, at most ``WORST_COUNT`` and
    never every bone (with one bone, none)."""
    ok = sorted((b for b in range(len(means)) if finite(means[b])), key=lambda b: -means[b])
    return ok[: max(min(WORST_COUNT, len(means) - 1), 0)]
