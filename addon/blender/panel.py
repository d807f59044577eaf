"""The sidebar (3D Viewport > Sidebar > Average) and the menu entries (Object > Animation,
File > Import). The panels only draw; their texts come from functions here the tests measure."""
import textwrap
from collections import namedtuple
from pathlib import Path

import bpy

from ..core.options import AverageOptions, CompareOptions, settings_of
from ..core.timebase import nominal_rate
from . import action_compat, compare_ui, import_ui, operators, read_actions, report_ui, run
from .render import operators as render_operators

PANEL_ID = "VIEW3D_PT_average_actions"
CATEGORY = "Average"
WRAP_CHARS = 32  # longer result lines are wrapped (about 190 px of the UI font)

# Texts drawn as they are (the tests measure them with the others).
HINT_SELECT = "Select the takes' armatures"
HINT_ONE_MORE = "Select one more take"
HINT_LEAD = "Lead take: rest pose and name"
HINT_IMPORT = "Import Takes..."


TakeRow = namedtuple("TakeRow", "name text icon lead ok use")  # a row of the takes list


def take_rows(context) -> list:
    """The takes list's rows (the lead first): ``"kick_01  240 fr, 100 fps"`` or what is wrong."""
    fps = read_actions.scene_fps(context.scene)
    lead = next(iter(run.selected_armatures(context)), None)
    rows = []
    for obj in run.candidate_armatures(context):
        use = bool(getattr(obj, run.USE_PROP, True))
        action = action_compat.active_action(obj)
        if action is None or action_compat.keyframe_count(obj) == 0:
            text = f"{obj.name}: {'no action' if action is None else 'no keys'}"
            rows.append(TakeRow(obj.name, text, "ERROR", obj == lead, False, use))
            continue
        take_fps = read_actions.take_rate(obj, fps)
        start, end = action.frame_range
        frames = int(round((end - start) * take_fps / fps)) + 1
        rate = f"{take_fps:.3g}" if abs(take_fps - round(take_fps)) > 1e-6 else f"{int(round(take_fps))}"
        outlier = obj.get(run.OUTLIER_PROP, "")
        text = f"{obj.name}: {outlier}" if outlier else f"{obj.name}  {frames} fr, {rate} fps"
        icon = "SOLO_ON" if obj == lead else "ERROR" if outlier else "ARMATURE_DATA"
        rows.append(TakeRow(obj.name, text, icon, obj == lead, True, use))
    return rows


def draw_row(layout, obj, row) -> None:
    """One take's row: the checkbox that leaves it out, its text, Make Lead."""
    line = layout.row(align=True)
    line.prop(obj, run.USE_PROP, text="")
    line.label(text=row.text, icon=row.icon)
    if row.lead or not (row.ok and row.use):
        line.label(text="", icon="BLANK1")
    else:
        line.operator(operators.ANIM_OT_average_actions_make_lead.bl_idname, text="",
                      icon="SOLO_OFF").name = row.name


class AVERAGE_UL_takes(bpy.types.UIList):
    """The selected takes, the lead first; the checkbox leaves a take out."""

    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index=0):
        row = next((r for r in take_rows(context) if r.name == item.name), None)
        if row is not None:
            draw_row(layout, item, row)

    def filter_items(self, context, data, propname):
        objs = getattr(data, propname)
        rank = {o.name: k for k, o in enumerate(run.candidate_armatures(context))}
        flags = [self.bitflag_filter_item if o.name in rank else 0 for o in objs]
        hidden = iter(range(len(rank), len(objs)))
        return flags, [rank[o.name] if o.name in rank else next(hidden) for o in objs]


def left_out_text(n: int) -> str:
    """``"1 average left out"`` / ``"3 averages left out"``; empty for 0."""
    return f"{n} average{'' if n == 1 else 's'} left out" if n > 0 else ""


def degrees_text(degrees: float, distance: float) -> str:
    """``"3.2° (0.049e-3)"``: the mean angle to the takes and the normalized distance x 10^-3."""
    return f"{degrees:.1f}\u00b0 ({distance * 1e3:.3f}e-3)"


def wrap(text: str, most: int = 6) -> list:
    """``text`` in at most ``most`` lines of :data:`WRAP_CHARS` characters ("..." when cut)."""
    lines = textwrap.wrap(text, WRAP_CHARS, break_long_words=True) if text else []
    if len(lines) > most:
        lines = lines[:most]
        lines[-1] = lines[-1][:WRAP_CHARS - 3].rstrip() + "..."
    return lines


def summary_lines(settings) -> list:
    """``[(text, icon), ...]`` of the last run's result as the panel shows it."""
    if not settings.has_result:
        return []
    n = settings.last_iterations
    lines = [
        (settings.last_object, "CHECKMARK"),
        (f"{settings.last_takes} takes, {settings.last_frames} frames", "NONE"),
        *[(f"{action_compat.keyframe_count(o):,} keys kept", "NONE")
          for o in [bpy.data.objects.get(settings.last_object)] if o is not None],
        (f"{n} round{'' if n == 1 else 's'}, {'' if settings.last_converged else 'not '}settled", "NONE"),
        ("Mean deviation " + degrees_text(settings.last_mean_degrees, settings.last_mean_distance), "NONE"),
    ]
    worst = f"Worst: {settings.last_worst_bone}"
    numbers = degrees_text(settings.last_worst_degrees, settings.last_worst_distance)
    if len(worst) + 1 + len(numbers) <= WRAP_CHARS:
        lines.append((f"{worst} {numbers}", "NONE"))
    else:  # a long bone name: the numbers on their own line
        lines += [(worst, "NONE"), (numbers, "BLANK1")]
    kinds = settings.last_warning.splitlines()[:6]  # one line per kind of warning
    for kind in kinds:
        lines += [(part, "ERROR" if k == 0 else "BLANK1")
                  for k, part in enumerate(wrap(kind, most=max(2, 6 // len(kinds))))]
    return lines


def result_lines(settings) -> list:
    """``[(text, icon)]`` of the last comparison as the Compare panel shows it."""
    if not settings.last_comparison:
        return []
    lines = [(settings.last_take or Path(settings.last_comparison).parent.name, "CHECKMARK")]
    if not settings.last_flagged:
        return lines + [("No bone out of range", "NONE")]
    parts = wrap(f"Flagged: {settings.last_flagged}", most=4)
    return lines + [(p, "ERROR" if k == 0 else "BLANK1") for k, p in enumerate(parts)]


def _split(layout):
    col = layout.column(align=True)
    col.use_property_split = True
    col.use_property_decorate = False
    return col


def _lines(layout, lines):
    box = layout.box()
    col = box.column(align=True)
    for text, icon in lines:
        col.label(text=text, icon=icon)
    return box


def draw_main(layout, context):
    settings = context.scene.average_actions
    rows = take_rows(context)
    if rows:
        layout.template_list("AVERAGE_UL_takes", "", bpy.data, "objects", settings, "take_index",
                             rows=min(max(len(rows), 2), 8))
    col = layout.column(align=True)
    if len(rows) >= 2:
        col.label(text=HINT_LEAD, icon="INFO")
    left_out = sum(1 for o in context.selected_objects if run.is_made_by_us(o))
    if left_out:
        col.label(text=left_out_text(left_out), icon="HIDE_ON")
    rows = [r for r in rows if r.use]
    state = operators.current_run
    problem = ("" if state is not None else "Switch to Object Mode" if context.mode != "OBJECT"
               else HINT_SELECT if not rows else HINT_ONE_MORE if len(rows) == 1 else "")
    if problem:
        layout.label(text=problem, icon="INFO")
    if len(rows) < 2:
        layout.operator(import_ui.ANIM_OT_average_actions_import_takes.bl_idname, text=HINT_IMPORT,
                        icon="IMPORT")
    if state is not None:
        row = layout.row(align=True)
        row.progress(factor=state.factor, type="BAR", text=state.text())
        if not state.stop:
            row.operator(operators.ANIM_OT_average_actions_cancel.bl_idname, text="", icon="X")
    else:
        row = layout.row()
        row.scale_y = 1.4
        row.operator(operators.ANIM_OT_average_actions.bl_idname, icon="ARMATURE_DATA")
    lines = summary_lines(settings)
    if not lines:
        return
    row = _lines(layout, lines).row(align=True)
    row.operator(report_ui.ANIM_OT_average_actions_open_report.bl_idname, icon="URL")
    takes = operators.takes_of(operators.last_average(context))
    hidden = bool(takes) and all(o.hide_get() for o in takes if o.name in context.view_layer.objects)
    row.operator(operators.ANIM_OT_average_actions_hide_takes.bl_idname,
                 text="Show Takes" if hidden else "Hide Takes",
                 icon="HIDE_OFF" if hidden else "HIDE_ON").hide = not hidden
    row.operator(operators.ANIM_OT_average_actions_line_up_takes.bl_idname, text="",
                 icon="ALIGN_JUSTIFY")


def smoothing_frames_text(settings, context) -> str:
    """The smoothing window in frames at the lead take's rate (the scene's when unknown)."""
    arms = run.selected_armatures(context)
    fps = read_actions.scene_fps(context.scene)
    fps = nominal_rate(read_actions.take_rate(arms[0], fps) if arms else fps)  # 0.033333 s is 30 fps
    frames = AverageOptions(window_seconds=float(f"{settings.window_seconds:.7g}")).window_frames(fps)
    return f"= {frames} frames at {float(fps):g} fps" if frames > 1 else "= no smoothing"


def _settings(layout, context, advanced):
    settings = context.scene.average_actions
    col = _split(layout)
    for name, (s, _default, _kind) in settings_of(AverageOptions).items():
        if not s.panel or s.advanced != advanced or (name == "seed" and settings.init != "random"):
            continue
        col.prop(settings, name)
        if name == "window_seconds":
            col.label(text=smoothing_frames_text(settings, context))
    if not advanced:
        col.prop(settings, "takes_after_run", text="Takes After")


def draw_report(layout, context):
    settings = context.scene.average_actions
    _split(layout).prop(settings, "report_dir", text="Folder")
    if settings.last_report:
        layout.prop(settings, "report_path", text="", icon="FILE_BLEND")
    row = layout.row(align=True)
    row.operator(report_ui.ANIM_OT_average_actions_open_report.bl_idname, icon="URL")
    row.operator(report_ui.ANIM_OT_average_actions_open_folder.bl_idname, icon="FILE_FOLDER")


def draw_compare(layout, context):
    s = context.scene.average_actions_compare
    col = _split(layout)
    for name, (st, _default, _kind) in settings_of(CompareOptions).items():
        if st.panel:
            col.prop(s, name)
    reason = compare_ui.problem(context)
    if reason:
        layout.label(text=reason[0], icon="INFO")
    row = layout.row()
    row.scale_y = 1.2
    row.operator(compare_ui.ANIM_OT_average_actions_compare.bl_idname, icon="GRAPH")
    lines = result_lines(s)
    if lines:
        box = _lines(layout, lines)
        box.prop(s, "comparison_path", text="", icon="FILE_BLEND")
        box.operator(compare_ui.ANIM_OT_average_actions_open_comparison.bl_idname, icon="URL")


def draw_render(layout, context):
    s = context.scene.average_actions_render
    col = _split(layout)
    col.prop(s, "engine")
    row = col.row(align=True)
    row.prop(s, "width", text="Size")
    row.prop(s, "height", text="")
    if s.engine != "WORKBENCH":
        col.prop(s, "samples")
    for name in ("layout", "framing", "frames", "frame_step", "output_dir"):
        col.prop(s, name)
    if s.running:
        row = layout.row(align=True)
        row.progress(factor=s.progress / 100.0, type="BAR",
                     text=render_operators.progress_text(s.running, s.progress))
        row.operator(render_operators.RENDER_OT_average_actions_cancel_render.bl_idname, text="",
                     icon="X")
        return
    col = layout.column(align=True)
    col.operator(render_operators.RENDER_OT_average_actions_kick_frames.bl_idname, icon="RENDER_STILL")
    col.operator(render_operators.RENDER_OT_average_actions_turntable.bl_idname, icon="RENDER_ANIMATION")
    col.operator(render_operators.RENDER_OT_average_actions_open_renders.bl_idname, icon="FILE_FOLDER")
    if s.last_output:
        layout.label(text=Path(s.last_output).name, icon="FILE_FOLDER")
        img = bpy.data.images.get(render_operators.CONTACT_IMAGE)
        preview = getattr(img, "preview", None) if img is not None else None
        if preview is not None and preview.icon_id:
            layout.template_icon(icon_value=preview.icon_id, scale=8.0)


def _panel(name, label, draw, closed=False):
    """A sidebar panel (a sub-panel when ``name``) drawn by ``draw(layout, context)``."""
    idname = f"{PANEL_ID}_{name}" if name else PANEL_ID
    return type(idname, (bpy.types.Panel,), {
        "bl_idname": idname, "bl_label": label, "bl_space_type": "VIEW_3D", "bl_region_type": "UI",
        "bl_category": CATEGORY, "bl_options": {"DEFAULT_CLOSED"} if closed else set(),
        **({"bl_parent_id": PANEL_ID} if name else {}),
        "draw_layout": staticmethod(draw), "draw": lambda self, context: draw(self.layout, context)})


VIEW3D_PT_average_actions = _panel("", "Average Actions", draw_main)
VIEW3D_PT_average_actions_settings = _panel("settings", "Settings",
                                            lambda layout, context: _settings(layout, context, False))
VIEW3D_PT_average_actions_advanced = _panel("advanced", "Advanced",
                                            lambda layout, context: _settings(layout, context, True), closed=True)
VIEW3D_PT_average_actions_report = _panel("report", "Report", draw_report)
VIEW3D_PT_average_actions_compare = _panel("compare", "Compare", draw_compare)
VIEW3D_PT_average_actions_render = _panel("render", "Render", draw_render, closed=True)
PANELS = (VIEW3D_PT_average_actions, VIEW3D_PT_average_actions_settings,
          VIEW3D_PT_average_actions_advanced, VIEW3D_PT_average_actions_report,
          VIEW3D_PT_average_actions_compare, VIEW3D_PT_average_actions_render)
DRAWS = tuple((c, c.draw_layout) for c in PANELS)  # (panel class, draw(layout, context)), for the tests
CLASSES = (AVERAGE_UL_takes, *PANELS)


# ---------------------------------------------------------------------------------------------
# Menu entries

def draw_object_animation(self, context):
    layout = self.layout
    layout.separator()
    layout.operator(operators.ANIM_OT_average_actions.bl_idname, icon="ARMATURE_DATA")
    layout.operator(import_ui.ANIM_OT_average_actions_import_takes.bl_idname, icon="IMPORT")
    layout.operator(compare_ui.ANIM_OT_average_actions_compare.bl_idname,
                    text="Compare Take with the Average", icon="GRAPH")
    layout.operator(render_operators.RENDER_OT_average_actions_kick_frames.bl_idname,
                    text="Render Average Kick Frames", icon="RENDER_STILL")
    layout.operator(render_operators.RENDER_OT_average_actions_turntable.bl_idname,
                    text="Render Average Turntable", icon="RENDER_ANIMATION")
    layout.operator(operators.ANIM_OT_average_actions_hide_takes.bl_idname,
                    text="Hide Takes of the Average", icon="HIDE_ON").hide = True
    layout.operator(operators.ANIM_OT_average_actions_hide_takes.bl_idname,
                    text="Show Takes of the Average", icon="HIDE_OFF").hide = False
    layout.operator(operators.ANIM_OT_average_actions_line_up_takes.bl_idname,
                    text="Line Up Takes Beside the Average", icon="ALIGN_JUSTIFY")


def draw_file_import(self, context):
    self.layout.operator(import_ui.ANIM_OT_average_actions_import_takes.bl_idname,
                         text="Motion Takes for Averaging (.bvh)")


# (menu class name, draw function)
ENTRIES = (("VIEW3D_MT_object_animation", draw_object_animation),
           ("TOPBAR_MT_file_import", draw_file_import))


def register():
    for menu, draw in ENTRIES:
        getattr(bpy.types, menu).append(draw)


def unregister():
    for menu, draw in ENTRIES:
        getattr(bpy.types, menu).remove(draw)
