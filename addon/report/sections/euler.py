"""The paper's Figs. 2-7: every bone's X, Y and Z Euler angles of the takes, the raw DBA average
and the smoothed average against the frames of the average, grouped by body part."""
from __future__ import annotations

import re

import numpy as np

from .. import euler as _curves
from ..data import ReportData
from ..format import data_value, esc, fmt_e3
from ..svg import TAKE_COLOURS, Frame, coord, decimate_index, fmt_tick, nice_ticks
from ..thin import thin_lines

MAX_PLOT_POINTS = 400  # frames drawn per line at most (evenly spread, first and last kept)
POINT_BUDGET = 120_000  # points of all lines of the section together, about
MIN_LINE_POINTS = 24  # per line, whatever the budget
MAX_JUMP = 180.0  # degrees: a line breaks where neighbouring points differ by more
OPEN_ALL_BONES = 24  # up to this many bones every body part starts open
X_AXIS_ID = "euler-x"  # the x grid, ticks and label every plot shows (drawn once)
WIDTH, HEIGHT, MARGIN = 372, 168, (42, 8, 16, 24)


def points_per_line(n_plots: int, n_takes: int) -> tuple:
    """``(take line, average line)``: how many points a take's line and an average's line
    (raw or smoothed, twice a take's) may have in ``n_plots`` plots of ``n_takes`` takes, so
    that the section holds about ``POINT_BUDGET`` points; each between ``MIN_LINE_POINTS`` and
    ``MAX_PLOT_POINTS``. With 100 bones (300 plots) and 10 takes: 28 and 57."""
    take = POINT_BUDGET // max(n_plots * (n_takes + 4), 1)

    def clamp(n):
        return max(MIN_LINE_POINTS, min(MAX_PLOT_POINTS, n))
    return clamp(take), clamp(2 * take)


def drawn_points(frames: np.ndarray, lines: np.ndarray) -> list:
    """For ``lines`` (B, 3, K + 2, n) at ``frames`` (n,): the indices drawn of every line, as
    ``[b][c][series]`` (see ``thin.thin_lines``)."""
    B, _, S, n = lines.shape
    take_cap, avg_cap = points_per_line(3 * B, S - 2)
    takes = thin_lines(frames, lines[:, :, :-2].reshape(-1, n), take_cap, max_jump=MAX_JUMP)
    avgs = thin_lines(frames, lines[:, :, -2:].reshape(-1, n), avg_cap, max_jump=MAX_JUMP)
    return [[takes[(b * 3 + c) * (S - 2):(b * 3 + c + 1) * (S - 2)]
             + avgs[(b * 3 + c) * 2:(b * 3 + c + 1) * 2] for c in range(3)] for b in range(B)]

HELP = ('<p class="help">Rotation of each bone about X, Y and Z (degrees, in the bone\'s Euler '
        'order) against the frames of the average, as in the paper\'s Figs. 2-7: every take '
        'resampled to the length of the average (thin), the raw DBA average and the smoothed '
        'average. Angles are computed from the quaternions and unwrapped consistently, so a '
        'wrap at &plusmn;180&deg; does not draw a jump. Open a body part to see its bones.</p>')
LEGEND = ('<div class="plotlegend"><span class="sw take"></span>takes (thin)'
          '<span class="sw raw"></span>raw DBA average'
          '<span class="sw smooth"></span>smoothed average</div>')


def _x_axis(ticks_x: list, xlim: tuple) -> str:
    """The x axis all plots share, defined once (in a zero-size svg) and used by every plot.

    A ``<use>`` copy is not styled by the page's CSS selectors, so the colours and sizes of the
    grid lines and labels (those of ``svg .grid`` and ``svg .tick`` in ``page.CSS``) are
    attributes here."""
    fr = Frame(WIDTH, HEIGHT, xlim, (0.0, 1.0), margin=MARGIN)
    top, bottom, right = fr.mt, fr.height - fr.mb, fr.width - fr.mr
    xs = [(coord(fr.px(t)), fmt_tick(t)) for t in ticks_x]
    lines = "".join(f'<line class="grid" x1="{x}" y1="{top}" x2="{x}" y2="{bottom}" />'
                    for x, _ in xs)
    labels = "".join(f'<text class="tick" x="{x}" y="{bottom + 12}" text-anchor="middle">'
                     f'{esc(label)}</text>' for x, label in xs)
    return ('<svg class="shared" width="0" height="0" aria-hidden="true" '
            'style="position:absolute;width:0;height:0;overflow:hidden">'
            f'<defs><g id="{X_AXIS_ID}"><g stroke="#eaecf0" stroke-width="0.6">{lines}</g>'
            f'<g font-size="10" fill="#667085">{labels}<text class="axlabel" x="{right}" '
            f'y="{fr.height - 1}" text-anchor="end">frame</text></g></g></defs></svg>')


def _plot(d: ReportData, b: int, axis: str, series: list, keep: list, xs: np.ndarray,
          xlim: tuple) -> str:
    """One plot: the angle about ``axis`` of bone ``b``; ``series`` holds the K takes' lines,
    then the raw and the smoothed average's (degrees at the frames ``xs``), ``keep`` the indices
    of the points drawn of each."""
    K, name = d.K, d.bones[b]
    allv = np.concatenate(series) if series else np.zeros(0)
    allv = allv[np.isfinite(allv)]
    lo, hi = (float(allv.min()), float(allv.max())) if allv.size else (-1.0, 1.0)
    if hi - lo < 2.0:  # nearly constant: show a few degrees around it
        mid = 0.5 * (lo + hi)
        lo, hi = mid - 1.0, mid + 1.0
    ticks_y, ylim = nice_ticks(lo, hi, 4)
    fr = Frame(WIDTH, HEIGHT, xlim, ylim, margin=MARGIN)
    out = [fr.open("euler", f"{name} {axis} angle", f'data-bone="{esc(name)}" data-axis="{axis}"'),
           fr.axes([], ticks_y, ylabel=f"{axis} (\u00b0)", x_ref=X_AXIS_ID)]
    for k in range(K):
        colour_k = TAKE_COLOURS[k % len(TAKE_COLOURS)]
        out.append(_lines(fr, xs[keep[k]], series[k][keep[k]], "take", d.takes[k],
                          f' data-take="{k}" stroke="{colour_k}"'))
    for s, cls, title in ((K, "raw", "raw DBA average"), (K + 1, "smooth", "smoothed average")):
        out.append(_lines(fr, xs[keep[s]], series[s][keep[s]], cls, title))
    out.append("</svg>")
    return "".join(out)


_ZERO = re.compile(r"(?<![^ ,])-?0\.0(?![^ ,])")  # a coordinate "0.0" or "-0.0"
_POINT_ZERO = re.compile(r"\.0(?![^ ,])")  # a coordinate's trailing ".0"


def _points(px: np.ndarray, py: np.ndarray) -> str:
    """``"x,y x,y ..."`` of pixel coordinates, every number written as ``svg.coord`` does."""
    text = ("%.1f,%.1f " * len(px) % tuple(np.column_stack([px, py]).ravel().tolist()))[:-1]
    return _POINT_ZERO.sub("", _ZERO.sub("0", text))


def _lines(fr: Frame, xs: np.ndarray, ys: np.ndarray, cls: str, title: str, extra: str = "") -> str:
    """``fr.polylines(xs, ys, cls, title, MAX_JUMP, extra)`` with the points placed and written
    by numpy: the same markup (a run of one point is a dot), a line broken at a value that is
    not finite or a jump of more than ``MAX_JUMP``."""
    xs, ys = np.asarray(xs, dtype=float), np.asarray(ys, dtype=float)
    ok = np.flatnonzero(np.isfinite(xs) & np.isfinite(ys))
    if not ok.size:
        return ""
    cut = (np.diff(ok) > 1) | (np.abs(np.diff(ys[ok])) > MAX_JUMP)
    px, py = fr.x0 + xs[ok] * fr.xscale, fr.y0 - ys[ok] * fr.yscale
    bounds = [0, *(np.flatnonzero(cut) + 1).tolist(), ok.size]
    out, tip = [], f"<title>{esc(title)}</title>"
    for a, b in zip(bounds[:-1], bounds[1:]):
        if b - a == 1:  # a lone point: a dot so it stays visible
            out.append(f'<circle class="{cls} dot" cx="{coord(px[a])}" cy="{coord(py[a])}" '
                       f'r="1.5"{extra}>{tip}</circle>')
        else:
            out.append(f'<polyline class="{cls}" points="{_points(px[a:b], py[a:b])}"{extra}>'
                       f'{tip}</polyline>')
    return "".join(out)


def euler_section(d: ReportData) -> str:
    curves = _curves.curves(d.smoothed, d.raw, d.resampled, d.orders)
    sm, raw, tk, orders = curves["smoothed"], curves["raw"], curves["takes"], curves["orders"]
    L, B = sm.shape[:2]
    K = tk.shape[0]
    idx = decimate_index(L, MAX_PLOT_POINTS)
    # every line: (bone, axis, series) with the takes first, then the raw and smoothed average
    lines = np.concatenate([tk[:, idx], raw[None, idx], sm[None, idx]])  # (K + 2, n, B, 3)
    lines = lines.transpose(2, 3, 0, 1)  # (B, 3, K + 2, n)
    keep = drawn_points(idx, lines)
    worst = set(d.worst)
    ticks_x, xlim = nice_ticks(0, max(L - 1, 1), 5)
    xlim = (0, max(L - 1, 1))
    ticks_x = [t for t in ticks_x if 0 <= t <= xlim[1]]
    out = ['<section id="euler"><h2>Euler angles per bone</h2>', HELP, LEGEND,
           _x_axis(ticks_x, xlim)]
    open_all = B <= OPEN_ALL_BONES
    for g, members in d.groups:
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
                out.append(_plot(d, b, axis, list(lines[b, c]), keep[b][c], idx, xlim))
            out.append("</div></div>")
        out.append("</details>")
    out.append("</section>")
    return "".join(out)
