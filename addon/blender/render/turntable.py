"""Comparison turntable: the average and its time-aligned takes, overlaid as ghosts or side by
side in a row, while the camera orbits 360 degrees; a PNG sequence and, when the build has
FFmpeg, an MP4 (runs inside the render child)."""
from __future__ import annotations

from pathlib import Path

import bpy
import numpy as np

from . import actors, framing, stage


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
        stage.image_format(sc, "FFMPEG")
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
    out = stage.output_folder(job, "turntable", ["turntable_*.png", "turntable.mp4"])
    layout = job.get("layout", "overlay")
    cast = actors.cast(scene, job["average"], job.get("takes", []), job.get("paths"),
                       job.get("take_lengths"), layout=layout, take_starts=job.get("take_starts"))
    f0, f1 = cast.frames
    step = max(1, int(job.get("frame_step", 1)))
    frames = list(range(f0, f1 + 1, step))
    all_frames = list(range(f0, f1 + 1))
    # start where the kick frames look from: across the fastest effector's motion
    arm = cast.average.armature
    xy = actors.fastest_path_xy(arm, actors.bone_trajectories(scene, arm, all_frames)[2])
    az0 = framing.motion_azimuth(xy) if xy is not None else -90.0
    if layout == "row":  # side by side as seen from the first view
        rad = np.radians(az0)
        actors.arrange_row(scene, cast, (-np.sin(rad), np.cos(rad)))
    ident, cam, lo, hi, pts = stage.set_stage(scene, cast, job, fast=True)
    aspect = job["resolution"][0] / job["resolution"][1]
    el = 14.0  # degrees above the horizon
    views = [stage.view_direction(a, el) for a in np.linspace(0.0, 360.0, 24, endpoint=False)]
    motion = root, box_lo, box_hi, _ = actors.figure_motion(scene, cast, all_frames)
    framing_name = framing.choose(job.get("framing", "auto"), root[:, :2],
                                  float(np.median(box_hi[:, 2] - box_lo[:, 2])))
    center = (lo + hi) / 2
    fps = scene.render.fps / scene.render.fps_base
    if framing_name == "follow":  # the orbit rides along with the figure
        track, dist = stage.follow_camera(cam.data, aspect, motion, fps, views)
        centers = [track[f - f0] for f in frames]
    else:  # one distance for the whole orbit: the widest of all views of the motion's box
        dist = max(stage.fit_distance(cam.data, aspect, pts, center, v) for v in views)
        centers = [center for _ in frames]
    n = len(frames)
    files, cams = stage.shoot(scene, cam, ident, [
        (out / f"turntable_{k + 1:04d}.png", f, centers[k],
         stage.view_direction(az0 + 360.0 * k / n, el), dist) for k, f in enumerate(frames)],
        progress, n + 1)
    progress(n, n + 1, "movie")
    mp4, mp4_error = None, None
    ffmpeg = bool(getattr(bpy.app.build_options, "codec_ffmpeg", False))
    if job.get("mp4", True) and ffmpeg and n > 1:
        try:
            mp4 = str(encode_mp4(files, out / "turntable.mp4", max(1, round(fps / step)),
                                 job["resolution"]))
        except Exception as exc:  # the PNG sequence stands; say why there is no movie
            mp4_error = f"{type(exc).__name__}: {exc}"
    elif not ffmpeg:
        mp4_error = "this Blender build has no FFmpeg"
    progress(n + 1, n + 1, "done")
    return {"kind": "turntable", "engine": ident, "layout": layout, "frames": frames,
            "files": files, "mp4": mp4, "mp4_error": mp4_error, "camera_locations": cams,
            "orbit_center": center.tolist(), "orbit_distance": dist, "framing": framing_name,
            "orbit_centers": [list(map(float, c)) for c in centers],
            "takes": [t.source for t in cast.takes], "bounds": [lo.tolist(), hi.tolist()]}
