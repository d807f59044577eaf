"""``distances.csv``: the normalized distance of the smoothed average to every take, per bone."""
from __future__ import annotations

import csv
from pathlib import Path

from ..core.pipeline import AverageResult
from .data import ReportData


def write_csv(path, d: ReportData) -> Path:
    """Write the ``takes x bones`` table of ``d`` to ``path``; return the path."""
    path = Path(path)
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["take"] + d.bones)
        for k in range(d.K):
            w.writerow([d.takes[k]] + [repr(v) if v is not None else "" for v in d.nd_exact[k]])
    return path


def write_distances_csv(path, result: AverageResult) -> Path:
    """``takes x bones`` normalized distances (smoothed average), exact values as in
    metrics.json; header ``take,<bone>...``; a missing value is an empty cell. Returns ``path``."""
    return write_csv(path, ReportData.from_result(result))
