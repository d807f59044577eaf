""""Compare Take" (each selected take against the selected average's reference: a page in
``<report folder>/<take>_vs_<average>`` and a retimed copy ``<take>_compare`` with deviation
curves) and "Open Comparison"."""
import json
from pathlib import Path

import bpy
import numpy as np

from .. import artifacts
from ..core.compare import compare_take
from ..core.options import CompareOptions, OptionError
from . import action_compat, bake, read_actions, reference_store, report_ui, run
from .read_actions import InputError, quoted
from .render.actors import retimed_action

COMPARE_TAG = run.COMPARE_TAG  # on the copies Compare Take makes (JSON: take, average, page)
FLAGGED_PALETTE = "THEME01"  # the flagged bones of a compared take (the average uses bake.AVERAGE_PALETTE)
DEV_GROUP = "Deviation (spreads)"
DEG_GROUP = "Deviation (degrees)"
THRESHOLD_PROP = "dev_threshold"

# short texts for the panel (the buttons' tooltips give the full sentence)
HINT_MODE = "Switch to Object Mode"
HINT_AVERAGE = "Select an average and a take"
HINT_ONE_AVERAGE = "Select only one average"
HINT_TAKE = "Select a take to compare"
HINT_NO_REFERENCE = "The average has no reference"


def selected_average(context):
    """``(average, None)``: the active average, else the one selected; else ``(None, (short,
    long))`` why not."""
    active = context.view_layer.objects.active
    if run.is_result(active):
        return active, None
    found = [o for o in context.selected_objects if run.is_result(o)]
    if len(found) == 1:
        return found[0], None
    if not found:
        return None, (HINT_AVERAGE, "Select the average (an armature made by Average Actions) "
                                    "and the takes to compare with it")
    names = quoted(sorted(o.name for o in found))
    return None, (HINT_ONE_AVERAGE, f"Several averages are selected ({names}): make the one to "
                                    "compare with active")


def problem(context):
    """``(short, long)`` why Compare Take cannot run, or None when it can."""
    if getattr(context, "mode", "OBJECT") != "OBJECT":
        return HINT_MODE, "Switch to Object Mode"
    avg, reason = selected_average(context)
    if avg is None:
        return reason
    if not reference_store.has_reference(avg):
        return HINT_NO_REFERENCE, f"{avg.name} has no reference: make it with Average Actions"
    if not run.candidate_armatures(context):
        return HINT_TAKE, (f"Select one or more takes (armatures with actions) beside "
                           f"'{avg.name}' to compare with it")
    return None


def read_take(obj, reference, average_name, fps):
    """``(quats (T, B, 4), first frame)`` of ``obj``'s action for the reference's bones."""
    action = read_actions.keyed_action(obj)
    missing = [n for n in reference.bone_names if n not in obj.pose.bones]
    if missing:
        shown = quoted(missing[:8]) + (f" and {len(missing) - 8} more" if len(missing) > 8 else "")
        raise InputError(f"Armature '{obj.name}' lacks {shown} (bones of '{average_name}')")
    quats, start = read_actions.pose_rotations(obj, list(reference.bone_names), fps)
    if not np.all(np.isfinite(quats)):
        raise InputError(f"Non-finite rotations in '{obj.name}'")
    if quats.shape[0] < 2:
        raise InputError(f"Action '{action.name}' of armature '{obj.name}' has only one frame")
    return quats, start


def _prop_path(key: str) -> str:
    return f'["{bpy.utils.escape_identifier(key)}"]'


def key_deviations(obj, action, frames, comparison, threshold) -> None:
    """Key ``dev_threshold``, ``dev_<bone>`` (spreads) and ``deg_<bone>`` (degrees) on ``frames``."""
    obj[THRESHOLD_PROP] = float(threshold)
    bake.write_fcurve(action, obj, _prop_path(THRESHOLD_PROP), 0, [frames[0], frames[-1]],
                      [float(threshold)] * 2, DEV_GROUP)
    for b, bone in enumerate(comparison.bones):
        for key, values, group, unit in (
                (f"dev_{bone}", comparison.spreads[:, b], DEV_GROUP, "spreads of the reference takes"),
                (f"deg_{bone}", comparison.deviation_deg[:, b], DEG_GROUP, "degrees from the average")):
            obj[key] = float(values[0])
            obj.id_properties_ui(key).update(description=f"{bone}: {unit} (keyed per frame)")
            bake.write_fcurve(action, obj, _prop_path(key), 0, frames, values, group)


def compare_selected(context, options: CompareOptions, report_dir: str):
    """``[(take, copy, Comparison, page)]`` of every selected take against the selected average;
    on failure nothing is added."""
    avg, reason = selected_average(context)
    if avg is None:
        raise InputError(reason[1])
    takes = run.candidate_armatures(context)
    if not takes:
        raise InputError(f"Select one or more takes (armatures with actions) beside '{avg.name}'")
    reference = reference_store.load(avg)
    fps = read_actions.scene_fps(context.scene)
    avg_action = action_compat.active_action(avg)
    avg_start = int(round(avg_action.frame_range[0])) if avg_action is not None else context.scene.frame_start

    # 1. read and compare (nothing changes)
    compared = []
    for obj in takes:
        take = read_take(obj, reference, avg.name, fps)
        comparison = compare_take(  # at the take's own rate (a take keyed in scene time too)
            reference, take[0], take_name=obj.name, fps=read_actions.take_rate(obj, fps),
            bone_names=list(reference.bone_names),
            mode=options.compare_mode, threshold_spreads=options.threshold_spreads,
            threshold_deg=options.threshold_deg, min_seconds=options.min_seconds,
            spread_floor_deg=options.spread_floor_deg,
            cost=reference.settings.get("cost", "abs"), band=reference.settings.get("band"))
        compared.append((obj, take, comparison))

    # 2. the files (outside the .blend)
    pages = [Path(artifacts.write_comparison(run.report_folder(report_dir, f"{obj.name}_vs_{avg.name}"),
                                             comparison, reference))
             for obj, _take, comparison in compared]

    # 3. the copies, their retimed actions and deviation curves
    made = []
    scene = context.scene
    frames = np.arange(avg_start, avg_start + reference.frames, dtype=np.float64)
    try:
        for (obj, take, comparison), page in zip(compared, pages):
            copy = obj.copy()
            copy.data = obj.data.copy()
            made += [copy.data, copy]
            copy.name = f"{obj.name}_compare"
            copy.data.name = copy.name
            bake.link_beside(copy, obj, scene)
            copy.matrix_world = avg.matrix_world.copy()
            # for every average frame, the scene frame of the take aligned to it
            take_frames = take[1] + np.asarray(comparison.take_time_s, dtype=np.float64) * fps
            action = retimed_action(obj, frames, take_frames, f"{obj.name}_vs_{avg.name}")
            made.append(action)
            action_compat.assign(copy, action, action_compat.slot_identifier(obj))
            key_deviations(copy, action, frames, comparison, options.threshold_spreads)
            for name in comparison.flagged_bones:  # pose bone colours: the copy's own
                copy.pose.bones[name].color.palette = FLAGGED_PALETTE
            copy.data.show_bone_colors = True
            copy[COMPARE_TAG] = json.dumps({"take": obj.name, "average": avg.name, "page": str(page),
                                            "flagged": list(comparison.flagged_bones)})
    except BaseException:
        bake.remove_created(reversed(made))
        raise
    copies = [item for item in made if isinstance(item, bpy.types.Object)]

    bake.select_only(context, copies + [avg], avg)
    context.view_layer.update()

    settings, last = scene.average_actions_compare, compared[-1][2]
    settings.last_comparison = str(pages[-1])
    settings.last_take = last.take
    settings.last_flagged = ", ".join(last.flagged_bones)
    return [(obj, c, comparison, page) for (obj, _t, comparison), c, page in zip(compared, copies, pages)]


class ANIM_OT_average_actions_compare(bpy.types.Operator):
    """Compare the selected takes with the selected average: where, when and by how much each
    bone leaves the range its takes span (a retimed copy with deviation curves, and a page)"""
    bl_idname = "anim.average_actions_compare"
    bl_label = "Compare Take"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return context.scene is not None and report_ui.poll_reason(cls, (problem(context) or ("", ""))[1])

    def execute(self, context):
        try:
            options = context.scene.average_actions_compare.to_options().validated()
            report_dir = context.scene.average_actions.report_dir
            done = compare_selected(context, options, report_dir)
        except (InputError, OptionError, reference_store.ReferenceMissing, ValueError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        except OSError as exc:
            self.report({"ERROR"}, f"The comparison could not be written: {exc}")
            return {"CANCELLED"}
        for _obj, _copy, comparison, _page in done:
            flagged = comparison.flagged_bones
            shown = ", ".join(flagged[:5]) + (f" and {len(flagged) - 5} more" if len(flagged) > 5 else "")
            self.report({"INFO"}, f"{comparison.take}: {len(flagged)} bone{'s' if len(flagged) != 1 else ''} "
                                  f"flagged ({shown})" if flagged else
                                  f"{comparison.take}: every bone within the normal range")
        self.report({"INFO"}, f"Compared {len(done)} take{'s' if len(done) != 1 else ''}; "
                              f"the page is {done[-1][3]}")
        return {"FINISHED"}


class ANIM_OT_average_actions_open_comparison(report_ui.OpenOperator, bpy.types.Operator):
    """Open the last comparison's page (compare.html) in the web browser"""
    bl_idname = "anim.average_actions_open_comparison"
    bl_label = "Open Comparison"
    what, panel = "comparison", "Compare"
    none_yet = "No comparison yet: run Compare Take first"
    again = "run Compare Take again"

    @classmethod
    def path(cls, context):
        settings = context.scene.average_actions_compare
        return Path(settings.last_comparison) if settings.last_comparison else None


CLASSES = (ANIM_OT_average_actions_compare, ANIM_OT_average_actions_open_comparison)
