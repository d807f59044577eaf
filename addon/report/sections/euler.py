"""The paper's Figs. 2-7: every bone's X, Y and Z Euler angles of the takes, the raw DBA average
and the smoothed average against the frames of the average, grouped by body part."""
from __future__ import annotations

import numpy as np

from .. import euler as _curves
from ..data import ReportData
from ..format import data_value, esc, fmt_e3
from ..groups import group_bones
from ..svg import TAKE_COLOURS, Frame, decimate_index, nice_ticks

MAX_PLOT_POINTS = 400  # frames drawn per line at most (evenly spread, first and last kept)
OPEN_ALL_BONES = 24  # up to this many bones every body part starts open

HELP = ('<p class="help">Rotation of each bone about X, Y and Z (degrees, in the bone\'s Euler '
        'order) against the frames of the average, as in the paper\'s Figs. 2-7: every take '
        'resampled to the length of the average (thin), the raw DBA average and the smoothed '
        'average. Angles are computed from the quaternions and unwrapped consistently, so a '
        'wrap at &plusmn;180&deg; does not draw a jump. Open a body part to see its bones.</p>')
LEGEND = ('<div class="plotlegend"><span class="sw take"></span>takes (thin)'
          '<span class="sw raw"></span>raw DBA average'
          '<span class="sw smooth"></span>smoothed average</div>')


def _plot(d: ReportData, b: int, c: int, axis: str, series: list, xs: list, ticks_x: list,
          xlim: tuple) -> str:
    """One plot: the angle about ``axis`` (component ``c``) of bone ``b``; ``series`` holds the
    K takes' lines, then the raw and the smoothed average's (degrees at the frames ``xs``)."""
    K, name = d.K, d.bones[b]
    allv = np.concatenate(series) if series else np.zeros(0)
    allv = allv[np.isfinite(allv)]
    lo, hi = (float(allv.min()), float(allv.max())) if allv.size else (-1.0, 1.0)
    if hi - lo < 2.0:  # nearly constant: show a few degrees around it
        mid = 0.5 * (lo + hi)
        lo, hi = mid - 1.0, mid + 1.0
    ticks_y, ylim = nice_ticks(lo, hi, 4)
    fr = Frame(372, 168, xlim, ylim, margin=(42, 8, 16, 24))
    out = [fr.open("euler", f"{name} {axis} angle", f'data-bone="{esc(name)}" data-axis="{axis}"'),
           fr.axes(ticks_x, ticks_y, xlabel="frame", ylabel=f"{axis} (\u00b0)")]
    for k in range(K):
        colour_k = TAKE_COLOURS[k % len(TAKE_COLOURS)]
        out.append(fr.polylines(xs, series[k], "take", d.takes[k], max_jump=180.0,
                                extra=f' data-take="{k}" stroke="{colour_k}"'))
    out.append(fr.polylines(xs, series[K], "raw", "raw DBA average", max_jump=180.0))
    out.append(fr.polylines(xs, series[K + 1], "smooth", "smoothed average", max_jump=180.0))
    out.append("</svg>")
    return "".join(out)


def euler_section(d: ReportData) -> str:
    curves = _curves.curves(d.smoothed, d.raw, d.resampled, d.orders)
    sm, raw, tk, orders = curves["smoothed"], curves["raw"], curves["takes"], curves["orders"]
    L, B = sm.shape[:2]
    K = tk.shape[0]
    idx = decimate_index(L, MAX_PLOT_POINTS)
    xs = idx.tolist()
    worst = set(d.worst)
    out = ['<section id="euler"><h2>Euler angles per bone</h2>', HELP, LEGEND]
    ticks_x, xlim = nice_ticks(0, max(L - 1, 1), 5)
    xlim = (0, max(L - 1, 1))
    ticks_x = [t for t in ticks_x if 0 <= t <= xlim[1]]
    open_all = B <= OPEN_ALL_BONES
    for g, members in group_bones(d.bones):
        has_worst = any(b in worst for b in members)
        is_open = " open" if open_all or has_worst else ""
        out.append(f'<details class="group"{is_open} data-group="{esc(g)}"><summary>{esc(g)} '
                   f'<span class="muted">({len(members)} bone{"s" if len(members) != 1 else ""}'
                   f')</span></summary>')
        for b in members:
            name = d.bones[b]
            mark = ' <span class="badge">worst</span>' if b in worst else ""
            out.append(f'<div class="bone" id="bone-{b}" data-bone="{esc(name)}"><h4>'
                       f'{esc(name)}{mark} <span class="muted">order {esc(orders[b])} '
                       f'&middot; mean <span data-v="{data_value(d.mean_exact[b])}">'
                       f'{fmt_e3(d.mean_exact[b])}</span> &plusmn; '
                       f'<span data-v="{data_value(d.std_exact[b])}">{fmt_e3(d.std_exact[b])}'
                       '</span> x10<sup>-3</sup></span></h4><div class="plots">')
            for c, axis in enumerate("XYZ"):
                series = [tk[k, idx, b, c] for k in range(K)] + [raw[idx, b, c], sm[idx, b, c]]
                out.append(_plot(d, b, c, axis, series, xs, ticks_x, xlim))
            out.append("</div></div>")
        out.append("</details>")
    out.append("</section>")
    return "".join(out)
