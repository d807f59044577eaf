"""Kick frames: stills of the average at chosen frames or where the motion peaks, plus a
contact sheet with the frame numbers (runs inside the render child)."""
from __future__ import annotations

import bpy
import numpy as np

from ...core.kick import kick_indices
from . import actors, figure, frame_rules, framing, png, stage


def pick_frames(arm_obj, frames, tails):
    """``(frames, info)``: the kick phases of the fastest end effector (``tails (F, B, 3)`` over
    ``frames``), merged when closer than 3 frames; ``info`` names the effector and phases."""
    f0, f1 = frames[0], frames[-1]
    names, traj = actors.effectors(arm_obj, tails)
    if not names or len(frames) < 3:
        return sorted({f0, f1}), {"effector": None}
    e, at = kick_indices(traj, traj[:, :, 2])  # the core's kick rule, Z up in Blender
    info = {"effector": names[e], "start": f0, "rise_frame": frames[at["rise"]],
            "max_speed_frame": frames[at["top speed"]],
            "highest_frame": frames[at["highest point"]], "return_frame": frames[at["return"]],
            "end": f1}
    chosen = []
    must = {info["max_speed_frame"], info["highest_frame"], f0, f1}
    for f in sorted({f0, info["rise_frame"], *must, info["return_frame"]}):
        if not chosen or f - chosen[-1] >= 3 or f in must:
            chosen.append(f)
    return chosen, info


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


def choose_frames(cast, frames_all, trajectories, fps, height):
    """``(frames, labels, info)``: the kick rule's frames where the fastest effector kicks,
    else ``frame_rules.motion_frames`` (contacts or the extremes of the most moving joint)."""
    avg = cast.average.armature
    names, heads, tails = trajectories
    frames, info = pick_frames(avg, frames_all, tails)
    info["chosen_by"] = "peaks"
    if info["effector"] is not None and frame_rules.is_kick(
            tails[:, names.index(info["effector"]), 2], height):
        return frames, frame_rules.kick_labels(frames, info), info
    hidden = figure.hidden_of(cast.average.figure)
    shown = [b for b, n in enumerate(names) if n not in hidden]
    at = {names[b]: k for k, b in enumerate(shown)}
    parents = [at.get(getattr(avg.pose.bones[b].parent, "name", None), -1) for b in shown]
    root_name = actors.body_root(avg, hidden)
    root = heads[:, names.index(root_name)] if root_name else heads.mean(1)
    step = root[-1, :2] - root[0, :2]
    idx, labels, rule = frame_rules.motion_frames(
        [names[b] for b in shown], parents, heads[:, shown], root, fps,
        step if np.linalg.norm(step) > 0.25 * height else None)
    info = {"chosen_by": rule, "effector": info["effector"], "fps": fps,
            "min_gap_seconds": frame_rules.GAP_SECONDS}
    return [frames_all[i] for i in idx], labels, info


def run(job: dict, progress) -> dict:
    scene = bpy.context.scene
    out = stage.output_folder(job, "kick_frames", ["frame_*.png", "contact_sheet.png"])
    cast = actors.cast(scene, job["average"])
    f0, f1 = cast.frames
    frames_all = list(range(f0, f1 + 1))
    fps = scene.render.fps / scene.render.fps_base
    traj = actors.bone_trajectories(scene, cast.average.armature, frames_all)
    motion = root, box_lo, box_hi, _ = actors.figure_motion(scene, cast, frames_all)
    height = float(np.median(box_hi[:, 2] - box_lo[:, 2]))
    framing_name = framing.choose(job.get("framing", "auto"), root[:, :2], height)
    if job.get("frames"):
        frames = sorted({int(f) for f in job["frames"]})
        labels, info = ["" for _ in frames], {"chosen_by": "user"}
    else:
        frames, labels, info = choose_frames(cast, frames_all, traj, fps, height)
    bad = [f for f in frames if not f0 <= f <= f1]
    if bad:
        raise ValueError(f"frames {bad} lie outside the average's frames {f0}..{f1}")

    ident, cam, lo, hi, pts = stage.set_stage(scene, cast, job)
    # the camera: across the fastest effector's motion (fixed), the root's (follow) or the
    # root's travel (path); follow places it per frame
    traj_xy = actors.fastest_path_xy(cast.average.armature, traj[2])
    aspect = job["resolution"][0] / job["resolution"][1]
    el = 18.0 if framing_name == "path" else 12.0
    if framing_name == "path":
        az = framing.across_azimuth(root[:, :2], framing.motion_azimuth(traj_xy))
    else:
        az = framing.motion_azimuth(root[:, :2] if framing_name == "follow" else traj_xy)
    view = stage.view_direction(az, el)
    if framing_name == "follow":
        track, dist = stage.follow_camera(cam.data, aspect, motion, fps, [view])
        targets = [track[f - f0] for f in frames]
    else:
        center, dist = stage.frame_points(cam.data, aspect, pts, view)
        targets = [center] * len(frames)
    files, cams = stage.shoot(scene, cam, ident, [(out / f"frame_{f:04d}.png", f, t, view, dist)
                                                  for f, t in zip(frames, targets)],
                              progress, len(frames) + 1)
    progress(len(frames), len(frames) + 1, "contact sheet")
    sheet = png.contact_sheet([image_pixels(p) for p in files],
                              [f"F {f} - {t}" if t else f"F {f}" for f, t in zip(frames, labels)])
    sheet_path = png.write_png(out / "contact_sheet.png", sheet)
    progress(len(frames) + 1, len(frames) + 1, "done")
    return {"kind": "kick-frames", "engine": ident, "frames": frames, "files": files,
            "labels": labels, "contact_sheet": str(sheet_path), "picks": info,
            "framing": framing_name,
            "camera": {"location": list(cam.location), "azimuth": az, "elevation": el},
            "camera_locations": cams,
            "bounds": [lo.tolist(), hi.tolist()]}
