"""One run of the sidebar's button: read the armatures, average (``core.prepare``), and
``finish``: bake, keep the metadata, store the figures, write the report."""
import re
import tempfile
from collections import namedtuple
from dataclasses import asdict, dataclass
from pathlib import Path

import bpy
import numpy as np

from .. import artifacts
from ..core.options import AverageOptions
from ..core.prepare import average_recordings
from . import bake, read_actions, reference_store
from .reference_store import RESULT_TAG, remember_result

COMPARE_TAG = "average_actions_comparison"  # on the copies Compare Take makes


Outcome = namedtuple("Outcome", "object result inputs warnings")  # what a run made


def take_names(objects):
    """Labels of the takes for the result: the object name, and the action when it differs."""
    actions = [getattr(o.animation_data, "action", None) for o in objects]
    return [o.name if a is None or a.name == o.name else f"{o.name}:{a.name}" for o, a in zip(objects, actions)]


@dataclass(frozen=True)
class Figures:
    """The numbers people read: normalized distance (x 10^-3 in the UI) and degrees."""
    mean_distance: float
    worst_bone: str
    worst_distance: float
    mean_degrees: float
    worst_degrees: float


def figures(result) -> Figures:
    """Mean and worst bone of ``result``: normalized distance and mean degrees to the takes."""
    worst = result.worst_bone
    idx = list(result.bone_names).index(worst)
    deg = np.asarray(result.spread_deg, dtype=np.float64)
    per_bone = deg.mean(axis=0) if deg.size else np.zeros(len(result.bone_names))
    return Figures(float(result.mean_distance), worst, float(np.asarray(result.bone_mean)[idx]),
                   float(per_bone.mean()) if per_bone.size else 0.0,
                   float(per_bone[idx]) if per_bone.size else 0.0)


def outcome_text(outcome) -> str:
    result, f = outcome.result, figures(outcome.result)
    state = "converged" if result.converged else "did not converge"
    return (f"Averaged {len(result.take_names)} takes into '{outcome.object.name}' "
            f"({result.iterations} rounds, {state}): mean deviation {f.mean_degrees:.1f} deg, "
            f"distance {f.mean_distance * 1e3:.3f}e-3; worst bone {f.worst_bone} "
            f"({f.worst_degrees:.1f} deg, {f.worst_distance * 1e3:.3f}e-3)")


def warning_kinds(messages, names) -> list:
    """One line per kind of warning: messages that differ only in the take they name
    (``"<take>: ..."``) become ``"take_a, take_b: ..."``."""
    kinds = {}
    for msg in dict.fromkeys(messages):
        who = next((n for n in names if msg.startswith(f"{n}: ")), None)
        text = msg if who is None else msg[len(who) + 2:]
        key = re.sub(r"\b\d+(\.\d+)?\b", "#", text) if who is not None else text
        kinds.setdefault(key, [text, []])[1].extend([who] if who else [])
    lines = []
    for text, who in kinds.values():
        shown = ", ".join(who[:3]) + (f" +{len(who) - 3}" if len(who) > 3 else "")
        lines.append(f"{shown}: {text}" if who else text)
    return lines


def is_result(obj) -> bool:
    """True for an armature made by Average Actions (never taken as an input)."""
    return obj is not None and RESULT_TAG in obj.keys()


def is_made_by_us(obj) -> bool:
    """An average or a compared take's copy: never an input of an average."""
    return obj is not None and (RESULT_TAG in obj.keys() or COMPARE_TAG in obj.keys())


USE_PROP = "average_actions_use"  # Object property: off leaves the take out (--exclude)
OUTLIER_PROP = "average_actions_outlier"  # why the last run found the take far from the others


def candidate_armatures(context):
    """The selected armatures in take order (active first), without averages made earlier,
    with the takes left out (:data:`USE_PROP` off)."""
    active = context.view_layer.objects.active
    arms = [o for o in context.selected_objects if o.type == "ARMATURE" and not is_made_by_us(o)]
    return sorted(arms, key=lambda o: (o != active, o.name))


def selected_armatures(context):
    """The takes to average: :func:`candidate_armatures` without those left out."""
    return [o for o in candidate_armatures(context) if getattr(o, USE_PROP, True)]


def report_folder(report_dir: str, result_name: str) -> Path:
    """``report_dir/result_name``; ``//`` is the blend file's folder, the system's temporary
    folder while the file is unsaved."""
    base = report_dir or "//average_actions"
    if base.startswith("//") and not bpy.data.filepath:
        folder = Path(tempfile.gettempdir()) / base[2:]
    else:
        folder = Path(bpy.path.abspath(base))
    return folder / (bpy.path.clean_name(result_name) or "average")


def finish(context, objects, inputs, computed, report_dir=None, options=None):
    """Bake the result next to the lead armature, keep its metadata on it (the takes, the paths,
    the reference), store the figures and write the report; the :class:`Outcome`."""
    prep, result = computed
    skip = prep.trimmed.get(inputs.takes[0].name, (0, 0))[0]  # the average starts where the lead's kept frames do
    shown = list(context.selected_objects)  # the takes left out stay selected (their rows stay)
    obj = bake.bake_result(context, objects[0], inputs, result, skip=skip, keys=options)
    obj[RESULT_TAG] = 1
    names = [t.name for t in inputs.takes]
    said = [m.replace("leave it out with --exclude", "untick its row to leave it out")  # the panel's way
            for m in inputs.warnings + result.warnings]
    outcome = Outcome(obj, result, inputs, warning_kinds(said, names))
    try:  # the reference Compare Take holds new takes against, saved with the file
        reference_store.store(obj, result, fps=result.fps)
    except ValueError as exc:
        outcome.warnings.append(f"no reference for Compare Take: {exc}")
    # the inputs stay selected beside the new armature (which is active), so that the Graph
    # Editor shows the averaged curves together with the takes' curves
    bake.select_only(context, set(objects) | set(shown) | {obj}, obj)
    per_take = np.mean(np.asarray(result.normalized_distance), axis=1)
    for k, take in enumerate(objects):  # shown in the take's row
        if k in result.outlier_takes:
            take[OUTLIER_PROP] = f"far: {per_take[k] / (float(np.median(per_take)) or 1.0):.1f}x median"
        elif OUTLIER_PROP in take:
            del take[OUTLIER_PROP]
    # the renders map the paths' resampled frames onto the scene frames of each take's kept part
    # (trimmed pose frames left out; a take keyed in scene time spans step frames a frame)
    kept = [prep.trimmed.get(t.name, (0, 0)) for t in inputs.takes]
    starts = [s.start + s.step * lead for s, (lead, _) in zip(inputs.sources, kept)]
    spans = [s.step * (t.n_frames - lead - trail - 1) + 1
             for s, t, (lead, trail) in zip(inputs.sources, inputs.takes, kept)]
    remember_result(obj, objects, result.paths, spans, starts)
    settings = context.scene.average_actions
    last = dict(asdict(figures(result)), object=obj.name, iterations=int(result.iterations),
                converged=bool(result.converged), takes=len(result.take_names),
                frames=int(np.asarray(result.output).shape[0]), warning="\n".join(outcome.warnings))
    for name, value in last.items():
        setattr(settings, f"last_{name}", value)
    settings.has_result = True
    frame_in_view(context, list(objects) + [obj])
    if report_dir:
        extra = {"backend": "blender-panel", "blender": bpy.app.version_string,
                 "inputs": list(result.take_names), "result_object": obj.name,
                 "warnings": list(outcome.warnings)}
        try:
            settings.last_report = str(artifacts.write_report_files(
                report_folder(report_dir, obj.name), result, extra, orders=inputs.takes[0].orders))
        except OSError as exc:
            outcome.warnings.append(f"the report could not be written: {exc}")
    return outcome


def frame_in_view(context, objects) -> bool:
    """Frame ``objects`` (selected) in every 3D view of the window; False without one."""
    window = getattr(context, "window", None)
    areas = [a for a in (window.screen.areas if window else ()) if a.type == "VIEW_3D"]
    for area in areas:
        region = next(r for r in area.regions if r.type == "WINDOW")
        with context.temp_override(window=window, area=area, region=region,
                                   selected_objects=list(objects), selected_editable_objects=list(objects)):
            bpy.ops.view3d.view_selected()
    return bool(areas)


def read(context, objects):
    """``(armatures, Inputs)``: the armatures of ``objects`` (in take order) read as takes."""
    arms = [o for o in objects if o.type == "ARMATURE"]
    return arms, read_actions.read_inputs(arms, read_actions.scene_fps(context.scene), labels=take_names(arms))


def run_average(context, objects=None, options: AverageOptions | None = None, progress=None,
                should_stop=None, report_dir=None):
    """The synchronous run of ``objects`` (the takes in order; default: the selected ones).

    Raises ``InputError``, ``OptionError`` or ``core.Cancelled``, changing nothing in the file."""
    options = options or AverageOptions()
    arms, inputs = read(context, selected_armatures(context) if objects is None else objects)
    computed = average_recordings(inputs.takes, options, progress=progress, should_stop=should_stop)
    return finish(context, arms, inputs, computed, report_dir, options)
