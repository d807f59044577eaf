"""The entry the batch command and the panel call: save the scene, render in a child."""
from __future__ import annotations

from pathlib import Path

from ...core.options import ENGINES, LAYOUTS, RenderOptions, settings_of
from .runner import KINDS, ChildRender, RenderError

DEFAULT_RESOLUTION = RenderOptions().resolution
FRAMINGS = settings_of(RenderOptions)["framing"][0].values


def _name(obj):
    return obj if isinstance(obj, str) else obj.name


def normalize_kinds(kinds) -> list[str]:
    if isinstance(kinds, str):
        kinds = [k for k in kinds.replace(" ", "").split(",") if k]
    out = []
    for k in kinds:
        k = k.replace("_", "-").lower()
        if k not in KINDS:
            raise RenderError(f"unknown render kind {k!r}; choose from {', '.join(KINDS)}")
        if k not in out:
            out.append(k)
    return out


def check_engine(engine: str) -> str:
    e = (engine or "WORKBENCH").upper()
    if e in ENGINES or e.startswith("BLENDER_"):
        return e
    raise RenderError(f"unknown render engine {engine!r}; choose from {', '.join(ENGINES)}",
                      engine=engine)


def build_job(kinds, *, frames=None, resolution=DEFAULT_RESOLUTION, engine="WORKBENCH", samples=None,
              layout="overlay", average_obj=None, take_objs=(), paths=None, take_lengths=None,
              frame_step=1, kick_ghosts=False, framing="auto", **extra) -> dict:
    if average_obj is None:
        raise RenderError("render needs the average's armature object (average_obj)")
    if layout not in LAYOUTS:
        raise RenderError(f"layout must be one of {', '.join(LAYOUTS)}, not {layout!r}")
    if framing not in FRAMINGS:
        raise RenderError(f"framing must be one of {', '.join(FRAMINGS)}, not {framing!r}")
    w, h = (int(v) for v in resolution)
    if w < 16 or h < 16:
        raise RenderError(f"resolution {w}x{h} is too small")
    job = {
        "kinds": normalize_kinds(kinds), "engine": check_engine(engine),
        "resolution": [w, h], "samples": None if samples is None else int(samples),
        "layout": layout, "average": _name(average_obj),
        "takes": [_name(o) for o in take_objs or ()],
        "paths": None if paths is None else [[[int(a), int(b)] for a, b in p] for p in paths],
        "take_lengths": None if take_lengths is None else [int(n) for n in take_lengths],
        "frames": None if frames is None else sorted({int(f) for f in frames}),
        "frame_step": int(frame_step), "kick_ghosts": bool(kick_ghosts), "framing": framing,
    }
    job.update(extra)
    return job


def save_scene_copy(out_dir) -> Path:
    """Save the current file as a copy under ``out_dir/renders`` (the open file is untouched)."""
    import bpy
    path = Path(out_dir).resolve() / "renders" / ".work" / "scene.blend"
    path.parent.mkdir(parents=True, exist_ok=True)
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True, check_existing=False,
                                compress=False, relative_remap=False)
    return path


def start_render(out_dir, kinds=KINDS, *, blend_path=None, blender=None, chroot=None,
                 timeout=None, **options) -> ChildRender:
    """Start a render child (the modal operator polls it); see ``render`` for the options."""
    job = build_job(kinds, **options)
    out_dir = Path(out_dir).resolve()
    blend = Path(blend_path) if blend_path else save_scene_copy(out_dir)
    return ChildRender(blend, out_dir, job, blender=blender, chroot=chroot, timeout=timeout,
                       name="-".join(job["kinds"])).start()


def render(out_dir, kinds=KINDS, frames=None, resolution=DEFAULT_RESOLUTION, engine="WORKBENCH",
           samples=None, layout="overlay", average_obj=None, take_objs=(), paths=None, *,
           take_lengths=None, blend_path=None, frame_step=1, kick_ghosts=False, blender=None,
           chroot=None, timeout=None, progress=None, **extra) -> dict:
    """Render kick frames and/or the turntable of ``average_obj`` (and ``take_objs`` aligned by
    ``paths``, ``AverageResult.paths``) into ``out_dir/renders/``. ``framing``: ``auto``,
    ``follow``, ``path`` or ``fixed`` (``RenderOptions.framing``).

    Returns ``{"kick-frames": {"frames", "files", "contact_sheet", ...},
    "turntable": {"files", "mp4", ...}, "blender": version}`` with ``Path`` values.
    ``progress(fraction, label)`` is called while the child runs. Raises ``RenderError``.
    """
    child = start_render(out_dir, kinds, blend_path=blend_path, blender=blender, chroot=chroot,
                         timeout=timeout, frames=frames, resolution=resolution, engine=engine,
                         samples=samples, layout=layout, average_obj=average_obj,
                         take_objs=take_objs, paths=paths, take_lengths=take_lengths,
                         frame_step=frame_step, kick_ghosts=kick_ghosts, **extra)
    import time
    last = None
    while not child.poll():
        if progress is not None and child.progress != last:
            last = child.progress
            progress(child.fraction(), f"{last[0]}: {last[3]}")
        time.sleep(0.2)
    manifest = child.result()
    if blend_path is None:
        try:
            child.blend_path.unlink()
        except OSError:
            pass
    out = dict(manifest["kinds"])
    out["blender"] = manifest.get("blender")
    out["log"] = child.stderr_path
    return out
