"""How the report writes numbers and text (every number on the page goes through here).

- normalized DTW distances: x 10^3 with three decimals, ``f"{value * 1e3:.3f}"``;
- DTW costs: six significant digits, ``f"{value:.6g}"``;
- times: seconds with three decimals, ``f"{value:.3f}"``;
- angles: degrees with one decimal, ``f"{value:.1f}"``;
- a missing (None) or non-finite value: ``NA``; a value that rounds to zero: no minus sign;
- the exact value of a number, for its element's ``data-v`` attribute: ``repr(float(value))``,
  empty when missing.
"""
from __future__ import annotations

import math
from html import escape

NA = "n/a"


def esc(text) -> str:
    """HTML/SVG-escaped text (quotes too, safe in attributes)."""
    return escape(str(text), quote=True)


def finite(v) -> bool:
    """True for a number that is not None, NaN or infinite."""
    try:
        return v is not None and math.isfinite(float(v))
    except (TypeError, ValueError):
        return False


def _fixed(v, decimals: int, scale: float = 1.0) -> str:
    """``v * scale`` with ``decimals`` decimals, never ``-0.000`` ("n/a" if missing)."""
    if not finite(v):
        return NA
    s = f"{float(v) * scale:.{decimals}f}"
    return s[1:] if s.startswith("-") and not s.strip("-0.") else s


def fmt_e3(v) -> str:
    """A normalized distance as shown: x 10^3, three decimals."""
    return _fixed(v, 3, 1e3)


def fmt_cost(v) -> str:
    """A DTW cost: six significant digits."""
    return f"{float(v):.6g}" if finite(v) else NA


def fmt_seconds(v) -> str:
    """A time in seconds: three decimals."""
    return _fixed(v, 3)


def fmt_deg(v) -> str:
    """An angle in degrees: one decimal."""
    return _fixed(v, 1)


def data_value(v) -> str:
    """The exact value for a ``data-v`` attribute (empty when missing)."""
    return repr(float(v)) if finite(v) else ""


def inline_bar(v, vmax: float) -> str:
    """A small bar (CSS only) drawn in front of a table number, ``v / vmax`` of its track;
    an empty track when the value is missing."""
    if not finite(v):
        return '<span class="track"></span>'
    w = min(100.0, max(0.0, 100.0 * float(v) / vmax))
    return f'<span class="track"><span class="bar" style="width:{w:.1f}%"></span></span>'
