"""A large run stays a mailable page: 100 bones x 500 frames x 10 takes under 3 MB, its Euler
lines thinned (every drawn point a point of the curve, no jump over 180 degrees, first and last
frame kept) and its spread map in fewer columns."""
from __future__ import annotations

import numpy as np
import pytest

from addon.report import write_report
from addon.report.sections import euler as euler_section
from addon.report.sections import spread as spread_section

from report_helpers import KARATE_BONES, large_result, parse_html, plot_values

MAX_BYTES = 3_000_000


@pytest.fixture(scope="module")
def large(tmp_path_factory):
    result = large_result(K=10, B=100, L=500)
    result.bone_names = [f"{KARATE_BONES[b % 20]}{b // 20}" for b in range(100)]
    out = tmp_path_factory.mktemp("large")
    page = write_report(out, result)
    text = page.read_text(encoding="utf-8")
    return result, page, text, parse_html(text)


def test_large_report_is_under_3_mb(large):
    result, page, text, tree = large
    assert page.stat().st_size < MAX_BYTES, page.stat().st_size
    # still every plot, cell and row
    assert len(tree.find_all("svg", cls="euler")) == 300
    assert len(tree.find("svg", id="heatmap").find_all("rect", cls="cell")) == 1000
    assert len(tree.find("table", id="bone-table").find("tbody").find_all("tr")) == 100


def test_large_report_lines_are_thinned_points_of_the_curves(large):
    result, page, text, tree = large
    take_cap, avg_cap = euler_section.points_per_line(300, 10)
    assert take_cap < 100 and avg_cap == 2 * take_cap
    curves = euler_section.curves(result.smoothed, result.raw, result.resampled, ["XYZ"] * 100)
    rng = np.random.default_rng(0)
    plots = tree.find_all("svg", cls="euler")
    for svg in [plots[i] for i in rng.choice(len(plots), 12, replace=False)]:
        b = result.bone_names.index(svg.attrs["data-bone"])
        c = "XYZ".index(svg.attrs["data-axis"])
        for pl in svg.find_all("polyline"):
            frames, deg = plot_values(svg, pl)
            cls = pl.attrs["class"]
            cap = take_cap if cls == "take" else avg_cap
            assert len(frames) <= cap + 20  # a few points put back against jumps at most
            # drawn at frames of the average (coordinates are rounded to 0.1 px)
            xtol, ytol = (0.051 / float(svg.attrs[a]) for a in ("data-xscale", "data-yscale"))
            assert abs(frames[0]) < xtol and abs(frames[-1] - 499) < xtol
            steps = np.abs(np.diff(deg))
            assert steps.max() <= 180.0
            f = np.round(frames).astype(int)
            assert np.abs(np.array(frames) - f).max() < xtol
            full = (curves["takes"][int(pl.attrs["data-take"]), :, b, c] if cls == "take"
                    else curves["raw" if cls == "raw" else "smoothed"][:, b, c])
            assert np.abs(np.array(deg) - full[f]).max() < ytol


def test_large_report_spread_has_fewer_columns(large):
    result, page, text, tree = large
    n = spread_section.columns(500, 100)
    assert n == spread_section.CELL_BUDGET // 100 < 500
    rects = tree.find("svg", id="spread-map").find_all("rect")
    assert len(rects) == 100 * n
    # a column is the mean over its frames
    cols = spread_section.column_means(result.spread_deg, n)
    a, e, means = cols[3]
    assert np.isclose(means[0], result.spread_deg[a:e + 1, 0].mean())
    assert rects[3].child_text("title") == (f"{result.bone_names[0]}, frames {a}-{e}: "
                                            f"{means[0]:.1f}\u00b0")
