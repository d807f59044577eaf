"""The sidebar run writes the report; "Open Report" opens it; the Graph Editor can compare."""
import json
from pathlib import Path

import numpy as np
import pytest

from tests.data_paths import import_or_require  # noqa: E402

bpy = import_or_require("bpy", "BPY")

import blender_helpers as H  # noqa: E402
from addon.blender import action_compat, panel, report_ui, run  # noqa: E402

FRAMES = 40


def _takes():
    a = H.make_armature("TakeA", rotation_mode="XYZ")
    H.key_take(a, H.smooth_motion(FRAMES, len(H.BONES), seed=1), None, name="ActA")
    b = H.make_armature("TakeB", rotation_mode="XYZ")
    H.key_take(b, H.smooth_motion(FRAMES + 6, len(H.BONES), seed=2), None, name="ActB")
    H.select([a, b], active=a)
    return a, b


def test_every_run_writes_the_report_and_open_report_opens_it(clean, tmp_path, monkeypatch):
    a, b = _takes()
    s = bpy.context.scene.average_actions
    s.iterations = 5
    s.report_dir = str(tmp_path / "reports")
    assert bpy.ops.anim.average_actions() == {"FINISHED"}
    new = bpy.context.view_layer.objects.active
    page = Path(s.last_report)
    assert page == tmp_path / "reports" / new.name / "report.html" and page.is_file()
    metrics = json.loads((page.parent / "metrics.json").read_text())
    assert metrics["takes"] == ["TakeA:ActA", "TakeB:ActB"]
    assert metrics["frames"] == FRAMES + 6 and metrics["iterations"] == 5
    assert metrics["backend"] == "blender-panel" and metrics["result_object"] == new.name
    assert (page.parent / "distances.csv").read_text().splitlines()[0].split(",")[1:] == metrics["bones"]
    html = page.read_text()
    assert "Table 1" in html and "TakeA:ActA" in html
    # "Open Report" hands the page's file URL to the browser
    opened = []
    monkeypatch.setattr(report_ui, "open_url", lambda url: opened.append(url) or True)
    assert bpy.ops.anim.average_actions_open_report() == {"FINISHED"}
    assert opened == [page.resolve().as_uri()]
    # a second run writes its own report beside the first, never over it
    H.select([a, b], active=a)
    assert bpy.ops.anim.average_actions() == {"FINISHED"}
    second = Path(s.last_report)
    assert second != page and second.is_file() and page.is_file()


def test_open_report_needs_a_report(clean, tmp_path):
    s = bpy.context.scene.average_actions
    s.last_report = ""
    assert not bpy.ops.anim.average_actions_open_report.poll()
    s.last_report = str(tmp_path / "gone" / "report.html")
    with pytest.raises(RuntimeError, match="no longer exists"):
        bpy.ops.anim.average_actions_open_report()


def test_unsaved_file_reports_go_to_the_temporary_folder(clean):
    import tempfile
    assert not bpy.data.filepath
    folder = run.report_folder("//average_actions", "Take_average")
    assert folder == Path(tempfile.gettempdir()) / "average_actions" / "Take_average"


def test_graph_editor_shows_the_average_with_the_takes(clean, tmp_path):
    a, b = _takes()
    s = bpy.context.scene.average_actions
    s.iterations = 3
    s.report_dir = str(tmp_path)
    assert bpy.ops.anim.average_actions() == {"FINISHED"}
    new = bpy.context.view_layer.objects.active
    # the Graph Editor lists the F-curves of the selected objects: the average and the takes
    assert set(bpy.context.selected_objects) == {new, a, b}
    curves = {o.name: {(fc.data_path, fc.array_index) for fc in action_compat.iter_fcurves(o)}
              for o in (new, a, b)}
    # every channel of the takes has its averaged curve, so they compare one to one
    assert curves[a.name] <= curves[new.name] and curves[b.name] <= curves[new.name]
    # grouped by bone like the takes' curves
    groups = {fc.group.name for fc in action_compat.iter_fcurves(new) if fc.group is not None}
    assert {bn.name for bn in new.data.bones} <= groups


def test_report_is_a_sub_panel_of_the_sidebar(registered):
    sub = panel.VIEW3D_PT_average_actions_report
    assert sub.bl_parent_id == panel.PANEL_ID and hasattr(bpy.types, sub.bl_idname)
