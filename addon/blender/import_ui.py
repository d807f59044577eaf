""""Import Takes...": many BVH files at once, each as its own armature, ready to average.

One file browser (multi-select, or "Whole Folder" for every ``.bvh`` in the folder). Every file
is read with the core's BVH reader first (``addon.core.bvh.read_bvh``): a bad file gets one
line naming it (path, line, reason) and nothing is imported. Then Blender's own BVH importer
(``io_anim_bvh``, enabled when needed) imports each file, one frame per BVH frame, stood up the
way File > Import does; the new armatures are selected, the first one active (the lead take).
"""
import warnings
from pathlib import Path

import bpy
from bpy.props import BoolProperty, CollectionProperty, StringProperty
from bpy_extras.io_utils import ImportHelper

from ..core import bvh as core_bvh

FPS_PROP = "average_actions_fps"        # the file's frame rate, shown in the panel's rows
SOURCE_PROP = "average_actions_source"  # the file the take was imported from


def chosen_paths(directory: str, names, whole_folder: bool, filepath: str = "") -> list:
    """The files to import: every ``.bvh`` in ``directory`` (``whole_folder``), else the chosen
    ``names`` in ``directory`` (else ``filepath``), in the order chosen, without repeats."""
    folder = Path(directory) if directory else (Path(filepath).parent if filepath else None)
    if whole_folder:
        if folder is None or not folder.is_dir():
            return []
        return sorted((p for p in folder.iterdir() if p.suffix.lower() == ".bvh" and p.is_file()),
                      key=lambda p: p.name.lower())
    paths = [folder / n for n in names if n] if folder is not None else []
    if not paths and filepath and not Path(filepath).is_dir():
        paths = [Path(filepath)]
    seen, out = set(), []
    for p in paths:
        if p not in seen:
            seen.add(p)
            out.append(p)
    return out


def check_files(paths):
    """Read every file with the core's reader. Returns ``(ready, problems)``: ``ready`` is
    ``[(path, BvhData)]``, ``problems`` one line per bad file (path as given, line, reason)."""
    ready, problems = [], []
    for p in paths:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", core_bvh.BvhWarning)
                data = core_bvh.read_bvh(str(p))
        except core_bvh.BvhError as exc:
            problems.append(str(exc))
            continue
        except OSError as exc:
            problems.append(f"{p}: {exc.strerror or exc}")
            continue
        ready.append((p, data))
    return ready, problems


def enable_bvh_io():
    """Make sure Blender's bundled BVH importer (``io_anim_bvh``) is enabled."""
    try:
        bpy.ops.import_anim.bvh.get_rna_type()
        return
    except (AttributeError, KeyError):
        pass
    import addon_utils
    addon_utils.enable("io_anim_bvh", default_set=True)
    try:
        bpy.ops.import_anim.bvh.get_rna_type()
    except (AttributeError, KeyError):
        raise RuntimeError("Blender's BVH add-on (io_anim_bvh) could not be enabled") from None


def import_take(path, name):
    """Import one BVH with Blender's importer, standing it up the way File > Import does
    (Y up, -Z forward), one frame per BVH frame from frame 1; returns the new armature."""
    before = set(bpy.data.objects)
    bpy.ops.import_anim.bvh(filepath=str(path), rotate_mode="NATIVE", use_fps_scale=False,
                            update_scene_fps=False, update_scene_duration=False, frame_start=1,
                            axis_forward="-Z", axis_up="Y")
    new = [o for o in bpy.data.objects if o not in before and o.type == "ARMATURE"]
    if len(new) != 1:
        raise RuntimeError(f"the importer made {len(new)} armatures")
    obj = new[0]
    obj.name = name
    if obj.animation_data and obj.animation_data.action:
        obj.animation_data.action.name = name
    return obj


def _remove(objs):
    for obj in objs:
        data = obj.data
        action = obj.animation_data.action if obj.animation_data else None
        bpy.data.objects.remove(obj)
        if data is not None and data.users == 0:
            bpy.data.armatures.remove(data)
        if action is not None and action.users == 0:
            bpy.data.actions.remove(action)


def import_takes(context, paths):
    """Check then import ``paths``; returns ``(objects, problems)``. With any problem nothing is
    imported and ``objects`` is empty."""
    ready, problems = check_files(paths)
    if problems:
        n = len(problems)
        tail = ("nothing was imported" if n == 1
                else f"{n} of {len(paths)} files cannot be read, nothing was imported")
        return [], [f"{line} ({tail})" for line in problems]
    enable_bvh_io()
    made = []
    for path, data in ready:
        try:
            obj = import_take(path, Path(path).stem)
        except Exception as exc:  # the importer's own failure, after the core reader accepted it
            _remove(made)
            detail = " ".join(str(exc).split())[:200]
            return [], [f"{path}: Blender's BVH importer failed: {detail} (nothing was imported)"]
        obj[FPS_PROP] = float(data.fps)
        obj[SOURCE_PROP] = str(path)
        made.append(obj)
    for o in list(context.selected_objects):
        o.select_set(False)
    for obj in made:
        obj.select_set(True)
    context.view_layer.objects.active = made[0]
    scene = context.scene
    longest = max(d.n_frames for _p, d in ready)
    scene.frame_end = max(scene.frame_end, scene.frame_start + longest - 1)
    return made, []


class ANIM_OT_average_actions_import_takes(bpy.types.Operator, ImportHelper):
    """Import several BVH files at once, each as its own armature (the takes to average)"""
    bl_idname = "anim.average_actions_import_takes"
    bl_label = "Import Takes..."
    bl_options = {"REGISTER", "UNDO"}

    filename_ext = ".bvh"
    filter_glob: StringProperty(default="*.bvh", options={"HIDDEN"})
    files: CollectionProperty(type=bpy.types.OperatorFileListElement,
                              options={"HIDDEN", "SKIP_SAVE"})
    directory: StringProperty(subtype="DIR_PATH", options={"HIDDEN", "SKIP_SAVE"})
    whole_folder: BoolProperty(
        name="Whole Folder", default=False,
        description="Import every .bvh file in the folder, not only the selected ones")

    @classmethod
    def poll(cls, context):
        if context.mode != "OBJECT":
            cls.poll_message_set("Switch to Object Mode")
            return False
        return context.scene is not None

    def draw(self, context):
        self.layout.prop(self, "whole_folder")

    def execute(self, context):
        paths = chosen_paths(self.directory, [f.name for f in self.files], self.whole_folder,
                             self.filepath)
        if not paths:
            where = self.directory or self.filepath or "the chosen folder"
            self.report({"ERROR"}, f"No .bvh files chosen in {where}")
            return {"CANCELLED"}
        try:
            made, problems = import_takes(context, paths)
        except RuntimeError as exc:  # the BVH add-on cannot be enabled
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        for line in problems:
            self.report({"ERROR"}, line)
        if problems:
            return {"CANCELLED"}
        self.report({"INFO"}, f"Imported {len(made)} takes; '{made[0].name}' leads")
        return {"FINISHED"}


CLASSES = (ANIM_OT_average_actions_import_takes,)
