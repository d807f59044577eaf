"""The top of the page: notices (not converged, one take, one bone) and the summary cards."""
from __future__ import annotations

import numpy as np

from ..data import ReportData
from ..format import NA, data_value, esc, finite, fmt_deg, fmt_e3

MODE_TEXT = {"per-bone": "per-bone: every bone aligned in time on its own",
             "whole-body": "whole-body: one timing per take for all bones"}


def notices(d: ReportData) -> str:
    outliers = ", ".join(esc(d.takes[k]) for k in d.outliers)
    shown = [
        (not d.converged, "bad", "not-converged", '<strong>DBA did not converge.</strong> It stopped '
         f'after {esc(d.iterations)} iteration{"s" * (d.iterations != 1)} while the DTW cost was '
         'still falling by more than the tolerance. The average is usable, but may still change: '
         'run again with more iterations (or a larger tolerance) to be sure.'),
        (d.K == 1, "warn", "one-take", '<strong>Only one take.</strong> The average is that take '
         '(smoothed); distances only show the smoothing. Record more takes to see how consistent '
         'the performer is.'),
        (d.B == 1, "warn", "one-bone", '<strong>Only one bone</strong> was averaged.'),
        (d.outliers, "warn", "outliers", f'<strong>Far from the others:</strong> {outliers} (more '
         'than twice the median take\'s distance; a dark row in Fig. 9). Leave a failed take out '
         'with <code>--exclude</code>.'),
        (d.warnings, "warn", "run-warnings", '<strong>Notes on the takes</strong><ul>'
         + "".join(f"<li>{esc(w)}</li>" for w in d.warnings) + '</ul>'),
    ]
    return "".join(f'<div class="notice {cls}" id="{ident}">{text}</div>'
                   for on, cls, ident, text in shown if on)


def _degrees(ident: str, v) -> str:
    """An angle of the summary: one decimal and a degree sign, the exact value in ``data-v``."""
    return (f'<span class="num" id="{ident}" data-v="{data_value(v)}">{fmt_deg(v)}</span>'
            f'{"&deg;" if finite(v) else ""}')


def summary(d: ReportData) -> str:
    """The summary cards: mean distance and mean deviation (degrees) of all bones and of the least
    consistent bone (and of the bone deviating most in degrees, when visibly more)."""
    conv = ('<span class="pill ok">converged</span>' if d.converged
            else '<span class="pill bad">did not converge</span>')
    dev = d.bone_deviation
    if d.worst:
        b = d.worst[0]
        worst_html = f'<a href="#bone-{b}">{esc(d.bones[b])}</a>'
        worst_sub = (f'mean distance <span class="num" data-v="{data_value(d.bone_mean[b])}">'
                     f'{fmt_e3(d.bone_mean[b])}</span> x10<sup>-3</sup>, '
                     f'{_degrees("sum-worst-deviation", dev[b])} mean deviation')
        most = int(np.argmax(np.where(np.isfinite(dev), dev, -np.inf)))
        if np.isfinite(dev).any() and most != b and fmt_deg(dev[most]) != fmt_deg(dev[b]):
            worst_sub += (f'; in degrees <a href="#bone-{most}" id="sum-most-deviating">'
                          f'{esc(d.bones[most])}</a> '
                          f'({_degrees("sum-most-deviation", dev[most])})')
    else:
        worst_html, worst_sub = NA, "highest mean distance"
    cards = [
        ("Takes", f'<span id="sum-takes">{d.K}</span>', "recordings averaged"),
        ("Average", f'<span id="sum-frames">{esc(d.frames)}</span> frames',
         "length of the result"),
        ("DBA", f'<span id="sum-iterations">{esc(d.iterations)}</span> iterations', conv),
        ("Least consistent bone", worst_html, worst_sub),
        ("Mean distance", f'<span class="num" id="sum-mean" '
                          f'data-v="{data_value(d.mean_distance)}">{fmt_e3(d.mean_distance)}'
                          '</span> <span class="unit">x10<sup>-3</sup></span>',
         f'all takes and bones; {_degrees("sum-deviation", d.mean_deviation)} mean deviation'),
    ]
    cards = "".join(f'<div class="card"><div class="label">{esc(label)}</div>'
                    f'<div class="value">{value}</div><div class="sub">{sub}</div></div>'
                    for label, value, sub in cards)
    return (f'<section id="summary"><div class="cards">{cards}</div><p class="mode">Mode <strong '
            f'id="sum-mode">{esc(d.mode)}</strong> ({esc(MODE_TEXT.get(d.mode, d.mode))}).</p></section>')
