"""Kick frames: stills of the average at chosen frames or where the motion peaks, plus a
contact sheet with the frame numbers (runs inside the render child)."""
from __future__ import annotations

import math
from pathlib import Path

import bpy
import numpy as np

from ...core.kick import kick_indices
from . import actors, figure, png, stage

SUBDIR = "kick_frames"


def pick_frames(scene, arm_obj, f0: int, f1: int):
    """Where the motion peaks, for the fastest end effector (e.g. the kicking foot): start,
    the rise (half way up to its highest point), its maximum speed, its highest point, the
    return (half way down again) and the end. Frames closer than 3 apart are merged.

    Returns ``(frames, info)``; ``info`` names the effector and why each frame was chosen."""
    frames = list(range(f0, f1 + 1))
    names, traj = actors.effector_trajectories(scene, arm_obj, frames)
    if not names or len(frames) < 3:
        return sorted({f0, f1}), {"effector": None}
    e, at = kick_indices(traj, traj[:, :, 2])  # the core's kick rule, Z up in Blender
    rise_i, speed_i, high_i, fall_i = at["rise"], at["top speed"], at["highest point"], at["return"]
    info = {"effector": names[e], "start": f0, "rise_frame": frames[rise_i],
            "max_speed_frame": frames[speed_i], "highest_frame": frames[high_i],
            "return_frame": frames[fall_i], "end": f1}
    chosen = []
    must = {frames[speed_i], frames[high_i], f0, f1}
    for f in sorted({f0, frames[rise_i], frames[speed_i], frames[high_i], frames[fall_i], f1}):
        if chosen and f - chosen[-1] < 3 and f not in must:
            continue
        chosen.append(f)
    return chosen, info


def motion_azimuth(traj_xy) -> float:
    """Azimuth (degrees) of the camera: 60 degrees off the effector's main horizontal motion,
    so the motion runs across the picture and slightly toward the viewer."""
    p = np.asarray(traj_xy, float)
    p = p - p.mean(0)
    if len(p) < 2 or not np.any(p):
        return -60.0
    _, _, vt = np.linalg.svd(p, full_matrices=False)
    a = vt[0]
    far = p[int(np.argmax(np.linalg.norm(p, axis=1)))]
    if far @ a < 0:
        a = -a
    return math.degrees(math.atan2(a[1], a[0])) + 60.0


def image_pixels(path) -> np.ndarray:
    """(H, W, 3) uint8 top-down pixels of a PNG, read through Blender's image loader."""
    img = bpy.data.images.load(str(path), check_existing=False)
    try:
        w, h = img.size
        buf = np.empty(w * h * img.channels, dtype=np.float32)
        img.pixels.foreach_get(buf)
        px = buf.reshape(h, w, img.channels)[::-1, :, :3]
        return np.clip(np.round(px * 255), 0, 255).astype(np.uint8)
    finally:
        bpy.data.images.remove(img)


def choose_frames(scene, cast, frames_all, fps, height):
    """``(frames, labels, info)``: the kick rule's frames where the fastest effector kicks,
    else ``frame_rules.motion_frames`` (contacts or the extremes of the most moving joint)."""
    from . import frame_rules
    avg = cast.average.armature
    frames, info = pick_frames(scene, avg, frames_all[0], frames_all[-1])
    info["chosen_by"] = "peaks"
    names, heads, tails = actors.bone_trajectories(scene, avg, frames_all)
    if info.get("effector") in names:
        z = tails[:, names.index(info["effector"]), 2]
        if frame_rules.is_kick(z, height):
            return frames, frame_rules.kick_labels(frames, info), info
    hidden = figure.hidden_of(cast.average.figure)
    shown = [b for b, n in enumerate(names) if n not in hidden]
    at = {b: k for k, b in enumerate(shown)}
    bones = avg.pose.bones
    parents = [at.get(names.index(bones[names[b]].parent.name), -1) if bones[names[b]].parent
               else -1 for b in shown]
    root_name = actors.body_root(avg, hidden)
    root = heads[:, names.index(root_name)] if root_name else heads.mean(1)
    step = root[-1, :2] - root[0, :2]
    forward = step if np.linalg.norm(step) > 0.25 * height else None
    idx, labels, rule = frame_rules.motion_frames([names[b] for b in shown], parents,
                                                  heads[:, shown], root, fps, forward)
    info = {"chosen_by": rule, "effector": info.get("effector"), "fps": fps,
            "min_gap_seconds": frame_rules.GAP_SECONDS}
    return [frames_all[i] for i in idx], labels, info


def place_still_camera(cam, job, framing_name, traj_xy, root, lo, hi, pts, aspect):
    """Aim ``cam`` for the stills of a ``fixed`` or ``path`` framing; returns ``(azimuth,
    elevation, direction)``, the direction to the camera for ``follow`` (placed per frame by
    the caller), else None."""
    from . import framing
    el = float(job.get("elevation", 12.0))
    if framing_name == "path":
        az = float(job.get("azimuth", framing.across_azimuth(root[:, :2], motion_azimuth(traj_xy))))
        el = float(job.get("elevation", 18.0))
    else:
        moving = framing_name == "follow"
        az = float(job.get("azimuth", motion_azimuth(root[:, :2] if moving else traj_xy)))
    d = stage.view_direction(az, el)
    if framing_name == "follow":
        return az, el, d
    center, dist = stage.frame_points(cam.data, aspect, lo, hi, d, points=pts)
    stage.place_camera(cam, center, d, dist)
    return az, el, None


def run(job: dict, progress) -> dict:
    from . import framing
    scene = bpy.context.scene
    out = Path(job["out_dir"]) / "renders" / SUBDIR
    out.mkdir(parents=True, exist_ok=True)
    stage.clear_outputs(out, ["frame_*.png", "contact_sheet.png"])
    ghosts = bool(job.get("kick_ghosts", False))
    cast = actors.cast(scene, job["average"], job.get("takes", []) if ghosts else [],
                       job.get("paths"), job.get("take_lengths"), layout="overlay")
    f0, f1 = cast.frames
    avg = cast.average.armature
    frames_all = list(range(f0, f1 + 1))
    fps = scene.render.fps / scene.render.fps_base
    names, traj = actors.effector_trajectories(scene, avg, frames_all)
    root, box_lo, box_hi, picked = actors.figure_motion(scene, cast, frames_all)
    height = float(np.median(box_hi[:, 2] - box_lo[:, 2]))
    framing_name = framing.choose(job.get("framing", "auto"), root[:, :2], height)
    if job.get("frames"):
        frames = sorted({int(f) for f in job["frames"]})
        labels, info = ["" for _ in frames], {"chosen_by": "user"}
    else:
        frames, labels, info = choose_frames(scene, cast, frames_all, fps, height)
    bad = [f for f in frames if not f0 <= f <= f1]
    if bad:
        raise ValueError(f"frames {bad} lie outside the average's frames {f0}..{f1}")

    figures = [a.figure for a in cast.all]
    stage.isolate(scene, {o.name for o in stage.render_collection(scene).objects})
    ident = stage.setup_engine(scene, job.get("engine", "WORKBENCH"), job["resolution"],
                               job.get("samples"))
    step = max(1, len(frames_all) // 60)
    pts = []
    lo, hi = stage.motion_bounds(scene, figures, frames_all[::step] + [f1], pts)
    coll = stage.render_collection(scene)
    stage.add_world(scene)
    stage.add_ground(scene, coll, lo, hi)
    stage.add_lights(scene, coll, lo, hi)
    cam = stage.add_camera(scene, coll)
    e = int(np.argmax(np.linalg.norm(np.diff(traj, axis=0), axis=2).max(0))) if names else 0
    traj_xy = traj[:, e, :2] if names else np.zeros((2, 2))
    aspect = job["resolution"][0] / job["resolution"][1]
    az, el, follow_dir = place_still_camera(cam, job, framing_name, traj_xy, root, lo, hi, pts,
                                            aspect)
    if follow_dir is not None:
        track = framing.follow_track(root, *framing.per_frame(box_lo, box_hi, picked), fps)
        dist = stage.follow_distance(cam.data, aspect, box_lo, box_hi, track[picked], [follow_dir])

    files, cams = [], []
    for i, f in enumerate(frames):
        progress(i, len(frames) + 1, f"frame {f}")
        if follow_dir is not None:
            stage.place_camera(cam, track[f - f0], follow_dir, dist)
        cams.append(list(cam.location))
        scene.frame_set(f)
        path = out / f"frame_{f:04d}.png"
        scene.render.filepath = str(path)
        bpy.ops.render.render(write_still=True)
        if not path.exists():
            raise RuntimeError(f"{ident} wrote no image for frame {f}")
        files.append(str(path))
    progress(len(frames), len(frames) + 1, "contact sheet")
    sheet = png.contact_sheet([image_pixels(p) for p in files],
                              [f"F {f} - {t}" if t else f"F {f}" for f, t in zip(frames, labels)],
                              columns=job.get("columns"))
    sheet_path = png.write_png(out / "contact_sheet.png", sheet)
    progress(len(frames) + 1, len(frames) + 1, "done")
    return {"kind": "kick-frames", "engine": ident, "frames": frames, "files": files,
            "labels": labels, "contact_sheet": str(sheet_path), "picks": info,
            "framing": framing_name,
            "camera": {"location": list(cam.location), "azimuth": az, "elevation": el},
            "camera_locations": cams,
            "bounds": [lo.tolist(), hi.tolist()]}

