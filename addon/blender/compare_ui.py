""""Compare Take" and "Open Comparison": hold new takes against an averaged armature.

With the average (an armature made by Average Actions, which keeps its reference, see
``reference_store``) and one or more other armatures with actions selected, Compare Take reads
every take's action, compares it with :func:`addon.core.compare.compare_take` (the settings of
``scene.average_actions_compare``) and, per take:

- writes ``compare.json`` and ``compare.html`` into the report folder
  (``<report folder>/<take>_vs_<average>``) and remembers the page for Open Comparison;
- adds ``<take>_compare``: a copy of the take (its own copy of the armature data) at the
  average's place, playing a retimed copy of the take's action in step with the average (for
  every average frame, the take frame aligned to it); its flagged bones are coloured
  (:data:`FLAGGED_PALETTE`, apart from the average's own colour); and its object properties
  ``dev_<bone>`` (spreads of the reference takes) and ``deg_<bone>`` (degrees from the
  average) are keyed on every frame, so the Graph Editor shows when each bone leaves the
  normal range (above the Spreads setting, keyed as the flat curve ``dev_threshold``).

Everything is checked and computed before anything is added; bad input is one line and
nothing changes; Ctrl+Z removes what was made. The take's own objects and actions are never
modified. The comparison is quick (one alignment per take), so the operator runs in one go.
"""
import json
from pathlib import Path

import bpy
import numpy as np

from .. import artifacts
from ..core.compare import compare_take
from ..core.options import CompareOptions, OptionError, settings_of
from . import action_compat, bake, read_actions, reference_store, report_ui, run
from .read_actions import InputError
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


def is_comparison(obj) -> bool:
    """True for a copy made by Compare Take (never taken as a take to compare)."""
    return obj is not None and COMPARE_TAG in obj.keys()


def selected_average(context):
    """``(average, reason)``: the active object when it is an average, else the one selected
    average; ``None`` and why (short, long) when there is none or more than one."""
    active = context.view_layer.objects.active
    if run.is_result(active):
        return active, None
    found = [o for o in context.selected_objects if run.is_result(o)]
    if len(found) == 1:
        return found[0], None
    if not found:
        return None, (HINT_AVERAGE, "Select the average (an armature made by Average Actions) "
                                    "and the takes to compare with it")
    names = ", ".join(f"'{o.name}'" for o in sorted(found, key=lambda o: o.name))
    return None, (HINT_ONE_AVERAGE, f"Several averages are selected ({names}): make the one to "
                                    "compare with active")


def selected_takes(context):
    """The selected armatures to compare, by name (active first): no averages, no copies made
    by Compare Take."""
    objs = [o for o in context.selected_objects if not run.is_result(o) and not is_comparison(o)]
    active = context.view_layer.objects.active
    return read_actions.ordered_armatures(objs, None if run.is_result(active) else active)


def problem(context):
    """``(short, long)`` why Compare Take cannot run, or None when it can."""
    if getattr(context, "mode", "OBJECT") != "OBJECT":
        return HINT_MODE, "Switch to Object Mode"
    avg, reason = selected_average(context)
    if avg is None:
        return reason
    if not reference_store.has_reference(avg):
        return HINT_NO_REFERENCE, f"{avg.name} has no reference: make it with Average Actions"
    if not selected_takes(context):
        return HINT_TAKE, (f"Select one or more takes (armatures with actions) beside "
                           f"'{avg.name}' to compare with it")
    return None


def _names(items):
    return ", ".join(f"'{n}'" for n in items)


def read_take(obj, reference, average_name, fps):
    """``(quats (T, B, 4), first frame)`` of ``obj``'s action (pose-bone rotations), bones by
    name against the reference's. InputError naming the armature, action or bones when it
    cannot be compared."""
    action = action_compat.active_action(obj)
    if action is None:
        raise InputError(f"Armature '{obj.name}' has no active action")
    if action_compat.keyframe_count(obj) == 0:
        raise InputError(f"Action '{action.name}' of armature '{obj.name}' has no keyframes")
    missing = [n for n in reference.bone_names if n not in obj.pose.bones]
    if missing:
        shown = _names(missing[:8]) + (f" and {len(missing) - 8} more" if len(missing) > 8 else "")
        raise InputError(f"Armature '{obj.name}' lacks {shown} (bones of '{average_name}')")
    quats, start = read_actions.pose_rotations(obj, list(reference.bone_names), fps)
    if not np.all(np.isfinite(quats)):
        raise InputError(f"Non-finite rotations in '{obj.name}'")
    if quats.shape[0] < 2:
        raise InputError(f"Action '{action.name}' of armature '{obj.name}' has only one frame")
    return quats, start


def aligned_take_frames(comparison, frame_start: float, fps: float) -> np.ndarray:
    """For every average frame, the scene frame of the take aligned to it (fractional):
    ``frame_start + take_time_s * fps`` (``fps`` the scene's)."""
    return float(frame_start) + np.asarray(comparison.take_time_s, dtype=np.float64) * float(fps)


def _prop_path(key: str) -> str:
    return f'["{bpy.utils.escape_identifier(key)}"]'


def key_deviations(obj, action, frames, comparison, threshold) -> list:
    """Key ``dev_<bone>`` (spreads) and ``deg_<bone>`` (degrees) on ``obj`` on ``frames``;
    returns the keys made."""
    keys = [THRESHOLD_PROP]
    obj[THRESHOLD_PROP] = float(threshold)
    # a flat line beside the dev_ curves in the Graph Editor
    bake.write_fcurve(action, obj, _prop_path(THRESHOLD_PROP), 0, [frames[0], frames[-1]],
                      [float(threshold)] * 2, DEV_GROUP)
    for b, bone in enumerate(comparison.bones):
        for key, values, group, unit in (
                (f"dev_{bone}", comparison.spreads[:, b], DEV_GROUP, "spreads of the reference takes"),
                (f"deg_{bone}", comparison.deviation_deg[:, b], DEG_GROUP, "degrees from the average")):
            obj[key] = float(values[0])
            try:
                obj.id_properties_ui(key).update(description=f"{bone}: {unit} (keyed per frame)")
            except (AttributeError, TypeError):
                pass
            bake.write_fcurve(action, obj, _prop_path(key), 0, frames, np.asarray(values, np.float64), group)
            keys.append(key)
    return keys


def colour_flagged(obj, flagged) -> None:
    """Give the flagged bones of ``obj`` their own colour (pose bone colours, per object)."""
    for name in flagged:
        pb = obj.pose.bones.get(name)
        color = getattr(pb, "color", None) if pb is not None else None
        if color is not None:
            color.palette = FLAGGED_PALETTE
    if hasattr(obj.data, "show_bone_colors"):
        obj.data.show_bone_colors = True


def summary_text(comparison) -> str:
    flagged = comparison.flagged_bones
    if not flagged:
        return f"{comparison.take}: every bone within the normal range"
    shown = ", ".join(flagged[:5]) + (f" and {len(flagged) - 5} more" if len(flagged) > 5 else "")
    return f"{comparison.take}: {len(flagged)} bone{'s' if len(flagged) != 1 else ''} flagged ({shown})"


def compare_selected(context, options: CompareOptions, report_dir: str):
    """Compare every selected take with the selected average.

    Returns ``[(take object, copy, Comparison, page)]``. Raises InputError, OptionError,
    ``reference_store.ReferenceMissing``, ValueError (the core's checks) or OSError (the report
    folder) before anything is added to the file; a failure while adding removes what was
    added.
    """
    avg, reason = selected_average(context)
    if avg is None:
        raise InputError(reason[1])
    takes = selected_takes(context)
    if not takes:
        raise InputError(f"Select one or more takes (armatures with actions) beside '{avg.name}'")
    reference = reference_store.load(avg)
    fps = reference_store.scene_fps(context.scene)
    avg_action = action_compat.active_action(avg)
    avg_start = (read_actions.frame_range(avg_action)[0] if avg_action is not None
                 else context.scene.frame_start)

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
    pages = []
    for obj, _take, comparison in compared:
        folder = run.report_folder(report_dir, f"{obj.name}_vs_{avg.name}")
        written = artifacts.write_comparison(folder, comparison, reference)
        pages.append(Path(written["page"]))

    # 3. the copies, their retimed actions and deviation curves
    made = []
    scene = context.scene
    frames = np.arange(avg_start, avg_start + reference.frames, dtype=np.float64)
    try:
        for (obj, take, comparison), page in zip(compared, pages):
            copy = obj.copy()
            copy.data = obj.data.copy()
            made.append(("armature", copy.data))
            copy.name = f"{obj.name}_compare"
            copy.data.name = copy.name
            made.append(("object", copy))
            bake._link(copy, obj, scene)
            copy.matrix_world = avg.matrix_world.copy()
            take_frames = aligned_take_frames(comparison, take[1], fps)  # seconds -> scene frames
            action = retimed_action(obj, frames, take_frames, f"{obj.name}_vs_{avg.name}")
            ident = action_compat.slot_identifier(obj)
            made.append(("action", action))
            action_compat.assign(copy, action, ident)
            key_deviations(copy, action, frames, comparison, options.threshold_spreads)
            colour_flagged(copy, comparison.flagged_bones)
            copy[COMPARE_TAG] = json.dumps({"take": obj.name, "average": avg.name, "page": str(page),
                                            "flagged": list(comparison.flagged_bones)})
    except BaseException:
        for kind, item in reversed(made):
            try:
                coll = {"object": bpy.data.objects, "action": bpy.data.actions,
                        "armature": bpy.data.armatures}[kind]
                coll.remove(item)
            except (ReferenceError, RuntimeError):
                pass
        raise
    copies = [item for kind, item in made if kind == "object"]

    for o in list(context.selected_objects):
        o.select_set(False)
    for c in copies:
        c.select_set(True)
    avg.select_set(True)
    context.view_layer.objects.active = avg
    context.view_layer.update()

    settings = getattr(scene, "average_actions_compare", None)
    if settings is not None:
        last = compared[-1][2]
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
        if context.scene is None:
            return False
        reason = problem(context)
        if reason:
            cls.poll_message_set(reason[1])
            return False
        return True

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
            self.report({"INFO"}, summary_text(comparison))
        self.report({"INFO"}, f"Compared {len(done)} take{'s' if len(done) != 1 else ''}; "
                              f"the page is {done[-1][3]}")
        return {"FINISHED"}


def _last_comparison(context):
    settings = getattr(context.scene, "average_actions_compare", None)
    return Path(settings.last_comparison) if settings is not None and settings.last_comparison else None


class ANIM_OT_average_actions_open_comparison(bpy.types.Operator):
    """Open the last comparison's page (compare.html) in the web browser"""
    bl_idname = "anim.average_actions_open_comparison"
    bl_label = "Open Comparison"
    bl_options = {"REGISTER"}

    @classmethod
    def poll(cls, context):
        if _last_comparison(context) is None:
            cls.poll_message_set("No comparison yet: run Compare Take first")
            return False
        return True

    def execute(self, context):
        page = _last_comparison(context)
        if not page.is_file():
            self.report({"ERROR"}, f"The comparison {page} no longer exists; run Compare Take again")
            return {"CANCELLED"}
        if not report_ui.open_url(page.resolve().as_uri()):
            self.report({"ERROR"}, f"No web browser could be asked to open the comparison; it is "
                                   f"{page} (copy the path from the Compare panel)")
            return {"CANCELLED"}
        self.report({"INFO"}, f"Asked the system to open {page} in the browser")
        return {"FINISHED"}


# ---------------------------------------------------------------------------------------------
# The panel's part (drawn by panel.VIEW3D_PT_average_actions_compare)

WRAP_CHARS = 32


def result_lines(settings) -> list:
    """``[(text, icon)]`` of the last comparison as the panel shows it."""
    import textwrap
    if not settings.last_comparison:
        return []
    lines = [(settings.last_take or Path(settings.last_comparison).parent.name, "CHECKMARK")]
    if not settings.last_flagged:
        lines.append(("No bone out of range", "NONE"))
        return lines
    flagged = settings.last_flagged.split(", ")
    text = f"Flagged: {', '.join(flagged)}"
    parts = textwrap.wrap(text, WRAP_CHARS, break_long_words=True)
    if len(parts) > 4:
        parts = parts[:4]
        parts[-1] = parts[-1][:WRAP_CHARS - 3].rstrip() + "..."
    lines += [(p, "ERROR" if k == 0 else "BLANK1") for k, p in enumerate(parts)]
    return lines


def draw_compare(layout, context):
    s = context.scene.average_actions_compare
    col = layout.column(align=True)
    col.use_property_split = True
    col.use_property_decorate = False
    for name, (st, _default, _kind) in settings_of(CompareOptions).items():
        if st.panel:
            col.prop(s, name)
    reason = problem(context)
    if reason:
        layout.label(text=reason[0], icon="INFO")
    row = layout.row()
    row.scale_y = 1.2
    row.operator(ANIM_OT_average_actions_compare.bl_idname, icon="GRAPH")
    lines = result_lines(s)
    if lines:
        box = layout.box()
        c = box.column(align=True)
        for text, icon in lines:
            c.label(text=text, icon=icon)
        box.prop(s, "comparison_path", text="", icon="FILE_BLEND")
        box.operator(ANIM_OT_average_actions_open_comparison.bl_idname, icon="URL")


CLASSES = (ANIM_OT_average_actions_compare, ANIM_OT_average_actions_open_comparison)
