"""The paper's Figs. 2-7: every bone's Euler angles of the takes, the raw and the smoothed average
by body part; continuous curves, each on the branch and turn nearest the smoothed average's."""
from __future__ import annotations

import numpy as np

from ...core.reference import euler_curves, euler_near
from ..data import ReportData
from ..format import data_value, esc, fmt_e3
from ..svg import TAKE_COLOURS, Frame, nice_ticks
from ..thin import thin_lines

MAX_PLOT_POINTS = 400  # frames drawn per line at most (evenly spread, first and last kept)
POINT_BUDGET = 120_000  # points of all lines of the section together, about
MIN_LINE_POINTS = 24  # per line, whatever the budget
MAX_JUMP = 180.0  # degrees: a line breaks where neighbouring points differ by more
OPEN_ALL_BONES = 24  # up to this many bones every body part starts open
X_AXIS_ID = "euler-x"  # the x grid, ticks and label every plot shows (drawn once)
WIDTH, HEIGHT, MARGIN = 372, 168, (42, 8, 16, 24)
HELP = ('<p class="help">Rotation of each bone about X, Y and Z (degrees, in the bone\'s Euler '
        'order) against the frames of the average, as in the paper\'s Figs. 2-7: every take '
        'resampled to the length of the average (thin), the raw DBA average and the smoothed '
        'average. Angles are computed from the quaternions and unwrapped consistently, so a '
        'wrap at &plusmn;180&deg; does not draw a jump. Open a body part to see its bones.</p>')
LEGEND = ('<div class="plotlegend"><span class="sw take"></span>takes (thin)'
          '<span class="sw raw"></span>raw DBA average'
          '<span class="sw smooth"></span>smoothed average</div>')


def curves(smoothed, raw, resampled, orders) -> dict:
    """``{"smoothed", "raw": (L, B, 3), "takes": (K, L, B, 3)}`` degrees of the quaternions
    ``smoothed`` and ``raw`` (L, B, 4) and ``resampled`` (K, L, B, 4); ``orders``: one a bone."""
    s = euler_curves(smoothed, orders)
    q = np.concatenate([np.asarray(raw, dtype=float)[None], np.asarray(resampled, dtype=float)])
    out = np.zeros(q.shape[:3] + (3,))  # the raw average, then the takes
    for order in sorted(set(orders)):
        idx = [b for b, o in enumerate(orders) if o == order]
        t = np.moveaxis(q[:, :, idx], 1, 0)  # every curve and bone of the order: (L, K + 1, nb, 4)
        ref = np.broadcast_to(s[:, idx][:, None], t.shape[:-1] + (3,))
        out[:, :, idx] = np.moveaxis(euler_near(t, ref, order), 1, 0)
    return {"smoothed": np.degrees(s), "raw": np.degrees(out[0]), "takes": np.degrees(out[1:])}


def points_per_line(n_plots: int, n_takes: int) -> tuple:
    """``(take line, average line)`` point caps for ``n_plots`` plots of ``n_takes`` takes: about
    ``POINT_BUDGET`` in all, an average twice a take, within [MIN_LINE_POINTS, MAX_PLOT_POINTS]."""
    take = POINT_BUDGET // max(n_plots * (n_takes + 4), 1)
    return tuple(max(MIN_LINE_POINTS, min(MAX_PLOT_POINTS, n)) for n in (take, 2 * take))


def _plot(d: ReportData, b: int, axis: str, series, keep: list, xs: np.ndarray, xlim) -> str:
    """The angle about ``axis`` of bone ``b``: ``series`` (K + 2, n) degrees at frames ``xs``, the
    takes then the raw and the smoothed average; ``keep`` the indices drawn of each."""
    K, name = d.K, d.bones[b]
    allv = series[np.isfinite(series)]
    lo, hi = (float(allv.min()), float(allv.max())) if allv.size else (-1.0, 1.0)
    if hi - lo < 2.0:  # nearly constant: show a few degrees around it
        mid = 0.5 * (lo + hi)
        lo, hi = mid - 1.0, mid + 1.0
    ticks_y, ylim = nice_ticks(lo, hi, 4)
    fr = Frame(WIDTH, HEIGHT, xlim, ylim, margin=MARGIN)
    out = [fr.open("euler", f"{name} {axis} angle", f'data-bone="{esc(name)}" data-axis="{axis}"'),
           fr.axes([], ticks_y, ylabel=f"{axis} (\u00b0)", x_ref=X_AXIS_ID)]
    styles = [("take", d.takes[k], f' data-take="{k}" stroke="{TAKE_COLOURS[k % len(TAKE_COLOURS)]}"')
              for k in range(K)] + [("raw", "raw DBA average", ""), ("smooth", "smoothed average", "")]
    out += [fr.polylines(xs[keep[s]], series[s][keep[s]], cls, title, MAX_JUMP, extra)
            for s, (cls, title, extra) in enumerate(styles)]
    return "".join(out) + "</svg>"


def euler_section(d: ReportData) -> str:
    deg, (L, B) = curves(d.smoothed, d.raw, d.resampled, d.orders), d.smoothed.shape[:2]
    idx = np.arange(L)
    if L > MAX_PLOT_POINTS:  # evenly spread frames, first and last kept
        idx = np.unique(np.round(np.linspace(0, L - 1, MAX_PLOT_POINTS)).astype(int))
    # every line: (bone, axis, series) with the takes first, then the raw and smoothed average
    lines = np.concatenate([deg["takes"][:, idx], deg["raw"][None, idx], deg["smoothed"][None, idx]])
    lines = lines.transpose(2, 3, 0, 1)
    S, n = lines.shape[2:]
    take_cap, avg_cap = points_per_line(3 * B, S - 2)
    takes = thin_lines(idx, lines[:, :, :-2].reshape(-1, n), take_cap, max_jump=MAX_JUMP)
    avgs = thin_lines(idx, lines[:, :, -2:].reshape(-1, n), avg_cap, max_jump=MAX_JUMP)
    worst = set(d.worst)
    xlim = (0, max(L - 1, 1))
    ticks_x = [t for t in nice_ticks(*xlim, 5)[0] if 0 <= t <= xlim[1]]
    out = ['<section id="euler"><h2>Euler angles per bone</h2>', HELP, LEGEND,
           Frame(WIDTH, HEIGHT, xlim, (0.0, 1.0), margin=MARGIN).x_axis(ticks_x, "frame", X_AXIS_ID)]
    for g, members in d.groups:
        is_open = " open" if B <= OPEN_ALL_BONES or worst.intersection(members) else ""
        out.append(f'<details class="group"{is_open} data-group="{esc(g)}"><summary>{esc(g)} '
                   f'<span class="muted">({len(members)} bone{"s" if len(members) != 1 else ""}'
                   f')</span></summary>')
        for b in members:
            name = d.bones[b]
            mark = ' <span class="badge">worst</span>' if b in worst else ""
            out.append(f'<div class="bone" id="bone-{b}" data-bone="{esc(name)}"><h4>'
                       f'{esc(name)}{mark} <span class="muted">order {esc(d.orders[b])} '
                       f'&middot; mean <span data-v="{data_value(d.bone_mean[b])}">'
                       f'{fmt_e3(d.bone_mean[b])}</span> &plusmn; '
                       f'<span data-v="{data_value(d.bone_std[b])}">{fmt_e3(d.bone_std[b])}'
                       '</span> x10<sup>-3</sup></span></h4><div class="plots">')
            for c, axis in enumerate("XYZ"):
                first = (b * 3 + c) * (S - 2)
                keep = takes[first:first + S - 2] + avgs[(b * 3 + c) * 2:(b * 3 + c) * 2 + 2]
                out.append(_plot(d, b, axis, lines[b, c], keep, idx, xlim))
            out.append("</div></div>")
        out.append("</details>")
    out.append("</section>")
    return "".join(out)
