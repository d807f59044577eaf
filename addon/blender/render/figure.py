"""A renderable body for any armature: a tapered cylinder per bone and a sphere per joint, one
mesh deformed by an Armature modifier."""
from __future__ import annotations

import bmesh
import bpy
import numpy as np
from mathutils import Matrix, Vector

from .body import helper_bones

AVERAGE_COLOR = (0.95, 0.38, 0.06, 1.0)
TAKE_COLORS = [
    (0.20, 0.50, 0.90), (0.15, 0.70, 0.45), (0.60, 0.35, 0.85), (0.90, 0.70, 0.15),
    (0.15, 0.70, 0.80), (0.85, 0.35, 0.55), (0.50, 0.65, 0.20), (0.45, 0.45, 0.75),
]
GHOST_ALPHA = 0.35
_TORSO = ("spine", "chest", "hips", "pelvis", "abdomen", "torso", "back", "waist")


def rig_size(arm_obj) -> float:
    """Extent of the rest skeleton (armature space): the diagonal of its bounding box."""
    pts = [p for b in arm_obj.data.bones for p in (b.head_local, b.tail_local)]
    return (float(np.linalg.norm(np.ptp(np.array(pts), 0))) if pts else 0.0) or 1.0


def make_material(name: str, color, shaded=None):
    """A material that looks the same in Workbench (``color``, RGBA) and Cycles/EEVEE (its
    node's Base Color: ``shaded``, else ``color``)."""
    mat = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    mat.diffuse_color = color
    mat.roughness = 0.55
    mat.metallic = 0.0
    if color[3] < 1.0:
        mat.surface_render_method = "BLENDED"
        mat.use_backface_culling = True
    if bpy.app.version < (5, 0, 0):  # always on from 5.0
        mat.use_nodes = True
    bsdf = next(n for n in mat.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    bsdf.inputs["Base Color"].default_value = shaded or color
    bsdf.inputs["Roughness"].default_value = 0.55
    bsdf.inputs["Alpha"].default_value = color[3]
    return mat


def build_figure(arm_obj, *, name: str, color=AVERAGE_COLOR, collection=None):
    """The skinned body of ``arm_obj`` (parented to it); the helper bones get none and are named
    in its ``average_actions_hidden`` (comma-separated)."""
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
    obj = bpy.data.objects.new(name, bpy.data.meshes.new(name + " mesh"))
    bm = bmesh.new()
    weight = bm.verts.layers.deform.verify()

    def add(made, bone):  # bind the new vertices to the bone's group at weight 1
        group = obj.vertex_groups.get(bone) or obj.vertex_groups.new(name=bone)
        for v in made["verts"]:
            v[weight][group.index] = 1.0

    def cylinder(p0, p1, r0, r1, bone):
        if (p1 - p0).length > 1e-9:
            rot = (p1 - p0).to_track_quat("Z", "Y").to_matrix().to_4x4()
            add(bmesh.ops.create_cone(bm, cap_ends=True, cap_tris=True, segments=12,
                                      radius1=r0, radius2=r1, depth=(p1 - p0).length,
                                      matrix=Matrix.Translation((p0 + p1) / 2) @ rot), bone)

    def sphere(c, r, bone):
        add(bmesh.ops.create_uvsphere(bm, u_segments=12, v_segments=8, radius=r,
                                      matrix=Matrix.Translation(c)), bone)

    for b in bones:
        r, head, tail = radius[b.name], b.head_local, b.tail_local
        is_leaf = not any(c.name not in skip for c in b.children)  # of the body
        if is_leaf and "head" in b.name.lower():
            cylinder(head, head.lerp(tail, 0.35), r * 0.8, r * 0.8, b.name)  # neck
            sphere(head.lerp(tail, 0.55), max(0.55 * b.length, 0.055 * size), b.name)
        else:
            if b.length > 1e-6:
                cylinder(head, tail, r, 0.72 * r, b.name)
            if is_leaf:
                sphere(tail, 0.85 * r, b.name)
        sphere(head, 1.18 * r, b.name)
        p = b.parent
        if p is not None and p.name not in skip and (p.tail_local - head).length > 1e-3 * size \
                and (p.head_local - head).length > 1e-3 * size:
            rp = min(radius[p.name], r)
            cylinder(p.head_local, head, rp, rp, p.name)
    for f in bm.faces:
        f.smooth = True
    bm.to_mesh(obj.data)
    bm.free()
    obj.data.materials.append(make_material(f"{name} material", color))
    (collection or bpy.context.scene.collection).objects.link(obj)
    obj.parent = arm_obj
    mod = obj.modifiers.new("Armature", "ARMATURE")
    mod.object = arm_obj
    mod.use_vertex_groups = True
    mod.use_bone_envelopes = False
    obj["average_actions_hidden"] = ",".join(sorted(skip))
    return obj


def hidden_of(figure_obj) -> set:
    """The bones ``build_figure`` left out of ``figure_obj``'s body."""
    return set(filter(None, str(figure_obj.get("average_actions_hidden", "")).split(",")))
