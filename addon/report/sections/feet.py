"""Feet: a contact timeline (takes, the average, where it was locked) and the skating figures."""
from __future__ import annotations

import statistics

from ..data import ReportData
from ..format import esc

MAX_FEET = 6  # foot joints drawn (the first ones: ankles and toes of most skeletons)
ROW, LABEL, WIDTH = 9, 190, 900


def feet(d: ReportData) -> str:
    """The section, empty when the run measured no feet."""
    if not d.feet:
        return ""
    names = list(d.feet["joints"])
    shown, c = names[:MAX_FEET], d.feet["contacts"]
    rows = [(f"{take} · {foot}", c["takes"][take][foot], "#98a2b3") for foot in shown for take in d.takes]
    rows += [(f"average · {foot}", c["average"][foot], "#2f6fdb") for foot in shown]
    rows += [(f"locked · {foot}", c["locked"][foot], "#d92d20") for foot in shown if c["locked"][foot]]
    end = max([e for _n, iv, _c in rows for _s, e in iv] + [1e-9])
    scale = (WIDTH - LABEL - 10) / end
    parts = []
    for r, (label, intervals, colour) in enumerate(rows):
        y = r * ROW
        parts.append(f'<text x="0" y="{y + ROW - 2}" class="tick">{esc(label)}</text>')
        parts.extend(f'<rect x="{LABEL + s * scale:.1f}" y="{y + 1}" width="{max((e - s) * scale, 1.0):.1f}" '
                     f'height="{ROW - 2}" fill="{colour}"><title>{s:.3f}-{e:.3f} s</title></rect>'
                     for s, e in intervals)
    height = len(rows) * ROW + 14
    parts.append(f'<text x="{LABEL}" y="{height - 2}" class="axlabel">0 s</text>'
                 f'<text x="{WIDTH - 10}" y="{height - 2}" class="axlabel" text-anchor="end">{end:.2f} s</text>')
    ratio, slide = d.feet["skating_ratio"], d.feet["slide_m_per_contact_frame"]
    more = f" (the first {MAX_FEET} of {len(names)} foot joints)" if len(names) > MAX_FEET else ""
    return (f'<section id="feet"><h2>Feet</h2><p>Skating ratio (frame pairs where a foot near its '
            f'floor moves faster than 0.5 m/s): average {ratio["average"]:.3f}, takes\' median '
            f'{statistics.median(ratio["takes"].values()):.3f}; slide per contact frame: average '
            f'{100 * slide["average"]:.2f} cm. '
            f'Contacts in grey (takes), blue (the average) and red (where its feet were locked)'
            f'{esc(more)}.</p><div class="scroll"><svg viewBox="0 0 {WIDTH} {height}" width="{WIDTH}" '
            f'height="{height}" role="img" aria-label="contact timeline">{"".join(parts)}</svg></div>'
            f'</section>')
