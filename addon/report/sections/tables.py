"""The tables: Table 1 of the paper (per bone, the mean and standard deviation of the normalized
distance), the takes (frames and whole-body distance per take) and the run's settings."""
from __future__ import annotations

import math

from ..data import ReportData
from ..format import NA, data_value, esc, fmt_e3, inline_bar
from ..svg import TAKE_COLOURS, scale_max


def table1(d: ReportData) -> str:
    worst, mmax = d.worst, scale_max(d.bone_mean)
    groups = {b: g for g, idx in d.groups for b in idx}
    rows = []
    for b, (name, m, s) in enumerate(zip(d.bones, d.bone_mean, d.bone_std)):
        cls = ' class="worst"' if b in worst else ""
        badge = f' <span class="badge">#{worst.index(b) + 1} worst</span>' if b in worst else ""
        group = esc(groups.get(b, "Other"))
        rows.append(
            f'<tr{cls} data-bone="{esc(name)}"><td class="num" data-v="{b}">{b + 1}</td>'
            f'<td data-v="{esc(name)}"><a href="#bone-{b}">{esc(name)}</a>{badge}</td>'
            f'<td data-v="{group}" class="muted">{group}</td>'
            f'<td class="num barcell mean" data-v="{data_value(m)}">{inline_bar(m, mmax)}'
            f'<span class="v">{fmt_e3(m)}</span></td><td class="num std" data-v="{data_value(s)}">'
            f'{fmt_e3(s)}</td></tr>')
    return (
        '<section id="table1"><h2>Table 1 &middot; Distance of the average to the takes, per bone'
        '</h2><p class="help">Normalized DTW distance between the smoothed average and each '
        'take (DTW cost divided by the sum of both lengths), mean and standard deviation over '
        'the takes, x10<sup>-3</sup>. Small means the takes agree with the average. The '
        f'{len(worst)} highest means are marked. Click a column header to sort.</p>'
        '<div class="scroll"><table class="sortable" id="bone-table"><thead><tr>'
        '<th data-key="index">#</th><th data-key="bone">Bone</th><th data-key="group">Body part</th>'
        '<th data-key="mean">Mean x10<sup>-3</sup></th><th data-key="std">Std x10<sup>-3</sup></th>'
        f'</tr></thead><tbody>{"".join(rows)}</tbody></table></div></section>')


def takes_table(d: ReportData) -> str:
    wmax = scale_max(d.whole)
    rows = [f'<tr><td class="num" data-v="{k}">{k + 1}</td><td data-v="{esc(name)}">'
            f'<span class="swatch" style="background:{TAKE_COLOURS[k % len(TAKE_COLOURS)]}">'
            f'</span><span class="name">{esc(name)}</span></td><td class="num" data-v="{n}">{n}</td>'
            f'<td class="num barcell" data-v="{data_value(w)}">'
            f'{inline_bar(w, wmax)}<span class="v">{fmt_e3(w)}</span></td></tr>'
            for k, (name, n, w) in enumerate(zip(d.takes, d.lengths, d.whole))]
    return ('<table class="sortable" id="takes-table"><thead><tr>'
            '<th data-key="index">#</th><th data-key="take">Take</th>'
            '<th data-key="frames">Frames</th>'
            '<th data-key="whole">Whole-body distance x10<sup>-3</sup></th>'
            f'</tr></thead><tbody>{"".join(rows)}</tbody></table>')


def settings_list(d: ReportData) -> str:
    """The run's scalar settings (lists and dicts left out); empty when there are none."""
    items = [f'<span class="setting"><span class="k">{esc(k)}</span> <span class="v">'
             f'{esc(NA if isinstance(v, float) and not math.isfinite(v) else v)}</span></span>'
             for k, v in d.settings.items() if not isinstance(v, (list, tuple, dict))]
    return f'<p class="settings">Settings: {" ".join(items)}</p>' if items else ""
