"""A renderable body for any armature: one skinned mesh per armature.

Per bone a tapered cylinder, per joint a sphere, all sized from the bone lengths and the rig's
overall size, in one mesh whose vertices belong at weight 1 to the vertex group of their bone and
deform through an Armature modifier (one object per armature, fast to build and to evaluate).
Gaps between a parent's head and a child's head (pelvis, shoulders in BVH rigs) get a link
cylinder bound to the parent. A leaf bone called like a head gets a head-sized sphere.
"""
from __future__ import annotations

import math

import bpy
import numpy as np
from mathutils import Matrix

AVERAGE_COLOR = (0.95, 0.38, 0.06, 1.0)
TAKE_COLORS = [
    (0.20, 0.50, 0.90), (0.15, 0.70, 0.45), (0.60, 0.35, 0.85), (0.90, 0.70, 0.15),
    (0.15, 0.70, 0.80), (0.85, 0.35, 0.55), (0.50, 0.65, 0.20), (0.45, 0.45, 0.75),
]
GHOST_ALPHA = 0.35
_TORSO = ("spine", "chest", "hips", "pelvis", "abdomen", "torso", "back", "waist")


def take_color(index: int, alpha: float = GHOST_ALPHA):
    r, g, b = TAKE_COLORS[index % len(TAKE_COLORS)]
    return (r, g, b, alpha)


def _basis(d):
    d = d / (np.linalg.norm(d) or 1.0)
    a = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(d, a)
    u /= np.linalg.norm(u)
    return u, np.cross(d, u)


class _MeshBuilder:
    """Vertices, quads/triangles and vertex groups of cylinders (12 sides) and spheres (12 x 8)."""

    def __init__(self):
        self.verts: list = []
        self.faces: list = []
        self.groups: dict[str, list[int]] = {}
        self.seg, self.rings = 12, 8
        ang = np.linspace(0.0, 2 * math.pi, self.seg, endpoint=False)
        self._cos, self._sin = np.cos(ang), np.sin(ang)

    def _add(self, pts, group):
        base = len(self.verts)
        self.verts.extend(map(tuple, pts))
        self.groups.setdefault(group, []).extend(range(base, base + len(pts)))
        return base

    def cylinder(self, p0, p1, r0, r1, group):
        p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
        d = p1 - p0
        if np.linalg.norm(d) < 1e-9:
            return
        u, v = _basis(d)
        ring = self._cos[:, None] * u + self._sin[:, None] * v
        pts = np.concatenate([p0 + r0 * ring, p1 + r1 * ring, [p0, p1]])
        b = self._add(pts, group)
        n = self.seg
        for i in range(n):
            k = (i + 1) % n
            self.faces.append((b + i, b + k, b + n + k, b + n + i))
            self.faces.append((b + 2 * n, b + k, b + i))            # cap at p0
            self.faces.append((b + 2 * n + 1, b + n + i, b + n + k))  # cap at p1

    def sphere(self, c, r, group):
        c = np.asarray(c, float)
        n, m = self.seg, self.rings
        pts = [c + (0, 0, r)]
        for j in range(1, m):
            th = math.pi * j / m
            z, s = math.cos(th), math.sin(th)
            pts.extend(c + r * np.stack([s * self._cos, s * self._sin, np.full(n, z)], 1))
        pts.append(c - (0, 0, r))
        b = self._add(np.asarray(pts), group)
        last = b + 1 + n * (m - 1)
        for i in range(n):
            k = (i + 1) % n
            self.faces.append((b, b + 1 + k, b + 1 + i))
            lo = b + 1 + n * (m - 2)
            self.faces.append((last, lo + i, lo + k))
        for j in range(m - 2):
            r0, r1 = b + 1 + n * j, b + 1 + n * (j + 1)
            for i in range(n):
                k = (i + 1) % n
                self.faces.append((r0 + i, r0 + k, r1 + k, r1 + i))


def rig_size(arm_obj) -> float:
    """Extent of the rest skeleton (armature space): the diagonal of its bounding box."""
    pts = [b.head_local for b in arm_obj.data.bones] + [b.tail_local for b in arm_obj.data.bones]
    if not pts:
        return 1.0
    a = np.array([tuple(p) for p in pts])
    return float(np.linalg.norm(a.max(0) - a.min(0))) or 1.0


def make_material(name: str, color):
    """A material that looks the same in Workbench (diffuse_color) and Cycles/EEVEE (nodes)."""
    mat = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    rgba = tuple(color) if len(color) == 4 else (*color, 1.0)
    mat.diffuse_color = rgba
    mat.roughness = 0.55
    mat.metallic = 0.0
    alpha = rgba[3]
    if alpha < 1.0:
        for attr, value in (("surface_render_method", "BLENDED"), ("blend_method", "BLEND")):
            try:
                setattr(mat, attr, value)
                break
            except (AttributeError, TypeError):
                pass
        try:
            mat.use_backface_culling = True
        except AttributeError:
            pass
    if bpy.app.version < (5, 0, 0):  # always on from 5.0
        mat.use_nodes = True
    nt = mat.node_tree
    if nt is not None:
        bsdf = next((n for n in nt.nodes if n.type == "BSDF_PRINCIPLED"), None)
        if bsdf is None:
            bsdf = nt.nodes.new("ShaderNodeBsdfPrincipled")
            out = next((n for n in nt.nodes if n.type == "OUTPUT_MATERIAL"), None) \
                or nt.nodes.new("ShaderNodeOutputMaterial")
            nt.links.new(bsdf.outputs[0], out.inputs[0])
        bsdf.inputs["Base Color"].default_value = rgba
        bsdf.inputs["Roughness"].default_value = 0.55
        if "Alpha" in bsdf.inputs:
            bsdf.inputs["Alpha"].default_value = alpha
    return mat


def build_figure(arm_obj, *, name: str | None = None, color=AVERAGE_COLOR, collection=None):
    """Build the skinned body mesh of ``arm_obj`` and return its object (parented to the rig).

    The bones that are not part of the figure (``body.helper_bones``) get no body; the object's
    ``average_actions_hidden`` names them (comma-separated)."""
    if arm_obj.type != "ARMATURE":
        raise TypeError(f"{arm_obj.name} is not an armature")
    from .body import helper_bones
    skip = helper_bones(arm_obj)
    bones = [b for b in arm_obj.data.bones if b.name not in skip]
    size = rig_size(arm_obj)
    # size ~ the skeleton's bbox diagonal; a standing human is ~0.9 of it tall
    radius = {}
    for b in bones:
        low = b.name.lower()
        if any(w in low for w in _TORSO):
            radius[b.name] = 0.050 * size
        elif "neck" in low:
            radius[b.name] = 0.024 * size
        else:
            radius[b.name] = float(np.clip(0.14 * b.length, 0.016 * size, 0.036 * size))
    mb = _MeshBuilder()
    for b in bones:
        r = radius[b.name]
        head, tail = np.array(tuple(b.head_local)), np.array(tuple(b.tail_local))
        is_leaf = not any(c.name not in skip for c in b.children)  # of the body
        if is_leaf and "head" in b.name.lower():
            mb.cylinder(head, head + 0.35 * (tail - head), r * 0.8, r * 0.8, b.name)  # neck
            mb.sphere(head + 0.55 * (tail - head), max(0.55 * b.length, 0.055 * size), b.name)
        else:
            if b.length > 1e-6:
                mb.cylinder(head, tail, r, 0.72 * r, b.name)
            if is_leaf:
                mb.sphere(tail, 0.85 * r, b.name)
        mb.sphere(head, 1.18 * r, b.name)
        p = b.parent
        if p is not None and p.name not in skip:
            phead = np.array(tuple(p.head_local))
            gap_tail = np.linalg.norm(np.array(tuple(p.tail_local)) - head)
            if gap_tail > 1e-3 * size and np.linalg.norm(phead - head) > 1e-3 * size:
                rp = min(radius[p.name], r)
                mb.cylinder(phead, head, rp, rp, p.name)
    mesh = bpy.data.meshes.new((name or f"{arm_obj.name} body") + " mesh")
    mesh.from_pydata(mb.verts, [], mb.faces)
    mesh.validate(clean_customdata=False)
    if hasattr(mesh, "shade_smooth"):
        mesh.shade_smooth()
    else:
        mesh.polygons.foreach_set("use_smooth", [True] * len(mesh.polygons))
    mesh.update()
    obj = bpy.data.objects.new(name or f"{arm_obj.name} body", mesh)
    (collection or bpy.context.scene.collection).objects.link(obj)
    for bone_name, idx in mb.groups.items():
        obj.vertex_groups.new(name=bone_name).add(idx, 1.0, "REPLACE")
    mat = make_material(f"{obj.name} material", color)
    mesh.materials.append(mat)
    obj.parent = arm_obj
    obj.matrix_parent_inverse = Matrix.Identity(4)
    obj.matrix_basis = Matrix.Identity(4)
    mod = obj.modifiers.new("Armature", "ARMATURE")
    mod.object = arm_obj
    mod.use_vertex_groups = True
    mod.use_bone_envelopes = False
    obj["average_actions_figure"] = arm_obj.name
    obj["average_actions_hidden"] = ",".join(sorted(skip))
    return obj


def hidden_of(figure_obj) -> set:
    """The bones ``build_figure`` left out of ``figure_obj``'s body."""
    return set(filter(None, str(figure_obj.get("average_actions_hidden", "")).split(",")))
