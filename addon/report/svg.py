"""Small inline-SVG chart primitives for the report (pure Python + numpy).

Every function returns SVG markup as a string. Nothing here divides by a range or a count
without a guard, and nothing formats a non-finite number: such values are skipped (lines break
there) or shown as "n/a".
"""
from __future__ import annotations

import math

import numpy as np

from .format import esc, finite

# Sequential colour scale, light (small) to dark red (large): "small is good" reads at a glance.
_STOPS = (
    (0.00, (255, 255, 217)),
    (0.20, (254, 232, 152)),
    (0.40, (254, 178, 76)),
    (0.60, (252, 120, 52)),
    (0.80, (222, 45, 38)),
    (1.00, (140, 0, 38)),
)

# Light, distinct hues for the takes' thin lines.
TAKE_COLOURS = (
    "#8fb3d9", "#9fd3a0", "#d9b38f", "#c3a3d9", "#d99fb3",
    "#9fd3d3", "#c9c98f", "#b3b3b3", "#a3bfe0", "#d3b0a0",
)


def colour(t: float) -> str:
    """The scale's colour at ``t`` in [0, 1] (clamped; non-finite -> grey)."""
    if not finite(t):
        return "#e0e0e0"
    t = min(1.0, max(0.0, float(t)))
    for (t0, c0), (t1, c1) in zip(_STOPS, _STOPS[1:]):
        if t <= t1:
            f = 0.0 if t1 <= t0 else (t - t0) / (t1 - t0)
            r, g, b = (round(a + (b_ - a) * f) for a, b_ in zip(c0, c1))
            return f"#{r:02x}{g:02x}{b:02x}"
    r, g, b = _STOPS[-1][1]
    return f"#{r:02x}{g:02x}{b:02x}"


def text_colour(t: float) -> str:
    """Black or white text, whichever reads on ``colour(t)``."""
    return "#ffffff" if finite(t) and float(t) > 0.62 else "#1a1a1a"


def scale_max(values) -> float:
    """A positive upper bound for a colour scale starting at 0 (1.0 when nothing is positive)."""
    a = np.asarray(values, dtype=float).ravel()
    a = a[np.isfinite(a)]
    m = float(a.max()) if a.size else 0.0
    return m if m > 0.0 else 1.0


def nice_ticks(lo: float, hi: float, n: int = 5):
    """About ``n`` round tick values covering [lo, hi], and the covered (lo, hi)."""
    if not (finite(lo) and finite(hi)):
        lo, hi = 0.0, 1.0
    lo, hi = float(min(lo, hi)), float(max(lo, hi))
    if hi - lo < 1e-9:
        pad = max(abs(lo) * 0.05, 1.0)
        lo, hi = lo - pad, hi + pad
    raw = (hi - lo) / max(n, 1)
    mag = 10.0 ** math.floor(math.log10(raw))
    step = mag
    for m in (1.0, 2.0, 2.5, 5.0, 10.0):
        if raw <= m * mag:
            step = m * mag
            break
    start = math.floor(lo / step + 1e-9) * step
    stop = math.ceil(hi / step - 1e-9) * step
    count = int(round((stop - start) / step))
    ticks = [start + i * step for i in range(count + 1)]
    return ticks, (start, stop)


def fmt_tick(v: float) -> str:
    if abs(v) < 1e-12:
        return "0"
    if abs(v) >= 1000 or abs(v - round(v)) < 1e-9:
        return f"{v:.0f}"
    return f"{v:.3g}"


def coord(v: float) -> str:
    """A pixel coordinate as written: one decimal, no trailing ".0", never "-0"."""
    s = f"{v:.1f}"
    return "0" if s in ("-0.0", "0.0") else (s[:-2] if s.endswith(".0") else s)


def segments(xs, ys, max_jump=None):
    """Split a polyline where a value is not finite or (in data units) jumps more than
    ``max_jump``; returns lists of (x, y) runs with at least one point each."""
    runs, cur = [], []
    prev = None
    for x, y in zip(xs, ys):
        if not (finite(x) and finite(y)):
            if cur:
                runs.append(cur)
            cur, prev = [], None
            continue
        if prev is not None and max_jump is not None and abs(y - prev) > max_jump:
            runs.append(cur)
            cur = []
        cur.append((float(x), float(y)))
        prev = y
    if cur:
        runs.append(cur)
    return runs


def decimate_index(n: int, max_points: int) -> np.ndarray:
    """Indices of at most ``max_points`` evenly spread samples of ``n`` (first and last kept)."""
    if n <= max_points:
        return np.arange(n)
    return np.unique(np.round(np.linspace(0, n - 1, max_points)).astype(int))


class Frame:
    """A plot frame: data -> pixel mapping, exposed as data attributes.

    ``px = x0 + x * xscale`` and ``py = y0 - y * yscale``.
    """

    def __init__(self, width, height, xlim, ylim, margin=(40, 10, 16, 24)):
        self.width, self.height = width, height
        self.ml, self.mr, self.mt, self.mb = margin
        self.xlo, self.xhi = xlim
        self.ylo, self.yhi = ylim
        pw = width - self.ml - self.mr
        ph = height - self.mt - self.mb
        xr = self.xhi - self.xlo
        yr = self.yhi - self.ylo
        self.xscale = pw / xr if xr > 0 else 0.0
        self.yscale = ph / yr if yr > 0 else 0.0
        self.x0 = self.ml - self.xlo * self.xscale
        self.y0 = self.mt + self.yhi * self.yscale

    def px(self, x):
        return self.x0 + x * self.xscale

    def py(self, y):
        return self.y0 - y * self.yscale

    def attrs(self) -> str:
        return (f'data-x0="{self.x0!r}" data-xscale="{self.xscale!r}" '
                f'data-y0="{self.y0!r}" data-yscale="{self.yscale!r}"')

    def open(self, cls, label, extra="") -> str:
        return (f'<svg class="{cls}" '
                f'viewBox="0 0 {self.width} {self.height}" width="{self.width}" '
                f'height="{self.height}" role="img" aria-label="{esc(label)}" '
                f'{self.attrs()}{(" " + extra) if extra else ""}>')

    def axes(self, xticks, yticks, xlabel="", ylabel="", yfmt=fmt_tick, x_ref=None) -> str:
        """Background, grid, ticks and axis labels. With ``x_ref``, the x grid, ticks and label
        are a ``<use>`` of the element with that id (made once by :meth:`x_axis` for many
        plots of the same frame) instead of drawn here."""
        out = []
        left, right = self.ml, self.width - self.mr
        top, bottom = self.mt, self.height - self.mb
        out.append(f'<rect class="plotbg" x="{left}" y="{top}" width="{right - left}" '
                   f'height="{bottom - top}" />')
        for t in yticks:
            y = coord(self.py(t))
            out.append(f'<line class="grid" x1="{left}" y1="{y}" x2="{right}" y2="{y}" />')
            out.append(f'<text class="tick" x="{left - 4}" y="{y}" text-anchor="end" '
                       f'dominant-baseline="middle">{esc(yfmt(t))}</text>')
        if x_ref:
            out.append(f'<use href="#{esc(x_ref)}" />')
        else:
            out.append(self.x_axis(xticks, xlabel))
        if ylabel:
            out.append(f'<text class="axlabel" x="{left}" y="{top - 5}">{esc(ylabel)}</text>')
        return "".join(out)

    def x_axis(self, xticks, xlabel="") -> str:
        """The x grid lines, tick labels and axis label."""
        out = []
        right = self.width - self.mr
        top, bottom = self.mt, self.height - self.mb
        for t in xticks:
            x = coord(self.px(t))
            out.append(f'<line class="grid" x1="{x}" y1="{top}" x2="{x}" y2="{bottom}" />')
            out.append(f'<text class="tick" x="{x}" y="{bottom + 12}" '
                       f'text-anchor="middle">{esc(fmt_tick(t))}</text>')
        if xlabel:
            out.append(f'<text class="axlabel" x="{right}" y="{self.height - 1}" '
                       f'text-anchor="end">{esc(xlabel)}</text>')
        return "".join(out)

    def polylines(self, xs, ys, cls, title, max_jump=None, extra="") -> str:
        out = []
        for run in segments(xs, ys, max_jump=max_jump):
            pts = " ".join(f"{coord(self.px(x))},{coord(self.py(y))}" for x, y in run)
            if len(run) == 1:  # a lone point: draw a dot so it stays visible
                x, y = run[0]
                out.append(f'<circle class="{cls} dot" cx="{coord(self.px(x))}" '
                           f'cy="{coord(self.py(y))}" r="1.5"{extra}><title>{esc(title)}'
                           f'</title></circle>')
            else:
                out.append(f'<polyline class="{cls}" points="{pts}"{extra}><title>'
                           f'{esc(title)}</title></polyline>')
        return "".join(out)


def legend_bar(vmax: float, width=260, label="", fmt=lambda v: f"{v:.3f}", gid="g") -> str:
    """A horizontal colour legend from 0 to ``vmax``."""
    h = 34
    stops = "".join(f'<stop offset="{t:.2f}" stop-color="{colour(t)}" />'
                    for t in np.linspace(0, 1, 11))
    ticks = []
    for f in (0.0, 0.5, 1.0):
        x = 10 + f * (width - 20)
        anchor = "start" if f == 0 else ("end" if f == 1 else "middle")
        ticks.append(f'<text class="tick" x="{coord(x)}" y="{h - 2}" text-anchor="{anchor}">'
                     f'{esc(fmt(f * vmax))}</text>')
    return (f'<svg class="legend" viewBox="0 0 {width} {h}" '
            f'width="{width}" height="{h}" role="img" aria-label="colour scale {esc(label)}">'
            f'<defs><linearGradient id="{gid}" x1="0" x2="1" y1="0" y2="0">{stops}'
            f'</linearGradient></defs>'
            f'<rect x="10" y="4" width="{width - 20}" height="14" fill="url(#{gid})" '
            f'stroke="#999" stroke-width="0.5" />{"".join(ticks)}</svg>')
