"""``index.html`` of a dataset run, offline like the report: one sortable row per group linking to
its report, and a chart of the groups' mean normalized distance."""
from __future__ import annotations

from .format import NA, data_value, esc, finite, fmt_deg, fmt_e3, fmt_seconds
from .page import document
from .svg import Frame, coord, fmt_tick, nice_ticks

HEADERS = ("group", "status", "takes", "frames", "fps", "mean_distance", "mean_degrees", "worst_bone",
           "outlier_takes", "stop_reason", "seconds", "error")  # labelled by their key, spaced, but
LABELS = {"mean_distance": "mean distance x10<sup>-3</sup>", "mean_degrees": "mean deviation (&deg;)",
          "stop_reason": "stop"}
BAR, GAP, LEFT, RIGHT = 16, 4, 220, 20  # chart: bar height, gap, label and right margins


def _plain(v) -> str:
    return f"{v:g}" if finite(v) else NA


NUMBERS = {"takes": _plain, "frames": _plain, "fps": _plain, "mean_distance": fmt_e3,
           "mean_degrees": fmt_deg, "seconds": fmt_seconds}


def _cell(row, key) -> str:
    v = row.get(key)
    if key in NUMBERS:
        return f'<td class="num" data-v="{data_value(v)}">{NUMBERS[key](v)}</td>'
    text = esc(", ".join(v) if key == "outlier_takes" else "" if v is None else v)
    if key == "group" and row["status"] != "failed":
        text = f'<a href="{esc(row["folder"])}/report.html">{text}</a>'
    elif key == "status":
        text = f'<span class="pill {"ok" if v == "done" else "bad" if v == "failed" else ""}">{text}</span>'
    return f"<td>{text}</td>"


def chart(rows) -> str:
    """A horizontal bar per group of its mean normalized distance (x10^-3), worst first."""
    shown = sorted((r for r in rows if finite(r.get("mean_distance"))), key=lambda r: -r["mean_distance"])
    if not shown:
        return ""
    ticks, xlim = nice_ticks(0.0, max(r["mean_distance"] for r in shown) * 1e3, 5)
    height = 30 + len(shown) * (BAR + GAP)
    fr = Frame(1120, height, (0.0, xlim[1]), (0.0, 1.0), margin=(LEFT, RIGHT, 6, 24))
    out = [fr.open("chart", "mean normalized distance of every group"),
           fr.axes(ticks, [], xlabel="mean normalized distance x10^-3", yfmt=fmt_tick)]
    for n, r in enumerate(shown):
        y = 6 + n * (BAR + GAP)
        w = fr.px(r["mean_distance"] * 1e3) - fr.px(0.0)
        out.append(f'<text class="tick" x="{LEFT - 6}" y="{y + BAR / 2}" text-anchor="end" '
                   f'dominant-baseline="middle">{esc(r["group"])}</text>'
                   f'<rect class="bar" x="{LEFT}" y="{y}" width="{coord(w)}" height="{BAR}" '
                   f'fill="#2f6fdb"><title>{esc(r["group"])}: {fmt_e3(r["mean_distance"])}e-3'
                   f'</title></rect>')
    return "".join(out) + "</svg>"


def index_html(rows) -> str:
    """The whole page for the index rows (dicts with the ``index.json`` keys)."""
    failed = sum(r["status"] == "failed" for r in rows)
    head = "".join(f'<th data-key="{k}">{LABELS.get(k, k.replace("_", " "))}</th>' for k in HEADERS)
    body = "".join("<tr>" + "".join(_cell(r, k) for k in HEADERS) + "</tr>" for r in rows)
    parts = ['<section><h2>Consistency of the groups</h2><p class="help">Mean normalized DTW '
             'distance of every group\'s takes to its average (lower: the takes agree more).</p>',
             chart(rows), '</section>',
             '<section><h2>Groups</h2><p class="help">Click a column to sort; a group\'s name '
             'opens its report.</p><div style="overflow-x:auto"><table class="sortable" '
             f'id="group-table"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>'
             '</div></section>']
    sub = f"{len(rows)} group{'' if len(rows) == 1 else 's'} \u00b7 {failed} failed"
    return document("Average Actions dataset", sub, parts)
