"""Whole-body mode: the distance of every take to the average with one timing for all bones."""
from __future__ import annotations

from ..data import ReportData
from ..format import data_value, esc, finite, fmt_e3
from ..svg import colour, scale_max, svg_open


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
