"""How the run went: the DTW cost per DBA iteration (coarse-to-fine stages shaded) and the time
of every stage."""
from __future__ import annotations

from itertools import groupby

from ..data import ReportData
from ..format import data_value, esc, finite, fmt_cost, fmt_seconds
from ..svg import Frame, nice_ticks


def convergence(d: ReportData) -> str:
    cost, windows = d.cost, d.history_window
    if not cost:
        return ('<div id="convergence"><h3>Convergence</h3><p class="muted">No DTW cost was '
                'recorded (no DBA iteration ran).</p></div>')
    n = len(cost)
    vals = [c for c in cost if finite(c)]
    ticks_y, ylim = nice_ticks(min(vals) if vals else 0.0, max(vals) if vals else 1.0, 4)
    ticks_x = [t for t in nice_ticks(1, max(n, 2), 5)[0] if t >= 1 and abs(t - round(t)) < 1e-9]
    fr = Frame(540, 200, (1, max(n, 2)), ylim, margin=(62, 12, 20, 26))
    out = [fr.open("convergence", "total DTW cost per iteration", 'id="convergence-plot"'),
           fr.axes(ticks_x, ticks_y, xlabel="iteration", ylabel="total DTW cost",
                   yfmt=lambda v: f"{v:.4g}"),
           fr.polylines(range(1, n + 1), cost, "cost", "total DTW cost")]
    i = 1
    for w, run in groupby(windows[1:]):  # a stage on smoothed takes: iterations i to j
        j = i + len(list(run)) - 1
        if w:
            x0, x1 = fr.px(i + 0.5), fr.px(j + 1.5)
            out.append(f'<rect class="stage" x="{x0:.1f}" y="{fr.py(ylim[1]):.1f}" '
                       f'width="{x1 - x0:.1f}" height="{fr.py(ylim[0]) - fr.py(ylim[1]):.1f}">'
                       f'<title>iterations {i}-{j}: aligned to takes smoothed over {w} '
                       f'frames</title></rect><text class="stagelabel" x="{(x0 + x1) / 2:.1f}" '
                       f'y="{fr.py(ylim[1]) + 10:.1f}">w={w}</text>')
        i = j + 1
    for i, c in enumerate(cost):
        if finite(c):
            where = (f"against takes smoothed over {windows[i]} frames" if windows[i]
                     else "against the takes")
            out.append(f'<circle class="costpt{" coarse" if windows[i] else ""}" '
                       f'data-v="{data_value(c)}" cx="{fr.px(i + 1):.1f}" '
                       f'cy="{fr.py(c):.1f}" r="{2.5 if n <= 60 else 1.2}"><title>iteration '
                       f'{i}: {fmt_cost(c)} ({where})</title></circle>')
    stages_note = (" Shaded: the coarse-to-fine stages, where the average was aligned to smoothed "
                   "takes (w = smoothing window in frames); their costs are against those smoothed "
                   "takes, so the curve steps up where the stages end." if any(windows) else "")
    return ('<div id="convergence"><h3>Convergence</h3><p class="help">Total DTW cost of all '
            'takes and bones to the average after each DBA iteration. A flat end means the '
            f'average stopped changing.{stages_note} Last: <span class="num" '
            f'data-v="{data_value(cost[-1])}">{fmt_cost(cost[-1])}</span>.</p>{"".join(out)}</svg></div>')


def times_table(d: ReportData) -> str:
    if not d.seconds:
        return '<p class="muted">No stage times recorded.</p>'
    rows = "".join(f'<tr><td>{esc(k)}</td><td class="num" data-v="{data_value(v)}">'
                   f'{fmt_seconds(v)}</td></tr>' for k, v in d.seconds.items())
    return ('<table id="times-table"><thead><tr><th>Stage</th><th>Seconds</th></tr></thead>'
            f'<tbody>{rows}</tbody></table>')
