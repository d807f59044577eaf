"""Headless batch runs inside Blender (``cli.py`` with ``bpy``): averaged as the numpy path does,
written as ``average.blend``, ``average.bvh``, ``metrics.json`` and the report."""
import contextlib
import os
import sys

import bpy

from .. import artifacts
from ..core import bvh as core_bvh
from ..core.options import AverageOptions, RenderOptions
from ..core.takes import bvh_from_average
from ..file_run import average_read, read_checked
from ..frontend import log
from . import bake, reduce_keys, reference_store, run
from .build_armature import MAX_NAME_BYTES, blender_name, scene_rate, take_armature


@contextlib.contextmanager
def _silenced_stdout():
    """Standard output dropped inside, Blender's own lines too (``Info: Saved copy as ...``)."""
    import ctypes

    flush_c = getattr(ctypes.CDLL(None), "fflush", None) if os.name == "posix" else None
    sys.stdout.flush()
    if flush_c is not None:
        flush_c(None)  # Blender prints through C's buffered stdout
    kept, kept_py = os.dup(1), sys.stdout
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            sys.stdout = null  # where it goes through Python
            yield
    finally:
        if flush_c is not None:
            flush_c(None)
        sys.stdout = kept_py
        os.dup2(kept, 1)
        os.close(kept)


def render_outputs(average, result, objects, out_dir, blend, kinds, frames, ro: RenderOptions):
    """Render the kinds asked for with ``--render``; ``(exit status, image paths)``."""
    from . import render
    try:
        manifest = render.render(
            out_dir, kinds=tuple(kinds), frames=frames, resolution=ro.resolution,
            engine=ro.engine, samples=ro.samples or None, layout=ro.layout,
            frame_step=ro.frame_step, framing=ro.framing, average_obj=average, take_objs=objects,
            paths=result.paths, take_lengths=result.take_lengths, blend_path=str(blend))
    except render.RenderError as exc:
        log(f"error: rendering failed: {exc}")
        return 3, None
    images = []
    for part in (manifest.get(kind) or {} for kind in ("kick-frames", "turntable")):
        if part.get("contact_sheet") or part.get("files"):
            images.append(str(part.get("contact_sheet") or part["files"][0]))
    return 0, images or None


def run_batch(inputs, out_dir, options: AverageOptions | None = None, *, render=None, frames=None,
              render_options: RenderOptions | None = None, progress=None, quiet=False):
    """Average the BVH files ``inputs`` into ``out_dir`` (a folder or a checked
    :class:`addon.outputs.OutputSet`); the exit status. Everything is written into the set's
    staging folder and moved into place at the end (an error leaves the folder as it was)."""
    from ..inputs import InputFilesError, collect_inputs, label_stem, take_labels
    from ..outputs import OutputError, OutputSet

    options = options or AverageOptions()
    render_options = render_options or RenderOptions()
    try:
        inputs = collect_inputs(inputs)
        out = out_dir if isinstance(out_dir, OutputSet) else OutputSet(out_dir, inputs)
        out.check()
        datas, caught = read_checked(inputs, options.fps)
    except (core_bvh.BvhError, InputFilesError, OutputError) as exc:
        log(f"error: {exc}")
        return 2
    except (ValueError, OSError) as exc:
        log(f"error: cannot read {getattr(exc, 'filename', None) or 'an input'}: {exc}")
        return 2
    long_names = [n for n in datas[0].joint_names if len(n.encode("utf-8")) > MAX_NAME_BYTES]
    if long_names:
        shown = ", ".join(repr(n[:20] + "...") for n in long_names[:4])
        caught.append(f"{inputs[0]}: {len(long_names)} joint names are longer than Blender's "
                      f"{MAX_NAME_BYTES} bytes ({shown}); the bones and average.blend carry them "
                      f"shortened")
    labels = take_labels(inputs)
    # the numpy path's computation: takes from the reader's parse, prepared (pose frames, one
    # frame rate, headings), averaged with every joint's translation
    averaged = average_read(inputs, datas, caught, options, progress=progress, log=log)
    result, prep, fps = averaged.result, averaged.prep, averaged.prep.fps
    # what was averaged, as BVH data: the prepared takes and the average, on their own skeletons
    shown = [bvh_from_average(d, t.quats, positions=t.positions, fps=fps) for d, t in zip(datas, prep.takes)]
    average_data = artifacts.average_bvh(datas[0], result, fps=fps)

    with out:
        for line in out.recovered:  # what a killed run left, repaired
            log(line)
        if bpy.app.background:  # an empty scene (never in an interactive session)
            bpy.ops.wm.read_homefile(use_empty=True)
        scene = bpy.context.scene
        scene.render.fps, scene.render.fps_base = scene_rate(fps)

        objects = []
        used = {o.name for o in bpy.data.objects}
        for src, data, label in zip(inputs, shown, labels):
            name = blender_name(label_stem(label).replace("/", "_") or "take", used)
            used.add(name)
            try:
                objects.append(take_armature(data, name))
            except Exception as exc:  # one line naming the file, never a traceback
                last = str(exc).splitlines()[-1][:160] if str(exc).strip() else "no detail"
                log(f"error: {src}: Blender could not build its armature ({type(exc).__name__}: {last})")
                return 2
        name = blender_name(f"{objects[0].name}_average", used)
        average = take_armature(average_data, name)
        reduce_keys.apply(average, result, prep.takes[0], options)  # Keys: Reduced
        average[reference_store.RESULT_TAG] = 1
        bake.mark_average(average)
        if average.animation_data and average.animation_data.action:
            average.animation_data.action.name = name
        # the shown takes are the prepared ones: the paths are in their frames
        reference_store.remember_result(average, objects, result.paths, result.take_lengths)
        try:  # the reference Compare Take holds new takes against, saved in average.blend
            reference_store.store(average, result, fps, bones=list(average.data.bones))
        except ValueError as exc:
            averaged.warnings.append(f"no reference for Compare Take in average.blend: {exc}")
            log(f"warning: {averaged.warnings[-1]}")
        bake.select_only(bpy.context, objects + [average], average)
        scene.frame_start, scene.frame_end = 1, int(result.output.shape[0])
        if not quiet:
            s = run.figures(result)
            log(f"averaged {len(objects)} takes into '{name}' ({result.iterations} rounds, "
                f"{'converged' if result.converged else 'did not converge'}): mean deviation "
                f"{s.mean_degrees:.1f} deg, distance {s.mean_distance * 1e3:.3f}e-3; worst bone "
                f"{s.worst_bone} ({s.worst_degrees:.1f} deg)")

        staging = out.staging
        blend = staging / artifacts.AVERAGE_BLEND
        with out.writing():
            core_bvh.write_bvh(staging / artifacts.AVERAGE_BVH, average_data)
            artifacts.write_reference(staging, result, prep.takes[0])
            with _silenced_stdout() if quiet else contextlib.nullcontext():
                bpy.ops.wm.save_as_mainfile(filepath=str(blend), check_existing=False, copy=True)
        status, images = 0, None
        if render:
            status, images = render_outputs(average, result, objects, staging, blend, render, frames,
                                            render_options)
        inputs_info = {"backend": "blender", "blender": bpy.app.version_string,
                       "inputs": [str(p) for p in inputs], "fps": round(fps, 6),
                       "warnings": averaged.warnings}
        with out.writing():
            artifacts.write_report_files(staging, result, inputs_info, images=images,
                                         orders=prep.takes[0].orders)
        out.commit()
    log(f"wrote average.blend, average.bvh, metrics.json, distances.csv, report.html and "
        f"reference.npz into {out.given}")
    return status
