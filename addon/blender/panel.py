"""The sidebar panel: 3D Viewport > Sidebar > Average.

``draw`` calls the functions in ``SECTIONS`` in order, each ``section(layout, context, settings)``;
other modules add their own with ``add_section`` (for example a report or render section), or
add sub-panels with ``bl_parent_id = PANEL_ID``.
"""
import bpy

from . import action_compat, operators, read_actions

PANEL_ID = "VIEW3D_PT_average_actions"
CATEGORY = "Average"


def draw_inputs(layout, context, settings):
    box = layout.box()
    arms = operators.selected_armatures(context)
    box.label(text=f"Selected armatures: {len(arms)}", icon="ARMATURE_DATA")
    if not arms:
        box.label(text="Select two or more armatures with actions", icon="INFO")
    col = box.column(align=True)
    for o in arms:
        action = action_compat.active_action(o)
        if action is None:
            col.label(text=f"{o.name}: no action", icon="ERROR")
            continue
        start, end = read_actions.frame_range(action)
        col.label(text=f"{o.name}: {action.name} [{start}-{end}]", icon="ACTION")
    if len(arms) == 1:
        box.label(text="Select at least one more armature", icon="INFO")


def draw_settings(layout, context, settings):
    col = layout.column(align=True)
    col.use_property_split = True
    col.use_property_decorate = False
    col.prop(settings, "mode")
    col.prop(settings, "iterations")
    col.prop(settings, "tolerance")
    col.prop(settings, "window")
    col.prop(settings, "init")
    if settings.init == "RANDOM":
        col.prop(settings, "seed")
    col.prop(settings, "band")
    col.prop(settings, "schedule")
    col.prop(settings, "root_translation")


def draw_run(layout, context, settings):
    run = operators.current_run()
    if run is not None:
        col = layout.column(align=True)
        if hasattr(col, "progress"):
            col.progress(factor=run.factor, type="BAR", text=run.text())
        else:
            col.label(text=run.text())
        col.label(text="Press Esc to cancel", icon="CANCEL")
        return
    row = layout.row()
    row.scale_y = 1.4
    row.operator(operators.ANIM_OT_average_actions.bl_idname, icon="ARMATURE_DATA")


def draw_summary(layout, context, settings):
    if not settings.has_result:
        return
    box = layout.box()
    box.label(text=f"Last result: {settings.last_object}", icon="CHECKMARK")
    col = box.column(align=True)
    state = "converged" if settings.last_converged else "not converged"
    col.label(text=f"{settings.last_takes} takes, {settings.last_frames} frames")
    col.label(text=f"Iterations: {settings.last_iterations} ({state})")
    col.label(text=f"Mean distance: {settings.last_mean_distance:.4f}")
    col.label(text=f"Worst bone: {settings.last_worst_bone} ({settings.last_worst_distance:.4f})")
    if settings.last_warning:
        col.label(text=settings.last_warning, icon="ERROR")


SECTIONS = [draw_inputs, draw_settings, draw_run, draw_summary]


def add_section(func, after=None):
    """Add ``func(layout, context, settings)`` to the panel, after section ``after`` (a function)
    or at the end."""
    if func in SECTIONS:
        return
    if after is not None and after in SECTIONS:
        SECTIONS.insert(SECTIONS.index(after) + 1, func)
    else:
        SECTIONS.append(func)


def remove_section(func):
    if func in SECTIONS:
        SECTIONS.remove(func)


class VIEW3D_PT_average_actions(bpy.types.Panel):
    bl_idname = PANEL_ID
    bl_label = "Average Actions"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = CATEGORY

    def draw(self, context):
        settings = context.scene.average_actions
        for section in SECTIONS:
            section(self.layout, context, settings)


CLASSES = (VIEW3D_PT_average_actions,)
