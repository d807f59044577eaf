"""What the report shows, read once from an ``AverageResult``: :class:`ReportData`.

Every distance, cost and time comes from ``result.to_metrics()`` (the ``metrics.json``
document), so the page shows exactly the numbers of that file; names, lengths, settings and the
rotations come from the result's own fields.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.pipeline import AverageResult
from . import euler as _euler
from .format import finite
from .groups import group_bones

WORST_COUNT = 3


def _exact(values) -> list:
    """metrics.json numbers as floats, None where missing or not finite."""
    return [float(v) if finite(v) else None for v in values]


def _floats(values) -> np.ndarray:
    """metrics.json numbers as a float array, NaN where missing."""
    return np.array([v if v is not None else math.nan for v in values], dtype=float)


def _shape_error(name, got, want) -> ValueError:
    return ValueError(f"report: result.{name} has shape {tuple(got)}, expected {tuple(want)}")


@dataclass(frozen=True)
class ReportData:
    """The report's view of one run. Shapes: K takes, L frames, B bones.

    ``*_exact`` are the metrics.json values (float, or None where not finite), for ``data-v``
    attributes and distances.csv; the arrays beside them hold the same values with NaN.
    """

    bones: list  # B bone names
    takes: list  # K take names
    lengths: list  # K original frame counts
    mode: str
    iterations: int
    converged: bool
    frames: int  # L
    nd: np.ndarray  # (K, B) normalized distance of the smoothed average
    nd_exact: list  # K lists of B
    bone_mean: np.ndarray  # (B,)
    bone_std: np.ndarray  # (B,)
    mean_exact: list  # B
    std_exact: list  # B
    whole: np.ndarray  # (K,) whole-body distance
    whole_exact: list  # K
    mean_distance: float | None
    cost: list  # total DTW cost per iteration (NaN where missing)
    history_window: list  # per cost entry, the smoothing window it was measured against (0: takes)
    seconds: dict  # stage -> seconds
    settings: dict
    orders: list  # B Euler orders for the plots
    worst: list  # bone indices marked worst, worst first
    smoothed: np.ndarray  # (L, B, 4)
    raw: np.ndarray  # (L, B, 4)
    resampled: np.ndarray  # (K, L, B, 4)
    spread_deg: np.ndarray  # (L, B)
    bone_deviation: np.ndarray  # (B,) mean of spread_deg over the frames (NaN: none finite)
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
        """The view of ``result``.

        Parameters
        ----------
        result : AverageResult
            A finished run (``addon.core.average_takes``).
        orders : str, list of str (one per bone) or dict bone -> order, optional
            The Euler order of every bone for the plots; default ``result.settings["orders"]``
            (or ``rotation_orders``, ``euler_orders``, ``rotation_modes``) if present, else
            "XYZ". Anything but the six Euler orders is shown as "XYZ".

        Raises
        ------
        TypeError
            ``result`` is not an ``AverageResult``.
        ValueError
            Its arrays do not agree with its take and bone names (the message names the field).
        """
        if not isinstance(result, AverageResult):
            raise TypeError(f"report: expected an AverageResult, got {type(result).__name__}")
        bones = [str(b) for b in result.bone_names]
        takes = [str(t) for t in result.take_names]
        k, b, n = len(takes), len(bones), int(result.frames)
        for name, value, want in (
                ("normalized_distance", result.normalized_distance, (k, b)),
                ("bone_mean", result.bone_mean, (b,)), ("bone_std", result.bone_std, (b,)),
                ("whole_body_distance", result.whole_body_distance, (k,)),
                ("smoothed", result.smoothed, (n, b, 4)), ("raw", result.raw, (n, b, 4)),
                ("resampled", result.resampled, (k, n, b, 4)),
                ("spread_deg", result.spread_deg, (n, b))):
            if np.shape(value) != want:
                raise _shape_error(name, np.shape(value), want)
        if len(result.take_lengths) != k:
            raise ValueError(f"report: result.take_lengths has {len(result.take_lengths)} "
                             f"entries for {k} takes")
        m = result.to_metrics()
        cost = [float(c) if finite(c) else math.nan for c in m["cost_history"]]
        windows = list(m["cost_history_window"])
        if len(windows) != len(cost):
            windows = [0] * len(cost)
        settings = dict(result.settings)
        if orders is not None:
            bone_orders = _euler.bone_orders({"orders": orders}, bones)
        else:
            bone_orders = _euler.bone_orders(settings, bones)
        md = m["mean_distance"]
        mean_exact = _exact(m["bone_mean"])
        spread = np.asarray(result.spread_deg, dtype=float)
        bone_dev, mean_dev = deviations(spread)
        return cls(
            bones=bones, takes=takes, lengths=[int(v) for v in result.take_lengths],
            mode=str(m["mode"]), iterations=int(m["iterations"]), converged=bool(m["converged"]),
            frames=int(m["frames"]),
            nd=np.array([_floats(row) for row in m["normalized_distance"]]).reshape(k, b),
            nd_exact=[_exact(row) for row in m["normalized_distance"]],
            bone_mean=_floats(m["bone_mean"]), bone_std=_floats(m["bone_std"]),
            mean_exact=mean_exact, std_exact=_exact(m["bone_std"]),
            whole=_floats(m["whole_body_distance"]), whole_exact=_exact(m["whole_body_distance"]),
            mean_distance=float(md) if finite(md) else None,
            cost=cost, history_window=windows, seconds=dict(m["seconds"]), settings=settings,
            orders=bone_orders, worst=worst_bones(mean_exact),
            smoothed=np.asarray(result.smoothed, dtype=float),
            raw=np.asarray(result.raw, dtype=float),
            resampled=np.asarray(result.resampled, dtype=float),
            spread_deg=spread, bone_deviation=bone_dev, mean_deviation=mean_dev,
            warnings=tuple(str(w) for w in result.warnings),
            outliers=tuple(int(k) for k in result.outlier_takes),
            groups=tuple(group_bones(bones, result.parents)),
            feet=m.get("feet"),
        )

    @property
    def most_deviating(self):
        """The bone with the largest mean deviation in degrees (None if no value is finite)."""
        ok = np.isfinite(self.bone_deviation)
        return int(np.argmax(np.where(ok, self.bone_deviation, -np.inf))) if ok.any() else None


def deviations(spread_deg: np.ndarray) -> tuple:
    """``(per bone (B,), overall)`` means of ``spread_deg`` (L, B) over its finite values: the
    mean angle in degrees between the average and the take frames aligned to it (over frames,
    then over frames and bones); NaN / None where no value is finite."""
    ok = np.isfinite(spread_deg)
    vals = np.where(ok, spread_deg, 0.0)
    count = ok.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        per_bone = np.where(count > 0, vals.sum(axis=0) / np.maximum(count, 1), np.nan)
    overall = float(vals.sum() / ok.sum()) if ok.any() else None
    return per_bone, overall


def worst_bones(means) -> list:
    """Indices of the bones marked worst: the highest means (None: not a candidate), at most
    ``WORST_COUNT`` and never every bone (with one bone, none)."""
    n = min(WORST_COUNT, len(means) - 1)
    ok = [b for b in range(len(means)) if finite(means[b])]
    ok.sort(key=lambda b: -means[b])
    return ok[: max(n, 0)]
