"""The HTML report: structure, numbers equal to metrics.json, robustness, Euler unwrapping."""
from __future__ import annotations

import base64
import csv
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from addon.report import bone_group, group_bones, write_report
from addon.report.format import fmt_e3

from report_helpers import NAN_RE, make_result, parse_html, plot_values, polyline_points

REPO = Path(__file__).resolve().parents[2]


def _write(tmp_path, result, **kw):
    page = write_report(tmp_path, result, **kw)
    text = page.read_text(encoding="utf-8")
    return page, text, parse_html(text)


def _metrics(result):
    """metrics.json as the product writes it (a JSON round trip of ``to_metrics``)."""
    return json.loads(json.dumps(result.to_metrics()))


def _shown(node) -> float:
    return float(node.own_text().strip() or node.text.strip().split()[-1])


def _cell_text(td) -> str:
    v = td.find(cls="v")
    return (v.text if v is not None else td.text).strip()


def _check_e3(text, value):
    """``text`` is ``value`` shown by the documented rule: x1e3 with 3 decimals."""
    if value is None:
        assert text == "n/a"
    else:
        assert text == f"{value * 1e3:.3f}"
        assert abs(float(text) - value * 1e3) <= 0.0005 + 1e-12


@pytest.fixture
def standard(tmp_path):
    r = make_result(K=6, B=19, L=90, seed=1)
    page, text, tree = _write(tmp_path, r)
    return r, page, text, tree


# ----------------------------------------------------------------------------- structure

def test_page_is_balanced_self_contained_html(standard):
    r, page, text, tree = standard
    assert text.startswith("<!DOCTYPE html>")
    assert tree.find("html") is not None and tree.find("body") is not None
    # nothing fetched from anywhere: no links, no external scripts, no url() but fragments
    assert not tree.find_all("link")
    assert all("src" not in s.attrs for s in tree.find_all("script"))
    assert not re.search(r"https?:|//[a-z0-9.-]+\.[a-z]{2,}/", text, re.I)
    assert not re.search(r"url\((?!#)", text)
    assert "@import" not in text and "@font-face" not in text
    assert not tree.find_all(cls="section-error")


def test_outputs_written(standard, tmp_path):
    r, page, text, tree = standard
    assert page == tmp_path / "report.html"
    assert (tmp_path / "distances.csv").is_file()


def test_one_table_row_per_bone_with_metrics_numbers(standard):
    r, page, text, tree = standard
    m = _metrics(r)
    rows = tree.find("table", id="bone-table").find("tbody").find_all("tr")
    assert [row.attrs["data-bone"] for row in rows] == m["bones"]
    for b, row in enumerate(rows):
        mean, std = row.find("td", cls="mean"), row.find("td", cls="std")
        _check_e3(_cell_text(mean), m["bone_mean"][b])
        _check_e3(_cell_text(std), m["bone_std"][b])
        assert float(mean.attrs["data-v"]) == m["bone_mean"][b]
        assert float(std.attrs["data-v"]) == m["bone_std"][b]


def test_worst_bones_marked(standard):
    r, page, text, tree = standard
    m = _metrics(r)
    rows = tree.find("table", id="bone-table").find("tbody").find_all("tr")
    marked = [row.attrs["data-bone"] for row in rows if "worst" in row.classes()]
    order = sorted(range(len(m["bones"])), key=lambda b: -m["bone_mean"][b])
    assert sorted(marked) == sorted(m["bones"][b] for b in order[:3])
    card = tree.find(id="summary").find("a")
    assert card.text == m["bones"][order[0]]


def test_one_heatmap_cell_per_take_and_bone(standard):
    r, page, text, tree = standard
    m = _metrics(r)
    cells = tree.find("svg", id="heatmap").find_all("rect", cls="cell")
    K, B = len(m["normalized_distance"]), len(m["bones"])
    assert len(cells) == K * B
    seen = set()
    for c in cells:
        k, b = int(c.attrs["data-take"]), int(c.attrs["data-bone"])
        seen.add((k, b))
        v = m["normalized_distance"][k][b]
        assert float(c.attrs["data-v"]) == v
        title = c.child_text("title")
        assert title.startswith(f"{r.take_names[k]} \u00b7 {m['bones'][b]}: ")
        shown = title.split(": ")[1].split()[0]
        _check_e3(shown, v)
        assert c.attrs["fill"].startswith("#")
    assert seen == {(k, b) for k in range(K) for b in range(B)}
    assert tree.find("svg", cls="legend") is not None


def test_three_plots_per_bone(standard):
    r, page, text, tree = standard
    plots = tree.find_all("svg", cls="euler")
    assert len(plots) == 3 * len(r.bone_names)
    for name in r.bone_names:
        mine = [p for p in plots if p.attrs["data-bone"] == name]
        assert [p.attrs["data-axis"] for p in mine] == ["X", "Y", "Z"]
        for p in mine:
            takes = {pl.attrs["data-take"] for pl in p.find_all("polyline", cls="take")}
            assert takes == {str(k) for k in range(len(r.take_names))}
            assert p.find("polyline", cls="raw") is not None
            assert p.find("polyline", cls="smooth") is not None


def test_bones_grouped_and_collapsible(standard):
    r, page, text, tree = standard
    groups = tree.find("section", id="euler").find_all("details", cls="group")
    names = [g.attrs["data-group"] for g in groups]
    assert names == ["Spine and head", "Left arm", "Right arm", "Left leg", "Right leg"]
    inside = [b.attrs["data-bone"] for g in groups for b in g.find_all("div", cls="bone")]
    assert sorted(inside) == sorted(r.bone_names)


def test_summary_numbers(standard):
    r, page, text, tree = standard
    m = _metrics(r)
    assert tree.find(id="sum-takes").text == str(len(m["takes"]))
    assert tree.find(id="sum-frames").text == str(m["frames"])
    assert tree.find(id="sum-iterations").text == str(m["iterations"])
    assert tree.find(id="sum-mode").text == m["mode"]
    assert tree.find(id="not-converged") is None
    assert tree.find(cls="pill", **{}).text == "converged"
    rows = tree.find("table", id="takes-table").find("tbody").find_all("tr")
    assert len(rows) == len(m["takes"])
    for k, row in enumerate(rows):
        tds = row.find_all("td")
        assert tds[1].text == r.take_names[k]
        assert tds[2].text == str(r.take_lengths[k])
        _check_e3(_cell_text(tds[3]), m["whole_body_distance"][k])
    times = tree.find("table", id="times-table").find("tbody").find_all("tr")
    assert [t.find_all("td")[0].text for t in times] == list(m["seconds"])
    for t in times:
        stage, shown = (td.text for td in t.find_all("td"))
        assert shown == f"{m['seconds'][stage]:.3f}"


def test_summary_mean_deviation_in_degrees(tmp_path):
    """Beside the normalized distance: the mean of spread_deg over frames and bones, and the
    least consistent bone's own mean, in degrees; the bone that deviates most in degrees is
    named when it is another one and its mean shows larger."""
    r = make_result(K=4, B=5, L=30, seed=4)
    m = _metrics(r)
    worst = max(range(5), key=lambda b: m["bone_mean"][b])
    other = (worst + 1) % 5
    for most, extra in ((other, 10.0), (worst, 10.0), (other, 0.01)):
        r.spread_deg[:] = np.linspace(1.0, 3.0, 30)[:, None] * (1 + np.arange(5)) / 5
        if extra < 1:  # the two bones' means equal to the shown decimal
            r.spread_deg[:, [worst, most]] = 7.0
        r.spread_deg[:, most] += extra
        tree = _write(tmp_path / f"{most}-{extra}", r)[2]
        sp = r.spread_deg
        dev = tree.find(id="sum-deviation")
        assert dev.text == f"{sp.mean():.1f}" and float(dev.attrs["data-v"]) == pytest.approx(sp.mean())
        assert "\u00b0 mean deviation" in dev.parent.text
        w = tree.find(id="sum-worst-deviation")
        assert w.text == f"{sp[:, worst].mean():.1f}"
        assert float(w.attrs["data-v"]) == pytest.approx(sp[:, worst].mean())
        named = tree.find(id="sum-most-deviating")
        assert int(np.argmax(sp.mean(axis=0))) == most
        if most == worst or extra < 1:
            assert named is None
        else:
            assert named.text == r.bone_names[most]
            assert named.attrs["href"] == f"#bone-{most}"
            assert tree.find(id="sum-most-deviation").text == f"{sp[:, most].mean():.1f}"


def test_summary_deviation_without_finite_spread_is_na(tmp_path):
    r = make_result(K=2, B=3, L=12)
    r.spread_deg[:] = np.nan
    page, text, tree = _write(tmp_path, r)
    assert tree.find(id="sum-deviation").text == "n/a"
    assert tree.find(id="sum-deviation").attrs["data-v"] == ""
    assert tree.find(id="sum-most-deviating") is None
    _assert_clean(text, tree)


def test_report_needs_an_average_result(tmp_path):
    with pytest.raises(TypeError, match="expected an AverageResult, got dict"):
        write_report(tmp_path, {"bone_names": ["Hips"]})


def test_report_names_a_field_of_the_wrong_shape(tmp_path):
    r = make_result(K=3, B=2, L=20, bones=["Hips", "Head"])
    r.bone_std = r.bone_std[:1]
    with pytest.raises(ValueError, match=r"result\.bone_std has shape \(1,\), expected \(2,\)"):
        write_report(tmp_path, r)
    assert not (tmp_path / "report.html").exists()


def test_convergence_curve_equals_cost_history(standard):
    r, page, text, tree = standard
    m = _metrics(r)
    svg = tree.find("svg", id="convergence-plot")
    pts = svg.find_all("circle", cls="costpt")
    assert [float(p.attrs["data-v"]) for p in pts] == m["cost_history"]
    for i, p in enumerate(pts):
        assert p.child_text("title") == f"iteration {i}: {m['cost_history'][i]:.6g} (against the takes)"
    assert not svg.find_all("rect", cls="stage")
    # the plotted line goes through the values (scale exposed on the svg)
    y0, ys = float(svg.attrs["data-y0"]), float(svg.attrs["data-yscale"])
    ys_back = [(y0 - y) / ys for _, y in polyline_points(svg.find("polyline", cls="cost"))]
    span = max(m["cost_history"]) - min(m["cost_history"])
    assert np.allclose(ys_back, m["cost_history"], atol=0.01 * span)


def test_convergence_marks_the_coarse_to_fine_stages(tmp_path):
    # 20 iterations on 40 frames: 3 on takes smoothed over 6 frames, 3 over 3, then the takes
    r = make_result(K=3, B=2, L=40, seed=2, schedule="coarse-to-fine", iterations=20,
                    converged=None)
    n = len(r.cost_history)
    windows = [0] + [6] * 3 + [3] * 3 + [0] * (n - 7)
    assert r.settings["history_window"] == windows
    page, text, tree = _write(tmp_path, r)
    svg = tree.find("svg", id="convergence-plot")
    pts = svg.find_all("circle", cls="costpt")
    assert [("coarse" in p.classes()) for p in pts] == [bool(w) for w in windows]
    for i, p in enumerate(pts):
        where = f"against takes smoothed over {windows[i]} frames" if windows[i] else "against the takes"
        assert p.child_text("title") == f"iteration {i}: {r.cost_history[i]:.6g} ({where})"
    bands = svg.find_all("rect", cls="stage")
    assert [b.child_text("title") for b in bands] == [
        "iterations 1-3: aligned to takes smoothed over 6 frames",
        "iterations 4-6: aligned to takes smoothed over 3 frames"]
    assert "coarse-to-fine stages" in text


def test_spread_heatmap(standard):
    r, page, text, tree = standard
    svg = tree.find("svg", id="spread-map")
    rects = svg.find_all("rect")
    L, B = r.spread_deg.shape
    assert len(rects) == L * B  # L <= 240: one column per frame
    first = rects[0].child_text("title")
    assert first == f"{r.bone_names[0]}, frame 0: {r.spread_deg[0, 0]:.1f}\u00b0"


def test_csv_equals_metrics(standard, tmp_path):
    r, page, text, tree = standard
    m = _metrics(r)
    with (tmp_path / "distances.csv").open(newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["take"] + m["bones"]
    assert [row[0] for row in rows[1:]] == r.take_names
    for k, row in enumerate(rows[1:]):
        assert [float(v) for v in row[1:]] == m["normalized_distance"][k]


def test_no_nan_or_inf_anywhere(standard):
    r, page, text, tree = standard
    visible = " ".join(n.own_text() for n in tree.iter() if n.tag not in ("script", "style"))
    assert not NAN_RE.search(visible)
    assert not NAN_RE.search(text)


def test_sorting_script_is_small_and_optional(standard):
    r, page, text, tree = standard
    scripts = tree.find_all("script")
    assert len(scripts) == 1 and len(scripts[0].text) < 2000
    # without JS the table is in skeleton order and every number is already in the markup
    rows = tree.find("table", id="bone-table").find("tbody").find_all("tr")
    assert [row.find("td").text for row in rows] == [str(i + 1) for i in range(len(rows))]


# ----------------------------------------------------------------------------- robustness

def _assert_clean(text, tree):
    assert not NAN_RE.search(text)
    assert not tree.find_all(cls="section-error")


def test_not_converged_says_so(tmp_path):
    # one round is too few: DBA stops by the count (a longer run reaches a fixed point)
    r = make_result(K=3, B=4, L=30, converged=False, iterations=1)
    page, text, tree = _write(tmp_path, r)
    notice = tree.find(id="not-converged")
    assert notice is not None and "did not converge" in notice.text.lower()
    assert "after 1 iteration " in notice.text and _metrics(r)["iterations"] == 1
    assert any(p.text == "did not converge" for p in tree.find_all(cls="pill"))
    _assert_clean(text, tree)


def test_one_take(tmp_path):
    r = make_result(K=1, B=5, L=40)
    r.normalized_distance[:] = 0.0
    r.bone_mean, r.bone_std = r.normalized_distance.mean(0), r.normalized_distance.std(0)
    r.whole_body_distance[:] = 0.0
    page, text, tree = _write(tmp_path, r)
    assert tree.find(id="one-take") is not None
    assert len(tree.find("svg", id="heatmap").find_all("rect", cls="cell")) == 5
    assert len(tree.find_all("svg", cls="euler")) == 15
    assert all(_cell_text(td) == "0.000" for td in tree.find_all("td", cls="mean"))
    _assert_clean(text, tree)


def test_one_bone(tmp_path):
    r = make_result(K=4, B=1, L=25, bones=["Hips"])
    page, text, tree = _write(tmp_path, r)
    assert tree.find(id="one-bone") is not None
    rows = tree.find("table", id="bone-table").find("tbody").find_all("tr")
    assert len(rows) == 1 and "worst" not in rows[0].classes()
    assert len(tree.find("svg", id="heatmap").find_all("rect", cls="cell")) == 4
    assert len(tree.find_all("svg", cls="euler")) == 3
    _assert_clean(text, tree)


def test_one_take_one_bone_one_frame_no_iterations(tmp_path):
    r = make_result(K=1, B=1, L=1, bones=["Hips"], iterations=0, converged=False)
    r.cost_history = []
    page, text, tree = _write(tmp_path, r)
    assert tree.find(id="convergence").find("p").text.startswith("No DTW cost")
    assert len(tree.find_all("svg", cls="euler")) == 3
    _assert_clean(text, tree)


def test_missing_and_non_finite_values_show_na(tmp_path):
    r = make_result(K=3, B=3, L=20)
    r.normalized_distance[1, 2] = np.nan
    r.bone_std[:] = np.nan
    r.whole_body_distance[0] = np.inf
    r.cost_history = [float("nan"), 5.0, 5.0]
    r.spread_deg[:] = 0.0
    r.seconds["dba"] = float("nan")
    page, text, tree = _write(tmp_path, r)
    _assert_clean(text, tree)
    cell = tree.find("rect", cls="cell", data_take="1", data_bone="2")
    assert cell.attrs["data-v"] == "" and cell.child_text("title").endswith("n/a x10^-3")
    assert all(_cell_text(td) == "n/a" for td in tree.find_all("td", cls="std"))
    with (tmp_path / "distances.csv").open(newline="") as f:
        rows = list(csv.reader(f))
    assert rows[2][3] == ""


def test_constant_values_do_not_divide_by_zero(tmp_path):
    r = make_result(K=2, B=2, L=10)
    r.normalized_distance[:] = 0.0
    r.bone_mean[:] = 0.0
    r.bone_std[:] = 0.0
    r.whole_body_distance[:] = 0.0
    r.cost_history = [3.0, 3.0]
    r.resampled[:] = r.smoothed[None]  # flat curves identical everywhere
    r.raw = r.smoothed.copy()
    r.smoothed[:] = r.smoothed[:1]
    r.raw[:] = r.smoothed
    r.resampled[:] = r.smoothed[None]
    page, text, tree = _write(tmp_path, r, title="Flat")
    _assert_clean(text, tree)
    for svg in tree.find_all("svg", cls="euler"):
        assert float(svg.attrs["data-yscale"]) > 0 and float(svg.attrs["data-xscale"]) > 0


def test_whole_body_mode_shows_distance_per_take(tmp_path):
    r = make_result(K=4, B=3, L=20, mode="whole-body")
    m = _metrics(r)
    page, text, tree = _write(tmp_path, r)
    bars = tree.find("svg", id="wholebody-plot").find_all("rect", cls="wbbar")
    assert len(bars) == 4
    for k, bar in enumerate(bars):
        assert float(bar.attrs["data-v"]) == m["whole_body_distance"][k]
        _check_e3(bar.child_text("title").split(": ")[1].split()[0], m["whole_body_distance"][k])
    r2 = make_result(K=4, B=3, L=20, mode="per-bone")
    _, _, tree2 = _write(tmp_path / "pb", r2)
    assert tree2.find(id="wholebody") is None


def test_images_embedded_or_linked(tmp_path):
    png = base64.b64decode(
        "iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR42mP8z8BQDwAEhQGAhKmMIQAAAABJRU5ErkJggg==")
    (tmp_path / "kick_frame_01.png").write_bytes(png)
    r = make_result(K=2, B=2, L=10)
    page, text, tree = _write(tmp_path, r, images=["kick_frame_01.png", "missing.png"])
    imgs = tree.find("section", id="images").find_all("img")
    assert len(imgs) == 1 and imgs[0].attrs["src"].startswith("data:image/png;base64,")
    assert base64.b64decode(imgs[0].attrs["src"].split(",", 1)[1]) == png
    assert "image not found: missing.png" in tree.find("section", id="images").text


def test_orders_are_used(tmp_path):
    r = make_result(K=2, B=3, L=10, bones=["Hips", "LeftArm", "RightArm"])
    page, text, tree = _write(tmp_path, r, orders=["zyx", "QUATERNION", None])
    heads = [b.find("h4").text for b in tree.find_all("div", cls="bone")]
    assert "order ZYX" in heads[0] and "order XYZ" in heads[1] and "order XYZ" in heads[2]


# ----------------------------------------------------------------------------- Euler wrap

def _z_plot(tree, bone):
    return [p for p in tree.find_all("svg", cls="euler")
            if p.attrs["data-bone"] == bone and p.attrs["data-axis"] == "Z"][0]


def _assert_no_jump(svg, limit=180.0):
    lines = svg.find_all("polyline")
    assert lines
    for pl in lines:
        _, deg = plot_values(svg, pl)
        steps = np.abs(np.diff(deg))
        assert steps.size == 0 or steps.max() <= limit, (pl.attrs.get("class"), steps.max())


def test_euler_wrap_draws_no_jump_and_takes_stay_by_the_average(tmp_path):
    r = make_result(K=4, B=3, L=80, wrap=True, bones=["Hips", "LeftArm", "RightLeg"])
    # the wrap is really there in plain (principal) Euler angles
    from addon.core.rotations import quat_to_euler
    principal = np.degrees(quat_to_euler(r.resampled[0, :, 0], "XYZ", continuous=False))[:, 2]
    assert np.abs(np.diff(principal)).max() > 300
    page, text, tree = _write(tmp_path, r)
    svg = _z_plot(tree, "Hips")
    _assert_no_jump(svg)
    smooth = plot_values(svg, svg.find("polyline", cls="smooth"))[1]
    for k in range(4):
        lines = svg.find_all("polyline", cls="take", data_take=str(k))
        assert len(lines) == 1  # one unbroken line
        frames, deg = plot_values(svg, lines[0])
        assert len(deg) == 80 and np.allclose(frames, np.arange(80), atol=0.05)
        # drawn next to the average, not a full turn away
        assert np.abs(np.array(deg) - np.array(smooth)).max() < 20.0
    # take 0 goes from 172 to 188 degrees (continuing through 180)
    deg0 = plot_values(svg, svg.find("polyline", cls="take", data_take="0"))[1]
    assert abs(deg0[0] - 172) < 1.5 and abs(deg0[-1] - 188) < 1.5
    for p in tree.find_all("svg", cls="euler"):
        _assert_no_jump(p)


def test_alternative_euler_solution_is_the_same_rotation():
    from addon.core.rotations import EULER_ORDERS as ORDERS, euler_alternative as _alternative
    from addon.core.rotations import euler_to_quat, quat_angle
    rng = np.random.default_rng(3)
    e = rng.uniform(-3, 3, (50, 3))
    for order in ORDERS:
        q1 = euler_to_quat(e, order)
        q2 = euler_to_quat(_alternative(e, order), order)
        assert quat_angle(q1, q2).max() < 1e-6, order


def test_take_on_the_other_euler_solution_is_drawn_with_the_others(tmp_path):
    from addon.core.rotations import euler_alternative as _alternative, euler_to_quat
    from addon.report.sections.euler import curves as euler_curves
    r = make_result(K=3, B=1, L=50, bones=["Hips"])
    e = np.stack([np.linspace(-0.5, 0.5, 50), np.full(50, 1.2), np.linspace(0, 1, 50)], -1)
    alt = _alternative(e, "XYZ")  # same rotations, angles ~180 degrees away
    r.smoothed = euler_to_quat(e, "XYZ")[:, None]
    r.raw = r.smoothed.copy()
    r.resampled = np.stack([euler_to_quat(x, "XYZ")[:, None] for x in (e, alt, e)])
    curves = euler_curves(r.smoothed, r.raw, r.resampled, ["XYZ"])
    assert np.allclose(curves["takes"][1, :, 0], curves["smoothed"][:, 0], atol=1e-6)


def test_long_takes_are_decimated_but_keep_no_jumps(tmp_path):
    r = make_result(K=2, B=1, L=3000, bones=["Hips"], wrap=True, band=0.05, iterations=2,
                    converged=None)
    page, text, tree = _write(tmp_path, r)
    svg = _z_plot(tree, "Hips")
    from addon.report.sections.euler import MAX_PLOT_POINTS
    n = len(polyline_points(svg.find("polyline", cls="smooth")))
    assert n <= MAX_PLOT_POINTS
    frames, _ = plot_values(svg, svg.find("polyline", cls="smooth"))
    assert abs(frames[0]) < 0.5 and abs(frames[-1] - 2999) < 0.5  # first and last frame kept
    _assert_no_jump(svg)


# ----------------------------------------------------------------------------- grouping

@pytest.mark.parametrize("name,group", [
    ("Hips", "Spine and head"), ("SpineLow", "Spine and head"), ("Head", "Spine and head"),
    ("Neck", "Spine and head"), ("LeftShoulder", "Left arm"), ("LeftForearm", "Left arm"),
    ("RightHand", "Right arm"), ("LeftThigh", "Left leg"), ("RightFoot", "Right leg"),
    ("mixamorig:LeftUpLeg", "Left leg"), ("mixamorig:RightArm", "Right arm"),
    ("thigh_l", "Left leg"), ("upperarm_r", "Right arm"), ("hand.L", "Left arm"),
    ("foot.R", "Right leg"), ("LHipJoint", "Left leg"), ("RClavicle", "Right arm"),
    ("pelvis", "Spine and head"), ("Tail", "Other"), ("prop", "Other"),
    ("LeftToePinky", "Left leg"), ("RightRingToe1", "Right leg"), ("LeftIndexToe1", "Left leg"),
    ("LeftHandIndex1", "Left arm"),
])
def test_bone_groups(name, group):
    assert bone_group(name) == group


def test_group_bones_keeps_every_bone_once():
    names = ["Hips", "Tail", "LeftArm", "RightLeg", "Neck"]
    groups = group_bones(names)
    assert [g for g, _ in groups] == ["Spine and head", "Left arm", "Right leg", "Other"]
    assert sorted(i for _, idx in groups for i in idx) == list(range(5))


def _imported_modules(path: Path, src=None):
    """Absolute names of what a file of addon/report imports (``from m import n``: ``m.n``),
    relative imports resolved."""
    import ast
    package = list(path.relative_to(REPO).with_suffix("").parts[:-1])
    tree = ast.parse(path.read_text() if src is None else src)
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = package[: len(package) - node.level + 1] if node.level else []
            module = ".".join(base + ([node.module] if node.module else []))
            yield from (f"{module}.{a.name}" for a in node.names)


def test_report_never_imports_blender():
    """The report reads addon.core, the standard library and numpy only: no bpy, mathutils,
    addon.blender or addon.cli, anywhere in the package."""
    import sys

    def allowed(name):
        top = name.split(".")[0]
        return (top in sys.stdlib_module_names or top in ("numpy", "__future__")
                or name.startswith(("addon.core.", "addon.report.")))

    paths = sorted((REPO / "addon" / "report").rglob("*.py"))
    assert len(paths) > 5
    for path in paths:
        src = path.read_text()
        assert not re.search(r"__import__|importlib", src), path
        for name in _imported_modules(path):
            assert allowed(name), (path, name)
    # the check can fail: relative imports of the Blender side and of the CLI are caught
    probe = REPO / "addon" / "report" / "sections" / "probe.py"
    names = list(_imported_modules(probe, "from ...blender import bake\nfrom ... import cli\n"
                                          "from ..format import esc\nimport bpy\n"))
    assert names == ["addon.blender.bake", "addon.cli", "addon.report.format.esc", "bpy"]
    assert [allowed(n) for n in names] == [False, False, True, False]


def test_fmt_rule():
    assert fmt_e3(0.000713) == "0.713"
    assert fmt_e3(None) == "n/a" and fmt_e3(float("nan")) == "n/a"
    assert math.isclose(float(fmt_e3(6.1534e-3)), 6.153)


# ----------------------------------------------------------------------------- real runs

def _check_page_against_metrics(tree, m, take_names):
    rows = tree.find("table", id="bone-table").find("tbody").find_all("tr")
    assert [row.attrs["data-bone"] for row in rows] == m["bones"]
    for b, row in enumerate(rows):
        _check_e3(_cell_text(row.find("td", cls="mean")), m["bone_mean"][b])
        _check_e3(_cell_text(row.find("td", cls="std")), m["bone_std"][b])
    cells = tree.find("svg", id="heatmap").find_all("rect", cls="cell")
    assert len(cells) == len(m["takes"]) * len(m["bones"])
    for c in cells:
        v = m["normalized_distance"][int(c.attrs["data-take"])][int(c.attrs["data-bone"])]
        assert float(c.attrs["data-v"]) == v
        _check_e3(c.child_text("title").split(": ")[1].split()[0], v)
    assert len(tree.find_all("svg", cls="euler")) == 3 * len(m["bones"])
    pts = tree.find("svg", id="convergence-plot").find_all("circle", cls="costpt")
    assert [float(p.attrs["data-v"]) for p in pts] == m["cost_history"]
    assert tree.find(id="sum-iterations").text == str(m["iterations"])
    assert tree.find(id="sum-frames").text == str(m["frames"])
    _check_e3(tree.find(id="sum-mean").text, m["mean_distance"])
    rows = tree.find("table", id="takes-table").find("tbody").find_all("tr")
    for k, row in enumerate(rows):
        tds = row.find_all("td")
        assert tds[1].text == take_names[k] and tds[2].text == str(m["take_frames"][k])
    assert (tree.find(id="not-converged") is None) == m["converged"]


def _file_wraps(path):
    """(bone index, largest jump) of every joint whose stored Euler channels jump > 180."""
    import warnings
    from addon.core.bvh import read_bvh
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        data = read_bvh(path, fps=100.0)
    out = []
    for b in range(len(data.joint_names)):
        r = data.rotations_deg(b)
        if r is not None and len(r) > 1 and np.abs(np.diff(r, axis=0)).max() > 180.0:
            out.append(b)
    return out


def test_sample_bvh_report(sample_report):
    page, m = sample_report["page"], sample_report["metrics"]
    text = page.read_text(encoding="utf-8")
    tree = parse_html(text)
    _assert_clean(text, tree)
    _check_page_against_metrics(tree, m, sample_report["result"].take_names)
    with (page.parent / "distances.csv").open(newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["take"] + m["bones"]
    assert [[float(v) for v in r[1:]] for r in rows[1:]] == m["normalized_distance"]


def test_sample_bvh_wrap_draws_no_jump(sample_report):
    takes, tree = sample_report["takes"], parse_html(sample_report["page"].read_text())
    bones = takes[0].bones
    from report_runs import sample_files
    wrapped = [(k, b) for k, f in enumerate(sample_files()) for b in _file_wraps(f)]
    assert wrapped, "sample_bvh/ should hold a take whose Euler angles wrap"
    for svg in tree.find_all("svg", cls="euler"):
        _assert_no_jump(svg)
    for k, b in wrapped:
        for axis in "XYZ":
            svg = [p for p in tree.find_all("svg", cls="euler")
                   if p.attrs["data-bone"] == bones[b] and p.attrs["data-axis"] == axis][0]
            lines = svg.find_all("polyline", cls="take", data_take=str(k))
            assert len(lines) == 1, (bones[b], axis, k)  # never broken: drawn continuously
            # a long take line may be thinned: compare it with the average at its own frames
            f_smooth, smooth = plot_values(svg, svg.find("polyline", cls="smooth"))
            frames, deg = plot_values(svg, lines[0])
            smooth = np.interp(frames, f_smooth, smooth)
            assert np.median(np.abs(np.array(deg) - smooth)) < 90.0, (bones[b], axis, k)


def test_real_recordings_report(tmp_path):
    from report_runs import run_core
    from tests.data_paths import karate_dir
    KARATE = karate_dir() / "ShoriunRiu_1" / "mae_geri_right"
    result, takes = run_core(sorted(KARATE.glob("*.bvh")), iterations=5, mode="whole-body")
    page = write_report(tmp_path, result, orders=takes[0].orders)
    m = _metrics(result)
    text = page.read_text(encoding="utf-8")
    tree = parse_html(text)
    _assert_clean(text, tree)
    _check_page_against_metrics(tree, m, result.take_names)
    bars = tree.find("svg", id="wholebody-plot").find_all("rect", cls="wbbar")
    assert [float(b.attrs["data-v"]) for b in bars] == m["whole_body_distance"]
    assert any(_file_wraps(f) for f in sorted(KARATE.glob("*.bvh")))
    for svg in tree.find_all("svg", cls="euler"):
        _assert_no_jump(svg)
