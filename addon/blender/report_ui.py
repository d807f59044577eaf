"""The report of a sidebar run: written after every average, opened with "Open Report".

Every run of the "Average Actions" button writes ``report.html``, ``metrics.json`` and
``distances.csv`` (the same files as the batch command) into the scene's report folder, in a
sub-folder named after the new armature, so that runs never overwrite each other's reports.
"""
import tempfile
from pathlib import Path

import bpy

from . import panel

EULER = {"XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"}


def report_folder(report_dir: str, result_name: str) -> Path:
    """The folder of one run's report: ``report_dir/result_name``.

    ``//`` is the blend file's folder; while the file is unsaved it stands for the system's
    temporary folder (there is no blend file folder to write beside).
    """
    base = report_dir or "//average_actions"
    if base.startswith("//") and not bpy.data.filepath:
        folder = Path(tempfile.gettempdir()) / base[2:]
    else:
        folder = Path(bpy.path.abspath(base))
    safe = bpy.path.clean_name(result_name) or "average"
    return folder / safe


def write_run_report(context, outcome, report_dir: str) -> Path:
    """Write the report files of ``outcome`` and remember the page on the scene."""
    from .. import cli

    folder = report_folder(report_dir, outcome.object.name)
    inputs = outcome.inputs
    orders = [m if m in EULER else "XYZ" for m in (inputs.rotation_modes[n] for n in inputs.bone_names)]
    extra = {
        "backend": "blender-panel",
        "blender": bpy.app.version_string,
        "inputs": [f"{t.object_name}:{t.action_name}" for t in inputs.takes],
        "result_object": outcome.object.name,
        "warnings": list(outcome.warnings),
    }
    written = cli.write_outputs(folder, outcome.result, extra, orders=orders)
    page = written["report"]
    settings = getattr(context.scene, "average_actions", None)
    if settings is not None:
        settings.last_report = str(page)
    return Path(page)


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


def draw_report(layout, context, settings):
    col = layout.column(align=True)
    col.use_property_split = True
    col.use_property_decorate = False
    col.prop(settings, "report_dir")
    if settings.last_report:
        row = layout.row(align=True)
        row.operator(ANIM_OT_average_actions_open_report.bl_idname, icon="URL")
        layout.label(text=Path(settings.last_report).parent.name, icon="FILE_FOLDER")


CLASSES = (ANIM_OT_average_actions_open_report,)


def register():
    panel.add_section(draw_report, after=panel.draw_summary)


def unregister():
    panel.remove_section(draw_report)
