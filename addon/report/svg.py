"""Inline-SVG chart primitives of the report pages; non-finite values are skipped or "n/a"."""
from __future__ import annotations

import math
import re

import numpy as np

from .format import esc, finite

# Sequential colour scale, light (small) to dark red (large): "small is good" reads at a glance.
_STOPS = ((0.00, (255, 255, 217)), (0.20, (254, 232, 152)), (0.40, (254, 178, 76)),
          (0.60, (252, 120, 52)), (0.80, (222, 45, 38)), (1.00, (140, 0, 38)))

# Light, distinct hues for the takes' thin lines.
TAKE_COLOURS = ("#8fb3d9", "#9fd3a0", "#d9b38f", "#c3a3d9", "#d99fb3",
                "#9fd3d3", "#c9c98f", "#b3b3b3", "#a3bfe0", "#d3b0a0")
_ZERO = re.compile(r"(?<![^ ,])-?0\.0(?![^ ,])")  # a coordinate "0.0" or "-0.0"
_POINT_ZERO = re.compile(r"\.0(?![^ ,])")  # a coordinate's trailing ".0"


def colour(t: float) -> str:
    """The scale's colour at ``t`` in [0, 1] (clamped; non-finite -> grey)."""
    if not finite(t):
        return "#e0e0e0"
    t = min(1.0, max(0.0, float(t)))
    (t0, c0), (t1, c1) = next((a, b) for a, b in zip(_STOPS, _STOPS[1:]) if t <= b[0])
    f = (t - t0) / (t1 - t0)
    return "#" + "".join(f"{round(a + (b - a) * f):02x}" for a, b in zip(c0, c1))


def scale_max(values) -> float:
    """A positive upper bound for a colour scale starting at 0 (1.0 when nothing is positive)."""
    a = np.asarray(values, dtype=float)
    m = float(a[np.isfinite(a)].max(initial=0.0))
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
    step = next((m * mag for m in (1.0, 2.0, 2.5, 5.0, 10.0) if raw <= m * mag), mag)
    start = math.floor(lo / step + 1e-9) * step
    stop = math.ceil(hi / step - 1e-9) * step
    count = int(round((stop - start) / step))
    return [start + i * step for i in range(count + 1)], (start, stop)


def fmt_tick(v: float) -> str:
    if abs(v) < 1e-12:
        return "0"
    return f"{v:.0f}" if abs(v) >= 1000 or abs(v - round(v)) < 1e-9 else f"{v:.3g}"


def coord(v: float) -> str:
    """A pixel coordinate as written: one decimal, no trailing ".0", never "-0"."""
    return _POINT_ZERO.sub("", _ZERO.sub("0", f"{v:.1f}"))


def svg_open(cls: str, width, height, label: str, extra: str = "", ident: str = "") -> str:
    """An ``<svg>`` start tag of ``width`` x ``height`` px; ``extra``: more attributes."""
    ident = f' id="{ident}"' if ident else ""
    return (f'<svg class="{cls}"{ident} viewBox="0 0 {width} {height}" width="{width}" height="{height}" '
            f'role="img" aria-label="{esc(label)}"{(" " + extra) if extra else ""}>')


class Frame:
    """A plot of ``width`` x ``height`` px, ``margin`` (left, right, top, bottom) around the data
    box ``xlim`` x ``ylim``: ``px = x0 + x * xscale``, ``py = y0 - y * yscale``."""

    def __init__(self, width, height, xlim, ylim, margin=(40, 10, 16, 24)):
        self.width, self.height = width, height
        self.ml, self.mr, self.mt, self.mb = margin
        xr, yr = xlim[1] - xlim[0], ylim[1] - ylim[0]
        self.xscale = (width - self.ml - self.mr) / xr if xr > 0 else 0.0
        self.yscale = (height - self.mt - self.mb) / yr if yr > 0 else 0.0
        self.x0 = self.ml - xlim[0] * self.xscale
        self.y0 = self.mt + ylim[1] * self.yscale

    def px(self, x):
        return self.x0 + x * self.xscale

    def py(self, y):
        return self.y0 - y * self.yscale

    def attrs(self) -> str:
        return (f'data-x0="{self.x0!r}" data-xscale="{self.xscale!r}" '
                f'data-y0="{self.y0!r}" data-yscale="{self.yscale!r}"')

    def open(self, cls, label, extra="") -> str:
        return svg_open(cls, self.width, self.height, label,
                        self.attrs() + (" " + extra if extra else ""))

    def axes(self, xticks, yticks, xlabel="", ylabel="", yfmt=fmt_tick, x_ref=None) -> str:
        """Background, grid, ticks and axis labels; with ``x_ref``, the x axis is a ``<use>`` of
        that id (made once by :meth:`x_axis` for many plots of the same frame)."""
        left, right = self.ml, self.width - self.mr
        top, bottom = self.mt, self.height - self.mb
        out = [f'<rect class="plotbg" x="{left}" y="{top}" width="{right - left}" '
               f'height="{bottom - top}" />']
        for t in yticks:
            y = coord(self.py(t))
            out.append(f'<line class="grid" x1="{left}" y1="{y}" x2="{right}" y2="{y}" />'
                       f'<text class="tick" x="{left - 4}" y="{y}" text-anchor="end" '
                       f'dominant-baseline="middle">{esc(yfmt(t))}</text>')
        out.append(f'<use href="#{esc(x_ref)}" />' if x_ref else self.x_axis(xticks, xlabel))
        if ylabel:
            out.append(f'<text class="axlabel" x="{left}" y="{top - 5}">{esc(ylabel)}</text>')
        return "".join(out)

    def x_axis(self, xticks, xlabel="", define=None) -> str:
        """The x grid lines, tick labels and axis label; with ``define``, a hidden definition of that
        id for ``axes(x_ref=define)``, styled by attributes (CSS does not reach a ``<use>`` copy)."""
        bottom = self.height - self.mb
        xs = [coord(self.px(t)) for t in xticks]
        grid = [f'<line class="grid" x1="{x}" y1="{self.mt}" x2="{x}" y2="{bottom}" />' for x in xs]
        ticks = [f'<text class="tick" x="{x}" y="{bottom + 12}" text-anchor="middle">'
                 f'{esc(fmt_tick(t))}</text>' for x, t in zip(xs, xticks)]
        label = (f'<text class="axlabel" x="{self.width - self.mr}" y="{self.height - 1}" '
                 f'text-anchor="end">{esc(xlabel)}</text>' if xlabel else "")
        if define is None:
            return "".join(a + b for a, b in zip(grid, ticks)) + label
        return ('<svg class="shared" width="0" height="0" aria-hidden="true" '
                'style="position:absolute;width:0;height:0;overflow:hidden">'
                f'<defs><g id="{define}"><g stroke="#eaecf0" stroke-width="0.6">{"".join(grid)}</g>'
                f'<g font-size="10" fill="#667085">{"".join(ticks)}{label}</g></g></defs></svg>')

    def polylines(self, xs, ys, cls, title, max_jump=None, extra="") -> str:
        """A ``<polyline>`` per unbroken run of the points (broken where a value is not finite or
        jumps by more than ``max_jump``), a dot for a lone point; ``extra``: more attributes."""
        xs, ys = np.asarray(xs, dtype=float), np.asarray(ys, dtype=float)
        ok = np.flatnonzero(np.isfinite(xs) & np.isfinite(ys))
        if not ok.size:
            return ""
        jump = np.inf if max_jump is None else max_jump
        cut = (np.diff(ok) > 1) | (np.abs(np.diff(ys[ok])) > jump)
        px, py = self.px(xs[ok]), self.py(ys[ok])
        bounds = [0, *(np.flatnonzero(cut) + 1).tolist(), ok.size]
        out, tip = [], f"<title>{esc(title)}</title>"
        for a, b in zip(bounds[:-1], bounds[1:]):
            if b - a == 1:  # a lone point: a dot so it stays visible
                out.append(f'<circle class="{cls} dot" cx="{coord(px[a])}" cy="{coord(py[a])}" '
                           f'r="1.5"{extra}>{tip}</circle>')
                continue
            text = ("%.1f,%.1f " * (b - a) % tuple(np.column_stack([px[a:b], py[a:b]]).ravel().tolist()))
            points = _POINT_ZERO.sub("", _ZERO.sub("0", text[:-1]))
            out.append(f'<polyline class="{cls}" points="{points}"{extra}>{tip}</polyline>')
        return "".join(out)


def legend_bar(vmax: float, width=260, label="", fmt=lambda v: f"{v:.3f}", gid="g") -> str:
    """A horizontal colour legend from 0 to ``vmax``."""
    h = 34
    stops = "".join(f'<stop offset="{t:.2f}" stop-color="{colour(t)}" />'
                    for t in np.linspace(0, 1, 11))
    ticks = "".join(f'<text class="tick" x="{coord(10 + f * (width - 20))}" y="{h - 2}" '
                    f'text-anchor="{anchor}">{esc(fmt(f * vmax))}</text>'
                    for f, anchor in ((0.0, "start"), (0.5, "middle"), (1.0, "end")))
    return (svg_open("legend", width, h, f"colour scale {label}")
            + f'<defs><linearGradient id="{gid}" x1="0" x2="1" y1="0" y2="0">{stops}'
            f'</linearGradient></defs><rect x="10" y="4" width="{width - 20}" height="14" '
            f'fill="url(#{gid})" stroke="#999" stroke-width="0.5" />{ticks}</svg>')
