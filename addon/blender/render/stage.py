"""The stage around the figures: engine settings, world, checker ground, light rig, camera.

All sizes follow the motion's bounding box, evaluated through the depsgraph over all frames, so
a rig in centimetres and one in metres frame the same way.
"""
from __future__ import annotations

import math
from pathlib import Path

import bpy
import numpy as np
from mathutils import Vector

from . import framing

COLLECTION = "Average Actions Render"
MARGIN = 1.08  # the camera fits the motion with this much room around it


def engine_identifier(name: str) -> str:
    """Map a product engine name to this Blender's identifier (EEVEE changed names twice)."""
    n = (name or "WORKBENCH").upper()
    if n in ("WORKBENCH", "BLENDER_WORKBENCH"):
        return "BLENDER_WORKBENCH"
    if n == "CYCLES":
        return "CYCLES"
    if n in ("EEVEE", "BLENDER_EEVEE", "BLENDER_EEVEE_NEXT"):
        if (4, 2, 0) <= bpy.app.version < (5, 0, 0):
            return "BLENDER_EEVEE_NEXT"
        return "BLENDER_EEVEE"
    return name  # a raw identifier; setting it fails loudly if this build lacks it


def render_collection(scene):
    coll = bpy.data.collections.get(COLLECTION)
    if coll is None:
        coll = bpy.data.collections.new(COLLECTION)
    if coll.name not in scene.collection.children:
        scene.collection.children.link(coll)
    return coll


def setup_engine(scene, engine: str, resolution, samples: int | None = None,
                 fast: bool = False) -> str:
    """Engine, resolution, PNG output and the look. ``samples``: Workbench anti-aliasing samples
    (1: FXAA only), Cycles/EEVEE render samples; ``fast``: the Workbench default for many
    frames (FXAA: shadows in software GL cost about 0.3 s per AA sample at 640x360)."""
    ident = engine_identifier(engine)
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
    img = r.image_settings
    if hasattr(img, "media_type"):
        img.media_type = "IMAGE"
    img.file_format = "PNG"
    img.color_mode = "RGB"
    img.color_depth = "8"
    img.compression = 15
    vs = scene.view_settings
    if ident == "BLENDER_WORKBENCH":
        sh = scene.display.shading
        sh.light = "STUDIO"
        names = {l.name for l in bpy.context.preferences.studio_lights}
        if "paint.sl" in names:  # bright and even from above; readable colours
            sh.studio_light = "paint.sl"
        sh.color_type = "MATERIAL"
        sh.show_shadows = True
        sh.shadow_intensity = 0.45
        sh.show_cavity = True
        sh.cavity_type = "WORLD"
        sh.show_specular_highlight = True
        scene.display.light_direction = (0.3, 0.8, 0.5)  # view space: above, camera side
        if samples is None or (fast and samples <= 5):
            aa = "FXAA" if fast or samples == 1 else "8"
        else:  # many frames (fast): at most 5 AA samples, shadows make each one costly
            levels = ("5",) if fast else ("5", "8", "11", "16", "32")
            aa = "FXAA" if samples <= 1 else min(levels, key=lambda v: abs(int(v) - samples))
        scene.display.render_aa = aa
        try:
            vs.view_transform = "Standard"
        except TypeError:
            pass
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
        e = scene.eevee
        e.taa_render_samples = int(samples or 16)
    try:
        vs.look = "None"
    except TypeError:
        pass
    return ident


def motion_bounds(scene, objs, frames, points=None):
    """World-space (min, max) of the evaluated ``objs`` over ``frames`` (depsgraph); the
    per-frame box corners are appended to ``points`` when given (a tighter camera fit)."""
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    current = scene.frame_current
    for f in frames:
        scene.frame_set(int(f))
        dg = bpy.context.evaluated_depsgraph_get()
        for o in objs:
            pts = _box_corners(o, dg)
            if points is not None:
                points.extend(pts)
            lo = np.minimum(lo, pts.min(0))
            hi = np.maximum(hi, pts.max(0))
    scene.frame_set(current)
    if not np.all(np.isfinite(lo)):
        lo, hi = np.full(3, -1.0), np.full(3, 1.0)
    return lo, hi


def boxes(scene, obj, frames):
    """World-space boxes ``(lo, hi)``, each ``(F, 3)``, of the evaluated ``obj`` per frame."""
    lo, hi = [], []
    current = scene.frame_current
    for f in frames:
        scene.frame_set(int(f))
        pts = _box_corners(obj, bpy.context.evaluated_depsgraph_get())
        lo.append(pts.min(0))
        hi.append(pts.max(0))
    scene.frame_set(current)
    return np.array(lo).reshape(-1, 3), np.array(hi).reshape(-1, 3)


def _box_corners(obj, depsgraph) -> np.ndarray:
    """``(8, 3)`` world corners of the evaluated ``obj``'s bounding box."""
    oe = obj.evaluated_get(depsgraph)
    return np.array([tuple(oe.matrix_world @ Vector(c)) for c in oe.bound_box])


def follow_camera(cam_data, aspect, motion, fps: float, to_camera_list):
    """``(targets (F, 3), distance)`` of the follow camera: the hips' smoothed path
    (``framing.follow_track``) and one distance that shows the figure at about two thirds of
    the picture's height, and whole from every direction in ``to_camera_list``. ``motion`` is
    ``actors.figure_motion``'s ``(root, lo, hi, picked)``."""
    root, lo, hi, picked = motion
    track = framing.follow_track(root, *framing.per_frame(lo, hi, picked), fps)
    rel = np.concatenate([_corners(a, b) - t for a, b, t in zip(lo, hi, track[picked])])
    d = framing.follow_distance(cam_data.angle, aspect, float(np.median(hi[:, 2] - lo[:, 2])))
    fit = max(fit_distance(cam_data, aspect, None, None, v, points=rel, center=np.zeros(3))
              for v in to_camera_list)
    return track, max(d, fit)


def _corners(lo, hi):
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                     for z in (lo[2], hi[2])])


def view_direction(azimuth_deg: float, elevation_deg: float) -> np.ndarray:
    """Unit vector from the target to the camera."""
    az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
    return np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])


def fit_distance(cam_data, aspect: float, lo, hi, to_camera, points=None, center=None) -> float:
    """Distance from the box centre along ``to_camera`` that fits the whole box (or the given
    ``points``) in view."""
    tx, ty = (t / MARGIN for t in framing.half_tangents(cam_data.angle, aspect))
    center = (lo + hi) / 2 if center is None else np.asarray(center, float)
    back, right, up = _camera_axes(to_camera)
    q = (np.asarray(points, float) if points is not None and len(points) else
         _corners(lo, hi)) - center
    qx, qy, qz = q @ right, q @ up, q @ back
    return float(max(np.max(np.abs(qx) / tx + qz), np.max(np.abs(qy) / ty + qz)))


def _camera_axes(to_camera):
    """``(back, right, up)`` unit vectors of a camera looking along ``-to_camera``, z up."""
    back = np.asarray(to_camera, float) / np.linalg.norm(to_camera)
    right = np.cross(-back, (0.0, 0.0, 1.0))
    if np.linalg.norm(right) < 1e-6:
        right = np.array([1.0, 0.0, 0.0])
    right /= np.linalg.norm(right)
    return back, right, np.cross(right, -back)


def frame_points(cam_data, aspect: float, lo, hi, to_camera, points=None):
    """``(target, distance)`` of a camera looking along ``-to_camera`` that fits the box (or the
    points) with the picture centred on their projection, not on the box centre."""
    target = (lo + hi) / 2
    back, right, up = _camera_axes(to_camera)
    pts = np.asarray(points, float) if points is not None and len(points) else _corners(lo, hi)
    for _ in range(3):
        d = fit_distance(cam_data, aspect, lo, hi, back, points=pts, center=target)
        q = pts - target
        depth = d - q @ back
        x, y = (q @ right) / depth, (q @ up) / depth
        target = target + right * (x.max() + x.min()) / 2 * d + up * (y.max() + y.min()) / 2 * d
    return target, fit_distance(cam_data, aspect, lo, hi, back, points=pts, center=target)


def place_camera(cam, target, to_camera, distance) -> None:
    back = Vector(tuple(np.asarray(to_camera, float) / np.linalg.norm(to_camera)))
    cam.location = Vector(tuple(target)) + back * distance
    cam.rotation_mode = "QUATERNION"
    cam.rotation_quaternion = back.to_track_quat("Z", "Y")
    cam.data.clip_start = max(distance * 0.005, 1e-4)
    cam.data.clip_end = distance * 20


def add_camera(scene, coll):
    data = bpy.data.cameras.new("Average Actions Camera")
    data.lens = 50.0
    data.sensor_fit = "AUTO"
    cam = bpy.data.objects.new("Average Actions Camera", data)
    coll.objects.link(cam)
    scene.camera = cam
    return cam


def add_world(scene):
    world = bpy.data.worlds.new("Average Actions World")
    top = (0.80, 0.83, 0.88)
    world.color = top
    if bpy.app.version < (5, 0, 0):  # always on from 5.0
        world.use_nodes = True
    if world.node_tree is not None:
        bg = next((n for n in world.node_tree.nodes if n.type == "BACKGROUND"), None)
        if bg is not None:
            bg.inputs["Color"].default_value = (*top, 1.0)
            bg.inputs["Strength"].default_value = 0.35
    scene.world = world
    return world


def add_ground(scene, coll, lo, hi):
    """A checker floor under the motion: two materials on a grid of 100 x 100 quads."""
    from . import figure
    size = float(max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]))
    tile = size / 4.0
    center = (lo + hi) / 2
    z = float(lo[2]) - 1e-4 * size
    n = 100
    x0 = center[0] - n * tile / 2
    y0 = center[1] - n * tile / 2
    verts = [(x0 + i * tile, y0 + j * tile, z) for j in range(n + 1) for i in range(n + 1)]
    faces = [(j * (n + 1) + i, j * (n + 1) + i + 1, (j + 1) * (n + 1) + i + 1,
              (j + 1) * (n + 1) + i) for j in range(n) for i in range(n)]
    mesh = bpy.data.meshes.new("Average Actions Ground")
    mesh.from_pydata(verts, [], faces)
    mesh.materials.append(figure.make_material("Average Actions Ground A", (0.80, 0.80, 0.80, 1)))
    mesh.materials.append(figure.make_material("Average Actions Ground B", (0.70, 0.71, 0.73, 1)))
    for mat, grey in zip(mesh.materials, (0.42, 0.34)):  # path-traced: a darker floor
        bsdf = next((nd for nd in mat.node_tree.nodes if nd.type == "BSDF_PRINCIPLED"), None) \
            if mat.node_tree else None
        if bsdf is not None:
            bsdf.inputs["Base Color"].default_value = (grey, grey, grey * 1.03, 1.0)
    idx = [(i + j) % 2 for j in range(n) for i in range(n)]
    mesh.polygons.foreach_set("material_index", idx)
    mesh.update()
    obj = bpy.data.objects.new("Average Actions Ground", mesh)
    coll.objects.link(obj)
    return obj


def add_lights(scene, coll, lo, hi):
    """Key sun, large soft fill and a rim light (used by Cycles/EEVEE; Workbench uses studio)."""
    size = float(np.linalg.norm(hi - lo)) or 1.0
    center = Vector(tuple((lo + hi) / 2))
    made = []
    specs = [("Key", "SUN", 2.2, (45, -35), 0.0), ("Fill", "AREA", 0.0, (-60, 20), 0.5),
             ("Rim", "AREA", 0.0, (160, 35), 0.4)]
    for name, kind, strength, (az, el), rel in specs:
        data = bpy.data.lights.new(f"Average Actions {name}", kind)
        obj = bpy.data.objects.new(f"Average Actions {name}", data)
        coll.objects.link(obj)
        d = Vector(tuple(view_direction(az, abs(el) + 20)))
        obj.location = center + d * size * 1.5
        obj.rotation_mode = "QUATERNION"
        obj.rotation_quaternion = d.to_track_quat("Z", "Y")
        if kind == "SUN":
            data.energy = strength
            data.angle = math.radians(8)
        else:
            data.size = size * 0.8
            data.energy = rel * (size * 1.5) ** 2  # watts grow with distance^2: same light
        made.append(obj)
    return made


def output_folder(job, subdir: str, patterns) -> Path:
    """``out_dir/renders/subdir``, made, without the render's own earlier files (``patterns``);
    nothing else is removed."""
    out = Path(job["out_dir"]) / "renders" / subdir
    out.mkdir(parents=True, exist_ok=True)
    for pattern in patterns:
        for f in out.glob(pattern):
            f.unlink()
    return out


def set_stage(scene, cast, job, fast: bool = False):
    """Hide from the render the scene's objects outside the render's collection (but the
    armatures), set the engine (``setup_engine``) and build the world, ground, lights and
    camera around the motion of the cast's figures (their boxes over about 60 frames):
    ``(engine identifier, camera, lo, hi, points)``, ``lo``/``hi`` ``(3,)`` the motion's box,
    ``points`` the corners of its boxes (a tighter camera fit)."""
    coll = render_collection(scene)
    keep = {o.name for o in coll.objects}
    for obj in scene.objects:
        if obj.name not in keep and obj.type != "ARMATURE":
            obj.hide_render = True
    ident = setup_engine(scene, job.get("engine", "WORKBENCH"), job["resolution"],
                         job.get("samples"), fast=fast)
    f0, f1 = cast.frames
    frames, pts = list(range(f0, f1 + 1)), []
    lo, hi = motion_bounds(scene, [a.figure for a in cast.all],
                           frames[::max(1, len(frames) // 60)] + [f1], pts)
    add_world(scene)
    add_ground(scene, coll, lo, hi)
    add_lights(scene, coll, lo, hi)
    return ident, add_camera(scene, coll), lo, hi, pts


def render_still(scene, path: Path, frame: int, ident: str) -> str:
    """Render ``frame`` to the PNG ``path``; returns the path as text."""
    scene.frame_set(frame)
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    if not path.exists():
        raise RuntimeError(f"{ident} wrote no image for frame {frame}")
    return str(path)
