"""Scene settings of Average Actions (``scene.average_actions``) and the last run's summary."""
import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty

MODES = (
    ("PER_BONE", "Per Bone", "Align and average every bone on its own time line", 0),
    ("WHOLE_BODY", "Whole Body", "Align all bones together on one time line", 1),
)
INITS = (
    ("MEDOID", "Medoid", "Start from the take closest to all others", 0),
    ("LONGEST", "Longest", "Start from the longest take", 1),
    ("FIRST", "First", "Start from the first take (the active armature)", 2),
    ("RANDOM", "Random", "Start from a random take (see Seed)", 3),
)
COSTS = (
    ("ABS", "1 - |q.p|", "Sign-invariant quaternion distance", 0),
    ("DOT", "1 - q.p", "The paper's literal cost (sign-sensitive)", 1),
)
SCHEDULES = (
    ("PLAIN", "Plain", "The paper's DBA: every iteration aligns to the takes themselves", 0),
    ("COARSE_TO_FINE", "Coarse to Fine",
     "Align to smoothed takes for the first 45 % of the iterations, then to the takes "
     "(can reach lower costs, not on every motion)", 1),
)
CORE_MODE = {"PER_BONE": "per-bone", "WHOLE_BODY": "whole-body"}
CORE_SCHEDULE = {"COARSE_TO_FINE": "coarse-to-fine", "PLAIN": "plain"}


class AverageActionsSettings(bpy.types.PropertyGroup):
    mode: EnumProperty(name="Mode", items=MODES, default="PER_BONE",
                       description="Time alignment per bone or for the whole body")
    iterations: IntProperty(name="Iterations", default=100, min=1, max=10000,
                            description="Maximum number of averaging (DBA) iterations")
    tolerance: FloatProperty(name="Tolerance", default=1e-5, min=0.0, precision=6, step=0.001,
                             description="Stop when the relative cost change falls below this")
    window: IntProperty(name="Smoothing Window", default=10, min=0, max=1000,
                        description="Frames of the moving-average smoothing (0 or 1: none)")
    init: EnumProperty(name="Initial Average", items=INITS, default="MEDOID",
                       description="Which take the average starts from")
    seed: IntProperty(name="Seed", default=0, min=0, description="Seed for a random start")
    band: FloatProperty(name="Band", default=0.0, min=0.0, max=1.0, precision=3, step=1,
                        description="Sakoe-Chiba band of the time alignment as a fraction of the "
                                    "length, e.g. 0.1 (0: none)")
    cost: EnumProperty(name="Cost", items=COSTS, default="ABS",
                       description="Local cost of the time alignment")
    root_translation: BoolProperty(name="Root Translation", default=True,
                                   description="Average and key the root bone's location too")
    schedule: EnumProperty(name="Schedule", items=SCHEDULES, default="PLAIN",
                           description="How the averaging iterations are spent")
    report_dir: StringProperty(name="Report Folder", default="//average_actions", subtype="DIR_PATH",
                               description="Where each run writes report.html, metrics.json and "
                                           "distances.csv (// is the blend file's folder; an unsaved "
                                           "file uses the temporary folder)")
    last_report: StringProperty(name="Last Report", default="", subtype="FILE_PATH")

    # Progress of a running average (shown in the panel).
    running: BoolProperty(name="Running", default=False, options={"SKIP_SAVE"})
    progress: FloatProperty(name="Progress", default=0.0, min=0.0, max=100.0, subtype="PERCENTAGE",
                            options={"SKIP_SAVE"})
    progress_text: StringProperty(name="Progress Text", default="", options={"SKIP_SAVE"})

    # Summary of the last run.
    has_result: BoolProperty(name="Has Result", default=False)
    last_object: StringProperty(name="Result Object", default="")
    last_iterations: IntProperty(name="Iterations Run", default=0)
    last_converged: BoolProperty(name="Converged", default=False)
    last_mean_distance: FloatProperty(name="Mean Distance", default=0.0, precision=5)
    last_worst_bone: StringProperty(name="Worst Bone", default="")
    last_worst_distance: FloatProperty(name="Worst Bone Distance", default=0.0, precision=5)
    last_takes: IntProperty(name="Takes", default=0)
    last_frames: IntProperty(name="Frames", default=0)
    last_seconds: FloatProperty(name="Seconds", default=0.0, precision=2)
    last_warning: StringProperty(name="Warning", default="")

    def to_options(self, fps=None):
        """The settings as the ``options`` dict shared with the batch command."""
        return {
            "mode": CORE_MODE[self.mode],
            "iterations": int(self.iterations),
            "tolerance": float(self.tolerance),
            "window": int(self.window),
            "init": self.init.lower(),
            "seed": int(self.seed),
            "band": float(self.band) if self.band > 0 else None,
            "cost": self.cost.lower(),
            "fps": fps,
            "root_translation": bool(self.root_translation),
            "schedule": CORE_SCHEDULE[self.schedule],
            "report_dir": self.report_dir,
        }


CLASSES = (AverageActionsSettings,)


def register_props():
    bpy.types.Scene.average_actions = bpy.props.PointerProperty(type=AverageActionsSettings)


def unregister_props():
    if hasattr(bpy.types.Scene, "average_actions"):
        del bpy.types.Scene.average_actions
