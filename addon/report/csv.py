"""``distances.csv``: the normalized distance of the smoothed average to every take, per bone."""
from __future__ import annotations

import csv
from pathlib import Path

from .data import ReportData


def write_csv(path, d: ReportData) -> Path:
    """Write the ``takes x bones`` table of ``d`` to ``path`` (header ``take,<bone>...``, the
    exact metrics.json values, an empty cell where one is missing); return the path."""
    path = Path(path)
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["take"] + d.bones)
        for k in range(d.K):
            w.writerow([d.takes[k]] + [repr(v) if v is not None else "" for v in d.nd_exact[k]])
    return path
