"""The comparison page ``compare.html`` of one take against a reference (offline, no script):
summary by body part, bones x time map, flagged bones' plots, timing, bone table, renders."""
from __future__ import annotations

from itertools import groupby
from pathlib import Path

import numpy as np

from ..core.atomic import write_text
from .format import esc, finite
from .groups import bone_group  # one reading of a bone's side and limb for both pages
from .page import CSS as REPORT_CSS, document, page_link
from .svg import Frame, colour, nice_ticks, svg_open

PAGE = "compare.html"
PARTS = ("Head", "Spine", "Left arm", "Right arm", "Left leg", "Right leg", "Other")
_HEAD = ("head", "neck", "jaw", "eye", "skull")
_SPINE = ("hip", "pelvis", "root", "spine", "chest", "torso", "abdomen", "waist", "back", "belly")
PCT_TICKS = (0, 20, 40, 60, 80, 100)
CSS = REPORT_CSS + """
main{max-width:1000px}h3{margin:12px 0 4px}table{margin:4px 0 8px}th,td{padding:3px 8px}
ul.parts{margin:6px 0;padding-left:20px}ul.parts li{margin:3px 0}
.notice.ok{background:var(--okbg);border-color:#abefc6;color:var(--ok)}
tr.flagged td,tr.slower td,tr.faster td{background:#fff4ed}
svg .tick.sub{fill:#98a2b3}svg .flagname{font-weight:700;fill:#b42318}svg .tickline{stroke:#98a2b3}
svg .flagbox{fill:none;stroke:#1d2430;stroke-width:1.6}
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
.plots{grid-template-columns:repeat(2,minmax(0,1fr));gap:6px}
@media (max-width:760px){.plots{grid-template-columns:1fr}}
"""


def body_part(name: str) -> str:
    """One of :data:`PARTS`: an arm or leg as :func:`groups.bone_group` reads it, else the head,
    the spine or "Other" by the words of the name."""
    part, low = bone_group(str(name)), str(name).lower()
    if part.endswith((" arm", " leg")):
        return part
    if any(w in low for w in _HEAD):
        return "Head"
    return "Spine" if any(w in low for w in _SPINE) else "Other"


def part_summaries(comparison) -> list:
    """Per flagged body part, worst first: ``{"part", "bones", "spans", "max_deg", "excess",
    "text"}``; ``spans`` are the merged flagged intervals of its bones in the take's time."""
    groups = {}
    for bone in comparison.flagged_bones:
        groups.setdefault(body_part(bone), []).append(bone)
    rows = []
    for part, bones in groups.items():
        ivs = [iv for b in bones for iv in comparison.intervals[b]]
        spans = []  # the union of the intervals (overlapping or touching)
        for sp in sorted((iv["start_s"], iv["end_s"], iv["max_deg"], iv["start_pct"], iv["end_pct"])
                         for iv in ivs):
            a = spans.pop() if spans and sp[0] <= spans[-1][1] + 1e-9 else sp
            spans.append((a[0], max(a[1], sp[1]), max(a[2], sp[2]), min(a[3], sp[3]), max(a[4], sp[4])))
        worst = max(s[2] for s in spans)
        when = " and ".join(f"from {a:.2f} s to {b:.2f} s" for a, b, *_ in spans)
        pcts = ", ".join(f"{p0:.0f}-{p1:.0f} %" for *_, p0, p1 in spans)
        rows.append({"part": part, "bones": bones, "spans": spans, "max_deg": worst,
                     "excess": max(iv["max_excess_deg"] for iv in ivs),
                     "text": f"{part}: outside the normal range {when}, up to {worst:.0f} degrees "
                             f"({', '.join(bones)}; {pcts} of the motion)."})
    return sorted(rows, key=lambda r: -r["excess"])


def timing_sentences(timing) -> list:
    """Plain sentences for the phases (else the tenths) of unusual duration and the whole motion."""
    phases = timing.get("phases") or []
    out = [f"{r['verdict'].capitalize()} than the reference takes from {r['from']} to {r['to']}: "
           f"{r['take_s']:.2f} s against {r['reference_mean_s']:.2f} s (+- {r['reference_std_s']:.2f} s)."
           for r in phases if r["verdict"] != "as usual" and r["to_frame"] > r["from_frame"]]
    out += [f"{r['verdict'].capitalize()} than the reference takes from {r['from_pct']} % to "
            f"{r['to_pct']} % of the motion: {r['take_s']:.2f} s against {r['reference_mean_s']:.2f} s."
            for r in ([] if phases else timing.get("tenths", [])) if r["verdict"] != "as usual"]
    if tot := timing.get("total"):
        verdict = {"as usual": "as long as", "slower": "longer than", "faster": "shorter than"}
        out.append(f"The whole motion took {tot['take_s']:.2f} s, {verdict[tot['verdict']]} the "
                   f"reference takes ({tot['reference_mean_s']:.2f} s +- {tot['reference_std_s']:.2f} s).")
    return out


def heatmap(comparison, width=940) -> str:
    """Bones x time (percent of the motion) map of the deviation in spreads, flagged intervals
    outlined: 0 (or closer than usual) light, the threshold mid, twice it dark."""
    z = np.asarray(comparison.spreads, dtype=float)
    n_l, n_b = z.shape
    thr = float(comparison.settings.get("threshold_spreads", 2.0)) or 2.0
    left, top, row_h, levels = 112, 8, 14, 16
    qi = np.round(np.clip(np.nan_to_num(z, nan=0.0) / (2.0 * thr), 0.0, 1.0) * levels).astype(int)
    cw, tt = (width - left - 12) / max(n_l, 1), comparison.take_time_s
    out = [svg_open("heat", width, top + n_b * row_h + 40, "deviation in spreads, bones by time")]
    for b, name in enumerate(comparison.bones):
        y = top + b * row_h
        cls = ' class="flagname"' if name in comparison.intervals else ""
        out.append(f'<text x="{left - 6}" y="{y + row_h - 3}" text-anchor="end"{cls}>{esc(name)}</text>')
        i = 0
        for level, run in groupby(qi[:, b]):
            j = i + len(list(run)) - 1
            tip = (f"{name}, {comparison.pct[i]:.0f}-{comparison.pct[j]:.0f} % "
                   f"({tt[i]:.2f}-{tt[j]:.2f} s): up to {np.nanmax(z[i:j + 1, b]):.1f} spreads, "
                   f"{np.nanmax(comparison.deviation_deg[i:j + 1, b]):.1f} degrees")
            out.append(f'<rect x="{left + i * cw:.1f}" y="{y}" width="{(j - i + 1) * cw + 0.3:.1f}" '
                       f'height="{row_h - 1}" fill="{colour(level / levels)}"><title>{esc(tip)}'
                       f'</title></rect>')
            i = j + 1
        for iv in comparison.intervals.get(name, []):
            i0, i1 = iv["from_average_frame"], iv["to_average_frame"]
            out.append(f'<rect class="flagbox" x="{left + i0 * cw:.1f}" y="{y - 0.5}" '
                       f'width="{(i1 - i0 + 1) * cw:.1f}" height="{row_h}"><title>{esc(name)} flagged '
                       f'{iv["start_s"]:.2f}-{iv["end_s"]:.2f} s, up to {iv["max_deg"]:.0f} degrees'
                       f'</title></rect>')
    base = top + n_b * row_h
    for p in PCT_TICKS:
        i = int(round(p / 100 * (n_l - 1)))
        x = left + (i + 0.5) * cw
        anchor, tx = {0: ("start", left), 100: ("end", left + n_l * cw)}.get(p, ("middle", x))
        out.append(f'<line class="tickline" x1="{x:.1f}" y1="{base}" x2="{x:.1f}" y2="{base + 4}" />'
                   f'<text class="tick" x="{tx:.1f}" y="{base + 15}" text-anchor="{anchor}">{p} %</text>'
                   f'<text class="tick sub" x="{tx:.1f}" y="{base + 27}" text-anchor="{anchor}">'
                   f'{tt[i]:.2f} s</text>')
    out.append(f'<text class="axlabel" x="{left - 6}" y="{base + 15}" text-anchor="end">motion</text>'
               f'<text class="axlabel" x="{left - 6}" y="{base + 27}" text-anchor="end">take time</text>'
               '</svg>')
    legend = "".join(
        f'<span class="key" style="background:{colour(t)}"></span>{esc(label)}'
        for t, label in ((0.0, "within the usual spread"), (0.5, f"{thr:g} spreads"),
                         (1.0, f"{2 * thr:g} spreads or more")))
    return "".join(out) + f'<div class="legend">{legend}<span class="key box"></span>flagged</div>'


def _plot(comparison, name, cls, label, yt, ylim, ylabel, band, lines, margin_right) -> str:
    """One plot against % of the motion: the flagged stretches shaded, ``band`` ``(lo, hi,
    title)`` as a polygon, then ``lines`` ``[(values, class, title, max_jump)]``."""
    fr = Frame(460, 200, (0.0, 100.0), ylim, margin=(40, margin_right, 18, 26))
    x = comparison.pct
    out = [fr.open(cls, label), fr.axes(PCT_TICKS, yt, xlabel="% of the motion", ylabel=ylabel)]
    for iv in comparison.intervals.get(name, []):
        x0, x1 = fr.px(iv["start_pct"]), fr.px(iv["end_pct"])
        out.append(f'<rect class="flagspan" x="{x0:.1f}" y="{fr.py(ylim[1]):.1f}" '
                   f'width="{max(x1 - x0, 1.0):.1f}" height="{fr.py(ylim[0]) - fr.py(ylim[1]):.1f}" />')
    lo, hi, title = band
    pts = [f"{fr.px(a):.1f},{fr.py(b):.1f}" for a, b in [*zip(x, hi), *zip(x[::-1], lo[::-1])]]
    out.append(f'<polygon class="band" points="{" ".join(pts)}"><title>{esc(title)}</title></polygon>')
    out += [fr.polylines(x, ys, c, t, max_jump=j) for ys, c, t, j in lines]
    return "".join(out) + "</svg>"


def bone_plots(comparison, reference, b: int) -> str:
    """The take's angle to the average (degrees) against the normal range of the reference, and
    its Euler X, Y, Z against the average's with the reference takes' band."""
    name, s = comparison.bones[b], comparison.settings
    thr_s, thr_d = float(s["threshold_spreads"]), float(s["threshold_deg"])
    dev, mean, std = (a[:, b] for a in (comparison.deviation_deg, comparison.band_mean_deg,
                                         comparison.band_std_deg))
    hi = mean + thr_s * std
    line = np.maximum(hi, thr_d)
    yt, (_, yhi) = nice_ticks(0.0, float(max(np.nanmax(dev), np.nanmax(line), thr_d) * 1.08), 4)
    out = [_plot(comparison, name, "plot angle", f"{name}: angle to the average", yt, (0.0, yhi),
                 "degrees from the average",
                 (np.maximum(mean - thr_s * std, 0.0), hi, f"reference takes: mean +- {thr_s:g} spreads"),
                 [(mean, "refmean", "reference takes: mean angle", None),
                  (line, "flagline", f"flag line: {thr_s:g} spreads and {thr_d:g} degrees", None),
                  (dev, "takeline", f"{comparison.take}: angle to the average", None)], 10)]
    for c, axis in enumerate("XYZ"):
        avg, take = reference.euler_average_deg[:, b, c], comparison.take_euler_deg[:, b, c]
        m = reference.euler_mean_deg[:, b, c]
        sd = np.maximum(reference.euler_std_deg[:, b, c], float(s["spread_floor_deg"]))
        lo, hi = m - thr_s * sd, m + thr_s * sd
        vals = np.concatenate([avg, take, lo, hi])
        vals = vals[np.isfinite(vals)]
        yt, ylim = nice_ticks(float(vals.min()), float(vals.max()), 4)
        out.append(_plot(comparison, name, "plot euler", f"{name} Euler {axis}", yt, ylim,
                         f"{axis} (degrees, {reference.orders[b]})",
                         (lo, hi, f"reference takes: mean +- {thr_s:g} standard deviations"),
                         [(avg, "avgline", "average", 180.0),
                          (take, "takeline", comparison.take, 180.0)], 8))
    return "".join(out)


def _timing_table(rows, first_label) -> str:
    body = []
    for r in rows:
        label = f"{r['from']} to {r['to']}" if "from" in r else f"{r['from_pct']}-{r['to_pct']} %"
        cls = "" if r["verdict"] == "as usual" else f' class="{r["verdict"]}"'
        ratio = f"{r['ratio']:.2f}" if finite(r.get("ratio")) else "n/a"
        body.append(f"<tr{cls}><td>{esc(label)}</td><td class=num>{r['from_pct']:.0f}-{r['to_pct']:.0f}</td>"
                    f"<td class=num>{r['take_s']:.2f}</td>"
                    f"<td class=num>{r['reference_mean_s']:.2f} +- {r['reference_std_s']:.2f}</td>"
                    f"<td class=num>{ratio}</td><td>{esc(r['verdict'])}</td></tr>")
    return (f"<table><tr><th>{esc(first_label)}</th><th>% of the motion</th><th>take s</th>"
            f"<th>reference s</th><th>take / reference</th><th></th></tr>{''.join(body)}</table>")


def _bone_table(comparison) -> str:
    rows = []
    for b, name in enumerate(comparison.bones):
        ivs = comparison.intervals.get(name, [])
        spans = "; ".join(f"{iv['start_s']:.2f}-{iv['end_s']:.2f} s ({iv['max_deg']:.0f} deg)" for iv in ivs)
        score, cls = comparison.bone_score[b], ' class="flagged"' if ivs else ""
        rows.append(f"<tr{cls}><td>{esc(name)}</td><td class=muted>{esc(body_part(name))}</td>"
                    f"<td class=num>{f'{score:.2f}' if finite(score) else 'n/a'}</td>"
                    f"<td class=num>{comparison.bone_percentile[b]:.0f} %</td>"
                    f"<td class=num>{np.nanmax(comparison.deviation_deg[:, b]):.1f}</td>"
                    f"<td class=num>{np.nanmax(comparison.spreads[:, b]):.1f}</td>"
                    f"<td>{esc(spans) if spans else '<span class=muted>none</span>'}</td></tr>")
    return ("<table><tr><th>Bone</th><th>Body part</th><th>distance score</th><th>reference takes "
            "closer</th><th>max degrees</th><th>max spreads</th><th>flagged</th></tr>"
            f"{''.join(rows)}</table>")


def _summary(comparison) -> str:
    parts, s, n = part_summaries(comparison), comparison.settings, comparison.reference_takes
    rule = (f"at least {s['threshold_spreads']:g} spreads and more than {s['threshold_deg']:g} degrees "
            f"from the average for at least {s['min_seconds']:g} s")
    if parts:
        head = (f'<div class="notice bad">{len(comparison.flagged_bones)} bone(s) in {len(parts)} body '
                f'part(s) leave the normal range of the {n} reference takes.</div><ul class="parts">'
                + "".join(f"<li>{esc(p['text'])}</li>" for p in parts) + "</ul>")
    else:
        head = (f'<div class="notice ok">Every bone stays within the normal range of the {n} '
                'reference takes.</div>')
    timing = "".join(f"<li>{esc(t)}</li>" for t in timing_sentences(comparison.timing))
    return (f'<section id="summary"><h2>Summary</h2>{head}'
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
                   f'(half way up), top speed, highest point, return (half way down), end.</p>'
                   + _timing_table([r for r in t["phases"] if r["to_frame"] > r["from_frame"]], "phase"))
    elif t.get("phase_note"):
        out.append(f'<p class="help">No kick phases: {esc(t["phase_note"])}.</p>')
    return "".join(out) + f'<h3>Tenths of the motion</h3>{_timing_table(t["tenths"], "tenth")}</section>'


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
        spans = "; ".join(f"{iv['start_s']:.2f}-{iv['end_s']:.2f} s, up to {iv['max_deg']:.0f} degrees "
                          f"({iv['max_spreads']:.1f} spreads)" for iv in comparison.intervals[name])
        out.append(f'<h3 id="bone-{esc(name)}">{esc(name)} <span class="muted">({esc(body_part(name))}): '
                   f'{esc(spans)}</span></h3><div class="plots">'
                   f'{bone_plots(comparison, reference, comparison.bones.index(name))}</div>')
    return "".join(out) + "</section>"


def write_compare_page(out_dir, comparison, reference, title=None, images=None) -> Path:
    """Write ``out_dir/compare.html`` (the folder made when missing) and return its path.

    ``comparison``: a :class:`core.compare.Comparison` against ``reference`` (a
    :class:`core.reference.Reference`); ``images``: render paths, linked relative to ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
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
    figs = "".join(f'<figure><img src="{esc(page_link(p, out))}" alt="{esc(p.name)}" loading="lazy">'
                   f'<figcaption>{esc(p.name)}</figcaption></figure>' for p in map(Path, images or []))
    renders = figs and f'<section id="images"><h2>Renders</h2><div class="gallery">{figs}</div></section>'
    parts = [_summary(comparison), heat, _bone_sections(comparison, reference),
             _timing_section(comparison), table, renders]
    title = title or f"{comparison.take} against the average"
    return write_text(out / PAGE, document(title, sub, parts, css=CSS, tail=""))
