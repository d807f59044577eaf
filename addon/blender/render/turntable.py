"""Comparison turntable: the average and its time-aligned takes, overlaid as ghosts or side by
side in a row, while the camera orbits 360 degrees; a PNG sequence and, when the build has
FFmpeg, an MP4 (runs inside the render child)."""
from __future__ import annotations

from pathlib import Path

import bpy
import numpy as np

from . import actors, framing, stage

SUBDIR = "turntable"


def has_ffmpeg() -> bool:
    return bool(getattr(bpy.app.build_options, "codec_ffmpeg", False))


def encode_mp4(pngs, mp4_path: Path, fps: int, resolution) -> Path:
    """Encode a PNG sequence to H.264 MP4 through the sequencer of a scratch scene."""
    sc = bpy.data.scenes.new("Average Actions Encode")
    try:
        sc.render.resolution_x, sc.render.resolution_y = (int(v) for v in resolution)
        sc.render.resolution_percentage = 100
        sc.render.fps = int(fps)
        se = sc.sequence_editor_create()
        strips = se.strips if hasattr(se, "strips") else se.sequences
        strip = strips.new_image(name="frames", filepath=str(pngs[0]), channel=1, frame_start=1)
        for p in pngs[1:]:
            strip.elements.append(Path(p).name)
        sc.frame_start, sc.frame_end = 1, len(pngs)
        img = sc.render.image_settings
        if hasattr(img, "media_type"):
            img.media_type = "VIDEO"
        img.file_format = "FFMPEG"
        ff = sc.render.ffmpeg
        ff.format = "MPEG4"
        ff.codec = "H264"
        ff.constant_rate_factor = "HIGH"
        ff.audio_codec = "NONE"
        base = mp4_path.with_name(".encoding_")
        for old in mp4_path.parent.glob(".encoding_*"):
            old.unlink()
        sc.render.filepath = str(base)
        bpy.ops.render.render(animation=True, scene=sc.name)
        made = sorted(mp4_path.parent.glob(".encoding_*"))
        if not made:
            raise RuntimeError("the FFmpeg encoder wrote no file")
        made[-1].replace(mp4_path)
        return mp4_path
    finally:
        bpy.data.scenes.remove(sc)


def run(job: dict, progress) -> dict:
    scene = bpy.context.scene
    out = Path(job["out_dir"]) / "renders" / SUBDIR
    out.mkdir(parents=True, exist_ok=True)
    stage.clear_outputs(out, ["turntable_*.png", "turntable.mp4"])
    layout = job.get("layout", "overlay")
    if layout not in ("overlay", "row"):
        raise ValueError(f"layout must be 'overlay' or 'row', not {layout!r}")
    cast = actors.cast(scene, job["average"], job.get("takes", []), job.get("paths"),
                       job.get("take_lengths"), layout=layout)
    f0, f1 = cast.frames
    step = max(1, int(job.get("frame_step", 1)))
    frames = list(range(f0, f1 + 1, step))
    if job.get("max_frames"):
        frames = frames[: int(job["max_frames"])]
    figures = [a.figure for a in cast.all]
    stage.isolate(scene, {o.name for o in stage.render_collection(scene).objects})
    ident = stage.setup_engine(scene, job.get("engine", "WORKBENCH"), job["resolution"],
                               job.get("samples"), fast=True)
    all_frames = list(range(f0, f1 + 1))
    if "azimuth" in job:
        az0 = float(job["azimuth"])
    else:  # start where the kick frames look from: across the fastest effector's motion
        from .kick_frames import motion_azimuth
        names, traj = actors.effector_trajectories(scene, cast.average.armature, all_frames)
        if names:
            e = int(np.argmax(np.linalg.norm(np.diff(traj, axis=0), axis=2).max(0)))
            az0 = motion_azimuth(traj[:, e, :2])
        else:
            az0 = -90.0
    if layout == "row":  # side by side as seen from the first view
        rad = np.radians(az0)
        actors.arrange_row(cast, (-np.sin(rad), np.cos(rad)))
    pts = []
    lo, hi = stage.motion_bounds(scene, figures, all_frames[:: max(1, len(all_frames) // 60)]
                                 + [f1], pts)
    coll = stage.render_collection(scene)
    stage.add_world(scene)
    stage.add_ground(scene, coll, lo, hi)
    stage.add_lights(scene, coll, lo, hi)
    cam = stage.add_camera(scene, coll)
    aspect = job["resolution"][0] / job["resolution"][1]
    el = float(job.get("elevation", 14.0))
    views = [stage.view_direction(a, el) for a in np.linspace(0.0, 360.0, 24, endpoint=False)]
    root, box_lo, box_hi, picked = actors.figure_motion(scene, cast, all_frames)
    framing_name = framing.choose(job.get("framing", "auto"), root[:, :2],
                                  float(np.median(box_hi[:, 2] - box_lo[:, 2])))
    center = (lo + hi) / 2
    if framing_name == "follow":  # the orbit rides along with the figure
        fps = scene.render.fps / scene.render.fps_base
        track = framing.follow_track(root, *framing.per_frame(box_lo, box_hi, picked), fps)
        dist = stage.follow_distance(cam.data, aspect, box_lo, box_hi, track[picked], views)
        centers = [track[f - f0] for f in frames]
    else:  # one distance for the whole orbit: the widest of all views of the motion's box
        dist = max(stage.fit_distance(cam.data, aspect, lo, hi, v, points=pts) for v in views)
        centers = [center for _ in frames]
    n = len(frames)
    files, cams = [], []
    for k, f in enumerate(frames):
        progress(k, n + 1, f"frame {f}")
        az = az0 + 360.0 * k / n
        stage.place_camera(cam, centers[k], stage.view_direction(az, el), dist)
        scene.frame_set(f)
        path = out / f"turntable_{k + 1:04d}.png"
        scene.render.filepath = str(path)
        bpy.ops.render.render(write_still=True)
        if not path.exists():
            raise RuntimeError(f"{ident} wrote no image for frame {f}")
        files.append(str(path))
        cams.append([*cam.location])
    progress(n, n + 1, "movie")
    mp4, mp4_error = None, None
    if job.get("mp4", True) and has_ffmpeg() and n > 1:
        try:
            fps = job.get("fps") or max(1, round(scene.render.fps / scene.render.fps_base / step))
            mp4 = str(encode_mp4(files, out / "turntable.mp4", fps, job["resolution"]))
        except Exception as exc:  # the PNG sequence stands; say why there is no movie
            mp4_error = f"{type(exc).__name__}: {exc}"
    elif not has_ffmpeg():
        mp4_error = "this Blender build has no FFmpeg"
    progress(n + 1, n + 1, "done")
    return {"kind": "turntable", "engine": ident, "layout": layout, "frames": frames,
            "files": files, "mp4": mp4, "mp4_error": mp4_error, "camera_locations": cams,
            "orbit_center": center.tolist(), "orbit_distance": dist, "framing": framing_name,
            "orbit_centers": [list(map(float, c)) for c in centers],
            "takes": [t.source for t in cast.takes], "bounds": [lo.tolist(), hi.tolist()]}
