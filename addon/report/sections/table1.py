"""Table 1 of the paper: per bone, the mean and standard deviation of the normalized distance."""
from __future__ import annotations

from ..data import ReportData
from ..format import data_value, esc, fmt_e3, inline_bar
from ..svg import scale_max


def table1(d: ReportData) -> str:
    worst = d.worst
    mmax = scale_max(d.bone_mean)
    groups = {b: g for g, idx in d.groups for b in idx}
    rows = []
    for b in range(d.B):
        m, s = d.bone_mean[b], d.bone_std[b]
        cls = ' class="worst"' if b in worst else ""
        badge = (f' <span class="badge">#{worst.index(b) + 1} worst</span>'
                 if b in worst else "")
        bar = inline_bar(d.bone_mean[b], mmax)
        group = esc(groups.get(b, "Other"))
        rows.append(
            f'<tr{cls} data-bone="{esc(d.bones[b])}"><td class="num" data-v="{b}">{b + 1}</td>'
            f'<td data-v="{esc(d.bones[b])}"><a href="#bone-{b}">{esc(d.bones[b])}</a>{badge}</td>'
            f'<td data-v="{group}" class="muted">{group}</td>'
            f'<td class="num barcell mean" data-v="{data_value(m)}">{bar}<span class="v">'
            f'{fmt_e3(m)}</span></td><td class="num std" data-v="{data_value(s)}">{fmt_e3(s)}'
            '</td></tr>')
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
