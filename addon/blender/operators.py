"""The "Average Actions" operator and the code path it shares with the batch command.

``run_average`` is the synchronous pipeline: read and validate the selected armatures, run the
core, bake the result into a new armature, store the summary on the scene. The operator runs it
directly in ``execute`` (background mode, scripts, redo) and, in the UI, as a modal operator that
computes in a background thread (the core is pure numpy, no ``bpy`` there), reports progress in
the panel and the status bar, and cancels on Esc, leaving nothing behind.
"""
import threading
import time
from dataclasses import dataclass, field

import bpy
import numpy as np

from .. import core
from . import bake, read_actions
from .read_actions import InputError

DEFAULT_OPTIONS = {
    "mode": "per-bone",
    "iterations": 100,
    "tolerance": 1e-5,
    "window": 10,
    "init": "medoid",
    "seed": 0,
    "band": None,
    "cost": "abs",
    "fps": None,
    "root_translation": True,
    "schedule": "plain",
    "report_dir": None,
}


@dataclass
class Outcome:
    """What a run made: the new armature object, the core's result, the inputs, warnings."""
    object: object
    result: object
    inputs: object
    warnings: list = field(default_factory=list)
    seconds: float = 0.0


def merged_options(options=None):
    opts = dict(DEFAULT_OPTIONS)
    if options:
        opts.update({k: v for k, v in options.items() if v is not None or k in ("band", "fps")})
    return opts


def core_kwargs(inputs, options):
    """Keyword arguments of ``core.average_takes`` for these inputs and options."""
    band = options.get("band")
    kwargs = dict(
        mode=options["mode"],
        iterations=int(options["iterations"]),
        tolerance=float(options["tolerance"]),
        window=int(options["window"]),
        init=options["init"],
        seed=int(options["seed"]),
        band=float(band) if band else None,
        cost=options.get("cost", "abs"),
        bone_names=list(inputs.bone_names),
        take_names=[f"{t.object_name}:{t.action_name}" for t in inputs.takes],
        root_index=inputs.root_index,
        schedule=options.get("schedule") or "plain",
    )
    if options.get("root_translation", True):
        kwargs["root_positions"] = [t.root_location for t in inputs.takes]
    return kwargs


def compute(inputs, options, progress=None, should_stop=None):
    """Run the core on read inputs (no ``bpy`` access: safe in a worker thread).
    Raises ``core.Cancelled`` when ``should_stop`` fires."""
    return core.average_takes([t.quats for t in inputs.takes], progress=progress,
                              should_stop=should_stop, **core_kwargs(inputs, options))


def summary(result):
    """``(mean distance, worst bone name, worst bone distance)`` of a result."""
    if hasattr(result, "mean_distance") and hasattr(result, "worst_bone"):
        worst = result.worst_bone
        idx = list(result.bone_names).index(worst)
        return float(result.mean_distance), worst, float(np.asarray(result.bone_mean)[idx])
    names = list(result.bone_names)
    per_bone = getattr(result, "bone_mean", None)
    if per_bone is None:
        per_bone = np.asarray(result.normalized_distance).mean(axis=0)
    per_bone = np.asarray(per_bone, dtype=np.float64)
    if per_bone.size == 0:
        return 0.0, "", 0.0
    worst = int(np.argmax(per_bone))
    return float(per_bone.mean()), names[worst], float(per_bone[worst])


def store_summary(scene, outcome):
    settings = getattr(scene, "average_actions", None)
    if settings is None:
        return
    result = outcome.result
    mean, worst, worst_value = summary(result)
    settings.has_result = True
    settings.last_object = outcome.object.name
    settings.last_iterations = int(result.iterations)
    settings.last_converged = bool(result.converged)
    settings.last_mean_distance = mean
    settings.last_worst_bone = worst
    settings.last_worst_distance = worst_value
    settings.last_takes = len(outcome.inputs.takes)
    settings.last_frames = int(np.asarray(result.smoothed).shape[0])
    settings.last_seconds = float(outcome.seconds)
    settings.last_warning = "; ".join(outcome.warnings)


def summary_text(outcome):
    result = outcome.result
    mean, worst, worst_value = summary(result)
    state = "converged" if result.converged else "not converged"
    return (f"Averaged {len(outcome.inputs.takes)} takes into '{outcome.object.name}': "
            f"{result.iterations} iterations ({state}), mean distance {mean:.4f}, "
            f"worst bone '{worst}' ({worst_value:.4f})")


def selected_armatures(context):
    return read_actions.ordered_armatures(context.selected_objects, context.view_layer.objects.active)


def finish(context, objects, inputs, result, options, started=None):
    """Bake the result next to the first armature and store the summary."""
    obj = bake.bake_result(context, objects[0], inputs, result,
                           root_translation=options.get("root_translation", True))
    outcome = Outcome(obj, result, inputs, list(inputs.warnings),
                      time.perf_counter() - started if started else 0.0)
    # the inputs stay selected beside the new armature (which is active), so that the Graph
    # Editor shows the averaged curves together with the takes' curves
    for o in objects:
        o.select_set(True)
    obj.select_set(True)
    context.view_layer.objects.active = obj
    store_summary(context.scene, outcome)
    remember_for_renders(outcome, objects)
    if options.get("report_dir"):
        from . import report_ops
        try:
            report_ops.write_run_report(context, outcome, options["report_dir"])
        except OSError as exc:
            outcome.warnings.append(f"the report could not be written: {exc}")
    return outcome


def remember_for_renders(outcome, objects):
    """Tell the render operators which takes and warping paths belong to the new average."""
    try:
        from .render.operators import remember_result
    except ImportError:
        return
    result = outcome.result
    remember_result(outcome.object, [o.name for o in objects], getattr(result, "paths", None),
                    getattr(result, "take_lengths", None))


def run_average(context, objects=None, options=None, progress=None, should_stop=None):
    """The synchronous pipeline shared by the button and the batch command.

    ``objects``: the armatures in take order (default: the selected armatures, active first).
    Raises ``InputError`` on bad input and ``core.Cancelled`` when ``should_stop`` fires; in
    both cases nothing in the file is changed.
    """
    started = time.perf_counter()
    options = merged_options(options)
    if objects is None:
        objects = selected_armatures(context)
    inputs = read_actions.read_inputs(objects, options["root_translation"])
    objects = [o for o in objects if o.type == "ARMATURE"]
    result = compute(inputs, options, progress, should_stop)
    return finish(context, objects, inputs, result, options, started)


# ---------------------------------------------------------------------------------------------
# Modal runs

class Run:
    """State of the run in progress (read by the panel)."""

    def __init__(self, total):
        self.iteration = 0
        self.total = max(1, int(total))
        self.cost = None
        self.stop = False
        self.done = False
        self.result = None
        self.error = None
        self.started = time.perf_counter()

    @property
    def factor(self):
        return min(1.0, self.iteration / self.total)

    def text(self):
        if self.stop:
            return "Cancelling..."
        cost = "" if self.cost is None else f", cost {self.cost:.4g}"
        return f"Averaging: iteration {self.iteration}/{self.total}{cost} (Esc to cancel)"

    def progress(self, iteration, total, cost):
        self.iteration, self.total, self.cost = int(iteration), max(1, int(total)), float(cost)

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
    touches numpy data: the result (or the exception, ``core.Cancelled`` after ``run.stop``)
    lands on the ``Run``."""
    run = Run(options["iterations"])

    def work():
        try:
            run.result = compute(inputs, options, run.progress, run.should_stop)
        except BaseException as exc:  # handed to the main thread
            run.error = exc
        finally:
            run.done = True

    thread = threading.Thread(target=work, name="average-actions", daemon=True)
    thread.start()
    return run, thread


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

    def _options(self, context):
        settings = getattr(context.scene, "average_actions", None)
        fps = context.scene.render.fps / context.scene.render.fps_base
        return settings.to_options(fps) if settings is not None else merged_options({"fps": fps})

    def _report_outcome(self, outcome):
        for w in outcome.warnings:
            self.report({"WARNING"}, w)
        self.report({"INFO"}, summary_text(outcome))

    def execute(self, context):
        try:
            outcome = run_average(context, selected_armatures(context), self._options(context))
        except InputError as exc:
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
        self._objects = selected_armatures(context)
        self._opts = merged_options(self._options(context))
        try:
            self._inputs = read_actions.read_inputs(self._objects, self._opts["root_translation"])
        except InputError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self._names = [o.name for o in self._objects if o.type == "ARMATURE"]
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.progress_begin(0, 100)
        wm.modal_handler_add(self)
        self._run, self._thread = start_worker(self._inputs, self._opts)
        _set_current_run(self._run)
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
        run = self._run
        if event.type == "ESC" and event.value == "PRESS":
            run.stop = True
            return {"RUNNING_MODAL"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        if not run.done:
            context.window_manager.progress_update(100.0 * run.factor)
            if context.workspace is not None:
                context.workspace.status_text_set(run.text())
            _redraw(context)
            return {"RUNNING_MODAL"}
        self._thread.join()
        self._end(context)
        if isinstance(run.error, core.Cancelled) or (run.stop and run.error is not None):
            self.report({"INFO"}, "Average Actions cancelled, nothing was changed")
            return {"CANCELLED"}
        if run.error is not None:
            self.report({"ERROR"}, f"Average Actions failed: {run.error}")
            return {"CANCELLED"}
        objects = [bpy.data.objects.get(n) for n in self._names]
        if any(o is None for o in objects):
            self.report({"ERROR"}, "The input armatures changed during the run, nothing was made")
            return {"CANCELLED"}
        try:
            outcome = finish(context, objects, self._inputs, run.result, self._opts, run.started)
        except Exception as exc:
            self.report({"ERROR"}, f"Average Actions failed: {exc}")
            return {"CANCELLED"}
        self._report_outcome(outcome)
        return {"FINISHED"}

    def cancel(self, context):
        # Called when Blender ends the modal operator (closing the window, loading a file).
        self._run.stop = True
        self._end(context)


CLASSES = (ANIM_OT_average_actions,)
