"""The "Average Actions" operator (modal in the UI: the core runs in a worker thread, Esc
cancels; ``execute`` in background mode) and the takes' buttons."""
import json
import threading

import bpy

from .. import core
from ..core.options import OptionError
from ..core.prepare import average_recordings
from ..core.progress import Tracker
from . import read_actions, run
from .read_actions import InputError
from .reference_store import RENDER_PROP
from .report_ui import poll_reason

PROGRESS_CHARS = 30  # longer progress text drops the stage's detail (the sidebar's width)


class Job:
    """State of the run in progress, shared by the worker, the panel and the status bar."""

    def __init__(self):
        self.tracker = Tracker(("compile", "start", "average", "measure"))
        self.stop = self.done = False
        self.result = self.error = None

    @property
    def factor(self):
        return 1.0 if self.done else self.tracker.fraction

    @property
    def percent(self) -> int:
        return int(round(100 * self.factor))

    def text(self) -> str:
        """The bar's text: the event's, its stage alone when too long for the sidebar."""
        event = self.tracker.last
        if self.stop or event is None:
            return "Cancelling..." if self.stop else "Starting..."
        return event.text() if len(event.text()) <= PROGRESS_CHARS else event.label


def status_text(state) -> str:
    """The status bar's text while a run is going (it has the room for the detail)."""
    if state.stop:
        return "Average Actions: Cancelling..."
    event = state.tracker.last
    detail = event.text() if event is not None else "Starting..."
    return f"Average Actions: {detail} ({state.percent} %), Esc to cancel"


current_run = None  # the run in progress (a :class:`Job`), or None


def _redraw(context):
    for area in getattr(context.screen, "areas", ()):
        if area.type in {"VIEW_3D", "STATUSBAR"}:
            area.tag_redraw()


def start_worker(inputs, options):
    """``(Job, thread)``: the core run on ``inputs`` in a daemon thread, its outcome on the Job."""
    state = Job()

    def work():
        try:
            state.result = average_recordings(inputs.takes, options, progress=state.tracker.update,
                                              should_stop=lambda: state.stop)
        except BaseException as exc:  # handed to the main thread
            state.error = exc
        finally:
            state.done = True

    thread = threading.Thread(target=work, name="average-actions", daemon=True)
    thread.start()
    return state, thread


class ANIM_OT_average_actions(bpy.types.Operator):
    """Average the active actions of the selected armatures into a new armature"""
    bl_idname = "anim.average_actions"
    bl_label = "Average Actions"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        if current_run is not None:
            return poll_reason(cls, "An average is already running")
        if context.scene is None:
            return False
        if context.mode != "OBJECT":
            return poll_reason(cls, "Switch to Object Mode")
        try:
            read_actions.validate_objects(run.selected_armatures(context))
        except InputError as exc:
            return poll_reason(cls, str(exc))
        return True

    @staticmethod
    def _settings(context):
        settings = context.scene.average_actions
        return settings.to_options(read_actions.scene_fps(context.scene)), settings.report_dir

    def _report_outcome(self, context, outcome):
        after = context.scene.average_actions.takes_after_run
        if after == "HIDE":
            set_takes_hidden(context, outcome.object, True)
        elif after == "LINE_UP":
            line_up_takes(context, outcome.object)
        for w in outcome.warnings:
            self.report({"WARNING"}, w)
        self.report({"INFO"}, run.outcome_text(outcome))
        return {"FINISHED"}

    def _failed(self, message, level="ERROR"):
        self.report({level}, message)
        return {"CANCELLED"}

    def execute(self, context):
        try:
            options, report_dir = self._settings(context)
            outcome = run.run_average(context, run.selected_armatures(context), options,
                                      report_dir=report_dir)
        except (InputError, ValueError) as exc:  # OptionError is a ValueError
            return self._failed(str(exc))
        except core.Cancelled:
            return self._failed("Average Actions cancelled", "INFO")
        return self._report_outcome(context, outcome)

    def invoke(self, context, event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        try:
            self._opts, self._report_dir = self._settings(context)
            objects, self._inputs = run.read(context, run.selected_armatures(context))
        except (InputError, OptionError) as exc:
            return self._failed(str(exc))
        self._names = [o.name for o in objects]
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.progress_begin(0, 100)
        wm.modal_handler_add(self)
        global current_run
        self._state, self._thread = start_worker(self._inputs, self._opts)
        current_run = self._state
        return {"RUNNING_MODAL"}

    def _end(self, context):
        wm = context.window_manager
        if getattr(self, "_timer", None) is not None:
            wm.event_timer_remove(self._timer)
            self._timer = None
        wm.progress_end()
        if context.workspace is not None:
            context.workspace.status_text_set(None)
        global current_run
        current_run = None
        _redraw(context)

    def modal(self, context, event):
        state = self._state
        if event.type == "ESC" and event.value == "PRESS":
            state.stop = True
            return {"RUNNING_MODAL"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        if not state.done:
            context.window_manager.progress_update(100.0 * state.factor)
            if context.workspace is not None:
                context.workspace.status_text_set(status_text(state))
            _redraw(context)
            return {"RUNNING_MODAL"}
        self._thread.join()
        self._end(context)
        if isinstance(state.error, core.Cancelled) or (state.stop and state.error is not None):
            return self._failed("Average Actions cancelled, nothing was changed", "INFO")
        if state.error is not None:
            return self._failed(f"Average Actions failed: {state.error}")
        objects = [bpy.data.objects.get(n) for n in self._names]
        if any(o is None for o in objects):
            return self._failed("The input armatures changed during the run, nothing was made")
        try:
            outcome = run.finish(context, objects, self._inputs, state.result, self._report_dir, self._opts)
        except Exception as exc:
            return self._failed(f"Average Actions failed: {exc}")
        return self._report_outcome(context, outcome)

    def cancel(self, context):
        # Called when Blender ends the modal operator (closing the window, loading a file).
        self._state.stop = True
        self._end(context)


class ANIM_OT_average_actions_cancel(bpy.types.Operator):
    """Stop the running average; nothing is added to the file"""
    bl_idname = "anim.average_actions_cancel"
    bl_label = "Cancel Average"
    bl_options = {"REGISTER"}

    @classmethod
    def poll(cls, context):
        return poll_reason(cls, "No average is running" if current_run is None
                           else "Already cancelling" if current_run.stop else "")

    def execute(self, context):
        current_run.stop = True
        _redraw(context)
        return {"FINISHED"}


# ---------------------------------------------------------------------------------------------
# The takes of an average: the lead, hiding, showing and lining them up

def last_average(context):
    """The armature made by the last run (or the active one when it is an average), or None."""
    settings = context.scene.average_actions
    for obj in (bpy.data.objects.get(settings.last_object), getattr(context, "active_object", None)):
        if run.is_result(obj):
            return obj
    return None


def takes_of(average):
    """The take objects an average was made from (those still in the file)."""
    try:
        names = json.loads(average[RENDER_PROP]).get("takes", [])
    except (TypeError, ValueError, KeyError):
        return []
    return [bpy.data.objects[n] for n in names if n in bpy.data.objects]


def set_takes_hidden(context, average, hidden: bool) -> int:
    """Hide (or show) the takes of ``average`` in the viewport; return how many changed."""
    changed = [o for o in takes_of(average) if o.name in context.view_layer.objects and o.hide_get() != hidden]
    for obj in changed:
        obj.hide_set(hidden)
    return len(changed)


def line_up_takes(context, average) -> int:
    """Place the takes of ``average`` beside it along world X; return how many moved."""
    takes = [o for o in takes_of(average) if o.name in context.view_layer.objects]
    step = 1.5 * max(max(max(o.dimensions) for o in [average] + takes), 0.5)
    base = average.matrix_world.translation
    for k, obj in enumerate(takes, start=1):
        m = obj.matrix_world.copy()
        m.translation = base.copy()
        m.translation.x += k * step
        obj.matrix_world = m
    context.view_layer.update()
    return len(takes)


class _TakesOperator:
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        avg = last_average(context)
        return poll_reason(cls, "No average yet: run Average Actions first" if avg is None
                           else "" if takes_of(avg) else "The takes of this average are no longer in the file")


class ANIM_OT_average_actions_line_up_takes(_TakesOperator, bpy.types.Operator):
    """Place the takes of the last average side by side beside it (Ctrl+Z puts them back)"""
    bl_idname = "anim.average_actions_line_up_takes"
    bl_label = "Line Up Takes"

    def execute(self, context):
        avg = last_average(context)
        self.report({"INFO"}, f"Placed {line_up_takes(context, avg)} takes beside '{avg.name}'")
        return {"FINISHED"}


class ANIM_OT_average_actions_hide_takes(_TakesOperator, bpy.types.Operator):
    """Hide the takes of the last average (or show them again) so the average stands alone"""
    bl_idname = "anim.average_actions_hide_takes"
    bl_label = "Hide Takes"

    hide: bpy.props.BoolProperty(name="Hide", default=True,
                                 description="Hide the takes (off: show them again)")

    @classmethod
    def description(cls, context, properties):
        return ("Hide the takes of the last average so it stands alone" if properties.hide
                else "Show the takes of the last average again")

    def execute(self, context):
        avg = last_average(context)
        n = set_takes_hidden(context, avg, self.hide)
        self.report({"INFO"}, f"{'Hid' if self.hide else 'Showed'} {n} takes of '{avg.name}'")
        return {"FINISHED"}


class ANIM_OT_average_actions_make_lead(bpy.types.Operator):
    """Make this take the lead: the average uses its rest pose, name and place"""
    bl_idname = "anim.average_actions_make_lead"
    bl_label = "Make Lead"
    bl_options = {"REGISTER", "UNDO"}

    name: bpy.props.StringProperty(name="Take", description="The armature to lead")

    @classmethod
    def poll(cls, context):
        return poll_reason(cls, context.mode != "OBJECT" and "Switch to Object Mode")

    def execute(self, context):
        obj = bpy.data.objects.get(self.name)
        if obj is None or obj.type != "ARMATURE" or obj.name not in context.view_layer.objects:
            self.report({"ERROR"}, f"No armature '{self.name}' in this view layer")
            return {"CANCELLED"}
        if run.is_result(obj):
            self.report({"ERROR"}, f"'{obj.name}' is an average, not a take")
            return {"CANCELLED"}
        obj.select_set(True)
        context.view_layer.objects.active = obj
        return {"FINISHED"}


CLASSES = (ANIM_OT_average_actions, ANIM_OT_average_actions_cancel,
           ANIM_OT_average_actions_hide_takes, ANIM_OT_average_actions_line_up_takes,
           ANIM_OT_average_actions_make_lead)
