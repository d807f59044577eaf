"""The offline HTML report of one averaging run (pure Python + numpy; no ``bpy``).

``write_report(out_dir, result, images=None, title=None)`` writes ``out_dir/report.html`` and
``out_dir/distances.csv`` and returns the path of the page.

The page is self-contained: inline CSS and SVG, no font, script or image fetched from anywhere.
A few lines of inline JavaScript only make the tables sortable (click a column header, or open
the page as ``report.html#sort=mean-desc``); without JavaScript every table reads in skeleton
order. Images passed in ``images`` (paths relative to ``out_dir``, or absolute) are embedded as
``data:`` URIs when they are at most ``IMAGE_INLINE_MAX`` bytes, so the page can be mailed
alone; larger ones are linked relatively and must stay beside the page.

Numbers. Every distance, cost and time shown is read from ``result.to_metrics()`` (the
``metrics.json`` content), never recomputed:

- normalized DTW distances (Table 1, heatmap, whole-body distance) are shown x 10^3 with three
  decimals: ``f"{value * 1e3:.3f}"``;
- the DTW cost per iteration with six significant digits: ``f"{value:.6g}"``;
- stage times in seconds with three decimals: ``f"{value:.3f}"``;
- the spread (``result.spread_deg``, not part of metrics.json) in degrees with one decimal,
  averaged over the frames a heatmap cell covers.

Every exact value is also in the element's ``data-v`` attribute. A missing or non-finite value
is shown as "n/a". Plots expose their mapping as ``data-x0``, ``data-xscale``, ``data-y0``,
``data-yscale``: ``px = x0 + frame * xscale``, ``py = y0 - degrees * yscale``.
"""
from __future__ import annotations

import base64
import csv
import datetime as _dt
import math
import re
from pathlib import Path

import numpy as np

from . import euler as _euler
from .svg import (NA, TAKE_COLOURS, Frame, colour, decimate_index, esc, finite, legend_bar,
                  nice_ticks, scale_max, text_colour)

IMAGE_INLINE_MAX = 1_500_000
MAX_PLOT_POINTS = 400
MAX_SPREAD_COLUMNS = 240
WORST_COUNT = 3

_MIME = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg",
         ".gif": "image/gif", ".webp": "image/webp", ".svg": "image/svg+xml"}


# ----------------------------------------------------------------------------- formatting

def fmt_e3(v) -> str:
    """A normalized distance as shown: x 10^3, three decimals ("n/a" if missing)."""
    return f"{float(v) * 1e3:.3f}" if finite(v) else NA


def fmt_cost(v) -> str:
    return f"{float(v):.6g}" if finite(v) else NA


def fmt_seconds(v) -> str:
    return f"{float(v):.3f}" if finite(v) else NA


def fmt_deg(v) -> str:
    return f"{float(v):.1f}" if finite(v) else NA


def _dv(v) -> str:
    """The exact value for a ``data-v`` attribute (empty when missing)."""
    return repr(float(v)) if finite(v) else ""


# ----------------------------------------------------------------------------- bone groups

GROUPS = ("Spine and head", "Left arm", "Right arm", "Left leg", "Right leg", "Other")
_CENTRE = ("hip", "pelvis", "root", "spine", "chest", "torso", "neck", "head", "abdomen",
           "waist", "jaw", "belly", "back")
_ARM = ("shoulder", "clavicle", "collar", "arm", "elbow", "hand", "wrist", "finger", "thumb",
        "index", "middle", "ring", "pinky", "little")
_LEG = ("thigh", "upleg", "leg", "knee", "shin", "calf", "foot", "toe", "ankle", "heel")


def _side(name: str):
    low = name.lower()
    if "left" in low:
        return "Left"
    if "right" in low:
        return "Right"
    if re.search(r"(^|[^a-z])l([^a-z]|$)", low) or re.match(r"^[lL](?=[A-Z])", name):
        return "Left"
    if re.search(r"(^|[^a-z])r([^a-z]|$)", low) or re.match(r"^[rR](?=[A-Z])", name):
        return "Right"
    return None


def bone_group(name: str) -> str:
    """The body part of a bone by its name (``GROUPS``), "Other" when nothing matches."""
    low = name.lower()
    side = _side(name)
    if side and any(w in low for w in _LEG + ("hip",)) and not any(w in low for w in _ARM):
        return f"{side} leg"
    if side and any(w in low for w in _ARM):
        return f"{side} arm"
    if any(w in low for w in _CENTRE):
        return "Spine and head"
    return "Other"


def group_bones(names) -> list:
    """``[(group, [bone indices])]`` in ``GROUPS`` order, empty groups left out."""
    by = {g: [] for g in GROUPS}
    for i, n in enumerate(names):
        by[bone_group(str(n))].append(i)
    return [(g, by[g]) for g in GROUPS if by[g]]


# ----------------------------------------------------------------------------- data access

class _Data:
    """What the page shows, taken from ``result.to_metrics()`` first, the result second."""

    def __init__(self, result):
        self.result = result
        self.orders = None
        try:
            m = result.to_metrics() if hasattr(result, "to_metrics") else {}
        except Exception:  # a broken metrics dump must not lose the report
            m = {}
        self.metrics = m if isinstance(m, dict) else {}

        def get(key, *attrs):
            if key in self.metrics and self.metrics[key] is not None:
                return self.metrics[key]
            for a in (key,) + attrs:
                v = getattr(result, a, None)
                if v is not None:
                    return v
            return None

        self.get = get
        nd = get("normalized_distance")
        self.nd = self._matrix(nd)
        self.K, self.B = self.nd.shape
        bones = getattr(result, "bone_names", None) or get("bones") or []
        self.bones = [str(b) for b in bones][: self.B] if self.B else [str(b) for b in bones]
        if self.B == 0:
            self.B = len(self.bones)
        self.bones += [f"bone {i}" for i in range(len(self.bones), self.B)]
        takes = getattr(result, "take_names", None) or get("takes") or []
        self.takes = [str(t) for t in takes][: self.K] if self.K else [str(t) for t in takes]
        if self.K == 0:
            self.K = len(self.takes)
        self.takes += [f"take {i}" for i in range(len(self.takes), self.K)]
        if self.nd.size == 0:
            self.nd = np.full((self.K, self.B), np.nan)
        self.bone_mean = self._vector(get("bone_mean"), self.B)
        self.bone_std = self._vector(get("bone_std"), self.B)
        self.whole = self._vector(get("whole_body_distance"), self.K)
        self.cost = [float(c) if finite(c) else math.nan for c in (get("cost_history") or [])]
        self.seconds = get("seconds") or {}
        md = self.metrics.get("mean_distance")
        self.mean_distance = float(md) if finite(md) else None
        self.mode = str(get("mode") or "per-bone")
        self.iterations = get("iterations")
        conv = get("converged")
        self.converged = bool(conv) if conv is not None else None
        frames = get("frames")
        self.frames = int(frames) if finite(frames) else None
        lengths = (getattr(result, "take_lengths", None) or get("take_lengths")
                   or get("take_frames") or [])
        self.lengths = [int(v) if finite(v) else None for v in list(lengths)][: self.K]
        self.lengths += [None] * (self.K - len(self.lengths))
        settings = getattr(result, "settings", None)
        if not isinstance(settings, dict):
            settings = self.metrics.get("settings") if isinstance(
                self.metrics.get("settings"), dict) else {}
        self.settings = settings
        # raw values exactly as in metrics (lists), for data-v and csv
        self.nd_exact = self._exact_matrix(nd, self.K, self.B)
        self.mean_exact = self._exact_vector(get("bone_mean"), self.B)
        self.std_exact = self._exact_vector(get("bone_std"), self.B)
        self.whole_exact = self._exact_vector(get("whole_body_distance"), self.K)

    @staticmethod
    def _matrix(v) -> np.ndarray:
        if v is None:
            return np.zeros((0, 0))
        a = np.array(v, dtype=float)
        if a.ndim == 1:
            a = a[None, :]
        if a.ndim != 2:
            return np.zeros((0, 0))
        return a

    @staticmethod
    def _vector(v, n) -> np.ndarray:
        a = np.full(n, np.nan)
        if v is None:
            return a
        vals = np.array(v, dtype=float).ravel()[:n]
        a[: vals.size] = vals
        return a

    @staticmethod
    def _exact_vector(v, n) -> list:
        vals = list(np.asarray(v, dtype=object).ravel()) if v is not None else []
        vals = [float(x) if finite(x) else None for x in vals[:n]]
        return vals + [None] * (n - len(vals))

    @classmethod
    def _exact_matrix(cls, v, k, b) -> list:
        rows = [] if v is None else [list(np.asarray(r, dtype=object).ravel()) for r in v]
        out = [cls._exact_vector(rows[i] if i < len(rows) else None, b) for i in range(k)]
        return out


# ----------------------------------------------------------------------------- sections

def _notices(d: _Data) -> str:
    out = []
    if d.converged is False:
        n = d.iterations if finite(d.iterations) else NA
        out.append(
            '<div class="notice bad" id="not-converged"><strong>DBA did not converge.</strong> '
            f'It stopped after {esc(n)} iterations while the DTW cost was still falling by more '
            'than the tolerance. The average is usable, but may still change: run again with '
            'more iterations (or a larger tolerance) to be sure.</div>')
    if d.K == 1:
        out.append('<div class="notice warn" id="one-take"><strong>Only one take.</strong> '
                   'The average is that take (smoothed); distances only show the smoothing. '
                   'Record more takes to see how consistent the performer is.</div>')
    if d.B == 1:
        out.append('<div class="notice warn" id="one-bone"><strong>Only one bone</strong> '
                   'was averaged.</div>')
    return "".join(out)


def _summary(d: _Data) -> str:
    if d.converged is None:
        conv = '<span class="pill">n/a</span>'
    elif d.converged:
        conv = '<span class="pill ok">converged</span>'
    else:
        conv = '<span class="pill bad">did not converge</span>'
    mode_text = {"per-bone": "per-bone: every bone aligned in time on its own",
                 "whole-body": "whole-body: one timing per take for all bones"}.get(
        d.mode, d.mode)
    worst = _worst(d)
    if worst:
        b = worst[0]
        worst_html = f'<a href="#bone-{b}">{esc(d.bones[b])}</a>'
        worst_sub = (f'mean distance <span class="num" data-v="{_dv(d.mean_exact[b])}">'
                     f'{fmt_e3(d.mean_exact[b])}</span> x10<sup>-3</sup>')
    else:
        worst_html, worst_sub = NA, "highest mean distance"
    its = d.iterations if finite(d.iterations) else NA
    frames = d.frames if d.frames is not None else NA
    cards = [
        ("Takes", f'<span id="sum-takes">{d.K}</span>', "recordings averaged"),
        ("Average", f'<span id="sum-frames">{esc(frames)}</span> frames', "length of the result"),
        ("DBA", f'<span id="sum-iterations">{esc(its)}</span> iterations', conv),
        ("Least consistent bone", worst_html, worst_sub),
        ("Mean distance", f'<span class="num" id="sum-mean" data-v="{_dv(d.mean_distance)}">'
                          f'{fmt_e3(d.mean_distance)}</span> <span class="unit">x10<sup>-3</sup>'
                          '</span>', "all takes and bones"),
    ]
    html = ['<section id="summary"><div class="cards">']
    for label, value, sub in cards:
        html.append(f'<div class="card"><div class="label">{esc(label)}</div>'
                    f'<div class="value">{value}</div><div class="sub">{sub}</div></div>')
    html.append('</div>')
    html.append(f'<p class="mode">Mode <strong id="sum-mode">{esc(d.mode)}</strong> '
                f'({esc(mode_text)}).</p>')
    html.append('</section>')
    return "".join(html)


def _bar(v, vmax) -> str:
    """A small inline bar (CSS only) in front of a number; empty when the value is missing."""
    if not finite(v):
        return '<span class="track"></span>'
    w = min(100.0, max(0.0, 100.0 * float(v) / vmax))
    return f'<span class="track"><span class="bar" style="width:{w:.1f}%"></span></span>'


def _takes_table(d: _Data) -> str:
    rows = []
    wmax = scale_max(d.whole)
    for k in range(d.K):
        n = d.lengths[k]
        w = d.whole_exact[k]
        bar = _bar(d.whole[k], wmax)
        sw = TAKE_COLOURS[k % len(TAKE_COLOURS)]
        rows.append(f'<tr><td class="num" data-v="{k}">{k + 1}</td><td data-v="{esc(d.takes[k])}">'
                    f'<span class="swatch" style="background:{sw}"></span>'
                    f'<span class="name">{esc(d.takes[k])}</span></td><td class="num" data-v="{n if n is not None else ""}">'
                    f'{n if n is not None else NA}</td><td class="num barcell" data-v="{_dv(w)}">'
                    f'{bar}<span class="v">{fmt_e3(w)}</span></td></tr>')
    return ('<table class="sortable" id="takes-table"><thead><tr>'
            '<th data-key="index">#</th><th data-key="take">Take</th>'
            '<th data-key="frames">Frames</th>'
            '<th data-key="whole">Whole-body distance x10<sup>-3</sup></th>'
            f'</tr></thead><tbody>{"".join(rows)}</tbody></table>')


def _times_table(d: _Data) -> str:
    if not isinstance(d.seconds, dict) or not d.seconds:
        return '<p class="muted">No stage times recorded.</p>'
    rows = "".join(f'<tr><td>{esc(k)}</td><td class="num" data-v="{_dv(v)}">{fmt_seconds(v)}'
                   '</td></tr>' for k, v in d.seconds.items())
    return ('<table id="times-table"><thead><tr><th>Stage</th><th>Seconds</th></tr></thead>'
            f'<tbody>{rows}</tbody></table>')


def _settings_list(d: _Data) -> str:
    items = []
    for k, v in (d.settings or {}).items():
        if isinstance(v, (list, tuple, dict)) or v is None and False:
            continue
        if isinstance(v, float) and not math.isfinite(v):
            v = NA
        items.append(f'<span class="setting"><span class="k">{esc(k)}</span> '
                     f'<span class="v">{esc(v)}</span></span>')
    if not items:
        return ""
    return f'<p class="settings">Settings: {" ".join(items)}</p>'


def _worst(d: _Data) -> list:
    """Indices of the bones marked worst: the highest mean distances, at most WORST_COUNT and
    never every bone (with one bone, none)."""
    n = min(WORST_COUNT, d.B - 1)
    ok = [b for b in range(d.B) if finite(d.mean_exact[b])]
    ok.sort(key=lambda b: -d.mean_exact[b])
    return ok[: max(n, 0)]


def _table1(d: _Data) -> str:
    worst = _worst(d)
    mmax = scale_max(d.bone_mean)
    groups = {b: g for g, idx in group_bones(d.bones) for b in idx}
    rows = []
    for b in range(d.B):
        m, s = d.mean_exact[b], d.std_exact[b]
        cls = ' class="worst"' if b in worst else ""
        badge = (f' <span class="badge">#{worst.index(b) + 1} worst</span>'
                 if b in worst else "")
        bar = _bar(d.bone_mean[b], mmax)
        rows.append(
            f'<tr{cls} data-bone="{esc(d.bones[b])}"><td class="num" data-v="{b}">{b + 1}</td>'
            f'<td data-v="{esc(d.bones[b])}"><a href="#bone-{b}">{esc(d.bones[b])}</a>{badge}</td>'
            f'<td data-v="{esc(groups.get(b, "Other"))}" class="muted">'
            f'{esc(groups.get(b, "Other"))}</td>'
            f'<td class="num barcell mean" data-v="{_dv(m)}">{bar}<span class="v">{fmt_e3(m)}'
            f'</span></td><td class="num std" data-v="{_dv(s)}">{fmt_e3(s)}</td></tr>')
    return (
        '<section id="table1"><h2>Table 1 &middot; Distance of the average to the takes, per bone'
        '</h2><p class="help">Normalized DTW distance between the smoothed average and each '
        'take (DTW cost divided by the sum of both lengths), mean and standard deviation over '
        'the takes, x10<sup>-3</sup>. Small means the takes agree with the average. The '
        f'{len(worst)} highest means are marked. Click a column header to sort.</p>'
        '<table class="sortable" id="bone-table"><thead><tr>'
        '<th data-key="index">#</th><th data-key="bone">Bone</th><th data-key="group">Body part</th>'
        '<th data-key="mean">Mean x10<sup>-3</sup></th><th data-key="std">Std x10<sup>-3</sup></th>'
        f'</tr></thead><tbody>{"".join(rows)}</tbody></table></section>')


def _heatmap(d: _Data) -> str:
    K, B = d.K, d.B
    vmax = scale_max(d.nd)
    label_w = min(190, 14 + 7 * max([len(t) for t in d.takes] + [4]))
    cell_w = max(14.0, min(64.0, (1130.0 - label_w) / max(B, 1)))
    cell_h = 28.0 if K <= 16 else (18.0 if K <= 40 else 10.0)
    top = min(130, 16 + 6 * max([len(b) for b in d.bones] + [4]))
    width = int(math.ceil(label_w + cell_w * B + 10))
    height = int(math.ceil(top + cell_h * K + 6))
    show_text = cell_w >= 38 and cell_h >= 16
    worst = set(_worst(d))
    out = [f'<svg class="heatmap" id="heatmap" '
           f'viewBox="0 0 {width} {height}" width="{width}" height="{height}" role="img" '
           f'aria-label="normalized DTW distance, takes by bones">']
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
            v = d.nd_exact[k][b]
            t = d.nd[k, b] / vmax if finite(v) else math.nan
            x = label_w + b * cell_w
            out.append(
                f'<rect class="cell" data-take="{k}" data-bone="{b}" data-v="{_dv(v)}" '
                f'x="{x:.1f}" y="{y:.1f}" width="{cell_w:.1f}" height="{cell_h:.1f}" '
                f'fill="{colour(t)}"><title>{esc(d.takes[k])} \u00b7 {esc(d.bones[b])}: '
                f'{fmt_e3(v)} x10^-3</title></rect>')
            if show_text:
                out.append(f'<text class="celltext" x="{x + cell_w / 2:.1f}" '
                           f'y="{y + cell_h / 2:.1f}" text-anchor="middle" '
                           f'dominant-baseline="middle" style="fill:{text_colour(t)}">{fmt_e3(v)}</text>')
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


def _convergence(d: _Data) -> str:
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
    windows = list((d.settings or {}).get("history_window") or [])
    if len(windows) != n:
        windows = [0] * n
    # coarse-to-fine: mark where each stage on smoothed takes begins and ends
    i = 1
    while i < n:
        if windows[i]:
            j = i
            while j + 1 < n and windows[j + 1] == windows[i]:
                j += 1
            x0, x1 = fr.px(i + 0.5), fr.px(j + 1.5)
            out.append(f'<rect class="stage" x="{x0:.1f}" y="{fr.py(ylim[1]):.1f}" width="{x1 - x0:.1f}" '
                       f'height="{fr.py(ylim[0]) - fr.py(ylim[1]):.1f}"><title>iterations {i}-{j}: '
                       f'aligned to takes smoothed over {windows[i]} frames</title></rect>'
                       f'<text class="stagelabel" x="{(x0 + x1) / 2:.1f}" y="{fr.py(ylim[1]) + 10:.1f}">'
                       f'w={windows[i]}</text>')
            i = j + 1
        else:
            i += 1
    for i, c in enumerate(cost):
        if finite(c):
            where = (f"against takes smoothed over {windows[i]} frames" if windows[i]
                     else "against the takes")
            out.append(f'<circle class="costpt{" coarse" if windows[i] else ""}" data-v="{_dv(c)}" '
                       f'cx="{fr.px(i + 1):.1f}" '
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
            f'average stopped changing.{stages_note} Last: <span class="num" data-v="{_dv(last)}">'
            f'{fmt_cost(last)}</span>.</p>{"".join(out)}</div>')


def _whole_body(d: _Data) -> str:
    K = d.K
    vmax = scale_max(d.whole)
    label_w = min(190, 14 + 7 * max([len(t) for t in d.takes] + [4]))
    bar_h = 22
    width, height = 760, 20 + bar_h * K + 10
    plot_w = width - label_w - 90
    out = [f'<svg class="wholebody" id="wholebody-plot" '
           f'viewBox="0 0 {width} {height}" width="{width}" height="{height}" role="img" '
           'aria-label="whole-body distance per take">']
    for k in range(K):
        y = 10 + k * bar_h
        v = d.whole_exact[k]
        w = plot_w * d.whole[k] / vmax if finite(v) else 0.0
        t = d.whole[k] / vmax if finite(v) else math.nan
        out.append(f'<text class="rowlabel" x="{label_w - 6}" y="{y + bar_h / 2:.1f}" '
                   f'text-anchor="end" dominant-baseline="middle">{esc(d.takes[k][:26])}</text>')
        out.append(f'<rect class="wbbar" data-take="{k}" data-v="{_dv(v)}" x="{label_w}" '
                   f'y="{y + 3}" width="{max(w, 0.0):.1f}" height="{bar_h - 6}" '
                   f'fill="{colour(0.25 + 0.75 * t) if finite(t) else "#e0e0e0"}">'
                   f'<title>{esc(d.takes[k])}: {fmt_e3(v)} x10^-3</title></rect>')
        out.append(f'<text class="barvalue" x="{label_w + max(w, 0.0) + 6:.1f}" '
                   f'y="{y + bar_h / 2:.1f}" dominant-baseline="middle">{fmt_e3(v)}</text>')
    out.append("</svg>")
    return ('<section id="wholebody"><h2>Whole-body distance per take</h2><p class="help">'
            'Normalized DTW distance of each take to the average with one shared timing for all '
            'bones (x10<sup>-3</sup>). The longest bar is the take that differs most as a whole.'
            f'</p>{"".join(out)}</section>')


def _spread(d: _Data) -> str:
    sp = getattr(d.result, "spread_deg", None)
    if sp is None:
        sp = d.metrics.get("spread_deg")
    if sp is None:
        return ('<section id="spread"><h2>Spread around the average</h2>'
                '<p class="muted">No spread was recorded.</p></section>')
    sp = np.array(sp, dtype=float)
    if sp.ndim != 2 or sp.shape[0] == 0:
        return ('<section id="spread"><h2>Spread around the average</h2>'
                '<p class="muted">No spread was recorded.</p></section>')
    L, B = sp.shape
    ncol = min(L, MAX_SPREAD_COLUMNS)
    edges = np.linspace(0, L, ncol + 1).round().astype(int)
    cols = []
    for c in range(ncol):
        a, b = edges[c], max(edges[c + 1], edges[c] + 1)
        block = sp[a:b]
        with np.errstate(all="ignore"):
            ok = np.isfinite(block)
            cnt = ok.sum(axis=0)
            s = np.where(ok, block, 0.0).sum(axis=0)
            cols.append((a, b - 1, np.where(cnt > 0, s / np.maximum(cnt, 1), np.nan)))
    vals = np.array([c[2] for c in cols]).T  # (B, ncol)
    vmax = scale_max(vals)
    label_w = min(170, 14 + 7 * max([len(x) for x in d.bones[:B]] + [4]))
    plot_w = 1130 - label_w
    cw = plot_w / ncol
    ch = 16.0 if B <= 30 else 9.0
    height = int(18 + ch * B + 28)
    fr = Frame(int(label_w + plot_w + 10), height, (0, max(L, 1)), (0, 1),
               margin=(label_w, 10, 18, 28))
    out = [f'<svg class="spreadmap" id="spread-map" '
           f'viewBox="0 0 {fr.width} {height}" width="{fr.width}" height="{height}" role="img" '
           f'aria-label="spread in degrees, bones by frames" {fr.attrs()}>']
    bones = d.bones[:B] + [f"bone {i}" for i in range(len(d.bones), B)]
    for b in range(B):
        y = 18 + b * ch
        out.append(f'<text class="rowlabel" x="{label_w - 6}" y="{y + ch / 2:.1f}" '
                   f'text-anchor="end" dominant-baseline="middle">{esc(bones[b])}</text>')
        for c, (a, e, _) in enumerate(cols):
            v = vals[b, c]
            frames = f"frame {a}" if a == e else f"frames {a}-{e}"
            out.append(f'<rect x="{label_w + c * cw:.1f}" y="{y:.1f}" width="{cw + 0.05:.2f}" '
                       f'height="{ch:.1f}" fill="{colour(v / vmax)}"><title>{esc(bones[b])}, '
                       f'{frames}: {fmt_deg(v)}\u00b0</title></rect>')
    ticks, _ = nice_ticks(0, max(L - 1, 1), 8)
    for t in ticks:
        if 0 <= t <= L - 1 or L == 1:
            x = label_w + (t + 0.5) * plot_w / max(L, 1)
            out.append(f'<line class="grid" x1="{x:.1f}" y1="{18 + ch * B:.1f}" x2="{x:.1f}" '
                       f'y2="{18 + ch * B + 4:.1f}" /><text class="tick" x="{x:.1f}" '
                       f'y="{18 + ch * B + 15:.1f}" text-anchor="middle">{t:.0f}</text>')
    out.append(f'<text class="axlabel" x="{label_w + plot_w:.1f}" y="{height - 2}" '
               'text-anchor="end">frame of the average</text></svg>')
    flat = np.where(np.isfinite(sp), sp, -np.inf)
    if np.isfinite(flat).any() and flat.max() > -np.inf:
        f_, b_ = np.unravel_index(int(np.argmax(flat)), flat.shape)
        peak = (f'Largest spread: <strong>{esc(bones[b_])}</strong> at frame {f_} '
                f'({fmt_deg(sp[f_, b_])}\u00b0).')
    else:
        peak = ""
    legend = legend_bar(vmax, width=300, label="degrees", fmt=lambda v: f"{v:.1f}\u00b0",
                        gid="sp-grad")
    return ('<section id="spread"><h2>Spread around the average</h2><p class="help">For every '
            'bone and frame of the average: the mean angle (degrees) between the average and '
            'the take frames aligned to it along the warping paths. Dark is where the performer '
            f'is least consistent. {peak}</p><div class="scroll">{"".join(out)}</div>'
            f'<div class="legendrow">{legend}<span class="muted">mean angle to the average, '
            'degrees</span></div></section>')


def _euler_section(d: _Data) -> str:
    r = d.result
    if any(getattr(r, a, None) is None for a in ("smoothed", "raw", "resampled")):
        return ('<section id="euler"><h2>Euler angles per bone</h2><p class="muted">No '
                'rotations in the result.</p></section>')
    names0 = d.bones[: np.asarray(r.smoothed).shape[1]]
    if d.orders is not None:
        orders = _euler.bone_orders({"orders": d.orders}, names0)
    else:
        orders = _euler.bone_orders(d.settings, names0)
    curves = _euler.euler_curves(r, orders)
    sm, raw, tk, orders = curves["smoothed"], curves["raw"], curves["takes"], curves["orders"]
    L, B = sm.shape[:2]
    K = tk.shape[0]
    names = d.bones[:B] + [f"bone {i}" for i in range(len(d.bones), B)]
    takes = d.takes[:K] + [f"take {i}" for i in range(len(d.takes), K)]
    idx = decimate_index(L, MAX_PLOT_POINTS)
    xs = idx.tolist()
    worst = set(_worst(d))
    legend = ['<div class="plotlegend"><span class="sw take"></span>takes (thin)'
              '<span class="sw raw"></span>raw DBA average'
              '<span class="sw smooth"></span>smoothed average</div>']
    out = ['<section id="euler"><h2>Euler angles per bone</h2><p class="help">Rotation of '
           'each bone about X, Y and Z (degrees, in the bone\'s Euler order) against the frames '
           'of the average, as in the paper\'s Figs. 2-7: every take resampled to the length of '
           'the average (thin), the raw DBA average and the smoothed average. Angles are '
           'computed from the quaternions and unwrapped consistently, so a wrap at '
           '&plusmn;180&deg; does not draw a jump. Open a body part to see its bones.</p>',
           "".join(legend)]
    ticks_x, xlim = nice_ticks(0, max(L - 1, 1), 5)
    xlim = (0, max(L - 1, 1))
    ticks_x = [t for t in ticks_x if 0 <= t <= xlim[1]]
    groups = group_bones(names)
    open_all = B <= 24
    for g, members in groups:
        has_worst = any(b in worst for b in members)
        is_open = " open" if open_all or has_worst else ""
        out.append(f'<details class="group"{is_open} data-group="{esc(g)}"><summary>{esc(g)} '
                   f'<span class="muted">({len(members)} bone{"s" if len(members) != 1 else ""}'
                   f')</span></summary>')
        for b in members:
            mark = ' <span class="badge">worst</span>' if b in worst else ""
            out.append(f'<div class="bone" id="bone-{b}" data-bone="{esc(names[b])}"><h4>'
                       f'{esc(names[b])}{mark} <span class="muted">order {esc(orders[b])} '
                       f'&middot; mean <span data-v="{_dv(d.mean_exact[b])}">'
                       f'{fmt_e3(d.mean_exact[b])}</span> &plusmn; '
                       f'<span data-v="{_dv(d.std_exact[b])}">{fmt_e3(d.std_exact[b])}</span> '
                       'x10<sup>-3</sup></span></h4><div class="plots">')
            for c, axis in enumerate("XYZ"):
                series = [tk[k, idx, b, c] for k in range(K)] + [raw[idx, b, c], sm[idx, b, c]]
                allv = np.concatenate(series) if series else np.zeros(0)
                allv = allv[np.isfinite(allv)]
                lo, hi = (float(allv.min()), float(allv.max())) if allv.size else (-1.0, 1.0)
                if hi - lo < 2.0:  # nearly constant: show a few degrees around it
                    mid = 0.5 * (lo + hi)
                    lo, hi = mid - 1.0, mid + 1.0
                ticks_y, ylim = nice_ticks(lo, hi, 4)
                fr = Frame(372, 168, xlim, ylim, margin=(42, 8, 16, 24))
                out.append(fr.open("euler", f"{names[b]} {axis} angle",
                                   f'data-bone="{esc(names[b])}" data-axis="{axis}"'))
                out.append(fr.axes(ticks_x, ticks_y, xlabel="frame", ylabel=f"{axis} (\u00b0)"))
                for k in range(K):
                    colour_k = TAKE_COLOURS[k % len(TAKE_COLOURS)]
                    out.append(fr.polylines(xs, series[k], "take", takes[k], max_jump=180.0,
                                            extra=f' data-take="{k}" stroke="{colour_k}"'))
                out.append(fr.polylines(xs, series[K], "raw", "raw DBA average", max_jump=180.0))
                out.append(fr.polylines(xs, series[K + 1], "smooth", "smoothed average",
                                        max_jump=180.0))
                out.append("</svg>")
            out.append("</div></div>")
        out.append("</details>")
    out.append("</section>")
    return "".join(out)


def _image_src(out_dir: Path, p) -> tuple:
    path = Path(p)
    full = path if path.is_absolute() else out_dir / path
    if not full.is_file():
        return None, path.name
    mime = _MIME.get(full.suffix.lower(), "application/octet-stream")
    if full.stat().st_size <= IMAGE_INLINE_MAX:
        data = base64.b64encode(full.read_bytes()).decode("ascii")
        return f"data:{mime};base64,{data}", path.name
    try:
        rel = full.resolve().relative_to(out_dir.resolve()).as_posix()
    except ValueError:
        rel = full.resolve().as_uri()
    return rel, path.name


def _images(out_dir: Path, images) -> str:
    if not images:
        return ""
    figs = []
    for p in images:
        src, name = _image_src(out_dir, p)
        caption = esc(Path(name).stem.replace("_", " "))
        if src is None:
            figs.append(f'<figure class="missing"><div class="muted">image not found: '
                        f'{esc(name)}</div><figcaption>{caption}</figcaption></figure>')
        else:
            figs.append(f'<figure><img src="{esc(src)}" alt="{caption}" loading="lazy" />'
                        f'<figcaption>{caption}</figcaption></figure>')
    return ('<section id="images"><h2>Key frames</h2><p class="help">Renders of the average '
            f'(and the takes).</p><div class="gallery">{"".join(figs)}</div></section>')


# ----------------------------------------------------------------------------- page

_CSS = """
:root{--ink:#1d2430;--muted:#667085;--line:#e3e7ee;--bg:#f6f7f9;--card:#fff;--accent:#2f6fdb;
--bad:#b42318;--badbg:#fef3f2;--ok:#067647;--okbg:#ecfdf3;--warnbg:#fffaeb;--warn:#b54708}
*{box-sizing:border-box}
body{margin:0;background:var(--bg);color:var(--ink);font:14px/1.45 system-ui,-apple-system,
"Segoe UI",Roboto,"Helvetica Neue","DejaVu Sans",Arial,sans-serif}
header{background:#1d2430;color:#fff;padding:18px 28px}
header h1{margin:0;font-size:22px;font-weight:650}
header p{margin:4px 0 0;color:#c8d0dc;font-size:13px}
main{max-width:1220px;margin:0 auto;padding:18px 24px 40px}
section,.panel{background:var(--card);border:1px solid var(--line);border-radius:10px;
padding:14px 18px;margin:0 0 16px}
h2{font-size:17px;margin:0 0 6px}h3{font-size:15px;margin:0 0 6px}
h4{font-size:14px;margin:10px 0 4px}
.help{color:var(--muted);margin:0 0 10px;max-width:95ch}
.muted{color:var(--muted);font-weight:normal}
.cards{display:grid;grid-template-columns:repeat(5,1fr);gap:12px}
.card{border:1px solid var(--line);border-radius:8px;padding:10px 14px;background:#fbfcfe}
.card .label{color:var(--muted);font-size:12px;text-transform:uppercase;letter-spacing:.04em}
.card .value{font-size:22px;font-weight:650;margin:2px 0}
.card .value .num{font-size:18px}.card .sub{color:var(--muted);font-size:12px}
.swatch{display:inline-block;width:14px;height:4px;border-radius:2px;margin-right:8px;
vertical-align:middle}
.unit{font-size:12px;color:var(--muted);font-weight:normal}
.mode{margin:10px 0 0}
.pill{display:inline-block;padding:1px 8px;border-radius:99px;font-size:12px;font-weight:600;
background:#eef1f5}
.pill.ok{background:var(--okbg);color:var(--ok)}.pill.bad{background:var(--badbg);color:var(--bad)}
.notice{border-radius:8px;padding:10px 14px;margin:0 0 14px;border:1px solid}
.notice.bad{background:var(--badbg);border-color:#fecdca;color:var(--bad)}
.notice.warn{background:var(--warnbg);border-color:#fedf89;color:var(--warn)}
.two{display:grid;grid-template-columns:minmax(0,1fr) minmax(0,1fr);gap:16px;align-items:start}
.two>section{margin:0}
.stack>section{margin:0 0 16px}
table{border-collapse:collapse;width:100%;font-variant-numeric:tabular-nums}
th,td{padding:4px 8px;border-bottom:1px solid var(--line);text-align:left;white-space:nowrap}
th{font-size:12px;color:var(--muted);font-weight:600;background:#fafbfc;position:relative}
table.sortable th{cursor:pointer;user-select:none}
table.sortable th:hover{color:var(--ink)}
th[aria-sort=ascending]::after{content:" \\25B2"}th[aria-sort=descending]::after{content:" \\25BC"}
td.num{text-align:right}
tr.worst td{background:#fff4ed}tr.worst td:first-child{box-shadow:inset 3px 0 0 #e04f16}
.badge{display:inline-block;margin-left:6px;padding:0 6px;border-radius:99px;background:#e04f16;
color:#fff;font-size:11px;font-weight:600;vertical-align:1px}
td.barcell .track{display:inline-block;width:48px;height:9px;margin-right:8px;background:#f2f4f7;
border-radius:2px;vertical-align:middle;text-align:left;overflow:hidden}
td.barcell .bar{display:block;height:100%;background:#f79009;border-radius:2px}
td.barcell .v{display:inline-block;min-width:3.6em}
a{color:var(--accent);text-decoration:none}a:hover{text-decoration:underline}
.scroll{overflow-x:auto}
svg{max-width:100%;height:auto;font-family:inherit}
svg text{font-size:11px;fill:#344054}
svg .tick{font-size:10px;fill:#667085}svg .axlabel{font-size:10px;fill:#667085}
svg .collabel{font-size:11px}svg .collabel.worst{font-weight:700;fill:#c4320a}
svg .celltext{font-size:10px}
svg .plotbg{fill:#fff;stroke:#d0d5dd;stroke-width:.6}
svg .grid{stroke:#eaecf0;stroke-width:.6}
svg polyline{fill:none;stroke-linejoin:round;stroke-linecap:round}
svg .take{stroke-width:.9;opacity:.85}svg polyline.take:hover{stroke-width:2.4;opacity:1}svg circle.take{fill:#98a2b3}
svg .raw{stroke:#2f6fdb;stroke-width:1.3}svg circle.raw{fill:#2f6fdb}
svg .smooth{stroke:#d92d20;stroke-width:2}svg circle.smooth{fill:#d92d20}
svg .cost{stroke:#2f6fdb;stroke-width:1.6}svg .costpt{fill:#2f6fdb}svg .costpt.coarse{fill:#98a2b3}svg .stage{fill:#eef2f7}svg .stagelabel{font-size:9px;fill:#667085;text-anchor:middle}
svg .cell{stroke:#fff;stroke-width:1}
.legendrow{display:flex;align-items:center;gap:10px;margin-top:6px}
.plotlegend{display:flex;gap:6px;align-items:center;color:var(--muted);margin:0 0 8px}
.plotlegend .sw{display:inline-block;width:22px;height:0;border-top:3px solid;margin:0 4px 0 12px}
.sw.take{border-color:#a3bfe0;border-top-width:1px}.sw.raw{border-color:#2f6fdb}
.sw.smooth{border-color:#d92d20}
details.group{border-top:1px solid var(--line);padding:6px 0}
details.group>summary{cursor:pointer;font-weight:650;font-size:15px;padding:4px 0}
.bone{padding:2px 0 6px}
.plots{display:grid;grid-template-columns:repeat(3,minmax(0,1fr));gap:8px}
.gallery{display:grid;grid-template-columns:repeat(auto-fill,minmax(260px,1fr));gap:10px}
figure{margin:0}figure img{width:100%;border:1px solid var(--line);border-radius:6px}
figcaption{color:var(--muted);font-size:12px}
.settings .setting{display:inline-block;margin:2px 8px 2px 0;padding:1px 6px;background:#f2f4f7;
border-radius:4px;font-size:12px}.settings .k{color:var(--muted)}
footer{color:var(--muted);font-size:12px;max-width:1220px;margin:0 auto;padding:0 24px 30px}
@media (max-width:900px){.cards{grid-template-columns:repeat(2,1fr)}.two{grid-template-columns:1fr}
.plots{grid-template-columns:1fr}}
@media print{details.group{display:block}body{background:#fff}}
"""

# Sorting only: click a header; "#sort=<key>-<asc|desc>" sorts on load. Readable without it.
_JS = """
(function(){
function val(c){var v=c.getAttribute('data-v');if(v===null)v=c.textContent;var n=parseFloat(v);
return {s:v,n:(v!==''&&isFinite(n))?n:null};}
function sortBy(th,desc){var t=th.closest('table'),b=t.tBodies[0],i=th.cellIndex;
var rows=[].slice.call(b.rows);rows.sort(function(r1,r2){var a=val(r1.cells[i]),c=val(r2.cells[i]);
if(a.n===null&&c.n===null)return desc?c.s.localeCompare(a.s):a.s.localeCompare(c.s);
if(a.n===null)return 1;if(c.n===null)return -1;return desc?c.n-a.n:a.n-c.n;});
rows.forEach(function(r){b.appendChild(r);});
[].forEach.call(th.parentNode.cells,function(h){h.removeAttribute('aria-sort');});
th.setAttribute('aria-sort',desc?'descending':'ascending');}
[].forEach.call(document.querySelectorAll('table.sortable th'),function(th){
th.addEventListener('click',function(){sortBy(th,th.getAttribute('aria-sort')==='ascending');});});
var m=/sort=([a-z]+)-(asc|desc)/.exec(location.hash||'');
if(m){var th=document.querySelector('#bone-table th[data-key="'+m[1]+'"]');if(th)sortBy(th,m[2]==='desc');}
document.documentElement.setAttribute('data-js','ready');
})();
"""


def _section(fn, *args) -> str:
    try:
        return fn(*args)
    except Exception as exc:  # one broken part must not lose the whole report
        return (f'<section class="section-error"><p class="notice bad">This part of the report '
                f'could not be drawn: {esc(type(exc).__name__)}: {esc(exc)}</p></section>')


def render_report(result, images=None, title=None, out_dir=".", orders=None) -> str:
    """The report page as a string (see ``write_report``)."""
    d = _Data(result)
    d.orders = orders
    out_dir = Path(out_dir)
    title = title or "Average Actions report"
    stamp = _dt.datetime.now().strftime("%Y-%m-%d %H:%M")
    sub = (f"{d.K} take{'s' if d.K != 1 else ''} \u00b7 {d.B} bone{'s' if d.B != 1 else ''} "
           f"\u00b7 mode {d.mode} \u00b7 written {stamp}")
    body = [
        f'<header><h1>{esc(title)}</h1><p>{esc(sub)}</p></header><main>',
        _section(_notices, d),
        _section(_summary, d),
        '<div class="two">',
        _section(_table1, d),
        '<div class="stack">',
        f'<section id="takes"><h2>Takes</h2>{_section(_takes_table, d)}'
        f'{_section(_settings_list, d)}</section>',
        f'<section id="run">{_section(_convergence, d)}<h3>Time per stage</h3>'
        f'{_section(_times_table, d)}</section>',
        '</div></div>',
        _section(_heatmap, d),
    ]
    if d.mode == "whole-body":
        body.append(_section(_whole_body, d))
    body += [
        _section(_spread, d),
        _section(_images, out_dir, images),
        _section(_euler_section, d),
        '</main><footer>Numbers: distances x10<sup>-3</sup> with 3 decimals, DTW cost with 6 '
        'significant digits, times in seconds with 3 decimals, all read from metrics.json; '
        'spread in degrees with 1 decimal. Exact values: metrics.json and distances.csv beside '
        'this page. Euler angles are derived from the averaged quaternions for display only.'
        '</footer>',
    ]
    return ('<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8" />'
            '<meta name="viewport" content="width=device-width, initial-scale=1" />'
            f'<title>{esc(title)}</title><style>{_CSS}</style></head><body>'
            + "".join(body) + f'<script>{_JS}</script></body></html>\n')


def write_distances_csv(path, result) -> Path:
    """``takes x bones`` normalized distances (smoothed average), exact values as in
    metrics.json; header ``take,<bone>...``; a missing value is an empty cell."""
    d = _Data(result)
    path = Path(path)
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["take"] + d.bones)
        for k in range(d.K):
            w.writerow([d.takes[k]] + [repr(v) if v is not None else ""
                                       for v in d.nd_exact[k]])
    return path


def write_report(out_dir, result, images=None, title=None, orders=None) -> Path:
    """Write ``out_dir/report.html`` and ``out_dir/distances.csv``; return the page's path.

    ``result`` is an ``AverageResult`` (docs/CONTRACTS.md). ``images``: paths of renders
    (relative to ``out_dir`` or absolute) shown under "Key frames". ``title``: the page title.
    ``orders``: the Euler order of every bone for the plots (a list per bone, a dict
    bone -> order or one string, e.g. ``take.orders``); default ``result.settings["orders"]``
    if present, else "XYZ".
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    page = out_dir / "report.html"
    page.write_text(render_report(result, images=images, title=title, out_dir=out_dir,
                                  orders=orders),
                    encoding="utf-8")
    write_distances_csv(out_dir / "distances.csv", result)
    return page
