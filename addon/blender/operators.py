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
from ..core.progress import STAGES, Tracker
from . import read_actions, run
from .read_actions import InputError
from .render.operators import PROP as RENDER_PROP

# Progress text longer than this many characters drops the stage's detail (it must fit the
# sidebar at its default width; the panel test measures it).
PROGRESS_CHARS = 30


def progress_text(event, stopping=False) -> str:
    """Short text of a run's progress for the bar: ``"Averaging: round 12 of 100"``.

    The stage's human name (``core.progress.STAGES``), its detail when both fit the sidebar,
    never a raw cost. ``"Cancelling..."`` alone once a stop was asked for."""
    if stopping:
        return "Cancelling..."
    if event is None:
        return "Starting..."
    label = STAGES.get(event.stage, (event.stage.replace("-", " ").capitalize(), 0))[0]
    if event.message:
        text = f"{label}: {event.message}"
        if len(text) <= PROGRESS_CHARS:
            return text
    return label


def input_problem(context):
    """Why the selection cannot be averaged (one line), or None when it can."""
    if getattr(context, "mode", "OBJECT") != "OBJECT":
        return "Switch to Object Mode"
    try:
        read_actions.validate_objects(run.selected_armatures(context))
    except InputError as exc:
        return str(exc)
    return None


# ---------------------------------------------------------------------------------------------
# Modal runs

class Job:
    """State of the run in progress (read by the panel and the status bar)."""

    def __init__(self):
        self.tracker = Tracker(("compile", "start", "average", "measure"))
        self.stop = False
        self.done = False
        self.result = None
        self.error = None
        self.started = time.perf_counter()

    @property
    def factor(self):
        return 1.0 if self.done else self.tracker.fraction

    def text(self):
        """The bar's text (short: it must fit the sidebar)."""
        return progress_text(self.tracker.last, self.stop)

    @property
    def percent(self) -> int:
        return int(round(100 * self.factor))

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
    """Run the core on ``inputs`` in a daemon thread; return ``(Job, thread)``. The thread only
    touches numpy data: the result (or the exception, ``core.Cancelled`` after ``stop``) lands
    on the ``Job``."""
    state = Job()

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
        if context.scene is None:
            return False
        problem = input_problem(context)
        if problem:
            cls.poll_message_set(problem)
            return False
        return True

    @staticmethod
    def _settings(context):
        settings = context.scene.average_actions
        fps = context.scene.render.fps / context.scene.render.fps_base
        return settings.to_options(fps), settings.report_dir

    def _report_outcome(self, context, outcome):
        settings = getattr(context.scene, "average_actions", None)
        after = getattr(settings, "takes_after_run", "KEEP") if settings is not None else "KEEP"
        if after == "HIDE":
            set_takes_hidden(context, outcome.object, True)
        elif after == "LINE_UP":
            line_up_takes(context, outcome.object)
        for w in outcome.warnings:
            self.report({"WARNING"}, w)
        self.report({"INFO"}, run.outcome_text(outcome))

    def execute(self, context):
        try:
            options, report_dir = self._settings(context)
            outcome = run.run_average(context, run.selected_armatures(context), options,
                                      report_dir=report_dir)
        except (InputError, ValueError) as exc:  # OptionError is a ValueError
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        except core.Cancelled:
            self.report({"INFO"}, "Average Actions cancelled")
            return {"CANCELLED"}
        self._report_outcome(context, outcome)
        return {"FINISHED"}

    def invoke(self, context, event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        try:
            self._opts, self._report_dir = self._settings(context)
            objects, self._inputs = run.read(context, run.selected_armatures(context))
        except (InputError, OptionError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self._names = [o.name for o in objects]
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
                context.workspace.status_text_set(status_text(state))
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
            outcome = run.finish(context, objects, self._inputs, state.result, state.started,
                                 self._report_dir, self._opts)
        except Exception as exc:
            self.report({"ERROR"}, f"Average Actions failed: {exc}")
            return {"CANCELLED"}
        self._report_outcome(context, outcome)
        return {"FINISHED"}

    def cancel(self, context):
        # Called when Blender ends the modal operator (closing the window, loading a file).
        self._state.stop = True
        self._end(context)


def status_text(state) -> str:
    """The status bar's text while a run is going (it has the room for the detail)."""
    if state.stop:
        return "Average Actions: Cancelling..."
    event = state.tracker.last
    detail = event.text() if event is not None else "Starting..."
    return f"Average Actions: {detail} ({state.percent} %), Esc to cancel"


class ANIM_OT_average_actions_cancel(bpy.types.Operator):
    """Stop the running average; nothing is added to the file"""
    bl_idname = "anim.average_actions_cancel"
    bl_label = "Cancel Average"
    bl_options = {"REGISTER"}

    @classmethod
    def poll(cls, context):
        state = _current_run
        if state is None:
            cls.poll_message_set("No average is running")
            return False
        if state.stop:
            cls.poll_message_set("Already cancelling")
            return False
        return True

    def execute(self, context):
        _current_run.stop = True
        _redraw(context)
        return {"FINISHED"}


# ---------------------------------------------------------------------------------------------
# The takes: the lead take, hiding and showing the takes of an average

def last_average(context):
    """The armature made by the last run (or the active one when it is an average), or None."""
    settings = getattr(context.scene, "average_actions", None)
    candidates = []
    if settings is not None and settings.last_object:
        candidates.append(bpy.data.objects.get(settings.last_object))
    candidates.append(getattr(context, "active_object", None))
    for obj in candidates:
        if obj is not None and run.is_result(obj):
            return obj
    return None


def takes_of(average):
    """The take objects an average was made from (those still in the file)."""
    import json
    if average is None or RENDER_PROP not in average:
        return []
    try:
        names = json.loads(average[RENDER_PROP]).get("takes", [])
    except (TypeError, ValueError):
        return []
    return [bpy.data.objects[n] for n in names if n in bpy.data.objects]


def set_takes_hidden(context, average, hidden: bool) -> int:
    """Hide (or show) the takes of ``average`` in the viewport; return how many changed."""
    n = 0
    for obj in takes_of(average):
        if obj.name not in context.view_layer.objects:
            continue
        if obj.hide_get() != hidden:
            obj.hide_set(hidden)
            n += 1
    return n


def line_up_takes(context, average) -> int:
    """Place the takes of ``average`` side by side beside it, along the world X axis, one
    armature's width apart (only the objects move; their actions stay as they are). Returns how
    many moved."""
    takes = [o for o in takes_of(average) if o.name in context.view_layer.objects]
    dims = [max(o.dimensions.x, o.dimensions.y, o.dimensions.z) for o in [average] + takes]
    step = 1.5 * max(max(dims), 0.5)
    base = average.matrix_world.translation.copy()
    for k, obj in enumerate(takes, start=1):
        m = obj.matrix_world.copy()
        m.translation = base.copy()
        m.translation.x += k * step
        obj.matrix_world = m
    context.view_layer.update()
    return len(takes)


class ANIM_OT_average_actions_line_up_takes(bpy.types.Operator):
    """Place the takes of the last average side by side beside it (Ctrl+Z puts them back)"""
    bl_idname = "anim.average_actions_line_up_takes"
    bl_label = "Line Up Takes"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return ANIM_OT_average_actions_hide_takes.poll.__func__(cls, context)

    def execute(self, context):
        avg = last_average(context)
        n = line_up_takes(context, avg)
        self.report({"INFO"}, f"Placed {n} takes beside '{avg.name}'")
        return {"FINISHED"}


class ANIM_OT_average_actions_hide_takes(bpy.types.Operator):
    """Hide the takes of the last average (or show them again) so the average stands alone"""
    bl_idname = "anim.average_actions_hide_takes"
    bl_label = "Hide Takes"
    bl_options = {"REGISTER", "UNDO"}

    hide: bpy.props.BoolProperty(name="Hide", default=True,
                                 description="Hide the takes (off: show them again)")

    @classmethod
    def description(cls, context, properties):
        return ("Hide the takes of the last average so it stands alone" if properties.hide
                else "Show the takes of the last average again")

    @classmethod
    def poll(cls, context):
        avg = last_average(context)
        if avg is None:
            cls.poll_message_set("No average yet: run Average Actions first")
            return False
        if not takes_of(avg):
            cls.poll_message_set("The takes of this average are no longer in the file")
            return False
        return True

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
        if context.mode != "OBJECT":
            cls.poll_message_set("Switch to Object Mode")
            return False
        return True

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
