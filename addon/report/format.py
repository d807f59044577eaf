"""How the report pages write numbers and text: distances x 10^3 with three decimals, DTW costs
with six significant digits, seconds with three decimals, degrees with one; "n/a" for a missing
or non-finite value, no minus sign on a value that rounds to zero; ``data-v`` exact values."""
from __future__ import annotations

import math
from functools import partial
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
    if not finite(v):
        return NA
    s = f"{float(v) * scale:.{decimals}f}"
    return s[1:] if s.startswith("-") and not s.strip("-0.") else s


fmt_e3 = partial(_fixed, decimals=3, scale=1e3)  # a normalized distance, x 10^3
fmt_seconds = partial(_fixed, decimals=3)
fmt_deg = partial(_fixed, decimals=1)


def fmt_cost(v) -> str:
    return f"{float(v):.6g}" if finite(v) else NA


def data_value(v) -> str:
    """The exact value for a ``data-v`` attribute (``repr``; empty when missing)."""
    return repr(float(v)) if finite(v) else ""


def inline_bar(v, vmax: float) -> str:
    """A small CSS bar in front of a table number, ``v / vmax`` of its track (empty: missing)."""
    if not finite(v):
        return '<span class="track"></span>'
    w = min(100.0, max(0.0, 100.0 * float(v) / vmax))
    return f'<span class="track"><span class="bar" style="width:{w:.1f}%"></span></span>'
