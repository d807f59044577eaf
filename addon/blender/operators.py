"""The "Average Actions" operator (UI only; the run itself is ``run.py``).

In background mode (scripts, the batch command, redo) it runs ``run.run_average`` directly in
``execute``. In the UI it is modal: the core computes in a worker thread (pure numpy, no
``bpy``), progress shows in the panel and the status bar, Esc cancels and leaves nothing behind,
and the result is baked on the main thread.
"""
import threading
import time

import bpy

from .. import core
from ..core.options import OptionError
from ..core.progress import Tracker
from . import read_actions, run
from .read_actions import InputError


# ---------------------------------------------------------------------------------------------
# Modal runs

class Run:
    """State of the run in progress (read by the panel and the status bar)."""

    def __init__(self):
        self.tracker = Tracker(("start", "average", "measure"))
        self.stop = False
        self.done = False
        self.result = None
        self.error = None
        self.started = time.perf_counter()

    @property
    def factor(self):
        return 1.0 if self.done else self.tracker.fraction

    def text(self):
        if self.stop:
            return "Cancelling..."
        event = self.tracker.last
        return event.text() if event is not None else "Starting"

    def progress(self, event):
        self.tracker.update(event)

    def should_stop(self):
        return self.stop


_current_run = None


def current_run():
    """The run in progress, or None."""
    return _current_run


def _set_current_run(run):
    global _current_run
    _current_run = run


def _redraw(context):
    screen = getattr(context, "screen", None)
    if screen is None:
        return
    for area in screen.areas:
        if area.type in {"VIEW_3D", "STATUSBAR"}:
            area.tag_redraw()


def start_worker(inputs, options):
    """Run the core on ``inputs`` in a daemon thread; return ``(Run, thread)``. The thread only
    touches numpy data: the result (or the exception, ``core.Cancelled`` after ``stop``) lands
    on the ``Run``."""
    state = Run()

    def work():
        try:
            state.result = run.compute(inputs, options, state.progress, state.should_stop)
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
        if _current_run is not None:
            cls.poll_message_set("An average is already running")
            return False
        if context.mode != "OBJECT":
            cls.poll_message_set("Switch to Object Mode")
            return False
        return context.scene is not None

    @staticmethod
    def _settings(context):
        settings = context.scene.average_actions
        fps = context.scene.render.fps / context.scene.render.fps_base
        return settings.to_options(fps), settings.report_dir

    def _report_outcome(self, outcome):
        for w in outcome.warnings:
            self.report({"WARNING"}, w)
        self.report({"INFO"}, run.summary_text(outcome))

    def execute(self, context):
        try:
            options, report_dir = self._settings(context)
            outcome = run.run_average(context, run.selected_armatures(context), options,
                                      report_dir=report_dir)
        except (InputError, OptionError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        except core.Cancelled:
            self.report({"INFO"}, "Average Actions cancelled")
            return {"CANCELLED"}
        self._report_outcome(outcome)
        return {"FINISHED"}

    def invoke(self, context, event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        self._objects = run.selected_armatures(context)
        try:
            self._opts, self._report_dir = self._settings(context)
            self._inputs = read_actions.read_inputs(self._objects, self._opts.root_translation)
        except (InputError, OptionError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self._names = [o.name for o in self._objects if o.type == "ARMATURE"]
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.progress_begin(0, 100)
        wm.modal_handler_add(self)
        self._state, self._thread = start_worker(self._inputs, self._opts)
        _set_current_run(self._state)
        return {"RUNNING_MODAL"}

    def _end(self, context):
        wm = context.window_manager
        if getattr(self, "_timer", None) is not None:
            wm.event_timer_remove(self._timer)
            self._timer = None
        wm.progress_end()
        if context.workspace is not None:
            context.workspace.status_text_set(None)
        _set_current_run(None)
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
                context.workspace.status_text_set(f"Average Actions: {state.text()}")
            _redraw(context)
            return {"RUNNING_MODAL"}
        self._thread.join()
        self._end(context)
        if isinstance(state.error, core.Cancelled) or (state.stop and state.error is not None):
            self.report({"INFO"}, "Average Actions cancelled, nothing was changed")
            return {"CANCELLED"}
        if state.error is not None:
            self.report({"ERROR"}, f"Average Actions failed: {state.error}")
            return {"CANCELLED"}
        objects = [bpy.data.objects.get(n) for n in self._names]
        if any(o is None for o in objects):
            self.report({"ERROR"}, "The input armatures changed during the run, nothing was made")
            return {"CANCELLED"}
        try:
            outcome = run.finish(context, objects, self._inputs, state.result, self._opts,
                                 state.started, self._report_dir)
        except Exception as exc:
            self.report({"ERROR"}, f"Average Actions failed: {exc}")
            return {"CANCELLED"}
        self._report_outcome(outcome)
        return {"FINISHED"}

    def cancel(self, context):
        # Called when Blender ends the modal operator (closing the window, loading a file).
        self._state.stop = True
        self._end(context)


CLASSES = (ANIM_OT_average_actions,)
