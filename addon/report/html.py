"""The offline HTML report of one averaging run: which sections, in which order.

``write_report(out_dir, result, images=None, title=None, orders=None)`` writes
``out_dir/report.html`` and ``out_dir/distances.csv`` and returns the path of the page.

The page is self-contained: inline CSS and SVG, no font, script or image fetched from anywhere
(``page``). Images passed in ``images`` (paths relative to ``out_dir``, or absolute) are
embedded as ``data:`` URIs when they are at most ``IMAGE_INLINE_MAX`` bytes, so the page can be
mailed alone; larger ones are linked relatively and must stay beside the page
(``sections.images``).

Numbers. Every distance, cost and time shown is read from ``result.to_metrics()`` (the
``metrics.json`` content), never recomputed (``data``), and written by the rules of ``format``:
distances x 10^3 with three decimals, costs with six significant digits, seconds with three
decimals; the spread (``result.spread_deg``, not part of metrics.json) in degrees with one
decimal, averaged over the frames a heatmap cell covers. Every exact value is also in the
element's ``data-v`` attribute. A missing or non-finite value is shown as "n/a". Plots expose
their mapping as ``data-x0``, ``data-xscale``, ``data-y0``, ``data-yscale``:
``px = x0 + frame * xscale``, ``py = y0 - degrees * yscale``.
"""
from __future__ import annotations

import datetime as _dt
from pathlib import Path

from ..core.pipeline import AverageResult
from .csv import write_csv
from .data import ReportData
from .format import fmt_e3  # noqa: F401  (the distance rule, named here since version 1)
from .page import document, guarded
from .sections.convergence import convergence, times_table
from .sections.euler import MAX_PLOT_POINTS, euler_section  # noqa: F401
from .sections.feet import feet
from .sections.heatmap import heatmap
from .sections.images import IMAGE_INLINE_MAX, images as image_gallery  # noqa: F401
from .sections.spread import spread
from .sections.summary import notices, summary
from .sections.table1 import table1
from .sections.takes import settings_list, takes_table
from .sections.whole_body import whole_body


def _plural(n: int, word: str) -> str:
    return f"{n} {word}{'s' if n != 1 else ''}"


def _page(d: ReportData, images, title, out_dir: Path) -> str:
    title = title or "Average Actions report"
    stamp = _dt.datetime.now().strftime("%Y-%m-%d %H:%M")
    sub = (f"{_plural(d.K, 'take')} \u00b7 {_plural(d.B, 'bone')} \u00b7 mode {d.mode} "
           f"\u00b7 written {stamp}")
    parts = [
        guarded(notices, d),
        guarded(summary, d),
        '<div class="two">',
        guarded(table1, d),
        '<div class="stack">',
        f'<section id="takes"><h2>Takes</h2>{guarded(takes_table, d)}'
        f'{guarded(settings_list, d)}</section>',
        f'<section id="run">{guarded(convergence, d)}<h3>Time per stage</h3>'
        f'{guarded(times_table, d)}</section>',
        '</div></div>',
        guarded(heatmap, d),
    ]
    if d.mode == "whole-body":
        parts.append(guarded(whole_body, d))
    parts += [
        guarded(spread, d),
        guarded(feet, d),
        guarded(image_gallery, out_dir, images),
        guarded(euler_section, d),
    ]
    return document(title, sub, parts)


def render_report(result: AverageResult, images=None, title=None, out_dir=".",
                  orders=None) -> str:
    """The report page of ``result`` as a string (see :func:`write_report`); image paths are
    relative to ``out_dir``."""
    return _page(ReportData.from_result(result, orders=orders), images, title, Path(out_dir))


def write_report(out_dir, result: AverageResult, images=None, title=None, orders=None) -> Path:
    """Write ``out_dir/report.html`` and ``out_dir/distances.csv``; return the page's path.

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
    orders : str, list of str or dict, optional
        The Euler order of every bone for the plots (a list per bone, a dict bone -> order or
        one string, e.g. ``take.orders``); default ``result.settings["orders"]`` if present,
        else "XYZ".

    Returns
    -------
    pathlib.Path
        ``out_dir/report.html``.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    d = ReportData.from_result(result, orders=orders)
    page = out_dir / "report.html"
    page.write_text(_page(d, images, title, out_dir), encoding="utf-8")
    write_csv(out_dir / "distances.csv", d)
    return page
