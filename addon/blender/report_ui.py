"""The "Open Report" operator: opens the last run's ``report.html`` in the system's browser.

Every run of the "Average Actions" button writes its report (see ``run.write_run_report``).
"""
from pathlib import Path

import bpy


def open_url(url: str) -> bool:
    """Open ``url`` in the system's browser (a seam tests replace)."""
    result = bpy.ops.wm.url_open(url=url)
    return "FINISHED" in result


class ANIM_OT_average_actions_open_report(bpy.types.Operator):
    """Open the report of the last average in the web browser"""
    bl_idname = "anim.average_actions_open_report"
    bl_label = "Open Report"
    bl_options = {"REGISTER"}

    @classmethod
    def poll(cls, context):
        settings = getattr(context.scene, "average_actions", None)
        if settings is None or not settings.last_report:
            cls.poll_message_set("Run Average Actions first")
            return False
        return True

    def execute(self, context):
        page = Path(context.scene.average_actions.last_report)
        if not page.is_file():
            self.report({"ERROR"}, f"The report {page} no longer exists; run Average Actions again")
            return {"CANCELLED"}
        if not open_url(page.resolve().as_uri()):
            self.report({"ERROR"}, f"Could not open a browser; the report is {page}")
            return {"CANCELLED"}
        self.report({"INFO"}, f"Opened {page}")
        return {"FINISHED"}


CLASSES = (ANIM_OT_average_actions_open_report,)
