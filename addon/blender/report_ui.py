""""Open Report" and "Open Folder": the last run's ``report.html`` and its folder.

Every run of the "Average Actions" button writes its report (see ``run.write_run_report``).
Blender's ``wm.url_open`` / ``wm.path_open`` hand the path to the system and return FINISHED
whether or not anything opened, so these operators first check that the system has a way to
open it (a web browser, a file manager) and otherwise say where the file is; when they do hand
it over they say "asked the system to open", never "opened".
"""
import os
import shutil
import sys
import webbrowser
from pathlib import Path

import bpy


def browser_available() -> bool:
    """True when Python finds a web browser to open pages with (a seam tests replace)."""
    try:
        webbrowser.get()
    except webbrowser.Error:
        return False
    return True


def file_manager_available() -> bool:
    """True when the system has a way to open folders (``xdg-open`` on Linux)."""
    if sys.platform.startswith(("win", "darwin")):
        return True
    return shutil.which("xdg-open") is not None


def open_url(url: str) -> bool:
    """Hand ``url`` to the system's browser (a seam tests replace); False when there is no
    browser or Blender refused."""
    if not browser_available():
        return False
    result = bpy.ops.wm.url_open(url=url)
    return "FINISHED" in result


def open_path(path: str) -> bool:
    """Hand a folder to the system's file manager (a seam tests replace); False when there is
    none or Blender refused."""
    if not file_manager_available():
        return False
    result = bpy.ops.wm.path_open(filepath=path)
    return "FINISHED" in result


def _last_report(context):
    settings = getattr(context.scene, "average_actions", None)
    return Path(settings.last_report) if settings is not None and settings.last_report else None


def report_poll(cls, context) -> bool:
    """Shared poll of the report buttons (sets the reason)."""
    if _last_report(context) is None:
        cls.poll_message_set("No report yet: run Average Actions first")
        return False
    return True


class ANIM_OT_average_actions_open_report(bpy.types.Operator):
    """Open the last average's report (report.html) in the web browser"""
    bl_idname = "anim.average_actions_open_report"
    bl_label = "Open Report"
    bl_options = {"REGISTER"}

    @classmethod
    def poll(cls, context):
        return report_poll(cls, context)

    def execute(self, context):
        page = _last_report(context)
        if not page.is_file():
            self.report({"ERROR"}, f"The report {page} no longer exists; run Average Actions again")
            return {"CANCELLED"}
        if not open_url(page.resolve().as_uri()):
            self.report({"ERROR"}, f"No web browser could be asked to open the report; it is "
                                   f"{page} (copy the path from the Report panel)")
            return {"CANCELLED"}
        self.report({"INFO"}, f"Asked the system to open {page} in the browser")
        return {"FINISHED"}


class ANIM_OT_average_actions_open_folder(bpy.types.Operator):
    """Open the folder of the last average's report (report.html, metrics.json, distances.csv)"""
    bl_idname = "anim.average_actions_open_folder"
    bl_label = "Open Folder"
    bl_options = {"REGISTER"}

    @classmethod
    def poll(cls, context):
        return report_poll(cls, context)

    def execute(self, context):
        folder = _last_report(context).parent
        if not folder.is_dir():
            self.report({"ERROR"}, f"The folder {folder} no longer exists; run Average Actions again")
            return {"CANCELLED"}
        if not open_path(os.fspath(folder)):
            self.report({"ERROR"}, f"No file manager could be asked to open the folder; it is "
                                   f"{folder}")
            return {"CANCELLED"}
        self.report({"INFO"}, f"Asked the system to open the folder {folder}")
        return {"FINISHED"}


CLASSES = (ANIM_OT_average_actions_open_report, ANIM_OT_average_actions_open_folder)
