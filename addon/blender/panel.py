"""The sidebar: 3D Viewport > Sidebar > Average.

A main panel (the takes, the button, the result) with collapsible sub-panels: Settings, Advanced
(closed by default), Report and Render. The panels only draw; the operators and the run live in
``operators``, ``report_ui``, ``render/operators`` and ``run``. Nothing imports this module but
``registration``.
"""
from pathlib import Path

import bpy

from ..core.options import AverageOptions, settings_of
from . import action_compat, operators, read_actions, report_ui, run
from .render import operators as render_operators

PANEL_ID = "VIEW3D_PT_average_actions"
CATEGORY = "Average"


def _split(layout):
    col = layout.column(align=True)
    col.use_property_split = True
    col.use_property_decorate = False
    return col


def draw_inputs(layout, context, settings):
    arms = run.selected_armatures(context)
    left_out = [o.name for o in context.selected_objects if run.is_result(o)]
    col = layout.column(align=True)
    if not arms:
        col.label(text="Select the takes' armatures", icon="INFO")
    for k, o in enumerate(arms):
        action = action_compat.active_action(o)
        if action is None:
            col.label(text=f"{o.name}: no action", icon="ERROR")
            continue
        start, end = read_actions.frame_range(action)
        icon = "PINNED" if k == 0 else "ARMATURE_DATA"
        col.label(text=f"{o.name}  {end - start + 1} frames", icon=icon)
    if len(arms) == 1:
        col.label(text="Select one more take", icon="INFO")
    if left_out:
        col.label(text=f"Averages left out: {len(left_out)}", icon="HIDE_ON")


def draw_run(layout, context, settings):
    state = operators.current_run()
    if state is not None:
        layout.progress(factor=state.factor, type="BAR", text=state.text())
        return
    row = layout.row()
    row.scale_y = 1.4
    row.operator(operators.ANIM_OT_average_actions.bl_idname, icon="ARMATURE_DATA")


def draw_summary(layout, context, settings):
    if not settings.has_result:
        return
    box = layout.box()
    box.label(text=settings.last_object, icon="CHECKMARK")
    col = box.column(align=True)
    state = "converged" if settings.last_converged else "did not converge"
    col.label(text=f"{settings.last_takes} takes, {settings.last_frames} frames")
    col.label(text=f"{settings.last_iterations} rounds, {state}")
    col.label(text=f"Mean deviation {settings.last_mean_degrees:.1f}\u00b0")
    col.label(text=f"Distance {settings.last_mean_distance * 1e3:.3f}e-3")
    col.label(text=f"Worst: {settings.last_worst_bone} {settings.last_worst_degrees:.1f}\u00b0")
    if settings.last_warning:
        col.label(text=settings.last_warning, icon="ERROR")


def _props(layout, settings, advanced):
    col = _split(layout)
    for name, (s, _default, _kind) in settings_of(AverageOptions).items():
        if not s.panel or s.advanced != advanced:
            continue
        if name == "seed" and settings.init != "random":
            continue
        col.prop(settings, name)


class VIEW3D_PT_average_actions(bpy.types.Panel):
    bl_idname = PANEL_ID
    bl_label = "Average Actions"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = CATEGORY

    def draw(self, context):
        settings = context.scene.average_actions
        draw_inputs(self.layout, context, settings)
        draw_run(self.layout, context, settings)
        draw_summary(self.layout, context, settings)


class _SubPanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = CATEGORY
    bl_parent_id = PANEL_ID


class VIEW3D_PT_average_actions_settings(_SubPanel, bpy.types.Panel):
    bl_idname = "VIEW3D_PT_average_actions_settings"
    bl_label = "Settings"

    def draw(self, context):
        _props(self.layout, context.scene.average_actions, advanced=False)


class VIEW3D_PT_average_actions_advanced(_SubPanel, bpy.types.Panel):
    bl_idname = "VIEW3D_PT_average_actions_advanced"
    bl_label = "Advanced"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        _props(self.layout, context.scene.average_actions, advanced=True)


class VIEW3D_PT_average_actions_report(_SubPanel, bpy.types.Panel):
    bl_idname = "VIEW3D_PT_average_actions_report"
    bl_label = "Report"

    def draw(self, context):
        settings = context.scene.average_actions
        _split(self.layout).prop(settings, "report_dir", text="Folder")
        self.layout.operator(report_ui.ANIM_OT_average_actions_open_report.bl_idname, icon="URL")
        if settings.last_report:
            self.layout.label(text=Path(settings.last_report).parent.name, icon="FILE_FOLDER")


class VIEW3D_PT_average_actions_render(_SubPanel, bpy.types.Panel):
    bl_idname = "VIEW3D_PT_average_actions_render"
    bl_label = "Render"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        s = context.scene.average_actions_render
        col = _split(self.layout)
        col.prop(s, "engine")
        row = col.row(align=True)
        row.prop(s, "width", text="Size")
        row.prop(s, "height", text="")
        if s.engine != "WORKBENCH":
            col.prop(s, "samples")
        col.prop(s, "layout")
        col.prop(s, "frames")
        col.prop(s, "frame_step")
        col.prop(s, "output_dir")
        if s.running:
            self.layout.progress(factor=s.progress / 100.0, type="BAR",
                                 text=f"Rendering: {s.progress}%")
            return
        col = self.layout.column(align=True)
        col.operator(render_operators.RENDER_OT_average_actions_kick_frames.bl_idname, icon="RENDER_STILL")
        col.operator(render_operators.RENDER_OT_average_actions_turntable.bl_idname, icon="RENDER_ANIMATION")
        if s.last_output:
            self.layout.label(text=Path(s.last_output).name, icon="FILE_FOLDER")


CLASSES = (VIEW3D_PT_average_actions, VIEW3D_PT_average_actions_settings,
           VIEW3D_PT_average_actions_advanced, VIEW3D_PT_average_actions_report,
           VIEW3D_PT_average_actions_render)
