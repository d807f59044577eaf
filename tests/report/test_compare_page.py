"""The comparison page says in words and draws what the comparison found, offline.

A sample take with one bone turned by 22 degrees over 40-60 % of it, against the average of the
other nine: the summary names the body part with the flagged interval and its angle, the map
outlines the interval, the bone's plots draw the comparison's numbers (read back from the SVG),
and nothing on the page is fetched from elsewhere.
"""
import math
import re
import warnings
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from addon.core import average_takes
from addon.core.bvh import read_bvh
from addon.core.compare import compare_take
from addon.core.reference import build_reference
from addon.core.rotations import axis_angle_to_quat, quat_multiply
from addon.core.takes import take_from_bvh
from addon.report.compare_page import (PARTS, body_part, part_summaries, timing_sentences,
                                       write_compare_page)
from report_helpers import NAN_RE, parse_html, plot_values

SAMPLE = Path(__file__).resolve().parents[2] / "sample_bvh"
BONE = "RightThigh"


@pytest.fixture(scope="module")
def compared():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        datas = [read_bvh(SAMPLE / f"take_{k:02d}.bvh") for k in range(10)]
    takes = [take_from_bvh(d, f"take_{k:02d}") for k, d in enumerate(datas)]
    result = average_takes([t.quats for t in takes[:9]], bone_names=takes[0].bones,
                           take_names=[t.name for t in takes[:9]], iterations=30)
    ref = build_reference(result, offsets=np.stack([j.offset for j in datas[0].joints]),
                          parents=takes[0].parents, orders=takes[0].orders, fps=100.0)
    t = takes[9]
    q = t.quats.copy()
    n = len(q)
    f0, f1 = round(0.4 * (n - 1)), round(0.6 * (n - 1))
    b = t.bones.index(BONE)
    turn = axis_angle_to_quat([math.radians(22), 0.3, -0.2, 0.93])
    q[f0:f1 + 1, b] = quat_multiply(q[f0:f1 + 1, b], turn)
    bad = compare_take(ref, q, take_name="take_09 <turned>", fps=t.fps)
    good = compare_take(ref, t.quats, take_name="take_09", fps=t.fps)
    assert bad.flagged_bones == [BONE] and good.flagged_bones == []
    return ref, bad, good


def _page(tmp_path, comparison, ref, **kw):
    path = write_compare_page(tmp_path, comparison, ref, **kw)
    assert path == tmp_path / "compare.html"
    text = path.read_text(encoding="utf-8")
    return text, parse_html(text)


def test_the_page_says_what_is_wrong(tmp_path, compared):
    ref, bad, _ = compared
    text, root = _page(tmp_path, bad, ref, title="Take 9 & the average")
    assert root.find("title").text == "Take 9 & the average"
    assert "take_09 &lt;turned&gt;" in text  # names are escaped
    iv = bad.intervals[BONE][0]
    items = [li.text for li in root.find("section", id="summary").find_all("li")]
    want = (f"Right leg: outside the normal range from {iv['start_s']:.2f} s to {iv['end_s']:.2f} s, "
            f"up to {iv['max_deg']:.0f} degrees ({BONE};")
    assert any(i.startswith(want) for i in items), (want, items)
    assert "1 bone(s) in 1 body part(s)" in root.find("section", id="summary").text
    # the rule is stated with the thresholds used
    assert "at least 2 spreads and more than 10 degrees from the average for at least 0.05 s" in text


def test_the_map_outlines_the_flagged_stretch(tmp_path, compared):
    ref, bad, _ = compared
    _, root = _page(tmp_path, bad, ref)
    heat = root.find("svg", cls="heat")
    names = [t.text for t in heat.find_all("text") if t.attrs.get("text-anchor") == "end"][:len(bad.bones)]
    assert names == bad.bones
    flagged = [t.text for t in heat.find_all("text", cls="flagname")]
    assert flagged == [BONE]
    boxes = heat.find_all("rect", cls="flagbox")
    assert len(boxes) == len(bad.intervals[BONE])
    # the box spans the interval's average frames on the map's column grid
    iv = bad.intervals[BONE][0]
    cells = [r for r in heat.find_all("rect") if "flagbox" not in r.classes()]
    left = min(float(r.attrs["x"]) for r in cells)
    right = max(float(r.attrs["x"]) + float(r.attrs["width"]) for r in cells)
    cw = (right - 0.3 - left) / ref.frames
    x = float(boxes[0].attrs["x"])
    assert x == pytest.approx(left + iv["from_average_frame"] * cw, abs=0.1)
    assert float(boxes[0].attrs["width"]) == pytest.approx(
        (iv["to_average_frame"] - iv["from_average_frame"] + 1) * cw, abs=0.1)
    # every row's cells tile the whole time axis
    y0 = {r.attrs["y"] for r in cells}
    assert len(y0) == len(bad.bones)
    for y in y0:
        row = sorted((float(r.attrs["x"]), float(r.attrs["width"])) for r in cells if r.attrs["y"] == y)
        assert row[0][0] == pytest.approx(left, abs=0.05)
        for (xa, wa), (xb, _) in zip(row, row[1:]):
            assert xb == pytest.approx(xa + wa - 0.3, abs=0.11)


def test_the_bone_plots_draw_the_comparison(tmp_path, compared):
    ref, bad, _ = compared
    _, root = _page(tmp_path, bad, ref)
    section = root.find("section", id="bones")
    assert [h.attrs["id"] for h in section.find_all("h3")] == [f"bone-{BONE}"]
    b = bad.bones.index(BONE)
    angle = section.find("svg", cls="angle")
    xs, ys = plot_values(angle, angle.find("polyline", cls="takeline"))
    np.testing.assert_allclose(xs, bad.pct, atol=0.2)
    np.testing.assert_allclose(ys, bad.deviation_deg[:, b], atol=0.2)
    # the flag line: the band's top (2 spreads) or the degree threshold, whichever is higher
    xs, ys = plot_values(angle, angle.find("polyline", cls="flagline"))
    want = np.maximum(bad.band_mean_deg[:, b] + 2 * bad.band_std_deg[:, b], 10.0)
    np.testing.assert_allclose(ys, want, atol=0.2)
    eulers = section.find_all("svg", cls="euler")
    assert len(eulers) == 3
    for c, svg in enumerate(eulers):
        _, avg = plot_values(svg, svg.find("polyline", cls="avgline"))
        np.testing.assert_allclose(avg, ref.euler_average_deg[:, b, c], atol=0.5)
        takes = svg.find_all("polyline", cls="takeline")
        ys = np.concatenate([plot_values(svg, p)[1] for p in takes])
        np.testing.assert_allclose(ys, bad.take_euler_deg[:, b, c], atol=0.5)
    # the flagged stretch is shaded on every plot of the bone
    assert len(section.find_all("rect", cls="flagspan")) == 4 * len(bad.intervals[BONE])


def test_a_clean_take_gets_a_clean_page(tmp_path, compared):
    ref, _, good = compared
    text, root = _page(tmp_path, good, ref)
    assert "Every bone stays within the normal range of the 9 reference takes." in text
    assert root.find("section", id="bones") is None
    assert root.find("svg", cls="heat").find("rect", cls="flagbox") is None
    # timing: the whole motion's duration is always stated
    assert any(s.startswith("The whole motion took") for s in timing_sentences(good.timing))
    assert root.find("section", id="timing").find_all("table")


def test_the_page_is_offline(tmp_path, compared):
    ref, bad, _ = compared
    renders = tmp_path / "renders"
    renders.mkdir()
    inside = renders / "frame_0001.png"
    inside.write_bytes(b"\x89PNG\r\n\x1a\n")
    elsewhere = tmp_path.parent / f"{tmp_path.name}_other.png"
    elsewhere.write_bytes(b"\x89PNG\r\n\x1a\n")
    text, root = _page(tmp_path, bad, ref, images=[inside, elsewhere])
    srcs = [img.attrs["src"] for img in root.find_all("img")]
    assert srcs == ["renders/frame_0001.png", f"../{elsewhere.name}"]
    assert not re.search(r"(src|href)=\"(https?:)?//", text)
    assert "url(http" not in text and "@import" not in text
    assert root.find("script") is None and root.find("link") is None
    assert not NAN_RE.search(re.sub(r"<[^>]+>", " ", text))


def test_body_parts_by_name():
    karate = {"Hips": "Spine", "LeftThigh": "Left leg", "LeftLeg": "Left leg", "RightFoot": "Right leg",
              "SpineLow": "Spine", "Chest": "Spine", "LeftShoulder": "Left arm", "RightForearm": "Right arm",
              "RightHand": "Right arm", "Neck": "Head", "Head": "Head"}
    other = {"mixamorig:LeftUpLeg": "Left leg", "mixamorig:RightForeArm": "Right arm",
             "mixamorig:Spine1": "Spine",
             "thigh.L": "Left leg", "upper_arm.R": "Right arm", "LThigh": "Left leg", "r_hand": "Right arm",
             "Hip_R": "Right leg", "pelvis": "Spine", "Prop": "Other", "Lamp": "Other",
             "LeftToePinky": "Left leg", "RightRingToe1": "Right leg", "LeftEye": "Head"}
    for name, part in {**karate, **other}.items():
        assert body_part(name) == part, name
        assert part in PARTS


def test_summaries_merge_a_body_parts_intervals():
    def iv(s, e, deg, p0, p1, excess):
        return {"start_s": s, "end_s": e, "max_deg": deg, "start_pct": p0, "end_pct": p1,
                "max_excess_deg": excess}

    c = SimpleNamespace(
        flagged_bones=["LeftArm", "RightLeg", "RightFoot"],
        intervals={"RightLeg": [iv(0.42, 0.55, 18.2, 40, 50, 12.0)],
                   "RightFoot": [iv(0.50, 0.61, 14.0, 45, 55, 9.0), iv(1.0, 1.2, 11.0, 80, 90, 5.0)],
                   "LeftArm": [iv(0.1, 0.2, 30.0, 5, 10, 20.0)]})
    rows = part_summaries(c)
    assert [r["part"] for r in rows] == ["Left arm", "Right leg"]  # worst first
    leg = rows[1]
    assert leg["spans"] == [(0.42, 0.61, 18.2, 40, 55), (1.0, 1.2, 11.0, 80, 90)]
    assert leg["text"] == ("Right leg: outside the normal range from 0.42 s to 0.61 s and from 1.00 s to "
                           "1.20 s, up to 18 degrees (RightLeg, RightFoot; 40-55 %, 80-90 % of the motion).")
