"""``write_report``: the report page, its sections in page order, and ``distances.csv``. Every
number has its exact value in ``data-v``; plots map ``px = x0 + frame * xscale``,
``py = y0 - degrees * yscale`` (their ``data-x0``, ``data-xscale``, ``data-y0``, ``data-yscale``)."""
from __future__ import annotations

import csv
import datetime as _dt
from pathlib import Path

from ..core.pipeline import AverageResult
from .data import ReportData
from .format import data_value
from .page import document, guarded
from .sections import convergence, euler, feet, heatmap, spread, summary, tables
from .sections import images as gallery


def write_report(out_dir, result: AverageResult, images=None, title=None, orders=None) -> Path:
    """Write ``out_dir/report.html`` (self-contained) and ``out_dir/distances.csv`` (takes x bones
    normalized distances, the metrics.json values); return the page's path.

    Parameters
    ----------
    out_dir : path
        The folder (created if needed).
    result : AverageResult
        The run (docs/CONTRACTS.md).
    images : list of paths, optional
        Renders (relative to ``out_dir`` or absolute) shown under "Key frames".
    title : str, optional
        The page title (default "Average Actions report").
    orders : list of str, optional
        The Euler order of every bone for the plots ("XYZ" for anything but the six orders).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    d = ReportData.from_result(result, orders=orders)
    sub = (f"{d.K} take{'s' * (d.K != 1)} \u00b7 {d.B} bone{'s' * (d.B != 1)} \u00b7 mode {d.mode} "
           f"\u00b7 written {_dt.datetime.now().strftime('%Y-%m-%d %H:%M')}")
    parts = [
        guarded(summary.notices, d),
        guarded(summary.summary, d),
        '<div class="two">',
        guarded(tables.table1, d),
        '<div class="stack">',
        f'<section id="takes"><h2>Takes</h2>{guarded(tables.takes_table, d)}'
        f'{guarded(tables.settings_list, d)}</section>',
        f'<section id="run">{guarded(convergence.convergence, d)}<h3>Time per stage</h3>'
        f'{guarded(convergence.times_table, d)}</section>',
        '</div></div>',
        guarded(heatmap.heatmap, d),
        guarded(heatmap.whole_body, d) if d.mode == "whole-body" else "",
        guarded(spread.spread, d),
        guarded(feet.feet, d),
        guarded(gallery.images, out_dir, images),
        guarded(euler.euler_section, d),
    ]
    page = out_dir / "report.html"
    page.write_text(document(title or "Average Actions report", sub, parts), encoding="utf-8")
    with (out_dir / "distances.csv").open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["take"] + d.bones)
        w.writerows([d.takes[k]] + [data_value(v) for v in d.nd[k]] for k in range(d.K))
    return page
