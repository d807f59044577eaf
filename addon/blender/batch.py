"""Headless batch runs inside Blender: import BVH takes, average them with the same code path as
the button, and write ``average.blend``, ``average.bvh`` and ``metrics.json``.

Called by ``addon/cli.py`` when ``bpy`` is importable (the only way in; this module never
imports the command line)::

    run_batch(inputs, out_dir, options, render=None, ...) -> int   # an exit status
"""
import json
import os
import re
import shutil
import sys
from pathlib import Path

import bpy

from .. import artifacts
from ..core import bvh as core_bvh
from ..core.options import AverageOptions, RenderOptions
from . import run
from .read_actions import InputError

# The importer bakes an axis conversion into the bones, which would change the exported
# average.bvh: import without one, so that bones, actions and average.bvh keep the takes' own
# axes, then stand the armature objects up the way File > Import does by default (BVH worlds
# are Y up, -Z forward). Blender's BVH exporter ignores the object's transform.
AXIS = {"axis_forward": "Y", "axis_up": "Z"}
VIEW_AXES = {"from_forward": "-Z", "from_up": "Y"}
_FRAME_TIME = re.compile(r"^(\s*Frame\s+Time\s*:\s*)(\S+)(.*)$", re.IGNORECASE | re.MULTILINE)


def render_outputs(outcome, objects, out_dir, blend, kinds, frames, ro: RenderOptions):
    """Render the kinds asked for with ``--render``; ``(exit status, image paths)``."""
    from . import render
    try:
        manifest = render.render(
            out_dir, kinds=tuple(kinds), frames=frames, resolution=ro.resolution,
            engine=ro.engine, samples=ro.samples or None, layout=ro.layout,
            frame_step=ro.frame_step, average_obj=outcome.object, take_objs=objects,
            paths=outcome.result.paths, take_lengths=outcome.result.take_lengths,
            blend_path=str(blend))
    except render.RenderError as exc:
        log(f"error: rendering failed: {exc}")
        return 3, None
    images = []
    for kind in ("kick-frames", "turntable"):
        part = manifest.get(kind) or {}
        sheet = part.get("contact_sheet")
        if sheet:
            images.append(str(sheet))
        elif part.get("files"):
            images.append(str(part["files"][0]))
    return 0, images or None


def log(msg):
    print(f"[average-actions] {msg}", file=sys.stderr, flush=True)


def enable_bvh_io():
    """Make sure Blender's bundled BVH importer/exporter (``io_anim_bvh``) is enabled."""
    if hasattr(bpy.ops.import_anim, "bvh") and _op_exists("import_anim.bvh"):
        return
    import addon_utils
    addon_utils.enable("io_anim_bvh", default_set=True)
    if not _op_exists("import_anim.bvh"):
        raise RuntimeError("Blender's BVH add-on (io_anim_bvh) could not be enabled")


def _op_exists(idname):
    mod, name = idname.split(".")
    try:
        getattr(getattr(bpy.ops, mod), name).get_rna_type()
        return True
    except (AttributeError, KeyError):
        return False


def prepare_input(path, fps, tmp_dir):
    """Validate a BVH with the core's reader; return the path Blender should import: the file
    itself, or a fixed copy in ``tmp_dir`` when its frame time is missing, zero or not a number
    (``fps`` or 100 Hz is used then; the input file is never modified)."""
    data = core_bvh.read_bvh(str(path), fps=fps)
    if data.file_frame_time == data.frame_time:  # the file's own frame time is valid
        return Path(path), data
    rate = data.fps  # the reader's fallback: ``fps``, else 100 Hz
    log(f"{path}: Frame Time {data.file_frame_time} is not valid, using {rate:g} fps")
    with open(path, "r", encoding="utf-8", errors="replace") as fh:
        text = fh.read()
    fixed, n = _FRAME_TIME.subn(lambda m: f"{m.group(1)}{1.0 / rate:.8f}{m.group(3)}", text, count=1)
    if n == 0:
        raise core_bvh.BvhError(f"{path}: no 'Frame Time' line")
    out = Path(tmp_dir) / Path(path).name
    k = 1
    while out.exists():
        out = Path(tmp_dir) / f"{Path(path).stem}_{k}{Path(path).suffix}"
        k += 1
    out.write_text(fixed, encoding="utf-8")
    return out, data


def import_take(path, name, upright=True):
    """Import one BVH with Blender's importer; return the new armature object.

    ``upright``: turn the object from the BVH's Y-up world to Blender's Z up (object transform
    only; the bones and the action are the file's own)."""
    before = set(bpy.data.objects)
    bpy.ops.import_anim.bvh(filepath=str(path), rotate_mode="NATIVE", use_fps_scale=False,
                            update_scene_fps=False, update_scene_duration=False, frame_start=1,
                            **AXIS)
    new = [o for o in bpy.data.objects if o not in before and o.type == "ARMATURE"]
    if len(new) != 1:
        raise RuntimeError(f"importing {path} made {len(new)} armatures")
    obj = new[0]
    obj.name = name
    if obj.animation_data and obj.animation_data.action:
        obj.animation_data.action.name = name
    if upright:
        from bpy_extras.io_utils import axis_conversion
        obj.matrix_world = axis_conversion(**VIEW_AXES).to_4x4() @ obj.matrix_world
    return obj


def _fresh_scene():
    """Start from an empty scene in background runs (never in an interactive session)."""
    if bpy.app.background:
        bpy.ops.wm.read_homefile(use_empty=True)


def export_bvh(obj, path, scene):
    for o in list(bpy.context.selected_objects):
        o.select_set(False)
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.export_anim.bvh(filepath=str(path), check_existing=False, frame_start=scene.frame_start,
                            frame_end=scene.frame_end, rotate_mode="NATIVE",
                            root_transform_only=True)


def run_batch(inputs, out_dir, options: AverageOptions | None = None, *, render=None, frames=None,
              render_options: RenderOptions | None = None, progress=None, quiet=False):
    """Average the BVH files ``inputs`` into ``out_dir`` (a folder, or an already checked
    :class:`addon.outputs.OutputSet`); return a process exit code.

    Everything is written into the set's staging folder and moved into place at the end, so an
    error or an interruption leaves the output folder as it was (temporary copies of inputs
    live in the staging folder too and go with it)."""
    from ..inputs import InputFilesError, collect_inputs
    from ..outputs import OutputError, OutputSet

    options = (options or AverageOptions()).validated()
    render_options = render_options or RenderOptions()
    try:
        inputs = collect_inputs(inputs)
        out = out_dir if isinstance(out_dir, OutputSet) else OutputSet(out_dir, inputs)
        out.check()
    except (InputFilesError, OutputError) as exc:
        log(f"error: {exc}")
        return 2
    with out:
        tmp = out.staging / ".inputs"
        tmp.mkdir()
        fps = options.fps
        prepared = []
        for p in inputs:
            try:
                prepared.append(prepare_input(p, fps, tmp))
            except (core_bvh.BvhError, ValueError, OSError) as exc:
                log(f"error: cannot read {p}: {exc}")
                return 2
        fps = prepared[0][1].fps
        options = options.replace(fps=fps)

        _fresh_scene()
        enable_bvh_io()
        scene = bpy.context.scene
        scene.render.fps = max(1, min(1000, int(round(fps))))
        scene.render.fps_base = scene.render.fps / fps

        objects = []
        used = set()
        for src, (path, _data) in zip(inputs, prepared):
            name = src.stem
            while name in used:
                name += "_"
            used.add(name)
            try:
                objects.append(import_take(path, name))
            except Exception as exc:  # Blender's importer: one line naming the file
                log(f"error: {src}: Blender could not import it ({type(exc).__name__}: "
                    f"{str(exc).splitlines()[-1][:160] if str(exc) else 'no detail'})")
                return 2
        for o in objects:
            o.select_set(True)
        bpy.context.view_layer.objects.active = objects[0]

        try:
            outcome = run.run_average(bpy.context, objects, options, progress=progress)
        except InputError as exc:
            log(f"error: {exc}")
            return 2
        for w in outcome.warnings:
            log(f"warning: {w}")
        if not quiet:
            log(run.summary_text(outcome))

        shutil.rmtree(tmp, ignore_errors=True)
        staging = out.staging
        blend = staging / artifacts.AVERAGE_BLEND
        with out.writing():
            export_bvh(outcome.object, staging / artifacts.AVERAGE_BVH, scene)
            bpy.ops.wm.save_as_mainfile(filepath=str(blend), check_existing=False, copy=True)
        status, images = 0, None
        if render:
            status, images = render_outputs(outcome, objects, staging, blend, render, frames,
                                            render_options)
        inputs_info = {"backend": "blender", "blender": bpy.app.version_string,
                       "inputs": [str(p) for p in inputs], "fps": fps,
                       "warnings": list(outcome.warnings)}
        with out.writing():
            artifacts.write_report_files(staging, outcome.result, inputs_info, images=images,
                                         orders=run.euler_orders(outcome.inputs))
        out.commit()
    log(f"wrote average.blend, average.bvh, metrics.json, distances.csv and report.html into {out.given}")
    return status
