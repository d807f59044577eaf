"""The stage around the figures (engine, world, ground, lights, camera), sized from the motion's box."""
from __future__ import annotations

import itertools
import math
from pathlib import Path

import bpy
import numpy as np
from mathutils import Vector

from . import figure, framing

COLLECTION = "Average Actions Render"
MARGIN = 1.08  # the camera fits the motion with this much room around it


def render_collection(scene):
    coll = bpy.data.collections.get(COLLECTION) or bpy.data.collections.new(COLLECTION)
    if coll.name not in scene.collection.children:
        scene.collection.children.link(coll)
    return coll


def image_format(scene, file_format: str):
    """Set the render output's file format (PNG or FFMPEG); its image settings."""
    img = scene.render.image_settings
    if hasattr(img, "media_type"):  # Blender 5
        img.media_type = "VIDEO" if file_format == "FFMPEG" else "IMAGE"
    img.file_format = file_format
    return img


def setup_engine(scene, engine: str, resolution, samples: int | None = None,
                 fast: bool = False) -> str:
    """Engine, resolution, PNG output and the look; ``samples``: Workbench AA (1: FXAA) or render
    samples; ``fast``: Workbench at most 5 AA samples (software GL shadows cost per sample)."""
    n = (engine or "WORKBENCH").upper()  # EEVEE changed names twice; a raw identifier fails loudly
    ident = ("BLENDER_WORKBENCH" if n in ("WORKBENCH", "BLENDER_WORKBENCH") else
             ("BLENDER_EEVEE_NEXT" if (4, 2, 0) <= bpy.app.version < (5, 0, 0) else "BLENDER_EEVEE")
             if n in ("EEVEE", "BLENDER_EEVEE", "BLENDER_EEVEE_NEXT") else n if n == "CYCLES" else engine)
    try:
        scene.render.engine = ident
    except TypeError as exc:
        raise RuntimeError(f"render engine {engine!r} ({ident}) is not available in this "
                           f"Blender {bpy.app.version_string}: {exc}") from None
    r = scene.render
    r.resolution_x, r.resolution_y = int(resolution[0]), int(resolution[1])
    r.resolution_percentage = 100
    r.film_transparent = False
    r.use_stamp = False
    img = image_format(scene, "PNG")
    img.color_mode = "RGB"
    img.color_depth = "8"
    img.compression = 15
    if ident == "BLENDER_WORKBENCH":
        sh = scene.display.shading
        sh.light = "STUDIO"
        if "paint.sl" in {l.name for l in bpy.context.preferences.studio_lights}:
            sh.studio_light = "paint.sl"  # bright and even from above; readable colours
        sh.color_type = "MATERIAL"
        sh.show_shadows = True
        sh.shadow_intensity = 0.45
        sh.show_cavity = True
        sh.cavity_type = "WORLD"
        sh.show_specular_highlight = True
        scene.display.light_direction = (0.3, 0.8, 0.5)  # view space: above, camera side
        if fast:
            aa = "FXAA" if samples is None or samples <= 5 else "5"
        elif samples is None:
            aa = "8"
        else:
            aa = "FXAA" if samples <= 1 else min(("5", "8", "11", "16", "32"),
                                                 key=lambda v: abs(int(v) - samples))
        scene.display.render_aa = aa
        scene.view_settings.view_transform = "Standard"
    elif ident == "CYCLES":
        c = scene.cycles
        c.device = "CPU"
        c.samples = int(samples or 32)
        c.use_adaptive_sampling = True
        c.max_bounces = 4
        try:
            c.use_denoising = True
            c.denoiser = "OPENIMAGEDENOISE"
        except (AttributeError, TypeError):
            c.use_denoising = False
    else:
        scene.eevee.taa_render_samples = int(samples or 16)
    scene.view_settings.look = "None"
    return ident


def corners(scene, objs, frames) -> np.ndarray:
    """``(F, 8 * len(objs), 3)`` world corners of the evaluated ``objs``' bounding boxes."""
    current, out = scene.frame_current, []
    for f in frames:
        scene.frame_set(int(f))
        dg = bpy.context.evaluated_depsgraph_get()
        out.append([tuple(oe.matrix_world @ Vector(c)) for oe in
                    (o.evaluated_get(dg) for o in objs) for c in oe.bound_box])
    scene.frame_set(current)
    return np.array(out, float).reshape(len(out), -1, 3)


def follow_camera(cam_data, aspect, motion, fps: float, to_camera_list):
    """``(targets (F, 3), distance)`` showing ``motion`` whole from every ``to_camera_list``."""
    root, lo, hi, picked = motion
    track = framing.follow_track(root, *framing.per_frame(lo, hi, picked), fps)
    rel = np.concatenate([np.array(list(itertools.product(*zip(a, b)))) - t  # box corners
                          for a, b, t in zip(lo, hi, track[picked])])
    d = framing.follow_distance(cam_data.angle, aspect, float(np.median(hi[:, 2] - lo[:, 2])))
    return track, max(d, *(fit_distance(cam_data, aspect, rel, np.zeros(3), v)
                           for v in to_camera_list))


def view_direction(azimuth_deg: float, elevation_deg: float) -> np.ndarray:
    """Unit vector from the target to the camera."""
    az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
    return np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])


def _camera_axes(to_camera):
    """``(right, up, back)`` unit vectors of a camera looking along ``-to_camera`` (``place_camera``'s)."""
    return np.array(Vector(tuple(to_camera)).to_track_quat("Z", "Y").to_matrix()).T


def fit_distance(cam_data, aspect: float, points, center, to_camera) -> float:
    """Distance from ``center`` along ``to_camera`` that fits the ``points`` ``(N, 3)`` in view."""
    tx, ty = (t / MARGIN for t in framing.half_tangents(cam_data.angle, aspect))
    right, up, back = _camera_axes(to_camera)
    q = np.asarray(points, float) - center
    qx, qy, qz = q @ right, q @ up, q @ back
    return float(max(np.max(np.abs(qx) / tx + qz), np.max(np.abs(qy) / ty + qz)))


def frame_points(cam_data, aspect: float, points, to_camera):
    """``(target, distance)`` fitting ``points`` centred on their projection along ``to_camera``."""
    target = (points.min(0) + points.max(0)) / 2
    right, up, back = _camera_axes(to_camera)
    for _ in range(3):
        d = fit_distance(cam_data, aspect, points, target, back)
        q = points - target
        depth = d - q @ back
        x, y = (q @ right) / depth, (q @ up) / depth
        target = target + right * (x.max() + x.min()) / 2 * d + up * (y.max() + y.min()) / 2 * d
    return target, fit_distance(cam_data, aspect, points, target, back)


def place_camera(cam, target, to_camera, distance) -> None:
    back = Vector(tuple(to_camera)).normalized()
    cam.location = Vector(tuple(target)) + back * distance
    cam.rotation_mode = "QUATERNION"
    cam.rotation_quaternion = back.to_track_quat("Z", "Y")
    cam.data.clip_start = max(distance * 0.005, 1e-4)
    cam.data.clip_end = distance * 20


def add_camera(scene, coll):
    cam = bpy.data.objects.new("Average Actions Camera",
                               bpy.data.cameras.new("Average Actions Camera"))
    cam.data.lens = 50.0
    coll.objects.link(cam)
    scene.camera = cam
    return cam


def add_ground(coll, lo, hi):
    """A checker floor under the motion: two materials on a grid of 100 x 100 quads."""
    size = float(max(hi - lo))
    tile, n = size / 4.0, 100
    x, y = np.meshgrid(*(c + (np.arange(n + 1) - n / 2) * tile for c in (lo + hi)[:2] / 2))
    verts = np.stack([x.ravel(), y.ravel(), np.full(x.size, lo[2] - 1e-4 * size)], 1)
    i, j = np.meshgrid(np.arange(n), np.arange(n))
    k = (j * (n + 1) + i).ravel()
    mesh = bpy.data.meshes.new("Average Actions Ground")
    mesh.from_pydata(verts.tolist(), [], np.stack([k, k + 1, k + n + 2, k + n + 1], 1).tolist())
    for ab, color, grey in (("A", (0.80, 0.80, 0.80, 1), 0.42), ("B", (0.70, 0.71, 0.73, 1), 0.34)):
        mesh.materials.append(figure.make_material(  # path-traced: a darker floor
            f"Average Actions Ground {ab}", color, shaded=(grey, grey, grey * 1.03, 1.0)))
    mesh.polygons.foreach_set("material_index", ((i + j) % 2).ravel().tolist())
    mesh.update()
    coll.objects.link(bpy.data.objects.new("Average Actions Ground", mesh))


def add_lights(coll, lo, hi):
    """Key sun, large soft fill and a rim light (used by Cycles/EEVEE; Workbench uses studio)."""
    size = float(np.linalg.norm(hi - lo)) or 1.0
    for name, kind, (az, el), energy in (("Key", "SUN", (45, -35), 2.2),
                                         ("Fill", "AREA", (-60, 20), 0.5 * (size * 1.5) ** 2),
                                         ("Rim", "AREA", (160, 35), 0.4 * (size * 1.5) ** 2)):
        obj = bpy.data.objects.new(f"Average Actions {name}",
                                   bpy.data.lights.new(f"Average Actions {name}", kind))
        coll.objects.link(obj)
        d = Vector(tuple(view_direction(az, abs(el) + 20)))
        obj.location = Vector(tuple((lo + hi) / 2)) + d * size * 1.5
        obj.rotation_mode = "QUATERNION"
        obj.rotation_quaternion = d.to_track_quat("Z", "Y")
        obj.data.energy = energy  # an area light's watts grow with distance^2: same light
        if kind == "SUN":
            obj.data.angle = math.radians(8)
        else:
            obj.data.size = size * 0.8


def output_folder(job, subdir: str, patterns) -> Path:
    """``out_dir/renders/subdir``, made, without earlier files matching ``patterns``."""
    out = Path(job["out_dir"]) / "renders" / subdir
    out.mkdir(parents=True, exist_ok=True)
    for f in (f for pattern in patterns for f in out.glob(pattern)):
        f.unlink()
    return out


def set_stage(scene, cast, job, fast: bool = False):
    """Hide the other objects but armatures, set the engine, build the stage around the cast:
    ``(engine, camera, lo (3,), hi (3,), points (N, 3))``, the motion's box and its corners."""
    coll = render_collection(scene)
    for obj in scene.objects:
        if obj.name not in coll.objects and obj.type != "ARMATURE":
            obj.hide_render = True
    ident = setup_engine(scene, job.get("engine", "WORKBENCH"), job["resolution"],
                         job.get("samples"), fast=fast)
    f0, f1 = cast.frames
    frames = list(range(f0, f1 + 1))
    pts = corners(scene, [a.figure for a in cast.all],
                  frames[::max(1, len(frames) // 60)] + [f1]).reshape(-1, 3)
    lo, hi = pts.min(0), pts.max(0)
    scene.world = world = bpy.data.worlds.new("Average Actions World")
    world.color = (0.80, 0.83, 0.88)
    if bpy.app.version < (5, 0, 0):  # always on from 5.0
        world.use_nodes = True
    bg = next(n for n in world.node_tree.nodes if n.type == "BACKGROUND")
    bg.inputs["Color"].default_value = (*world.color, 1.0)
    bg.inputs["Strength"].default_value = 0.35
    add_ground(coll, lo, hi)
    add_lights(coll, lo, hi)
    return ident, add_camera(scene, coll), lo, hi, pts


def shoot(scene, cam, ident: str, shots, progress, total: int):
    """Render each ``(PNG path, frame, camera target, to_camera, distance)`` of ``shots``,
    reporting ``progress(k, total, label)``: ``(paths as text, camera locations)``."""
    files, cams = [], []
    for k, (path, frame, target, to_camera, distance) in enumerate(shots):
        progress(k, total, f"frame {frame}")
        place_camera(cam, target, to_camera, distance)
        cams.append(list(cam.location))
        scene.frame_set(frame)
        scene.render.filepath = str(path)
        bpy.ops.render.render(write_still=True)
        if not path.exists():
            raise RuntimeError(f"{ident} wrote no image for frame {frame}")
        files.append(str(path))
    return files, cams
