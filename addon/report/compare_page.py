"""The comparison page: one take against a reference (``compare.html``, offline).

``write_compare_page(out_dir, comparison, reference, title=None, images=None) -> Path`` writes
``out_dir/compare.html`` from a :class:`addon.core.compare.Comparison` and the
:class:`addon.core.reference.Reference` it was made against. Everything is inline (CSS and SVG;
no script is needed, nothing is fetched); rendered images, when given, are linked by their path
relative to ``out_dir``.

Sections: a plain-language summary by body part, the timing against the reference takes, a
bones x time map of the deviation in spreads, a per-bone table (distance score and
percentile), per flagged bone its angle to the average against the normal range and its Euler
curves against the average with the reference takes' band, and the images.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..core.atomic import write_text
from .svg import Frame, colour, nice_ticks
from .format import esc, finite as _finite
from .groups import bone_group  # one reading of a bone's side and limb for both pages

PAGE = "compare.html"
PARTS = ("Head", "Spine", "Left arm", "Right arm", "Left leg", "Right leg", "Other")
_HEAD = ("head", "neck", "jaw", "eye", "skull")
_SPINE = ("hip", "pelvis", "root", "spine", "chest", "torso", "abdomen", "waist", "back", "belly")


# ----------------------------------------------------------------------------- body parts


def body_part(name: str) -> str:
    """The body part of a bone by its name: one of :data:`PARTS` ("Other" when nothing fits):
    an arm or a leg as the report reads it (:func:`groups.bone_group`), else neck and head
    words are the head; hips, spine and chest the spine."""
    part = bone_group(str(name))
    if part.endswith((" arm", " leg")):
        return part
    low = str(name).lower()
    if any(w in low for w in _HEAD):
        return "Head"
    if any(w in low for w in _SPINE):
        return "Spine"
    return "Other"


# ----------------------------------------------------------------------------- summary text


def _merge(spans):
    """Union of ``[(start, end, max_deg, start_pct, end_pct)]`` spans (overlapping or touching)."""
    out = []
    for s in sorted(spans):
        if out and s[0] <= out[-1][1] + 1e-9:
            a = out[-1]
            out[-1] = (a[0], max(a[1], s[1]), max(a[2], s[2]), min(a[3], s[3]), max(a[4], s[4]))
        else:
            out.append(tuple(s))
    return out


def _secs(v: float) -> str:
    return f"{v:.2f} s"


def part_summaries(comparison) -> list:
    """Per flagged body part, worst first: ``{"part", "bones", "spans", "max_deg", "text"}``;
    ``spans`` are the merged flagged intervals of its bones in the take's time."""
    groups = {}
    for bone in comparison.flagged_bones:
        groups.setdefault(body_part(bone), []).append(bone)
    rows = []
    for part, bones in groups.items():
        spans = _merge([(iv["start_s"], iv["end_s"], iv["max_deg"], iv["start_pct"], iv["end_pct"])
                        for b in bones for iv in comparison.intervals[b]])
        worst = max(s[2] for s in spans)
        excess = max(iv["max_excess_deg"] for b in bones for iv in comparison.intervals[b])
        when = " and ".join(f"from {_secs(a)} to {_secs(b)}" for a, b, *_ in spans)
        pcts = ", ".join(f"{p0:.0f}-{p1:.0f} %" for *_, p0, p1 in spans)
        text = (f"{part}: outside the normal range {when}, up to {worst:.0f} degrees "
                f"({', '.join(bones)}; {pcts} of the motion).")
        rows.append({"part": part, "bones": bones, "spans": spans, "max_deg": worst,
                     "excess": excess, "text": text})
    rows.sort(key=lambda r: -r["excess"])
    return rows


def timing_sentences(timing) -> list:
    """Plain sentences for the phases (or tenths) whose duration is unusual."""
    out = []
    phases = timing.get("phases") or []
    for r in phases:
        if r["verdict"] != "as usual" and r["to_frame"] > r["from_frame"]:
            out.append(f"{r['verdict'].capitalize()} than the reference takes from {r['from']} to "
                       f"{r['to']}: {r['take_s']:.2f} s against {r['reference_mean_s']:.2f} s "
                       f"(+- {r['reference_std_s']:.2f} s).")
    if not phases:
        for r in timing.get("tenths", []):
            if r["verdict"] != "as usual":
                out.append(f"{r['verdict'].capitalize()} than the reference takes from "
                           f"{r['from_pct']} % to {r['to_pct']} % of the motion: {r['take_s']:.2f} s "
                           f"against {r['reference_mean_s']:.2f} s.")
    tot = timing.get("total")
    if tot:
        verdict = {"as usual": "as long as", "slower": "longer than",
                   "faster": "shorter than"}[tot["verdict"]]
        out.append(f"The whole motion took {tot['take_s']:.2f} s, {verdict} the reference takes "
                   f"({tot['reference_mean_s']:.2f} s +- {tot['reference_std_s']:.2f} s).")
    return out


# ----------------------------------------------------------------------------- charts


def _pct_ticks():
    return [0, 20, 40, 60, 80, 100]


def heatmap(comparison, width=940) -> str:
    """Bones x time (percent of the motion) map of the deviation in spreads; flagged intervals
    outlined. Colour: 0 (or closer than usual) light, the threshold mid, twice it dark."""
    z = np.asarray(comparison.spreads, dtype=float)
    n_l, n_b = z.shape
    thr = float(comparison.settings.get("threshold_spreads", 2.0)) or 2.0
    zmax = 2.0 * thr
    levels = 16
    q = np.clip(np.nan_to_num(z, nan=0.0) / zmax, 0.0, 1.0)
    qi = np.round(q * levels).astype(int)
    left, top, row_h = 112, 8, 14
    plot_w = width - left - 12
    height = top + n_b * row_h + 40
    cw = plot_w / max(n_l, 1)
    tt = comparison.take_time_s
    out = [f'<svg class="heat" viewBox="0 0 {width} {height}" width="{width}" height="{height}" '
           f'role="img" aria-label="deviation in spreads, bones by time">']
    for b, name in enumerate(comparison.bones):
        y = top + b * row_h
        cls = ' class="flagname"' if name in comparison.intervals else ""
        out.append(f'<text x="{left - 6}" y="{y + row_h - 3}" text-anchor="end"{cls}>{esc(name)}</text>')
        i = 0
        while i < n_l:
            j = i
            while j + 1 < n_l and qi[j + 1, b] == qi[i, b]:
                j += 1
            seg = slice(i, j + 1)
            tip = (f"{name}, {comparison.pct[i]:.0f}-{comparison.pct[j]:.0f} % "
                   f"({tt[i]:.2f}-{tt[j]:.2f} s): up to {np.nanmax(z[seg, b]):.1f} spreads, "
                   f"{np.nanmax(comparison.deviation_deg[seg, b]):.1f} degrees")
            out.append(f'<rect x="{left + i * cw:.1f}" y="{y}" width="{(j - i + 1) * cw + 0.3:.1f}" '
                       f'height="{row_h - 1}" fill="{colour(qi[i, b] / levels)}"><title>{esc(tip)}'
                       f'</title></rect>')
            i = j + 1
        for iv in comparison.intervals.get(name, []):
            i0, i1 = iv["from_average_frame"], iv["to_average_frame"]
            out.append(f'<rect class="flagbox" x="{left + i0 * cw:.1f}" y="{y - 0.5}" '
                       f'width="{(i1 - i0 + 1) * cw:.1f}" height="{row_h}"><title>{esc(name)} flagged '
                       f'{iv["start_s"]:.2f}-{iv["end_s"]:.2f} s, up to {iv["max_deg"]:.0f} degrees'
                       f'</title></rect>')
    base = top + n_b * row_h
    for p in _pct_ticks():
        i = int(round(p / 100 * (n_l - 1)))
        x = left + (i + 0.5) * cw
        anchor = "start" if p == 0 else ("end" if p == 100 else "middle")
        tx = left if p == 0 else (left + n_l * cw if p == 100 else x)
        out.append(f'<line class="tickline" x1="{x:.1f}" y1="{base}" x2="{x:.1f}" y2="{base + 4}" />')
        out.append(f'<text class="tick" x="{tx:.1f}" y="{base + 15}" text-anchor="{anchor}">{p} %</text>')
        out.append(f'<text class="tick sub" x="{tx:.1f}" y="{base + 27}" text-anchor="{anchor}">'
                   f'{tt[i]:.2f} s</text>')
    out.append(f'<text class="axlabel" x="{left - 6}" y="{base + 15}" text-anchor="end">motion</text>')
    out.append(f'<text class="axlabel" x="{left - 6}" y="{base + 27}" text-anchor="end">take time</text>')
    out.append("</svg>")
    legend = "".join(
        f'<span class="key" style="background:{colour(t)}"></span>{esc(label)}'
        for t, label in ((0.0, "within the usual spread"), (0.5, f"{thr:g} spreads"),
                         (1.0, f"{2 * thr:g} spreads or more")))
    return "".join(out) + f'<div class="legend">{legend}<span class="key box"></span>flagged</div>'


def _band_polygon(fr: Frame, xs, lo, hi, cls, title) -> str:
    pts = [f"{fr.px(x):.1f},{fr.py(y):.1f}" for x, y in zip(xs, hi)]
    pts += [f"{fr.px(x):.1f},{fr.py(y):.1f}" for x, y in zip(xs[::-1], lo[::-1])]
    return f'<polygon class="{cls}" points="{" ".join(pts)}"><title>{esc(title)}</title></polygon>'


def _shade_flags(fr: Frame, comparison, name, ylo, yhi) -> str:
    out = []
    for iv in comparison.intervals.get(name, []):
        x0, x1 = fr.px(iv["start_pct"]), fr.px(iv["end_pct"])
        out.append(f'<rect class="flagspan" x="{x0:.1f}" y="{fr.py(yhi):.1f}" '
                   f'width="{max(x1 - x0, 1.0):.1f}" height="{fr.py(ylo) - fr.py(yhi):.1f}" />')
    return "".join(out)


def angle_plot(comparison, b: int, width=460, height=200) -> str:
    """The take's angle to the average (degrees) against the normal range of the reference."""
    name = comparison.bones[b]
    thr_s = float(comparison.settings["threshold_spreads"])
    thr_d = float(comparison.settings["threshold_deg"])
    x = comparison.pct
    dev = comparison.deviation_deg[:, b]
    mean = comparison.band_mean_deg[:, b]
    std = comparison.band_std_deg[:, b]
    hi = mean + thr_s * std
    lo = np.maximum(mean - thr_s * std, 0.0)
    line = np.maximum(hi, thr_d)
    ymax = float(max(np.nanmax(dev), np.nanmax(line), thr_d) * 1.08)
    yt, (ylo, yhi) = nice_ticks(0.0, ymax, 4)
    fr = Frame(width, height, (0.0, 100.0), (0.0, yhi), margin=(40, 10, 18, 26))
    out = [fr.open("plot angle", f"{name}: angle to the average"),
           fr.axes(_pct_ticks(), yt, xlabel="% of the motion", ylabel="degrees from the average"),
           _shade_flags(fr, comparison, name, 0.0, yhi),
           _band_polygon(fr, x, lo, hi, "band", f"reference takes: mean +- {thr_s:g} spreads"),
           fr.polylines(x, mean, "refmean", "reference takes: mean angle"),
           fr.polylines(x, line, "flagline", f"flag line: {thr_s:g} spreads and {thr_d:g} degrees"),
           fr.polylines(x, dev, "takeline", f"{comparison.take}: angle to the average"),
           "</svg>"]
    return "".join(out)


def euler_plots(comparison, reference, b: int, width=460, height=200) -> str:
    """Euler X, Y, Z (degrees) of the take and the average, with the reference takes' band."""
    name = comparison.bones[b]
    thr_s = float(comparison.settings["threshold_spreads"])
    floor = float(comparison.settings["spread_floor_deg"])
    x = comparison.pct
    out = []
    for c, axis in enumerate("XYZ"):
        avg = reference.euler_average_deg[:, b, c]
        take = comparison.take_euler_deg[:, b, c]
        m = reference.euler_mean_deg[:, b, c]
        s = np.maximum(reference.euler_std_deg[:, b, c], floor)
        lo, hi = m - thr_s * s, m + thr_s * s
        vals = np.concatenate([avg, take, lo, hi])
        vals = vals[np.isfinite(vals)]
        yt, (ylo, yhi) = nice_ticks(float(vals.min()), float(vals.max()), 4)
        fr = Frame(width, height, (0.0, 100.0), (ylo, yhi), margin=(40, 8, 18, 26))
        out.append(
            fr.open("plot euler", f"{name} Euler {axis}")
            + fr.axes(_pct_ticks(), yt, xlabel="% of the motion",
                      ylabel=f"{axis} (degrees, {reference.orders[b]})")
            + _shade_flags(fr, comparison, name, ylo, yhi)
            + _band_polygon(fr, x, lo, hi, "band", f"reference takes: mean +- {thr_s:g} standard deviations")
            + fr.polylines(x, avg, "avgline", "average", max_jump=180.0)
            + fr.polylines(x, take, "takeline", comparison.take, max_jump=180.0)
            + "</svg>")
    return "".join(out)


# ----------------------------------------------------------------------------- tables


def _timing_table(rows, first_label) -> str:
    head = (f"<tr><th>{esc(first_label)}</th><th>% of the motion</th><th>take s</th>"
            "<th>reference s</th><th>take / reference</th><th></th></tr>")
    body = []
    for r in rows:
        label = f"{r['from']} to {r['to']}" if "from" in r else f"{r['from_pct']}-{r['to_pct']} %"
        cls = "" if r["verdict"] == "as usual" else f' class="{r["verdict"]}"'
        ratio = f"{r['ratio']:.2f}" if _finite(r.get("ratio")) else "n/a"
        body.append(f"<tr{cls}><td>{esc(label)}</td><td class=num>{r['from_pct']:.0f}-{r['to_pct']:.0f}</td>"
                    f"<td class=num>{r['take_s']:.2f}</td>"
                    f"<td class=num>{r['reference_mean_s']:.2f} +- {r['reference_std_s']:.2f}</td>"
                    f"<td class=num>{ratio}</td><td>{esc(r['verdict'])}</td></tr>")
    return f"<table>{head}{''.join(body)}</table>"


def _bone_table(comparison) -> str:
    rows = []
    for b, name in enumerate(comparison.bones):
        ivs = comparison.intervals.get(name, [])
        spans = "; ".join(f"{iv['start_s']:.2f}-{iv['end_s']:.2f} s ({iv['max_deg']:.0f} deg)" for iv in ivs)
        cls = ' class="flagged"' if ivs else ""
        score = comparison.bone_score[b]
        score = f"{score:.2f}" if _finite(score) else "n/a"
        rows.append(f"<tr{cls}><td>{esc(name)}</td><td class=muted>{esc(body_part(name))}</td>"
                    f"<td class=num>{score}</td>"
                    f"<td class=num>{comparison.bone_percentile[b]:.0f} %</td>"
                    f"<td class=num>{np.nanmax(comparison.deviation_deg[:, b]):.1f}</td>"
                    f"<td class=num>{np.nanmax(comparison.spreads[:, b]):.1f}</td>"
                    f"<td>{esc(spans) if spans else '<span class=muted>none</span>'}</td></tr>")
    head = ("<tr><th>Bone</th><th>Body part</th><th>distance score</th><th>reference takes closer</th>"
            "<th>max degrees</th><th>max spreads</th><th>flagged</th></tr>")
    return f"<table>{head}{''.join(rows)}</table>"


# ----------------------------------------------------------------------------- page

_CSS = """
:root{--ink:#1d2430;--muted:#667085;--line:#e3e7ee;--bad:#b42318;--badbg:#fef3f2;--ok:#067647;
--okbg:#ecfdf3}
*{box-sizing:border-box}
body{margin:0;background:#f6f7f9;color:var(--ink);font:14px/1.45 system-ui,-apple-system,"Segoe UI",
Roboto,"DejaVu Sans",Arial,sans-serif}
header{background:#1d2430;color:#fff;padding:16px 26px}header h1{margin:0;font-size:21px}
header p{margin:4px 0 0;color:#c8d0dc;font-size:13px}
main{max-width:1000px;margin:0 auto;padding:16px 22px 36px}
section{background:#fff;border:1px solid var(--line);border-radius:10px;padding:14px 18px;margin:0 0 16px}
h2{font-size:17px;margin:0 0 8px}h3{font-size:15px;margin:12px 0 4px}
.help{color:var(--muted);max-width:95ch;margin:4px 0 10px}.muted{color:var(--muted)}
ul.parts{margin:6px 0;padding-left:20px}ul.parts li{margin:3px 0}
.verdict{border-radius:8px;padding:10px 14px;margin:0 0 10px;border:1px solid}
.verdict.bad{background:var(--badbg);border-color:#fecdca;color:var(--bad)}
.verdict.ok{background:var(--okbg);border-color:#abefc6;color:var(--ok)}
table{border-collapse:collapse;width:100%;font-variant-numeric:tabular-nums;margin:4px 0 8px}
th,td{padding:3px 8px;border-bottom:1px solid var(--line);text-align:left;white-space:nowrap}
th{font-size:12px;color:var(--muted);font-weight:600;background:#fafbfc}td.num{text-align:right}
tr.flagged td,tr.slower td,tr.faster td{background:#fff4ed}
.scroll{overflow-x:auto}
svg{max-width:100%;height:auto}svg text{font-size:11px;fill:#344054}
svg .tick{font-size:10px;fill:#667085}svg .tick.sub{fill:#98a2b3}svg .axlabel{font-size:10px;fill:#667085}
svg .flagname{font-weight:700;fill:#b42318}svg .tickline{stroke:#98a2b3}
svg .flagbox{fill:none;stroke:#1d2430;stroke-width:1.6}
svg .plotbg{fill:#fff;stroke:#d0d5dd;stroke-width:.6}svg .grid{stroke:#eaecf0;stroke-width:.6}
svg polyline{fill:none;stroke-linejoin:round}
svg .band{fill:#d0d5dd;opacity:.6;stroke:none}svg .flagspan{fill:#fee4e2;opacity:.8}
svg .refmean{stroke:#667085;stroke-width:1;stroke-dasharray:3 2}
svg .flagline{stroke:#f79009;stroke-width:1.2;stroke-dasharray:5 3}
svg .takeline{stroke:#d92d20;stroke-width:1.8}svg circle.takeline{fill:#d92d20}
svg .avgline{stroke:#1d2430;stroke-width:1.6}svg circle.avgline{fill:#1d2430}
.legend{display:flex;align-items:center;gap:6px;color:var(--muted);font-size:12px;margin:4px 0}
.legend .key{display:inline-block;width:18px;height:11px;border:1px solid #d0d5dd;margin-left:10px}
.legend .key.box{border:1.6px solid #1d2430;background:none}
.legend .sw{display:inline-block;width:22px;height:0;border-top:3px solid;margin:0 4px 0 12px}
.sw.take{border-color:#d92d20}.sw.avg{border-color:#1d2430}
.sw.ref{border-color:#667085;border-top-style:dashed;border-top-width:1px}
.sw.flag{border-color:#f79009;border-top-style:dashed;border-top-width:2px}
.sw.band{border-color:#d0d5dd;border-top-width:10px}.sw.span{border-color:#fee4e2;border-top-width:10px}
.plots{display:grid;grid-template-columns:repeat(2,minmax(0,1fr));gap:6px}
@media (max-width:760px){.plots{grid-template-columns:1fr}}
.gallery{display:grid;grid-template-columns:repeat(auto-fill,minmax(260px,1fr));gap:10px}
figure{margin:0}figure img{width:100%;border:1px solid var(--line);border-radius:6px}
figcaption{color:var(--muted);font-size:12px}
"""


def _summary(comparison, reference) -> str:
    parts = part_summaries(comparison)
    s = comparison.settings
    rule = (f"at least {s['threshold_spreads']:g} spreads and more than {s['threshold_deg']:g} degrees "
            f"from the average for at least {s['min_seconds']:g} s")
    if parts:
        head = (f'<div class="verdict bad">{len(comparison.flagged_bones)} bone(s) in {len(parts)} body '
                f'part(s) leave the normal range of the {comparison.reference_takes} reference takes.</div>')
        items = "".join(f"<li>{esc(p['text'])}</li>" for p in parts)
        body = f'<ul class="parts">{items}</ul>'
    else:
        head = (f'<div class="verdict ok">Every bone stays within the normal range of the '
                f'{comparison.reference_takes} reference takes.</div>')
        body = ""
    timing = "".join(f"<li>{esc(t)}</li>" for t in timing_sentences(comparison.timing))
    return (f'<section id="summary"><h2>Summary</h2>{head}{body}'
            f'<p class="help">Outside the normal range means: {esc(rule)}. A spread is the standard '
            f'deviation, at that moment of the motion, of how far the reference takes themselves are '
            f'from the average (at least {s["spread_floor_deg"]:g} degrees). Times are the take\'s own, '
            f'from its first frame; percentages are of the average motion.</p>'
            f'<h3>Timing</h3><ul class="parts">{timing}</ul></section>')


def _timing_section(comparison) -> str:
    t = comparison.timing
    out = ['<section id="timing"><h2>Timing</h2><p class="help">How long the take spends on each '
           'stretch of the motion, against the reference takes (their mean +- standard deviation). '
           'A stretch is slower or faster when the difference exceeds 2 standard deviations, 10 % and '
           '2 frames. The stretches are cut at the same moments of the average for every take.</p>']
    if t.get("phases"):
        src = t.get("phase_source") or {}
        out.append(f'<h3>Phases of the kick</h3><p class="help">Found on the average\'s fastest end '
                   f'effector ({esc(src.get("effector"))}; up is {esc(src.get("up"))}): start, rise '
                   f'(half way up), top speed, highest point, return (half way down), end.</p>')
        out.append(_timing_table([r for r in t["phases"] if r["to_frame"] > r["from_frame"]], "phase"))
    elif t.get("phase_note"):
        out.append(f'<p class="help">No kick phases: {esc(t["phase_note"])}.</p>')
    out.append("<h3>Tenths of the motion</h3>")
    out.append(_timing_table(t["tenths"], "tenth"))
    out.append("</section>")
    return "".join(out)


def _bone_sections(comparison, reference) -> str:
    if not comparison.flagged_bones:
        return ""
    s = comparison.settings
    out = ['<section id="bones"><h2>Flagged bones</h2>'
           '<p class="help">First plot: the take\'s angle to the average (red) at every moment of the '
           'motion, the reference takes\' mean angle (grey dashes) and their normal range, the mean '
           f'+- {s["threshold_spreads"]:g} spreads (grey band). The orange line is where a bone is '
           f'counted as outside: above the band and above {s["threshold_deg"]:g} degrees; flagged '
           'stretches are shaded red. The other three: the Euler angles X, Y, Z of the take (red, '
           'retimed onto the average) and of the average (black), with the reference takes\' mean +- '
           f'{s["threshold_spreads"]:g} standard deviations of the same angle (grey band) as a '
           'guide; the flags come from the angle in the first plot, which does not depend on the Euler '
           'order.</p>'
           '<div class="legend"><span class="sw take"></span>take<span class="sw avg"></span>average'
           '<span class="sw ref"></span>reference mean<span class="sw band"></span>normal range'
           '<span class="sw flag"></span>flag line<span class="sw span"></span>flagged</div>']
    for name in comparison.flagged_bones:
        b = comparison.bones.index(name)
        ivs = comparison.intervals[name]
        spans = "; ".join(f"{iv['start_s']:.2f}-{iv['end_s']:.2f} s, up to {iv['max_deg']:.0f} degrees "
                          f"({iv['max_spreads']:.1f} spreads)" for iv in ivs)
        out.append(f'<h3 id="bone-{esc(name)}">{esc(name)} <span class="muted">({esc(body_part(name))}): '
                   f'{esc(spans)}</span></h3><div class="plots">{angle_plot(comparison, b)}'
                   f'{euler_plots(comparison, reference, b)}</div>')
    out.append("</section>")
    return "".join(out)


def _images(images, out_dir: Path) -> str:
    if not images:
        return ""
    figs = []
    for p in images:
        p = Path(p)
        try:
            src = os.path.relpath(p.resolve(), out_dir.resolve())
        except ValueError:  # another drive on Windows
            src = p.resolve().as_uri()
        src = Path(src).as_posix()
        figs.append(f'<figure><img src="{esc(src)}" alt="{esc(p.name)}" loading="lazy">'
                    f'<figcaption>{esc(p.name)}</figcaption></figure>')
    return f'<section id="images"><h2>Renders</h2><div class="gallery">{"".join(figs)}</div></section>'


def render_compare_page(comparison, reference, title=None, images=None, out_dir=".") -> str:
    """The HTML text of the comparison page (see :func:`write_compare_page`)."""
    title = title or f"{comparison.take} against the average"
    s = comparison.settings
    resampled = (f"; resampled from {s['resampled_from_fps']:g} fps" if s.get("resampled_from_fps") else "")
    sub = (f"{comparison.take}: {comparison.take_frames} frames at {comparison.fps:g} fps "
           f"({comparison.duration_s:.2f} s{resampled}); reference: the average of "
           f"{comparison.reference_takes} takes ({reference.frames} frames), {comparison.mode} warp")
    heat = ('<section id="heatmap"><h2>Where and when</h2><p class="help">Every bone (row) at every '
            'moment of the motion (column, in percent of the average motion; the take\'s own time '
            'below): how many spreads the take is from the average beyond what the reference takes '
            'are usually. Light: within the usual spread; dark red: twice the threshold or more. '
            'Black boxes: flagged stretches. Hover a cell for its values.</p>'
            f'<div class="scroll">{heatmap(comparison)}</div></section>')
    table = ('<section id="scores"><h2>Bones</h2><p class="help">Distance score: the take\'s normalized '
             'DTW distance to the average (per bone, the paper\'s measure) divided by the reference '
             'takes\' mean distance (1: as far as a typical reference take). Reference takes closer: '
             'the share of reference takes nearer the average than this take (100 %: farther than '
             'all of them).</p>'
             f'<div class="scroll">{_bone_table(comparison)}</div></section>')
    body = (_summary(comparison, reference) + heat + _bone_sections(comparison, reference)
            + _timing_section(comparison) + table + _images(images, Path(out_dir)))
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<title>{esc(title)}</title><style>{_CSS}</style></head><body>"
            f"<header><h1>{esc(title)}</h1><p>{esc(sub)}</p></header><main>{body}</main></body></html>\n")


def write_compare_page(out_dir, comparison, reference, title=None, images=None) -> Path:
    """Write ``out_dir/compare.html`` and return its path.

    Parameters
    ----------
    out_dir : folder (created when missing).
    comparison : :class:`addon.core.compare.Comparison`.
    reference : the :class:`addon.core.reference.Reference` it was compared against.
    title : the page title (default: "<take> against the average").
    images : optional list of image paths (renders) shown at the end, linked relative to
        ``out_dir``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / PAGE
    text = render_compare_page(comparison, reference, title=title, images=images, out_dir=out)
    return write_text(path, text)
