"""How the run went: the DTW cost per DBA iteration (with coarse-to-fine stages marked) and the
time of every stage."""
from __future__ import annotations

from ..data import ReportData
from ..format import data_value, esc, finite, fmt_cost, fmt_seconds
from ..svg import Frame, nice_ticks


def convergence(d: ReportData) -> str:
    cost = d.cost
    if not cost:
        return ('<div id="convergence"><h3>Convergence</h3><p class="muted">No DTW cost was '
                'recorded (no DBA iteration ran).</p></div>')
    n = len(cost)
    vals = [c for c in cost if finite(c)]
    ticks_y, ylim = nice_ticks(min(vals) if vals else 0.0, max(vals) if vals else 1.0, 4)
    ticks_x, xlim = nice_ticks(1, max(n, 2), 5)
    ticks_x = [t for t in ticks_x if t >= 1 and abs(t - round(t)) < 1e-9]
    xlim = (1, max(n, 2))
    fr = Frame(540, 200, xlim, ylim, margin=(62, 12, 20, 26))
    xs = list(range(1, n + 1))
    out = [fr.open("convergence", "total DTW cost per iteration", 'id="convergence-plot"'),
           fr.axes(ticks_x, ticks_y, xlabel="iteration", ylabel="total DTW cost",
                   yfmt=lambda v: f"{v:.4g}"),
           fr.polylines(xs, cost, "cost", "total DTW cost")]
    windows = d.history_window
    # coarse-to-fine: mark where each stage on smoothed takes begins and ends
    i = 1
    while i < n:
        if windows[i]:
            j = i
            while j + 1 < n and windows[j + 1] == windows[i]:
                j += 1
            x0, x1 = fr.px(i + 0.5), fr.px(j + 1.5)
            out.append(f'<rect class="stage" x="{x0:.1f}" y="{fr.py(ylim[1]):.1f}" '
                       f'width="{x1 - x0:.1f}" height="{fr.py(ylim[0]) - fr.py(ylim[1]):.1f}">'
                       f'<title>iterations {i}-{j}: aligned to takes smoothed over {windows[i]} '
                       f'frames</title></rect><text class="stagelabel" x="{(x0 + x1) / 2:.1f}" '
                       f'y="{fr.py(ylim[1]) + 10:.1f}">w={windows[i]}</text>')
            i = j + 1
        else:
            i += 1
    for i, c in enumerate(cost):
        if finite(c):
            where = (f"against takes smoothed over {windows[i]} frames" if windows[i]
                     else "against the takes")
            out.append(f'<circle class="costpt{" coarse" if windows[i] else ""}" '
                       f'data-v="{data_value(c)}" cx="{fr.px(i + 1):.1f}" '
                       f'cy="{fr.py(c):.1f}" r="{2.5 if n <= 60 else 1.2}"><title>iteration '
                       f'{i}: {fmt_cost(c)} ({where})</title></circle>')
    out.append("</svg>")
    last = cost[-1]
    stages_note = ""
    if any(windows):
        stages_note = (" Shaded: the coarse-to-fine stages, where the average was aligned to "
                       "smoothed takes (w = smoothing window in frames); their costs are against "
                       "those smoothed takes, so the curve steps up where the stages end.")
    return ('<div id="convergence"><h3>Convergence</h3><p class="help">Total DTW cost of all '
            'takes and bones to the average after each DBA iteration. A flat end means the '
            f'average stopped changing.{stages_note} Last: <span class="num" '
            f'data-v="{data_value(last)}">{fmt_cost(last)}</span>.</p>{"".join(out)}</div>')


def times_table(d: ReportData) -> str:
    if not d.seconds:
        return '<p class="muted">No stage times recorded.</p>'
    rows = "".join(f'<tr><td>{esc(k)}</td><td class="num" data-v="{data_value(v)}">'
                   f'{fmt_seconds(v)}</td></tr>' for k, v in d.seconds.items())
    return ('<table id="times-table"><thead><tr><th>Stage</th><th>Seconds</th></tr></thead>'
            f'<tbody>{rows}</tbody></table>')
