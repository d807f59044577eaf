"""One averaging run inside Blender, shared by the sidebar button and the batch command.

``run_average`` is the synchronous pipeline: read and validate the armatures, run the core, bake
the result into a new armature, store the summary on the scene and write the run's report.
The operator runs ``compute`` in a worker thread (it touches no ``bpy`` data) and ``finish`` on
the main thread. Nothing here draws UI.
"""
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import bpy
import numpy as np

from .. import artifacts, core
from ..core.options import AverageOptions
from ..core.rotations import EULER_ORDERS
from . import bake, read_actions, reference_store
from .render.operators import remember_result

RESULT_TAG = "average_actions_result"  # custom property marking an armature made by a run


@dataclass
class Outcome:
    """What a run made: the new armature object, the core's result, the inputs, warnings."""
    object: object
    result: object
    inputs: object
    warnings: list = field(default_factory=list)
    seconds: float = 0.0
    report: Path | None = None


def take_names(inputs):
    """Labels of the takes for the result: the object name, and the action when it differs."""
    return [t.object_name if t.action_name == t.object_name else f"{t.object_name}:{t.action_name}"
            for t in inputs.takes]


def compute(inputs, options: AverageOptions, progress=None, should_stop=None, names=None):
    """Run the core on read inputs (no ``bpy`` access: safe in a worker thread).
    ``names``: the takes' labels in the result (default: :func:`take_names`).
    Raises ``core.Cancelled`` when ``should_stop`` fires."""
    roots = [t.root_location for t in inputs.takes] if options.root_translation else None
    return core.average_takes([t.quats for t in inputs.takes], options, root_positions=roots,
                              bone_names=list(inputs.bone_names), take_names=list(names) if names is not None else take_names(inputs),
                              root_index=inputs.root_index, progress=progress,
                              should_stop=should_stop)


@dataclass(frozen=True)
class Summary:
    """The numbers people read: normalized distance (x 10^-3 in the UI) and degrees."""
    mean_distance: float
    worst_bone: str
    worst_distance: float
    mean_degrees: float
    worst_degrees: float


def summary(result) -> Summary:
    """Mean and worst bone of the result, as normalized distance and as mean angle in degrees
    between the average and the take frames aligned to it."""
    worst = result.worst_bone
    idx = list(result.bone_names).index(worst)
    deg = np.asarray(result.spread_deg, dtype=np.float64)
    per_bone_deg = deg.mean(axis=0) if deg.size else np.zeros(len(result.bone_names))
    return Summary(float(result.mean_distance), worst, float(np.asarray(result.bone_mean)[idx]),
                   float(per_bone_deg.mean()) if per_bone_deg.size else 0.0,
                   float(per_bone_deg[idx]) if per_bone_deg.size else 0.0)


def summary_text(outcome) -> str:
    result = outcome.result
    s = summary(result)
    state = "converged" if result.converged else "did not converge"
    return (f"Averaged {len(outcome.inputs.takes)} takes into '{outcome.object.name}' "
            f"({result.iterations} rounds, {state}): mean deviation {s.mean_degrees:.1f} deg, "
            f"distance {s.mean_distance * 1e3:.3f}e-3; worst bone {s.worst_bone} "
            f"({s.worst_degrees:.1f} deg, {s.worst_distance * 1e3:.3f}e-3)")


def store_summary(scene, outcome) -> None:
    settings = getattr(scene, "average_actions", None)
    if settings is None:
        return
    result = outcome.result
    s = summary(result)
    settings.has_result = True
    settings.last_object = outcome.object.name
    settings.last_iterations = int(result.iterations)
    settings.last_converged = bool(result.converged)
    settings.last_mean_distance = s.mean_distance
    settings.last_worst_bone = s.worst_bone
    settings.last_worst_distance = s.worst_distance
    settings.last_mean_degrees = s.mean_degrees
    settings.last_worst_degrees = s.worst_degrees
    settings.last_takes = len(outcome.inputs.takes)
    settings.last_frames = int(np.asarray(result.smoothed).shape[0])
    settings.last_seconds = float(outcome.seconds)
    settings.last_backend = str(result.settings.get("alignment_backend", ""))
    settings.last_warning = "; ".join(outcome.warnings)


COMPARE_TAG = "average_actions_comparison"  # on the copies Compare Take makes


def is_result(obj) -> bool:
    """True for an armature made by Average Actions (never taken as an input)."""
    return obj is not None and RESULT_TAG in obj.keys()


def is_made_by_us(obj) -> bool:
    """An average or a compared take's copy: never an input of an average."""
    return obj is not None and (RESULT_TAG in obj.keys() or COMPARE_TAG in obj.keys())


def selected_armatures(context):
    """The selected armatures in take order (active first), without averages made earlier."""
    objs = [o for o in context.selected_objects if not is_made_by_us(o)]
    active = context.view_layer.objects.active
    return read_actions.ordered_armatures(objs, None if is_made_by_us(active) else active)


def euler_orders(inputs) -> list:
    """Every bone's Euler order for the report (XYZ for quaternion and axis-angle bones)."""
    return [m if m in EULER_ORDERS else "XYZ" for m in (inputs.rotation_modes[n] for n in inputs.bone_names)]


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
    return folder / (bpy.path.clean_name(result_name) or "average")


def write_run_report(context, outcome, report_dir: str) -> Path:
    """Write the report files of ``outcome`` into its own folder and remember the page."""
    folder = report_folder(report_dir, outcome.object.name)
    extra = {
        "backend": "blender-panel",
        "blender": bpy.app.version_string,
        "inputs": take_names(outcome.inputs),
        "result_object": outcome.object.name,
        "warnings": list(outcome.warnings),
    }
    written = artifacts.write_report_files(folder, outcome.result, extra, orders=euler_orders(outcome.inputs))
    page = written["report"]
    settings = getattr(context.scene, "average_actions", None)
    if settings is not None:
        settings.last_report = str(page)
    return Path(page)


def finish(context, objects, inputs, result, options: AverageOptions, started=None, report_dir=None):
    """Bake the result next to the first armature, store the summary, write the report."""
    obj = bake.bake_result(context, objects[0], inputs, result, root_translation=options.root_translation)
    obj[RESULT_TAG] = 1
    outcome = Outcome(obj, result, inputs, list(inputs.warnings),
                      time.perf_counter() - started if started else 0.0)
    try:  # the reference Compare Take holds new takes against, saved with the file
        reference_store.store(obj, result, inputs, fps=options.fps)
    except ValueError as exc:
        outcome.warnings.append(f"no reference for Compare Take: {exc}")
    # the inputs stay selected beside the new armature (which is active), so that the Graph
    # Editor shows the averaged curves together with the takes' curves
    for o in objects:
        o.select_set(True)
    obj.select_set(True)
    context.view_layer.objects.active = obj
    remember_result(obj, objects, result.paths, result.take_lengths)
    store_summary(context.scene, outcome)
    if report_dir:
        try:
            outcome.report = write_run_report(context, outcome, report_dir)
        except OSError as exc:
            outcome.warnings.append(f"the report could not be written: {exc}")
    return outcome


def run_average(context, objects=None, options: AverageOptions | None = None, progress=None,
                should_stop=None, report_dir=None, names=None):
    """The synchronous pipeline shared by the button and the batch command.

    ``objects``: the armatures in take order (default: the selected armatures, active first).
    ``names``: the takes' labels in the result (default: object and action names).
    Raises ``InputError`` on bad input, ``OptionError`` on bad settings and ``core.Cancelled``
    when ``should_stop`` fires; in every case nothing in the file is changed.
    """
    started = time.perf_counter()
    options = (options or AverageOptions()).validated()
    if objects is None:
        objects = selected_armatures(context)
    inputs = read_actions.read_inputs(objects, options.root_translation)
    objects = [o for o in objects if o.type == "ARMATURE"]
    result = compute(inputs, options, progress, should_stop, names)
    return finish(context, objects, inputs, result, options, started, report_dir)
