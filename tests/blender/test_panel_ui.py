"""The sidebar as an animator uses it: what the panels draw, the buttons' polls and their reasons,
the takes list (lead, averages left out), the result's numbers, the menus, Import Takes, and
that every text fits the sidebar at its default width.

The ``bpy`` module has no window to draw in (a popup from Python crashes it), so the panels'
draw functions run on :class:`FakeLayout`, which checks every call against ``UILayout``'s RNA
(method, keywords, icon names), lays the widgets out like Blender (rows share their width,
icon-only buttons take one unit, split properties give 40 % to the label) and measures every
text with ``blf`` in the UI font at the default size (11 points at UI scale 1.0).
"""
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from tests.data_paths import import_or_require  # noqa: E402

bpy = import_or_require("bpy", "BPY")

import blender_helpers as H  # noqa: E402
from addon.blender import import_ui, operators, panel, report_ui, run  # noqa: E402
from addon.blender.render import operators as render_operators  # noqa: E402
from addon.core import progress as core_progress  # noqa: E402
from addon.core.options import AverageOptions, RenderOptions, settings_of  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
SAMPLES = REPO / "sample_bvh"

# Blender's sidebar: UI_SIDEBAR_PANEL_WIDTH (280 px at UI scale 1.0), minus the category tabs
# (one widget unit, 20 px) and the panel's margins (8 px each side), minus the panel's inner
# padding; text is drawn at UI_DEFAULT_TEXT_POINTS (11) with the widget's padding on each side.
SIDEBAR = 280
UNIT = 20
CONTENT = SIDEBAR - UNIT - 2 * 8 - 8
TEXT_PAD = 8
FONT_POINTS = 11


# ---------------------------------------------------------------------------------------------
# A layout that records what the panels draw

_FUNCS = bpy.types.UILayout.bl_rna.functions
_ICONS = {i.identifier for i in _FUNCS["label"].parameters["icon"].enum_items}


def _check_call(name, kwargs):
    assert name in _FUNCS, f"UILayout has no {name}()"
    allowed = {p.identifier for p in _FUNCS[name].parameters}
    unknown = set(kwargs) - allowed
    assert not unknown, f"UILayout.{name}() has no keyword {sorted(unknown)}"
    icon = kwargs.get("icon")
    if icon is not None:
        assert icon in _ICONS, f"no icon {icon!r}"


class Widget:
    def __init__(self, kind, text, icon="NONE", split=False, values=(), idname=None):
        self.kind, self.text, self.icon, self.split = kind, text, icon, split
        self.values, self.idname = values, idname
        self.width = None
        self.value_column = False


class OperatorProps:
    """What ``layout.operator`` returns: the operator's properties, checked by name."""

    def __init__(self, idname):
        self.__dict__["_rna"] = _op_rna(idname)

    def __setattr__(self, name, value):
        assert name in self._rna.properties, f"{self._rna.identifier} has no property {name}"
        self.__dict__[name] = value


def _op_rna(idname):
    mod, name = idname.split(".")
    return getattr(getattr(bpy.ops, mod), name).get_rna_type()


class FakeLayout:
    """Records the widgets of a draw function (see the module's docstring)."""

    def __init__(self, horizontal=False, split=False, pad=0):
        self.children = []
        self.horizontal = horizontal
        self.use_property_split = split
        self.use_property_decorate = True
        self.scale_y = self.scale_x = 1.0
        self.enabled = self.active = True
        self.alert = False
        self.alignment = "EXPAND"
        self.pad = pad

    def _child(self, name, kwargs, horizontal, pad=0):
        _check_call(name, kwargs)
        child = FakeLayout(horizontal, self.use_property_split, pad)
        self.children.append(child)
        return child

    def row(self, **kw):
        return self._child("row", kw, True)

    def column(self, **kw):
        return self._child("column", kw, False)

    def box(self, **kw):
        return self._child("box", kw, False, pad=12)

    def separator(self, **kw):
        _check_call("separator", kw)

    def label(self, **kw):
        _check_call("label", kw)
        self.children.append(Widget("label", kw.get("text", ""), kw.get("icon", "NONE")))

    def operator(self, idname, **kw):
        _check_call("operator", kw)
        rna = _op_rna(idname)  # fails for an operator that is not registered
        text = kw["text"] if "text" in kw else rna.name
        self.children.append(Widget("operator", text, kw.get("icon", "NONE"), idname=idname))
        return OperatorProps(idname)

    def prop(self, data, prop, **kw):
        _check_call("prop", kw)
        rna = data.bl_rna.properties[prop]
        text = kw["text"] if "text" in kw else rna.name
        values = tuple(i.name for i in rna.enum_items) if rna.type == "ENUM" else ()
        # a split checkbox draws its text in the value column, after the box
        split = self.use_property_split and rna.type != "BOOLEAN"
        icon = "CHECKBOX_HLT" if rna.type == "BOOLEAN" else kw.get("icon", "NONE")
        w = Widget("prop", text, icon, split=split, values=values)
        w.value_column = self.use_property_split and rna.type == "BOOLEAN"
        self.children.append(w)

    def template_list(self, listtype, list_id, data, propname, active_data, active_propname, **kw):
        _check_call("template_list", kw)
        assert hasattr(bpy.types, listtype) and hasattr(active_data, active_propname)
        for r in panel.take_rows(bpy.context):  # the rows the list draws (AVERAGE_UL_takes)
            panel.draw_row(self.column(), bpy.data.objects[r.name], r)

    def template_icon(self, **kw):
        _check_call("template_icon", kw)
        assert kw.get("icon_value", 0) > 0
        self.children.append(Widget("icon", "", "NONE"))

    def progress(self, **kw):
        _check_call("progress", kw)
        assert 0.0 <= kw.get("factor", 0.0) <= 1.0
        self.children.append(Widget("progress", kw.get("text", "")))


def lay_out(layout, width):
    """Give every widget its width; returns the widgets in drawing order."""
    out = []
    width -= layout.pad
    items = layout.children
    if layout.horizontal and items:
        fixed = [c for c in items if isinstance(c, Widget) and not c.text and c.icon != "NONE"]
        share = (width - UNIT * len(fixed)) / max(len(items) - len(fixed), 1)
        widths = [UNIT if c in fixed else share for c in items]
    else:
        widths = [width] * len(items)
    for c, w in zip(items, widths):
        if isinstance(c, Widget):
            c.width = w
            out.append(c)
        else:
            out.extend(lay_out(c, w))
    return out


def text_width(text):
    import blf
    blf.size(0, FONT_POINTS * bpy.context.preferences.view.ui_scale)
    return blf.dimensions(0, text)[0]


def overflows(widgets):
    """``[(text, needed, room)]`` of every text wider than its widget."""
    bad = []
    for w in widgets:
        icon = UNIT if w.icon != "NONE" else 0
        texts = []
        if w.split:
            texts.append((w.text, 0.4 * w.width - TEXT_PAD))
            texts += [(v, 0.6 * w.width - UNIT - TEXT_PAD) for v in w.values]
        elif w.value_column:
            texts.append((w.text, 0.6 * w.width - icon - TEXT_PAD))
        else:
            texts.append((w.text, w.width - icon - TEXT_PAD))
            texts += [(v, w.width - UNIT - TEXT_PAD) for v in w.values]
        for text, room in texts:
            if text and text_width(text) > room:
                bad.append((text, round(text_width(text)), round(room)))
    return bad


def draw_all(context):
    """Every panel's widgets, keyed by panel id."""
    out = {}
    for cls, draw in panel.DRAWS:
        layout = FakeLayout()
        draw(layout, context)
        out[cls.bl_idname] = lay_out(layout, CONTENT)
    return out


def texts(drawn):
    return [w.text for ws in drawn.values() for w in ws]


# ---------------------------------------------------------------------------------------------
# Scenes

FRAMES = 40


def _takes(names=("kick_take_01", "kick_take_02", "kick_take_03")):
    objs = []
    for k, n in enumerate(names):
        o = H.make_armature(n, rotation_mode="XYZ")
        H.key_take(o, H.smooth_motion(FRAMES + 3 * k, len(H.BONES), seed=k + 1), name=f"{n}_act")
        objs.append(o)
    H.select(objs, active=objs[0])
    return objs


def _average(tmp_path, iterations=4):
    s = bpy.context.scene.average_actions
    s.iterations = iterations
    s.report_dir = str(tmp_path / "reports")
    assert bpy.ops.anim.average_actions() == {"FINISHED"}
    return bpy.context.view_layer.objects.active


def _poll_message(op):
    """The reason ``op``'s poll gives (the text of the RuntimeError Blender raises)."""
    with pytest.raises(RuntimeError) as err:
        op()
    return str(err.value)


# ---------------------------------------------------------------------------------------------
# Polls and their reasons

def test_average_button_poll_gives_the_reason(clean):
    op = bpy.ops.anim.average_actions
    assert not op.poll()
    assert "Select at least two armatures" in _poll_message(op)
    a = H.make_armature("Lonely", rotation_mode="XYZ")
    H.key_take(a, H.smooth_motion(20, len(H.BONES), seed=1), name="LonelyAct")
    H.select([a])
    assert "'Lonely'" in _poll_message(op)
    b = H.make_armature("Unkeyed")
    H.select([a, b], active=a)
    assert "Armature 'Unkeyed' has no active action" in _poll_message(op)
    H.key_take(b, H.smooth_motion(20, len(H.BONES), seed=2), name="UnkeyedAct")
    H.select([a, b], active=a)
    assert op.poll()
    bpy.ops.object.mode_set(mode="POSE")
    assert "Switch to Object Mode" in _poll_message(op)
    bpy.ops.object.mode_set(mode="OBJECT")
    operators.current_run = operators.Job()
    try:
        assert "already running" in _poll_message(op)
        assert bpy.ops.anim.average_actions_cancel.poll()
    finally:
        operators.current_run = None
    assert "No average is running" in _poll_message(bpy.ops.anim.average_actions_cancel)


def test_buttons_that_need_an_average_say_so(clean, tmp_path):
    for op in (bpy.ops.render.average_actions_kick_frames, bpy.ops.render.average_actions_turntable,
               bpy.ops.anim.average_actions_hide_takes):
        assert "No average yet" in _poll_message(op)
    bpy.context.scene.average_actions.last_report = ""
    for op in (bpy.ops.anim.average_actions_open_report, bpy.ops.anim.average_actions_open_folder):
        assert "No report yet" in _poll_message(op)
    assert "Nothing rendered yet" in _poll_message(bpy.ops.render.average_actions_open_renders)
    _takes()
    _average(tmp_path)
    for op in (bpy.ops.render.average_actions_kick_frames, bpy.ops.render.average_actions_turntable,
               bpy.ops.anim.average_actions_hide_takes, bpy.ops.anim.average_actions_open_report,
               bpy.ops.anim.average_actions_open_folder):
        assert op.poll(), op
    rs = bpy.context.scene.average_actions_render
    rs.running = "turntable"
    try:
        assert "Rendering Turntable" in _poll_message(bpy.ops.render.average_actions_kick_frames)
    finally:
        rs.running = ""


# ---------------------------------------------------------------------------------------------
# Takes list: the lead, averages left out

def test_rows_show_each_take_once_with_frames_and_rate_and_mark_the_lead(clean):
    a, b, c = _takes()
    bpy.context.scene.render.fps, bpy.context.scene.render.fps_base = 30, 1.0
    rows = panel.take_rows(bpy.context)
    assert [r.name for r in rows] == [a.name, b.name, c.name]
    assert [r.lead for r in rows] == [True, False, False]
    for r, k in zip(rows, range(3)):
        assert r.text == f"{r.name}  {FRAMES + 3 * k} fr, 30 fps" and r.text.count(r.name) == 1
    # "Make Lead" on a row makes it the active armature, so the run takes its rest pose
    assert bpy.ops.anim.average_actions_make_lead(name=c.name) == {"FINISHED"}
    assert bpy.context.view_layer.objects.active == c
    rows = panel.take_rows(bpy.context)
    assert rows[0].name == c.name and rows[0].lead and rows[0].icon == "SOLO_ON"
    drawn = draw_all(bpy.context)[panel.PANEL_ID]
    leads = [w for w in drawn if w.idname == operators.ANIM_OT_average_actions_make_lead.bl_idname]
    assert len(leads) == 2  # one per take that is not the lead


def test_a_row_left_out_is_not_averaged_and_outliers_are_marked(clean, tmp_path):
    names = ("kick_take_01", "kick_take_02", "kick_take_03", "kick_take_04")
    objs = _takes(names)
    # the fourth take moves unlike the others: far from the average
    H.key_take(objs[3], H.smooth_motion(FRAMES + 9, len(H.BONES), seed=99, amplitude=2.5),
               name="odd_act")
    H.select(objs, active=objs[0])
    avg = _average(tmp_path)
    res = json.loads((Path(bpy.context.scene.average_actions.last_report).parent / "metrics.json").read_text())
    labels = run.take_names(objs)
    assert res["outlier_takes"] == [labels[3]]
    said = bpy.context.scene.average_actions.last_warning  # the panel's way to leave a take out
    assert "far from the other takes" in said and "untick its row" in said and "--exclude" not in said
    rows = {r.name: r for r in panel.take_rows(_reselect(objs, avg))}
    assert rows[objs[3].name].icon == "ERROR" and "far: " in rows[objs[3].name].text
    assert not any("far" in rows[o.name].text for o in objs[:3])
    # its checkbox leaves it out: the next run averages three takes, and its row stays listed
    objs[3].average_actions_use = False
    rows = panel.take_rows(bpy.context)
    assert [r.name for r in rows] == list(names) and not rows[3].use
    second = _average(tmp_path)
    assert second.name != avg.name
    res = json.loads((Path(bpy.context.scene.average_actions.last_report).parent / "metrics.json").read_text())
    assert res["takes"] == labels[:3]
    drawn = draw_all(_reselect(objs, second))[panel.PANEL_ID]
    assert sum(1 for w in drawn if w.icon == "CHECKBOX_HLT") == 4  # a checkbox per row


def _reselect(objs, avg):
    H.select(objs, active=objs[0])
    avg.select_set(False)
    return bpy.context


def test_the_average_is_never_an_input_and_the_panel_says_so(clean, tmp_path):
    a, b, c = _takes()
    avg = _average(tmp_path)
    assert run.is_result(avg)
    for o in (a, b, c, avg):
        o.select_set(True)
    bpy.context.view_layer.objects.active = avg  # even when it is the active object
    assert [o.name for o in run.selected_armatures(bpy.context)] == [a.name, b.name, c.name]
    assert [r.name for r in panel.take_rows(bpy.context)] == [a.name, b.name, c.name]
    drawn = texts(draw_all(bpy.context))
    assert "1 average left out" in drawn
    assert panel.left_out_text(3) == "3 averages left out" and panel.left_out_text(0) == ""
    second = _average(tmp_path)
    metrics = json.loads((Path(bpy.context.scene.average_actions.last_report).parent
                          / "metrics.json").read_text())
    assert second != avg and avg.name not in " ".join(metrics["takes"])
    assert len(metrics["takes"]) == 3


# ---------------------------------------------------------------------------------------------
# The result's numbers

def test_summary_shows_degrees_and_distance_of_the_result(clean, tmp_path):
    _takes()
    objs = run.selected_armatures(bpy.context)
    opts = AverageOptions(iterations=4)
    outcome = run.run_average(bpy.context, objs, opts)
    res = outcome.result
    s = bpy.context.scene.average_actions
    # the numbers the panel reads, recomputed from the result
    deg = np.asarray(res.spread_deg, dtype=np.float64).mean(axis=0)
    worst = list(res.bone_names).index(res.worst_bone)
    assert s.last_mean_degrees == pytest.approx(deg.mean(), rel=1e-5)
    assert s.last_worst_degrees == pytest.approx(deg[worst], rel=1e-5)
    assert s.last_mean_distance == pytest.approx(res.mean_distance, rel=1e-5)
    assert s.last_worst_distance == pytest.approx(np.asarray(res.bone_mean)[worst], rel=1e-5)
    assert s.last_mean_degrees > 0.1 and s.last_mean_distance > 0
    lines = [t for t, _icon in panel.summary_lines(s)]
    mean = f"Mean deviation {deg.mean():.1f}\u00b0 ({res.mean_distance * 1e3:.3f}e-3)"
    worst_line = (f"Worst: {res.worst_bone} {deg[worst]:.1f}\u00b0 "
                  f"({np.asarray(res.bone_mean)[worst] * 1e3:.3f}e-3)")
    assert mean in lines and worst_line in " ".join(lines)
    assert not any("0.0000" in t for t in lines)
    # the status bar's message has the same numbers
    msg = run.outcome_text(outcome)
    assert f"{deg.mean():.1f} deg" in msg and f"{res.mean_distance * 1e3:.3f}e-3" in msg
    assert res.worst_bone in msg


def test_the_average_has_its_own_bone_colour_name_and_the_takes_can_hide(clean, tmp_path):
    a, b, c = _takes()
    bpy.context.scene.average_actions.takes_after_run = "HIDE"
    avg = _average(tmp_path)
    assert avg.name == f"{a.name}_average" and "average" in avg.name
    if "color" in bpy.types.Bone.bl_rna.properties:
        assert {bone.color.palette for bone in avg.data.bones} == {"THEME09"}
        assert {bone.color.palette for bone in a.data.bones} == {"DEFAULT"}
    assert all(o.hide_get() for o in (a, b, c)) and not avg.hide_get()
    drawn = texts(draw_all(bpy.context))
    assert "Show Takes" in drawn
    assert bpy.ops.anim.average_actions_hide_takes(hide=False) == {"FINISHED"}
    assert not any(o.hide_get() for o in (a, b, c))
    assert "Hide Takes" in texts(draw_all(bpy.context))
    # or side by side beside it: one step apart along X; only the objects move
    hashes = H.fcurves_hash([a, b, c])
    homes = [o.matrix_world.copy() for o in (a, b, c)]
    assert bpy.ops.anim.average_actions_line_up_takes() == {"FINISHED"}
    xs = [o.matrix_world.translation.x - avg.matrix_world.translation.x for o in (a, b, c)]
    assert xs[0] > 0 and np.allclose(np.diff(xs), xs[0])
    for o in (a, b, c):
        assert o.matrix_world.translation.y == pytest.approx(avg.matrix_world.translation.y)
    assert H.fcurves_hash([a, b, c]) != hashes  # the hash includes the objects' transforms
    for o, m in zip((a, b, c), homes):
        o.matrix_world = m
    assert H.fcurves_hash([a, b, c]) == hashes  # ... and nothing else changed


def test_takes_after_a_run_can_line_up(clean, tmp_path):
    a, b, c = _takes()
    bpy.context.scene.average_actions.takes_after_run = "LINE_UP"
    avg = _average(tmp_path)
    xs = sorted(o.matrix_world.translation.x - avg.matrix_world.translation.x for o in (a, b, c))
    assert xs[0] > 0 and len(set(np.round(xs, 6))) == 3 and not any(o.hide_get() for o in (a, b, c))


# ---------------------------------------------------------------------------------------------
# Progress

def test_progress_text_is_short_human_and_fills_the_bar(clean):
    state = operators.Job()
    assert state.text() == "Starting..."
    for stage in core_progress.STAGES:
        state.tracker.update(core_progress.ProgressEvent(stage, 0.5, "round 12 of 100", 12, 100, 3.871))
        text = state.text()
        assert core_progress.STAGES[stage][0] in text and "3.871" not in text and "cost" not in text
        assert "-" not in text.split(":")[0]
    # a run that settles early: the last round's event, then done -> the bar is full
    state = operators.Job()
    state.tracker.update(core_progress.ProgressEvent("average", 5 / 100, "round 5 of 100", 5, 100))
    assert state.factor < 1.0
    state.done = True
    assert state.factor == 1.0 and state.percent == 100
    state.stop = True
    assert state.text() == "Cancelling..."
    assert operators.status_text(state) == "Average Actions: Cancelling..."
    assert render_operators.progress_text("kick-frames", 40) == "Kick Frames: 40 %"
    assert render_operators.progress_text("turntable", 5) == "Turntable: 5 %"


def test_the_bar_has_a_cancel_button_that_stops_the_run(clean):
    _takes()
    state = operators.Job()
    state.tracker.update(core_progress.ProgressEvent("average", 0.3, "round 30 of 100", 30, 100))
    operators.current_run = state
    try:
        drawn = draw_all(bpy.context)[panel.PANEL_ID]
        bars = [w for w in drawn if w.kind == "progress"]
        assert [w.text for w in bars] == ["Averaging: round 30 of 100"]
        cancel = [w for w in drawn if w.idname == operators.ANIM_OT_average_actions_cancel.bl_idname]
        assert len(cancel) == 1
        assert bpy.ops.anim.average_actions_cancel() == {"FINISHED"}
        assert state.stop
        drawn = draw_all(bpy.context)[panel.PANEL_ID]
        assert [w.text for w in drawn if w.kind == "progress"] == ["Cancelling..."]
        assert not [w for w in drawn if w.idname == operators.ANIM_OT_average_actions_cancel.bl_idname]
        assert not overflows(drawn)
    finally:
        operators.current_run = None


# ---------------------------------------------------------------------------------------------
# Labels fit the sidebar

def _progress_states():
    """Run states for every stage with its longest usual detail."""
    details = {"start": "comparing 240 takes", "average": "round 10000 of 10000",
               "measure": "the unsmoothed average", "read": "take 240 of 240"}
    for stage in core_progress.STAGES:
        st = operators.Job()
        st.tracker.update(core_progress.ProgressEvent(stage, 0.5, details.get(stage, "")))
        yield st


def test_every_label_fits_the_default_sidebar_width(clean, tmp_path):
    import blf
    blf.size(0, FONT_POINTS)
    assert 60 < blf.dimensions(0, "Average Actions")[0] < 120  # the UI font at 11 points
    bad = []
    bad += overflows(draw_all(bpy.context)[panel.PANEL_ID])  # nothing selected
    _takes(("mawashi_geri_01", "mawashi_geri_02", "mawashi_geri_03"))
    bpy.context.scene.average_actions.init = "random"  # shows Seed too
    bpy.context.scene.average_actions_render.engine = "CYCLES"  # shows Samples too
    for drawn in draw_all(bpy.context).values():
        bad += overflows(drawn)
    _average(tmp_path)
    s = bpy.context.scene.average_actions
    s.last_worst_bone = "RightForeArm"  # a long bone name of the karate takes
    s.last_mean_degrees, s.last_worst_degrees = 12.345, 123.456
    s.last_warning = ("Bone names differ, averaging the 20 common bones only: 'mawashi_geri_02' "
                      "lacks 'LeftHandThumb', 'RightHandThumb' (present in 'mawashi_geri_01')")
    for drawn in draw_all(bpy.context).values():
        bad += overflows(drawn)
    lines = [t for t, _i in panel.summary_lines(s)]
    assert "Worst: RightForeArm" in lines and "123.5\u00b0 (" in lines[lines.index("Worst: RightForeArm") + 1]
    warning = lines[lines.index("Worst: RightForeArm") + 2:]
    assert 2 <= len(warning) <= 6 and " ".join(warning) == s.last_warning
    for state in _progress_states():
        operators.current_run = state
        try:
            bad += overflows(draw_all(bpy.context)[panel.PANEL_ID])
        finally:
            operators.current_run = None
    rs = bpy.context.scene.average_actions_render
    for kind in ("kick-frames", "turntable"):
        rs.running, rs.progress = kind, 100
        bad += overflows(draw_all(bpy.context)[panel.VIEW3D_PT_average_actions_render.bl_idname])
    rs.running = ""
    # every setting's label and choices, whether or not the current state draws them
    for cls in (AverageOptions, RenderOptions):
        for name, (st, _d, _k) in settings_of(cls).items():
            if st.panel:
                boolean = _k in (bool, "bool")
                w = Widget("prop", st.label, "CHECKBOX_HLT" if boolean else "NONE",
                           split=not boolean, values=tuple(c[1] for c in st.choices))
                w.width, w.value_column = CONTENT, boolean
                bad += overflows([w])
    assert not bad, f"wider than the sidebar (text, px, room): {bad}"


def test_sub_panels_are_collapsible_children_of_the_main_panel(registered):
    subs = panel.PANELS[1:]
    labels = [c.bl_label for c in subs]
    order = [lb for lb in labels if lb in ("Settings", "Advanced", "Report", "Render")]
    assert order == ["Settings", "Advanced", "Report", "Render"], labels
    for c in subs:
        assert c.bl_parent_id == panel.PANEL_ID and hasattr(bpy.types, c.bl_idname)
    closed = {c.bl_label for c in subs if "DEFAULT_CLOSED" in getattr(c, "bl_options", set())}
    assert {"Advanced", "Render"} <= closed and not {"Settings", "Report"} & closed
    # every panel's draw is measured by the width test
    assert {cls for cls, _draw in panel.DRAWS} == set(panel.PANELS)


# ---------------------------------------------------------------------------------------------
# Menus

def test_menu_entries_reach_the_operators(registered):
    menu = bpy.types.VIEW3D_MT_object_animation
    assert panel.draw_object_animation in menu._dyn_ui_initialize()
    assert panel.draw_file_import in bpy.types.TOPBAR_MT_file_import._dyn_ui_initialize()

    class Fake:
        layout = FakeLayout()
    panel.draw_object_animation(Fake, bpy.context)
    ids = {w.idname for w in lay_out(Fake.layout, 300)}
    assert {"anim.average_actions", "anim.average_actions_import_takes",
            "render.average_actions_kick_frames", "render.average_actions_turntable",
            "anim.average_actions_hide_takes"} <= ids


# ---------------------------------------------------------------------------------------------
# Report buttons

def test_open_report_and_folder_say_what_really_happened(clean, tmp_path, monkeypatch):
    _takes()
    _average(tmp_path)
    page = Path(bpy.context.scene.average_actions.last_report)
    assert bpy.context.scene.average_actions.report_path == str(page)
    # no browser: an error with the path, not "Opened"
    monkeypatch.setattr(report_ui, "browser_available", lambda: False)
    called = []
    monkeypatch.setattr(bpy.ops.wm, "url_open", lambda **kw: called.append(kw) or {"FINISHED"},
                        raising=False)
    with pytest.raises(RuntimeError, match=f"No web browser.*{page.name}"):
        bpy.ops.anim.average_actions_open_report()
    assert not called
    monkeypatch.setattr(report_ui, "open_url", lambda url: called.append(url) or True)
    assert bpy.ops.anim.average_actions_open_report() == {"FINISHED"}
    assert called == [page.resolve().as_uri()]
    monkeypatch.setattr(report_ui, "file_manager_available", lambda: False)
    with pytest.raises(RuntimeError, match="No file manager"):
        bpy.ops.anim.average_actions_open_folder()
    monkeypatch.setattr(report_ui, "open_path", lambda p: called.append(p) or True)
    assert bpy.ops.anim.average_actions_open_folder() == {"FINISHED"}
    assert called[-1] == str(page.parent)
    # the report's path is shown in a field that can be copied (read-only)
    drawn = draw_all(bpy.context)[panel.VIEW3D_PT_average_actions_report.bl_idname]
    assert any(w.kind == "prop" and w.text == "" for w in drawn)
    with pytest.raises((AttributeError, TypeError)):
        bpy.context.scene.average_actions.report_path = "elsewhere"


# ---------------------------------------------------------------------------------------------
# Import Takes

def _samples(n):
    files = sorted(SAMPLES.glob("take_*.bvh"))[:n]
    if len(files) < n:
        pytest.fail(f"sample_bvh/ has {len(files)} takes, {n} needed")
    return files


def test_import_takes_imports_each_file_as_an_armature(clean):
    files = _samples(3)
    res = bpy.ops.anim.average_actions_import_takes(
        directory=str(SAMPLES), files=[{"name": f.name} for f in files])
    assert res == {"FINISHED"}
    arms = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    assert sorted(o.name for o in arms) == [f.stem for f in files]
    assert set(bpy.context.selected_objects) == set(arms)
    assert bpy.context.view_layer.objects.active.name == files[0].stem
    for o in arms:
        assert o.animation_data.action is not None
        assert o[import_ui.FPS_PROP] == pytest.approx(100.0)
    rows = panel.take_rows(bpy.context)
    assert len(rows) == 3 and all("100 fps" in r.text for r in rows)
    assert bpy.ops.anim.average_actions.poll()


def test_import_takes_whole_folder(clean, tmp_path):
    for f in _samples(4):
        shutil.copy2(f, tmp_path / f.name)
    (tmp_path / "notes.txt").write_text("not a take")
    res = bpy.ops.anim.average_actions_import_takes(directory=str(tmp_path), whole_folder=True)
    assert res == {"FINISHED"}
    assert len([o for o in bpy.data.objects if o.type == "ARMATURE"]) == 4


def test_import_takes_refuses_a_bad_file_with_one_line_and_imports_nothing(clean, tmp_path):
    good = _samples(2)
    for f in good:
        shutil.copy2(f, tmp_path / f.name)
    bad = tmp_path / "broken.bvh"
    text = good[0].read_text().splitlines()
    bad.write_text("\n".join(text[:-5] + ["1.0 2.0 oops"]) + "\n")
    names = [f.name for f in good] + [bad.name]
    before = H.scene_state()
    with pytest.raises(RuntimeError) as err:
        bpy.ops.anim.average_actions_import_takes(directory=str(tmp_path),
                                                  files=[{"name": n} for n in names])
    lines = [ln for ln in str(err.value).splitlines() if ln.strip()]
    assert len(lines) == 1, lines
    assert str(bad) in lines[0] and "nothing was imported" in lines[0]
    assert H.scene_state() == before


# ---------------------------------------------------------------------------------------------
# Render results in Blender

def test_render_results_show_in_blender(clean, tmp_path):
    from addon.blender.render.png import write_png
    rs = bpy.context.scene.average_actions_render
    assert render_operators.show_contact_sheet(rs) is None  # nothing rendered yet
    folder = tmp_path / "renders" / "kick_frames"
    folder.mkdir(parents=True)
    write_png(folder / "contact_sheet.png", np.full((30, 40, 3), 128, np.uint8))
    rs.last_output = str(folder)
    img = render_operators.show_contact_sheet(rs)
    assert img is not None and img.name == render_operators.CONTACT_IMAGE
    assert tuple(img.size) == (40, 30)
    assert render_operators.show_contact_sheet(rs) == img  # a second render reuses it
    drawn = draw_all(bpy.context)[panel.VIEW3D_PT_average_actions_render.bl_idname]
    assert any(w.idname == "render.average_actions_open_renders" for w in drawn)
    assert bpy.ops.render.average_actions_open_renders.poll()
    # while a render runs: its bar with a cancel button beside it
    assert "No render is running" in _poll_message(bpy.ops.render.average_actions_cancel_render)
    rs.running, rs.progress = "kick-frames", 40
    try:
        drawn = draw_all(bpy.context)[panel.VIEW3D_PT_average_actions_render.bl_idname]
        assert [w.text for w in drawn if w.kind == "progress"] == ["Kick Frames: 40 %"]
        assert any(w.idname == "render.average_actions_cancel_render" for w in drawn)
        assert bpy.ops.render.average_actions_cancel_render() == {"FINISHED"}
        assert render_operators._cancel_requested
    finally:
        rs.running = ""
        render_operators._cancel_requested = False
