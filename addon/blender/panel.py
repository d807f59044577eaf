"""The sidebar: 3D Viewport > Sidebar > Average.

A main panel (the takes, the button or the progress bar, the result) with collapsible
sub-panels: Settings, Advanced (closed by default), Report, Compare and Render (closed by
default).
The panels only draw; the operators and the run live in ``operators``, ``report_ui``,
``import_ui``, ``compare_ui``, ``render/operators`` and ``run``. Every text the panels draw
comes from a pure function here (``take_rows``, ``summary_lines``, ...) or in ``compare_ui``
(``result_lines``) so the tests can measure it against the sidebar's default width. Nothing imports this module but ``registration`` and the tests.
"""
from dataclasses import dataclass
from pathlib import Path

import bpy

from ..core.options import AverageOptions, settings_of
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


@dataclass(frozen=True)
class TakeRow:
    """One row of the takes list: the armature's name, the text shown, its icon and state."""
    name: str
    text: str
    icon: str
    lead: bool
    ok: bool
    use: bool = True


def _fps_text(fps: float) -> str:
    return f"{fps:.3g} fps" if abs(fps - round(fps)) > 1e-6 else f"{int(round(fps))} fps"


def take_text(name: str, frames: int | None, fps: float | None, problem: str = "") -> str:
    """``"kick_01  240 fr, 100 fps"``; ``"kick_01: no action"`` when it cannot be used."""
    if problem:
        return f"{name}: {problem}"
    return f"{name}  {frames} fr, {_fps_text(fps)}"


def scene_fps(scene) -> float:
    return scene.render.fps / scene.render.fps_base


def take_rows(context) -> list:
    """The rows of the takes list: the selected armatures in take order (the lead first), the
    takes left out among them, averages made earlier left out; a take the last run found far
    from the others says so."""
    fps = scene_fps(context.scene)
    lead = next(iter(run.selected_armatures(context)), None)
    rows = []
    for obj in run.candidate_armatures(context):
        use = bool(getattr(obj, run.USE_PROP, True))
        action = action_compat.active_action(obj)
        problem = ("no action" if action is None else "no keys" if action_compat.keyframe_count(obj) == 0
                   else "")
        if problem:
            rows.append(TakeRow(obj.name, take_text(obj.name, None, None, problem), "ERROR", obj == lead, False, use))
            continue
        take_fps = read_actions.take_rate(obj, fps)
        start, end = action.frame_range
        frames = int(round((end - start) * take_fps / fps)) + 1
        outlier = obj.get(run.OUTLIER_PROP, "")
        icon = "SOLO_ON" if obj == lead else "ERROR" if outlier else "ARMATURE_DATA"
        rows.append(TakeRow(obj.name, take_text(obj.name, frames, take_fps, outlier), icon, obj == lead, True, use))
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
    if n <= 0:
        return ""
    return f"{n} average{'' if n == 1 else 's'} left out"


def short_problem(context, rows) -> str:
    """The reason the button is disabled, short enough for the sidebar (the tooltip of the
    button has the full sentence); empty when it can run."""
    if operators.current_run() is not None:
        return ""
    if context.mode != "OBJECT":
        return "Switch to Object Mode"
    if not rows:
        return HINT_SELECT
    if len(rows) == 1:
        return HINT_ONE_MORE
    return ""


def rounds_text(iterations: int, converged: bool) -> str:
    state = "settled" if converged else "not settled"
    return f"{iterations} round{'' if iterations == 1 else 's'}, {state}"


def degrees_text(degrees: float, distance: float) -> str:
    """``"3.2° (0.049e-3)"``: the mean angle to the takes and the normalized distance x 10^-3."""
    return f"{degrees:.1f}\u00b0 ({distance * 1e3:.3f}e-3)"


def summary_lines(settings) -> list:
    """``[(text, icon), ...]`` of the last run's result as the panel shows it."""
    if not settings.has_result:
        return []
    lines = [
        (settings.last_object, "CHECKMARK"),
        (f"{settings.last_takes} takes, {settings.last_frames} frames", "NONE"),
        *[(f"{action_compat.keyframe_count(o):,} keys kept", "NONE")
          for o in [bpy.data.objects.get(settings.last_object)] if o is not None],
        (rounds_text(settings.last_iterations, settings.last_converged), "NONE"),
        ("Mean deviation "
         + degrees_text(settings.last_mean_degrees, settings.last_mean_distance), "NONE"),
    ]
    worst = f"Worst: {settings.last_worst_bone}"
    numbers = degrees_text(settings.last_worst_degrees, settings.last_worst_distance)
    if len(worst) + 1 + len(numbers) <= WRAP_CHARS:
        lines.append((f"{worst} {numbers}", "NONE"))
    else:  # a long bone name: the numbers on their own line
        lines += [(worst, "NONE"), (numbers, "BLANK1")]
    kinds = settings.last_warning.splitlines()[:6]  # one line per kind of warning
    for kind in kinds:
        for k, part in enumerate(wrap(kind, most=max(2, 6 // len(kinds)))):
            lines.append((part, "ERROR" if k == 0 else "BLANK1"))
    return lines


def wrap(text: str, width: int = WRAP_CHARS, most: int = 6) -> list:
    """``text`` in lines of at most ``width`` characters (at most ``most`` lines, the last one
    ending in "..." when cut); the full text is in the report and the Info log."""
    import textwrap
    lines = textwrap.wrap(text, width, break_long_words=True) if text else []
    if len(lines) > most:
        lines = lines[:most]
        lines[-1] = lines[-1][:width - 3].rstrip() + "..."
    return lines


def _split(layout):
    col = layout.column(align=True)
    col.use_property_split = True
    col.use_property_decorate = False
    return col


def draw_inputs(layout, context, settings):
    rows = take_rows(context)
    left_out = sum(1 for o in context.selected_objects if run.is_made_by_us(o))
    if rows:
        layout.template_list("AVERAGE_UL_takes", "", bpy.data, "objects", settings, "take_index",
                             rows=min(max(len(rows), 2), 8))
    col = layout.column(align=True)
    if len(rows) >= 2:
        col.label(text=HINT_LEAD, icon="INFO")
    if left_out:
        col.label(text=left_out_text(left_out), icon="HIDE_ON")
    rows = [r for r in rows if r.use]
    problem = short_problem(context, rows)
    if problem:
        layout.label(text=problem, icon="INFO")
    if len(rows) < 2:
        layout.operator(import_ui.ANIM_OT_average_actions_import_takes.bl_idname, text=HINT_IMPORT,
                        icon="IMPORT")


def draw_run(layout, context, settings):
    state = operators.current_run()
    if state is not None:
        row = layout.row(align=True)
        row.progress(factor=state.factor, type="BAR", text=state.text())
        if not state.stop:
            row.operator(operators.ANIM_OT_average_actions_cancel.bl_idname, text="", icon="X")
        return
    row = layout.row()
    row.scale_y = 1.4
    row.operator(operators.ANIM_OT_average_actions.bl_idname, icon="ARMATURE_DATA")


def draw_summary(layout, context, settings):
    lines = summary_lines(settings)
    if not lines:
        return
    box = layout.box()
    col = box.column(align=True)
    for text, icon in lines:
        col.label(text=text, icon=icon)
    row = box.row(align=True)
    row.operator(report_ui.ANIM_OT_average_actions_open_report.bl_idname, icon="URL")
    avg = operators.last_average(context)
    takes = operators.takes_of(avg)
    hidden = bool(takes) and all(o.hide_get() for o in takes if o.name in context.view_layer.objects)
    op = row.operator(operators.ANIM_OT_average_actions_hide_takes.bl_idname,
                      text="Show Takes" if hidden else "Hide Takes",
                      icon="HIDE_OFF" if hidden else "HIDE_ON")
    op.hide = not hidden
    row.operator(operators.ANIM_OT_average_actions_line_up_takes.bl_idname, text="",
                 icon="ALIGN_JUSTIFY")


def smoothing_frames_text(settings, context) -> str:
    """The smoothing window in frames at the lead take's rate (the scene's when unknown)."""
    arms = run.selected_armatures(context)
    fps = arms[0].get(import_ui.FPS_PROP) if arms else None
    if not fps:
        r = context.scene.render
        fps = r.fps / r.fps_base
    fps = nominal_rate(float(fps))  # a file's 0.033333 s is 30 fps
    frames = AverageOptions(window_seconds=float(f"{settings.window_seconds:.7g}")).window_frames(fps)
    return f"= {frames} frames at {float(fps):g} fps" if frames > 1 else "= no smoothing"


def _props(layout, settings, advanced):
    col = _split(layout)
    for name, (s, _default, _kind) in settings_of(AverageOptions).items():
        if not s.panel or s.advanced != advanced:
            continue
        if name == "seed" and settings.init != "random":
            continue
        col.prop(settings, name)
        if name == "window_seconds":
            col.label(text=smoothing_frames_text(settings, bpy.context))
    if not advanced:
        col.prop(settings, "takes_after_run", text="Takes After")


def draw_main(layout, context):
    settings = context.scene.average_actions
    draw_inputs(layout, context, settings)
    draw_run(layout, context, settings)
    draw_summary(layout, context, settings)


class VIEW3D_PT_average_actions(bpy.types.Panel):
    bl_idname = PANEL_ID
    bl_label = "Average Actions"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = CATEGORY

    def draw(self, context):
        draw_main(self.layout, context)


class _SubPanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = CATEGORY
    bl_parent_id = PANEL_ID


def draw_settings(layout, context):
    _props(layout, context.scene.average_actions, advanced=False)


def draw_advanced(layout, context):
    _props(layout, context.scene.average_actions, advanced=True)


def draw_report(layout, context):
    settings = context.scene.average_actions
    _split(layout).prop(settings, "report_dir", text="Folder")
    if settings.last_report:
        layout.prop(settings, "report_path", text="", icon="FILE_BLEND")
    row = layout.row(align=True)
    row.operator(report_ui.ANIM_OT_average_actions_open_report.bl_idname, icon="URL")
    row.operator(report_ui.ANIM_OT_average_actions_open_folder.bl_idname, icon="FILE_FOLDER")


def draw_render(layout, context):
    s = context.scene.average_actions_render
    col = _split(layout)
    col.prop(s, "engine")
    row = col.row(align=True)
    row.prop(s, "width", text="Size")
    row.prop(s, "height", text="")
    if s.engine != "WORKBENCH":
        col.prop(s, "samples")
    col.prop(s, "layout")
    col.prop(s, "framing")
    col.prop(s, "frames")
    col.prop(s, "frame_step")
    col.prop(s, "output_dir")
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
        img = render_operators.contact_sheet_image()
        preview = getattr(img, "preview", None) if img is not None else None
        if preview is not None and preview.icon_id:
            layout.template_icon(icon_value=preview.icon_id, scale=8.0)


def _sub_panel(name, label, draw, closed=False):
    """A sub-panel of the main panel that draws with ``draw(layout, context)``."""
    return type(f"VIEW3D_PT_average_actions_{name}", (_SubPanel, bpy.types.Panel), {
        "bl_idname": f"VIEW3D_PT_average_actions_{name}", "bl_label": label,
        "bl_options": {"DEFAULT_CLOSED"} if closed else set(), "draw_layout": staticmethod(draw),
        "draw": lambda self, context: draw(self.layout, context)})


VIEW3D_PT_average_actions_settings = _sub_panel("settings", "Settings", draw_settings)
VIEW3D_PT_average_actions_advanced = _sub_panel("advanced", "Advanced", draw_advanced, closed=True)
VIEW3D_PT_average_actions_report = _sub_panel("report", "Report", draw_report)
VIEW3D_PT_average_actions_compare = _sub_panel("compare", "Compare", compare_ui.draw_compare)
VIEW3D_PT_average_actions_render = _sub_panel("render", "Render", draw_render, closed=True)
PANELS = (VIEW3D_PT_average_actions, VIEW3D_PT_average_actions_settings,
          VIEW3D_PT_average_actions_advanced, VIEW3D_PT_average_actions_report,
          VIEW3D_PT_average_actions_compare, VIEW3D_PT_average_actions_render)
# every draw function, for the tests: (panel class, draw(layout, context))
DRAWS = ((VIEW3D_PT_average_actions, draw_main),) + tuple((c, c.draw_layout) for c in PANELS[1:])
CLASSES = (AVERAGE_UL_takes, *PANELS)
