"""Menu entries, so that the operators are in Blender's menus and its search (F3) finds them:
Object > Animation (Average Actions, Import Takes..., Compare Take, the render actions,
Hide/Show/Line Up Takes) and
File > Import (Import Takes (.bvh)).
"""
import bpy

from . import compare_ui, import_ui, operators
from .render import operators as render_operators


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
        cls = getattr(bpy.types, menu, None)
        if cls is not None:
            try:
                cls.remove(draw)
            except ValueError:
                pass
