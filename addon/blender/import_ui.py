""""Import Takes...": many BVH files, each its own armature built as the batch builds it; every
file is read first, and one bad file imports nothing."""
import warnings
from pathlib import Path

import bpy
import numpy as np
from bpy.props import BoolProperty, CollectionProperty, FloatProperty, StringProperty
from bpy_extras.io_utils import ImportHelper

from ..core import bvh as core_bvh
from .bake import remove_created, select_only
from .read_actions import FPS_PROP, KEYS_PROP, SOURCE_PROP, keys_digest, scene_fps
from .report_ui import poll_reason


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
    return list(dict.fromkeys(paths))


def check_files(paths):
    """Read every file with the core's reader. Returns ``(ready, problems, cautions)``: ``ready``
    is ``[(path, BvhData)]``, ``problems`` one line per bad file (path as given, line, reason),
    ``cautions`` the reader's warnings about the good ones (``Frame Time: 0.0``, ...)."""
    ready, problems, cautions = [], [], []
    for p in paths:
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", core_bvh.BvhWarning)
                data = core_bvh.read_bvh(str(p))
        except core_bvh.BvhError as exc:
            problems.append(str(exc))
        except OSError as exc:
            problems.append(f"{p}: {exc.strerror or exc}")
        else:
            ready.append((p, data))
            cautions += [str(w.message) for w in caught if issubclass(w.category, core_bvh.BvhWarning)]
    return ready, problems, cautions


def import_takes(context, paths, scale=0.0, warn=None):
    """``(objects, problems, note)``: ``paths`` checked, then imported (none on a problem);
    ``scale``: object scale (0: 0.01 for centimetre skeletons, else 1); ``warn`` gets the reader's
    warnings, one line each. A scene without other animation takes their rate and range, else
    they are keyed in scene time (``note``)."""
    from ..core.keys import centimetres
    from ..core.takes import take_from_bvh
    from ..core.timebase import nominal_rate
    from .build_armature import blender_name, scene_rate, take_armature

    ready, problems, cautions = check_files(paths)
    if problems:
        n = len(problems)
        tail = ("nothing was imported" if n == 1
                else f"{n} of {len(paths)} files cannot be read, nothing was imported")
        return [], [f"{line} ({tail})" for line in problems], ""
    scene = context.scene
    rates = [nominal_rate(d.fps) for _p, d in ready]
    own = not any(getattr(o.animation_data, "action", None) for o in scene.objects)
    if own:
        scene.render.fps, scene.render.fps_base = scene_rate(max(rates))
    fps = scene_fps(scene)
    made, used = [], {o.name for o in bpy.data.objects}
    for (path, data), rate in zip(ready, rates):
        try:
            obj = take_armature(data, blender_name(Path(path).stem, used), step=fps / rate)
        except Exception as exc:  # never a traceback: one line naming the file
            remove_created([item for o in made for item in (o, o.data, o.animation_data.action)])
            detail = " ".join(str(exc).split())[:200]
            return [], [f"{path}: Blender could not build its armature: {detail} (nothing was imported)"], ""
        used.add(obj.name)
        obj.scale = (scale or (0.01 if centimetres(take_from_bvh(data)) else 1.0),) * 3
        obj[FPS_PROP] = float(data.fps)
        obj[SOURCE_PROP] = str(path)
        obj[KEYS_PROP] = keys_digest(obj)
        made.append(obj)
    for line in cautions if warn is not None else ():
        warn(line)
    select_only(context, made, made[0])
    last = max(1 + (d.n_frames - 1) * fps / r for (_p, d), r in zip(ready, rates))
    if own:
        scene.frame_start, scene.frame_end = 1, int(np.ceil(last - 1e-6))
        note = f"scene set to {fps:g} fps, frames 1-{scene.frame_end}"
    else:
        scene.frame_end = max(scene.frame_end, int(np.ceil(last - 1e-6)))
        note = f"keyed at the scene's {fps:g} fps (the scene holds other animation)"
    context.view_layer.update()
    from .run import frame_in_view
    frame_in_view(context, made)
    return made, [], note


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
    scale: FloatProperty(
        name="Scale", default=0.0, min=0.0, soft_max=10.0,
        description="Object scale of the takes (the bones keep the file's units). 0: automatic, "
                    "0.01 for centimetre skeletons (feet more than 10 units from the hips)")

    @classmethod
    def poll(cls, context):
        return (poll_reason(cls, context.mode != "OBJECT" and "Switch to Object Mode")
                and context.scene is not None)

    def execute(self, context):
        paths = chosen_paths(self.directory, [f.name for f in self.files], self.whole_folder,
                             self.filepath)
        if not paths:
            where = self.directory or self.filepath or "the chosen folder"
            self.report({"ERROR"}, f"No .bvh files chosen in {where}")
            return {"CANCELLED"}
        made, problems, note = import_takes(context, paths, self.scale,
                                            warn=lambda line: self.report({"WARNING"}, line))
        for line in problems:
            self.report({"ERROR"}, line)
        if problems:
            return {"CANCELLED"}
        self.report({"INFO"}, f"Imported {len(made)} take{'' if len(made) == 1 else 's'}; "
                              f"'{made[0].name}' leads; {note}")
        return {"FINISHED"}


CLASSES = (ANIM_OT_average_actions_import_takes,)
