"""The distance charts: Fig. 9 of the paper (every take and bone as a heatmap) and, in whole-body
mode, the distance of every take with one timing for all bones."""
from __future__ import annotations

import math

from ..data import ReportData
from ..format import data_value, esc, finite, fmt_e3
from ..svg import colour, legend_bar, scale_max, svg_open


def heatmap(d: ReportData) -> str:
    K, B = d.K, d.B
    vmax = scale_max(d.nd)
    label_w = min(190, 14 + 7 * max([len(t) for t in d.takes] + [4]))
    cell_w = max(14.0, min(64.0, (1130.0 - label_w) / max(B, 1)))
    cell_h = 28.0 if K <= 16 else (18.0 if K <= 40 else 10.0)
    top = min(130, 16 + 6 * max([len(b) for b in d.bones] + [4]))
    width = int(math.ceil(label_w + cell_w * B + 10))
    height = int(math.ceil(top + cell_h * K + 6))
    show_text = cell_w >= 38 and cell_h >= 16
    worst = set(d.worst)
    out = [svg_open("heatmap", width, height, "normalized DTW distance, takes by bones", ident="heatmap")]
    for b in range(B):
        x = label_w + (b + 0.5) * cell_w
        cls = "collabel worst" if b in worst else "collabel"
        out.append(f'<text class="{cls}" transform="translate({x:.1f},{top - 6}) rotate(-55)">'
                   f'{esc(d.bones[b])}</text>')
    for k in range(K):
        y = top + k * cell_h
        name = d.takes[k] if len(d.takes[k]) <= 26 else d.takes[k][:25] + "\u2026"
        out.append(f'<text class="rowlabel" x="{label_w - 6}" y="{y + cell_h / 2:.1f}" '
                   f'text-anchor="end" dominant-baseline="middle">{esc(name)}'
                   f'<title>{esc(d.takes[k])}</title></text>')
        for b in range(B):
            v = d.nd[k, b]
            t = v / vmax
            x = label_w + b * cell_w
            out.append(
                f'<rect class="cell" data-take="{k}" data-bone="{b}" data-v="{data_value(v)}" '
                f'x="{x:.1f}" y="{y:.1f}" width="{cell_w:.1f}" height="{cell_h:.1f}" '
                f'fill="{colour(t)}"><title>{esc(d.takes[k])} \u00b7 {esc(d.bones[b])}: '
                f'{fmt_e3(v)} x10^-3</title></rect>')
            if show_text:
                out.append(f'<text class="celltext" x="{x + cell_w / 2:.1f}" '
                           f'y="{y + cell_h / 2:.1f}" text-anchor="middle" '
                           f'dominant-baseline="middle" '
                           f'style="fill:{"#ffffff" if t > 0.62 else "#1a1a1a"}">'
                           f'{fmt_e3(v)}</text>')
    out.append('</svg>')
    legend = legend_bar(vmax * 1e3, width=300, label="distance x10^-3", gid="hm-grad")
    return ('<section id="fig9"><h2>Fig. 9 &middot; Distance per take and bone</h2>'
            '<p class="help">Each row is a take, each column a bone: the normalized DTW distance '
            'between that take and the smoothed average (x10<sup>-3</sup>; hover a cell for its '
            'value). Dark cells show where a take differs most from the average: an outlier take '
            'is a dark row, a difficult bone a dark column.</p>'
            f'<div class="scroll">{"".join(out)}</div>'
            f'<div class="legendrow">{legend}<span class="muted">distance x10<sup>-3</sup>, '
            'from 0 (light) to the largest value (dark)</span></div></section>')


def whole_body(d: ReportData) -> str:
    vmax = scale_max(d.whole)
    label_w = min(190, 14 + 7 * max([len(t) for t in d.takes] + [4]))
    bar_h = 22
    width, height = 760, 20 + bar_h * d.K + 10
    plot_w = width - label_w - 90
    out = [svg_open("wholebody", width, height, "whole-body distance per take", ident="wholebody-plot")]
    for k in range(d.K):
        y = 10 + k * bar_h
        v = d.whole[k]
        w = max(plot_w * v / vmax, 0.0) if finite(v) else 0.0
        out.append(f'<text class="rowlabel" x="{label_w - 6}" y="{y + bar_h / 2:.1f}" '
                   f'text-anchor="end" dominant-baseline="middle">{esc(d.takes[k][:26])}</text>')
        out.append(f'<rect class="wbbar" data-take="{k}" data-v="{data_value(v)}" x="{label_w}" '
                   f'y="{y + 3}" width="{w:.1f}" height="{bar_h - 6}" '
                   f'fill="{colour(0.25 + 0.75 * (v / vmax))}">'
                   f'<title>{esc(d.takes[k])}: {fmt_e3(v)} x10^-3</title></rect>')
        out.append(f'<text class="barvalue" x="{label_w + w + 6:.1f}" '
                   f'y="{y + bar_h / 2:.1f}" dominant-baseline="middle">{fmt_e3(v)}</text>')
    out.append("</svg>")
    return ('<section id="wholebody"><h2>Whole-body distance per take</h2><p class="help">'
            'Normalized DTW distance of each take to the average with one shared timing for all '
            'bones (x10<sup>-3</sup>). The longest bar is the take that differs most as a whole.'
            f'</p>{"".join(out)}</section>')
