"""Render Kick Frames / Turntable of the last average (modal in the UI, polling the render
child; synchronous in background mode), Cancel Render and Open Renders Folder."""
from __future__ import annotations

import json
import tempfile
from pathlib import Path

import bpy

from ...core.options import RENDER_KIND_LABELS, parse_frames
from .. import report_ui
from ..reference_store import RENDER_PROP as PROP
from . import runner
from .runner import RenderError

CONTACT_IMAGE = "Average Kick Frames"  # the image data-block of the last contact sheet
_cancel_requested = False  # set by the Cancel button beside the render's bar


def find_average(context):
    """The last run's average, else the active armature when it is one, or None."""
    aa = getattr(context.scene, "average_actions", None)
    last = aa is not None and getattr(aa, "has_result", False) and aa.last_object
    candidates = (bpy.data.objects.get(last) if last else None,
                  getattr(context, "active_object", None))
    return next((o for o in candidates if o is not None and o.type == "ARMATURE" and PROP in o),
                None)


def progress_text(kind: str, percent: int) -> str:
    """The render bar's text: ``"Kick Frames: 40 %"``."""
    return f"{RENDER_KIND_LABELS.get(kind, kind)}: {int(percent)} %"


def output_dir(settings) -> Path:
    raw = settings.output_dir or "//average_actions"
    if raw.startswith("//") and not bpy.data.filepath:
        return Path(tempfile.gettempdir()) / "average_actions"
    return Path(bpy.path.abspath(raw))


def options_for(settings, kind: str, context) -> dict:
    """``runner.render``'s options for ``kind`` (a take missing: the others retimed uniformly)."""
    avg = find_average(context)
    data = json.loads(avg[PROP])
    takes = [bpy.data.objects[n] for n in data["takes"] if n in bpy.data.objects]
    stored = (lambda key: data.get(key) if len(takes) == len(data["takes"]) else None)
    opts = settings.to_options()
    return dict(
        kinds=(kind,), resolution=opts.resolution, engine=opts.engine,
        samples=opts.samples or None, layout=opts.layout, average_obj=avg, take_objs=takes,
        paths=stored("paths"), take_lengths=stored("take_lengths"),
        take_starts=stored("take_starts"),
        frames=parse_frames(settings.frames) if kind == "kick-frames" else None,
        frame_step=opts.frame_step, framing=opts.framing,
    )


def _redraw(context):
    for window in context.window_manager.windows:
        for area in window.screen.areas:
            if area.type == "VIEW_3D":
                area.tag_redraw()


class _RenderOperator:
    bl_options = {"REGISTER"}
    kind = "kick-frames"

    @classmethod
    def poll(cls, context):
        s = getattr(context.scene, "average_actions_render", None)
        return s is not None and report_ui.poll_reason(cls, (
            f"Rendering {RENDER_KIND_LABELS.get(s.running, s.running)}: wait or press Esc"
            if s.running else "Switch to Object Mode" if context.mode != "OBJECT"
            else "No average yet: run Average Actions first" if find_average(context) is None
            else ""))

    def _error(self, exc):
        self.report({"ERROR"}, str(exc))
        return {"CANCELLED"}

    def _done(self, settings, kinds, message):
        """Remember the folder of the kind's images (``kinds[kind]``), show its sheet, report."""
        m = kinds[self.kind]
        first = m.get("contact_sheet") or (m["files"][0] if m["files"] else "")
        settings.last_output = str(Path(first).parent) if first else ""
        show_contact_sheet(settings)
        self.report({"INFO"}, message.format(n=len(m["files"]), folder=settings.last_output))
        return {"FINISHED"}

    def execute(self, context):
        settings = context.scene.average_actions_render
        try:
            out = runner.render(output_dir(settings), **options_for(settings, self.kind, context))
        except (RenderError, ValueError) as exc:
            return self._error(exc)
        return self._done(settings, out, "Rendered {n} images to {folder}")

    def invoke(self, context, event):
        if bpy.app.background:
            return self.execute(context)
        settings = context.scene.average_actions_render
        try:
            self._child = runner.start_render(output_dir(settings),
                                              **options_for(settings, self.kind, context))
        except (RenderError, ValueError) as exc:
            return self._error(exc)
        global _cancel_requested
        _cancel_requested = False
        settings.running = self.kind
        settings.progress = 0
        wm = context.window_manager
        wm.progress_begin(0, 100)
        self._timer = wm.event_timer_add(0.25, window=context.window)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def _finish(self, context):
        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        settings = context.scene.average_actions_render
        settings.running = ""
        settings.progress = 0
        context.workspace.status_text_set(None)
        _redraw(context)

    def modal(self, context, event):
        global _cancel_requested
        settings = context.scene.average_actions_render
        if event.type == "ESC" or _cancel_requested:
            _cancel_requested = False
            self._child.cancel()
            self._finish(context)
            self.report({"WARNING"}, "Render cancelled")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        done = self._child.poll()
        pct = int(100 * self._child.fraction())
        settings.progress = pct
        context.window_manager.progress_update(pct)
        detail = self._child.progress[3]
        context.workspace.status_text_set(
            f"Average Actions: rendering {RENDER_KIND_LABELS[self.kind]}"
            f"{f' ({detail})' if detail else ''}, {pct} %, Esc to cancel")
        _redraw(context)
        if not done:
            return {"RUNNING_MODAL"}
        self._finish(context)
        try:
            manifest = self._child.result()
        except RenderError as exc:
            return self._error(exc)
        self._child.blend_path.unlink(missing_ok=True)
        return self._done(settings, manifest["kinds"], "Rendered to {folder}")


class RENDER_OT_average_actions_kick_frames(_RenderOperator, bpy.types.Operator):
    """Render stills of the average where the motion peaks (or the chosen frames) and a
    contact sheet"""
    bl_idname = "render.average_actions_kick_frames"
    bl_label = "Render Kick Frames"
    kind = "kick-frames"


class RENDER_OT_average_actions_turntable(_RenderOperator, bpy.types.Operator):
    """Render the average and its time-aligned takes while the camera orbits 360 degrees"""
    bl_idname = "render.average_actions_turntable"
    bl_label = "Render Turntable"
    kind = "turntable"


def show_contact_sheet(settings):
    """The last contact sheet loaded as the image :data:`CONTACT_IMAGE`, or None."""
    sheet = Path(settings.last_output) / "contact_sheet.png"
    if not settings.last_output or not sheet.is_file():
        return None
    img = bpy.data.images.get(CONTACT_IMAGE)
    if img is None:
        img = bpy.data.images.load(str(sheet))
        img.name = CONTACT_IMAGE
    else:
        img.filepath = str(sheet)
        img.reload()
    try:
        img.preview_ensure()
    except (AttributeError, RuntimeError):
        pass
    return img


class RENDER_OT_average_actions_cancel_render(bpy.types.Operator):
    """Stop the render in progress (the images rendered so far stay)"""
    bl_idname = "render.average_actions_cancel_render"
    bl_label = "Cancel Render"
    bl_options = {"REGISTER"}

    @classmethod
    def poll(cls, context):
        s = getattr(context.scene, "average_actions_render", None)
        return report_ui.poll_reason(cls, not (s and s.running) and "No render is running")

    def execute(self, context):
        global _cancel_requested
        _cancel_requested = True
        return {"FINISHED"}


class RENDER_OT_average_actions_open_renders(report_ui.OpenOperator, bpy.types.Operator):
    """Open the folder of the last renders (stills, contact sheet, turntable) in the file manager"""
    bl_idname = "render.average_actions_open_renders"
    bl_label = "Open Renders Folder"
    what = "folder"
    none_yet = "Nothing rendered yet: render Kick Frames or a Turntable first"
    again = "render again"
    panel = None
    folder = True

    @classmethod
    def path(cls, context):
        last = context.scene.average_actions_render.last_output
        return Path(last) if last else None


CLASSES = (RENDER_OT_average_actions_kick_frames, RENDER_OT_average_actions_turntable,
           RENDER_OT_average_actions_open_renders, RENDER_OT_average_actions_cancel_render)
