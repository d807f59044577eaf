"""The spread around the average: per bone and frame, the mean angle (degrees) between the
average and the take frames aligned to it (``AverageResult.spread_deg``), as a heatmap."""
from __future__ import annotations

import numpy as np

from ..data import ReportData, deviations
from ..format import esc, fmt_deg
from ..svg import Frame, colour, legend_bar, nice_ticks, scale_max, svg_open

MAX_SPREAD_COLUMNS = 240  # columns of frames at most
CELL_BUDGET = 4000  # cells (bones x columns) at most, unless that leaves too few columns
MIN_SPREAD_COLUMNS = 24


def columns(n_frames: int, n_bones: int) -> int:
    """Columns of frames of the map: one a frame, at most ``MAX_SPREAD_COLUMNS`` and
    ``CELL_BUDGET / n_bones`` (at least ``MIN_SPREAD_COLUMNS``)."""
    return min(n_frames, max(MIN_SPREAD_COLUMNS, min(MAX_SPREAD_COLUMNS, CELL_BUDGET // max(n_bones, 1))))


def column_means(sp: np.ndarray, ncol: int) -> list:
    """``[(first frame, last frame, (B,) mean of the finite values, NaN: none)]`` of ``ncol``
    blocks of frames of ``sp`` (L, B)."""
    edges = np.linspace(0, sp.shape[0], ncol + 1).round().astype(int)
    ends = np.maximum(edges[1:], edges[:-1] + 1)
    return [(a, b - 1, deviations(sp[a:b])[0]) for a, b in zip(edges[:-1], ends)]


def spread(d: ReportData) -> str:
    sp = d.spread_deg
    L, B = sp.shape
    cols = column_means(sp, columns(L, B))
    ncol, vals = len(cols), np.array([c[2] for c in cols]).T  # (B, ncol)
    vmax = scale_max(vals)
    label_w = min(170, 14 + 7 * max([len(x) for x in d.bones] + [4]))
    plot_w = 1130 - label_w
    cw, ch = plot_w / ncol, 16.0 if B <= 30 else 9.0
    height = int(18 + ch * B + 28)
    fr = Frame(int(label_w + plot_w + 10), height, (0, max(L, 1)), (0, 1),
               margin=(label_w, 10, 18, 28))
    out = [svg_open("spreadmap", fr.width, height, "spread in degrees, bones by frames", fr.attrs(),
                    ident="spread-map")]
    for b in range(B):
        y = 18 + b * ch
        out.append(f'<text class="rowlabel" x="{label_w - 6}" y="{y + ch / 2:.1f}" '
                   f'text-anchor="end" dominant-baseline="middle">{esc(d.bones[b])}</text>')
        for c, (a, e, _) in enumerate(cols):
            v = vals[b, c]
            frames = f"frame {a}" if a == e else f"frames {a}-{e}"
            out.append(f'<rect x="{label_w + c * cw:.1f}" y="{y:.1f}" width="{cw + 0.05:.2f}" '
                       f'height="{ch:.1f}" fill="{colour(v / vmax)}"><title>{esc(d.bones[b])}, '
                       f'{frames}: {fmt_deg(v)}\u00b0</title></rect>')
    for t in nice_ticks(0, max(L - 1, 1), 8)[0]:
        if 0 <= t <= L - 1 or L == 1:
            x = label_w + (t + 0.5) * plot_w / max(L, 1)
            out.append(f'<line class="grid" x1="{x:.1f}" y1="{18 + ch * B:.1f}" x2="{x:.1f}" '
                       f'y2="{18 + ch * B + 4:.1f}" /><text class="tick" x="{x:.1f}" '
                       f'y="{18 + ch * B + 15:.1f}" text-anchor="middle">{t:.0f}</text>')
    out.append(f'<text class="axlabel" x="{label_w + plot_w:.1f}" y="{height - 2}" '
               'text-anchor="end">frame of the average</text></svg>')
    peak = ""
    if np.isfinite(sp).any():
        f_, b_ = np.unravel_index(int(np.argmax(np.where(np.isfinite(sp), sp, -np.inf))), sp.shape)
        peak = (f'Largest spread: <strong>{esc(d.bones[b_])}</strong> at frame {f_} '
                f'({fmt_deg(sp[f_, b_])}\u00b0).')
    legend = legend_bar(vmax, width=300, label="degrees", fmt=lambda v: f"{v:.1f}\u00b0",
                        gid="sp-grad")
    return ('<section id="spread"><h2>Spread around the average</h2><p class="help">For every '
            'bone and frame of the average: the mean angle (degrees) between the average and '
            'the take frames aligned to it along the warping paths. Dark is where the performer '
            f'is least consistent. {peak}</p><div class="scroll">{"".join(out)}</div>'
            f'<div class="legendrow">{legend}<span class="muted">mean angle to the average, '
            'degrees</span></div></section>')
