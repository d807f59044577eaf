"""The report of a 100-joint take (``tests/fixtures/realdata.py`` ``skeleton_100_joints_60fps``:
twist joints, fingers, toes named like fingers, a face of still joints): body parts follow the
hierarchy, still joints never read ``-0.000``, and Table 1 fits its column at 1280 px."""
from __future__ import annotations

import dataclasses
import json
import re
import warnings

import numpy as np
import pytest

from report_helpers import parse_html
from test_report_browser import WIDTH, run_browser

from addon.core.bvh import read_bvh
from addon.core.options import AverageOptions
from addon.core.prepare import average_recordings
from addon.core.takes import take_from_bvh
from addon.report import group_bones, write_report
from tests.fixtures.realdata import Skeleton, _hundred_joints, skeleton_100_joints_60fps


@pytest.fixture(scope="module")
def run100(tmp_path_factory):
    folder = tmp_path_factory.mktemp("walk100")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        takes = [take_from_bvh(read_bvh(p), p.name) for p in skeleton_100_joints_60fps(folder, n=3)]
    _, result = average_recordings(takes, AverageOptions(iterations=3).validated())
    return result, takes[0].orders


def _table1_groups(page_text: str) -> dict:
    tree = parse_html(page_text)
    rows = tree.find("table", id="bone-table").find("tbody").find_all("tr")
    return {r.attrs["data-bone"]: r.find_all("td")[2].text for r in rows}


def test_body_parts_follow_the_hierarchy(run100, tmp_path):
    result, orders = run100
    assert result.parents is not None and len(result.parents) == 100
    page = write_report(tmp_path, result, orders=orders).read_text(encoding="utf-8")
    groups = _table1_groups(page)
    assert len(groups) == 100
    for side in ("Left", "Right"):
        for toe in ("Big", "Index", "Middle", "Ring", "Pinky"):  # finger words, under the foot
            assert groups[f"{side}Toe{toe}"] == f"{side} leg"
        for bone in ("UpLeg", "UpLegRoll", "Leg", "Foot", "ToeBase"):
            assert groups[side + bone] == f"{side} leg"
        for bone in ("Shoulder", "ArmRoll", "HandMeta", "HandThumb1", "HandPinky4", "HandRing2"):
            assert groups[side + bone] == f"{side} arm"
        for bone in ("Eye", "Eyelid", "Brow", "Ear", "LipCorner"):  # the face, under the head
            assert groups[side + bone] == "Spine and head"
    for bone in ("Hips", "Spine3", "Neck1", "Head", "Jaw", "Nose", "Tongue2"):
        assert groups[bone] == "Spine and head"


def test_without_the_hierarchy_bones_go_by_name():
    spec, _ = _hundred_joints()
    skel = Skeleton.build(spec)
    by_parents = {skel.names[i]: g for g, idx in group_bones(skel.names, skel.parents) for i in idx}
    by_name = {skel.names[i]: g for g, idx in group_bones(skel.names) for i in idx}
    assert by_parents["LeftEye"] == "Spine and head" and by_name["LeftEye"] == "Other"
    assert by_name["LeftToePinky"] == by_parents["LeftToePinky"] == "Left leg"
    # a bone's own limb word never pulls it out of the limb it hangs from
    names, parents = ["Hips", "LeftUpLeg", "LeftFoot", "LeftHandProp"], [-1, 0, 1, 2]
    assert group_bones(names, parents) == [("Spine and head", [0]), ("Left leg", [1, 2, 3])]
    assert ("Left arm", [3]) in group_bones(names)


def test_still_joints_read_zero_not_minus_zero(run100, tmp_path):
    result, orders = run100
    still = ~result.moving
    assert still.sum() >= 30
    # rounding makes a still joint's distance a hair below zero in some runs: shown as 0.000
    nd = np.where(still[None], -1e-18, result.normalized_distance)
    bm = np.where(still, -1e-18, result.bone_mean)
    tiny = dataclasses.replace(result, normalized_distance=nd, bone_mean=bm,
                               bone_std=np.where(still, -0.0, result.bone_std))
    page = write_report(tmp_path, tiny, orders=orders).read_text(encoding="utf-8")
    assert not re.search(r">-0\.0+<", page)
    rows = parse_html(page).find("table", id="bone-table").find_all("tr")
    row = next(r for r in rows if r.attrs.get("data-bone") == "LeftEyelid")
    assert [td.text for td in row.find_all("td")[3:]] == ["0.000", "0.000"]


MEASURE = """<script>(function(){
var s=document.getElementById('table1'),t=document.getElementById('bone-table');
var last=t.querySelector('thead th:last-child'),box=t.parentNode;
document.documentElement.setAttribute('data-layout',JSON.stringify({
section:s.getBoundingClientRect().right,cell:last.getBoundingClientRect().right,
hidden:box.scrollWidth-box.clientWidth}));})();</script></body>"""


def test_table1_fits_its_column_at_1280px(run100, tmp_path):
    from test_report_browser import chromium
    from tests.data_paths import require

    exe = chromium()
    require("BROWSER", exe is not None, "no Chromium binary found (set AVERAGE_ACTIONS_CHROMIUM)")
    result, orders = run100
    page = write_report(tmp_path, result, orders=orders)
    page.write_text(page.read_text(encoding="utf-8").replace("</body>", MEASURE), encoding="utf-8")
    code, dom, err = run_browser(exe, page.resolve().as_uri(), "--dump-dom",
                                 f"--window-size={WIDTH},1000")
    assert code == 0, err[-2000:]
    layout = json.loads(re.search(r"data-layout=\"([^\"]+)\"", dom).group(1).replace("&quot;", '"'))
    assert layout["cell"] <= layout["section"], layout  # the Std column inside its card
    assert layout["hidden"] <= 0, layout  # nothing to scroll to
