""""Open Report", "Open Folder" and their base: Blender's ``wm.url_open``/``path_open`` report
FINISHED even when nothing opened, so the system's browser or file manager is checked first."""
import os
import shutil
import sys
import webbrowser
from pathlib import Path

import bpy


def browser_available() -> bool:
    """True when Python finds a web browser to open pages with."""
    try:
        webbrowser.get()
    except webbrowser.Error:
        return False
    return True


def file_manager_available() -> bool:
    """True when the system has a way to open folders (``xdg-open`` on Linux)."""
    return sys.platform.startswith(("win", "darwin")) or shutil.which("xdg-open") is not None


def open_url(url: str) -> bool:
    """Hand ``url`` to the system's browser; False when there is none or Blender refused."""
    return browser_available() and "FINISHED" in bpy.ops.wm.url_open(url=url)


def open_path(path: str) -> bool:
    """Hand a folder to the system's file manager; False when there is none or Blender refused."""
    return file_manager_available() and "FINISHED" in bpy.ops.wm.path_open(filepath=path)


def poll_reason(cls, reason) -> bool:
    """An operator's poll: False, showing ``reason``, when there is one."""
    if reason:
        cls.poll_message_set(reason)
    return not reason


class OpenOperator:
    """Base of the buttons that open the last page (``folder``: its folder) that ``path`` gives."""
    bl_options = {"REGISTER"}
    what = "report"  # the messages' name of the file
    none_yet = "No report yet: run Average Actions first"
    again = "run Average Actions again"
    panel = "Report"  # where its path can be copied
    folder = False

    @classmethod
    def path(cls, context):
        settings = context.scene.average_actions
        return Path(settings.last_report) if settings.last_report else None

    @classmethod
    def poll(cls, context):
        return poll_reason(cls, (context.scene is None or cls.path(context) is None) and cls.none_yet)

    def execute(self, context):
        path = self.path(context)
        if not (path.is_dir() if self.folder else path.is_file()):
            self.report({"ERROR"}, f"The {self.what} {path} no longer exists; {self.again}")
            return {"CANCELLED"}
        if self.folder:
            opened, by, done = open_path(os.fspath(path)), "file manager", f"the folder {path}"
        else:
            opened, by, done = open_url(path.resolve().as_uri()), "web browser", f"{path} in the browser"
        if not opened:
            where = f" (copy the path from the {self.panel} panel)" if self.panel else ""
            self.report({"ERROR"}, f"No {by} could be asked to open the {self.what}; it is {path}{where}")
            return {"CANCELLED"}
        self.report({"INFO"}, f"Asked the system to open {done}")
        return {"FINISHED"}


class ANIM_OT_average_actions_open_report(OpenOperator, bpy.types.Operator):
    """Open the last average's report (report.html) in the web browser"""
    bl_idname = "anim.average_actions_open_report"
    bl_label = "Open Report"


class ANIM_OT_average_actions_open_folder(OpenOperator, bpy.types.Operator):
    """Open the folder of the last average's report (report.html, metrics.json, distances.csv)"""
    bl_idname = "anim.average_actions_open_folder"
    bl_label = "Open Folder"
    what, panel, folder = "folder", None, True

    @classmethod
    def path(cls, context):
        page = OpenOperator.path(context)
        return page.parent if page is not None else None


CLASSES = (ANIM_OT_average_actions_open_report, ANIM_OT_average_actions_open_folder)
