"""The takes table (frames and whole-body distance per take) and the run's settings."""
from __future__ import annotations

import math

from ..data import ReportData
from ..format import NA, data_value, esc, fmt_e3, inline_bar
from ..svg import TAKE_COLOURS, scale_max


def takes_table(d: ReportData) -> str:
    rows = []
    wmax = scale_max(d.whole)
    for k, (name, n, w) in enumerate(zip(d.takes, d.lengths, d.whole)):
        rows.append(f'<tr><td class="num" data-v="{k}">{k + 1}</td><td data-v="{esc(name)}">'
                    f'<span class="swatch" style="background:{TAKE_COLOURS[k % len(TAKE_COLOURS)]}">'
                    f'</span><span class="name">{esc(name)}</span></td>'
                    f'<td class="num" data-v="{n}">{n}</td>'
                    f'<td class="num barcell" data-v="{data_value(w)}">'
                    f'{inline_bar(w, wmax)}<span class="v">{fmt_e3(w)}</span></td></tr>')
    return ('<table class="sortable" id="takes-table"><thead><tr>'
            '<th data-key="index">#</th><th data-key="take">Take</th>'
            '<th data-key="frames">Frames</th>'
            '<th data-key="whole">Whole-body distance x10<sup>-3</sup></th>'
            f'</tr></thead><tbody>{"".join(rows)}</tbody></table>')


def settings_list(d: ReportData) -> str:
    """The run's scalar settings (lists and dicts left out); empty when there are none."""
    items = [f'<span class="setting"><span class="k">{esc(k)}</span> '
             f'<span class="v">{esc(NA if isinstance(v, float) and not math.isfinite(v) else v)}</span></span>'
             for k, v in d.settings.items() if not isinstance(v, (list, tuple, dict))]
    return f'<p class="settings">Settings: {" ".join(items)}</p>' if items else ""
