"""Scene settings of Average Actions (``scene.average_actions`` and its render and compare
siblings), built from the core's options: each :class:`~addon.core.options.Setting` shown in
the panel becomes a Blender property (enum items from its choices, bounds from its range, the
tooltip from its help and unit), so the panel, the command line and the core agree.
"""
import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty

from ..core.options import AverageOptions, CompareOptions, RenderOptions, settings_of


def make_property(s, default, kind):
    """A ``bpy.props`` property for one :class:`Setting`, its tooltip the help text, its unit
    and what 0 means."""
    kind = (kind if isinstance(kind, str) else getattr(kind, "__name__", str(kind))).replace("| None", "").strip()
    desc = s.help[:1].upper() + s.help[1:]
    if s.unit and s.unit not in desc:
        desc += f" ({s.unit})"
    if s.optional and s.none_label:
        desc += f". 0: {s.none_label}"
    if s.choices:
        items = tuple((v, label, d, i) for i, (v, label, d) in enumerate(s.choices))
        return EnumProperty(name=s.label, items=items, default=default, description=desc)
    if kind == "bool":
        return BoolProperty(name=s.label, default=bool(default), description=desc)
    number = float if kind == "float" else int
    kw = {k: number(v) for k, v in (("min", s.minimum), ("max", s.maximum)) if v is not None}
    if kind == "int":
        return IntProperty(name=s.label, default=int(default or 0), description=desc, **kw)
    return FloatProperty(name=s.label, default=float(default or 0.0), description=desc,
                         precision=6 if (default or 0) and abs(default) < 1e-3 else 3,
                         step=1, **kw)


def _annotations(options_cls):
    return {name: make_property(s, default, kind)
            for name, (s, default, kind) in settings_of(options_cls).items() if s.panel}


def options_from(group, options_cls, **fixed):
    """The options object of a property group (0 stands for None where a setting allows None)."""
    values = {}
    for name, (s, _default, _kind) in settings_of(options_cls).items():
        if not s.panel:
            continue
        v = getattr(group, name)
        if isinstance(v, float):
            v = float(f"{v:.7g}")  # Blender stores floats in single precision
        if s.optional and not s.choices and v == 0:
            v = None
        values[name] = v
    values.update(fixed)
    return options_cls.from_mapping(values)


class AverageActionsSettings(bpy.types.PropertyGroup):
    __annotations__ = {
        **_annotations(AverageOptions),
        "report_dir": StringProperty(
            name="Report Folder", default="//average_actions", subtype="DIR_PATH",
            description="Where each run writes report.html, metrics.json and distances.csv, in a "
                        "sub-folder named after the result (// is the blend file's folder; an "
                        "unsaved file uses the system's temporary folder)"),
        "last_report": StringProperty(name="Last Report", default="", subtype="FILE_PATH"),
        # read-only copy of last_report for the panel: the path can be copied (Ctrl+C) but
        # not edited by mistake
        "report_path": StringProperty(
            name="Report", get=lambda self: self.last_report,
            description="The last run's report page. Hover and press Ctrl+C to copy the path"),
        "take_index": IntProperty(name="Take", default=0, options={"SKIP_SAVE"}),
        "takes_after_run": EnumProperty(
            name="Takes After a Run", default="KEEP",
            items=(("KEEP", "Keep Shown", "Leave the takes shown beside the average", 0),
                   ("HIDE", "Hide", "Hide the takes so the average stands alone (Show Takes "
                                    "brings them back)", 1),
                   ("LINE_UP", "Line Up", "Place the takes side by side beside the average "
                                          "(only the objects move; Ctrl+Z puts them back)", 2)),
            description="What happens to the takes once the average is made"),
        # Summary of the last run.
        "has_result": BoolProperty(name="Has Result", default=False),
        "last_object": StringProperty(name="Result Object", default=""),
        "last_iterations": IntProperty(name="Iterations Run", default=0),
        "last_converged": BoolProperty(name="Converged", default=False),
        "last_mean_distance": FloatProperty(name="Mean Distance", default=0.0, precision=6),
        "last_worst_bone": StringProperty(name="Worst Bone", default=""),
        "last_worst_distance": FloatProperty(name="Worst Bone Distance", default=0.0, precision=6),
        "last_mean_degrees": FloatProperty(name="Mean Deviation", default=0.0, precision=2),
        "last_worst_degrees": FloatProperty(name="Worst Bone Deviation", default=0.0, precision=2),
        "last_takes": IntProperty(name="Takes", default=0),
        "last_frames": IntProperty(name="Frames", default=0),
        "last_warning": StringProperty(name="Warning", default=""),
    }

    def to_options(self, fps=None) -> AverageOptions:
        return options_from(self, AverageOptions, fps=fps)


class AverageActionsRenderSettings(bpy.types.PropertyGroup):
    __annotations__ = {
        **_annotations(RenderOptions),
        "frames": StringProperty(
            name="Frames", default="",
            description="Kick frames to render, e.g. '1, 40-62, 80' (empty: where the motion peaks)"),
        "output_dir": StringProperty(
            name="Output", default="//average_actions", subtype="DIR_PATH",
            description="Folder for the renders (they go in its renders/ folder)"),
        "running": StringProperty(name="Running", default="", options={"SKIP_SAVE"}),
        "progress": IntProperty(name="Progress", default=0, min=0, max=100, subtype="PERCENTAGE",
                                options={"SKIP_SAVE"}),
        "last_output": StringProperty(name="Last Output", default="", options={"SKIP_SAVE"}),
    }

    def to_options(self) -> RenderOptions:
        return options_from(self, RenderOptions)


class AverageActionsCompareSettings(bpy.types.PropertyGroup):
    __annotations__ = {
        **_annotations(CompareOptions),
        "last_comparison": StringProperty(name="Last Comparison", default="", subtype="FILE_PATH"),
        "comparison_path": StringProperty(
            name="Comparison", get=lambda self: self.last_comparison,
            description="The last comparison's page. Hover and press Ctrl+C to copy the path"),
        "last_take": StringProperty(name="Compared Take", default=""),
        "last_flagged": StringProperty(name="Flagged Bones", default=""),
    }

    def to_options(self) -> CompareOptions:
        return options_from(self, CompareOptions)


CLASSES = (AverageActionsSettings, AverageActionsRenderSettings, AverageActionsCompareSettings)


def register():
    bpy.types.Object.average_actions_use = BoolProperty(
        name="Use", default=True, description="Average this take (off: leave it out, as --exclude does)")
    # declared so the Custom Properties panel leaves the long text out (reference_store.PROP)
    bpy.types.Object.average_actions_reference = StringProperty(
        name="Average Reference", default="", options={"HIDDEN"},
        description="The average and its takes' spread, for Compare Take (base64 of reference.npz)")
    bpy.types.Scene.average_actions = bpy.props.PointerProperty(type=AverageActionsSettings)
    bpy.types.Scene.average_actions_render = bpy.props.PointerProperty(type=AverageActionsRenderSettings)
    bpy.types.Scene.average_actions_compare = bpy.props.PointerProperty(type=AverageActionsCompareSettings)


def unregister():
    for owner, name in ((bpy.types.Object, "average_actions_use"), (bpy.types.Object, "average_actions_reference"),
                        (bpy.types.Scene, "average_actions_compare"),
                        (bpy.types.Scene, "average_actions_render"), (bpy.types.Scene, "average_actions")):
        if hasattr(owner, name):
            delattr(owner, name)
