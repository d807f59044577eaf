"""Build armatures and takes for the Blender tests."""
import hashlib

import bpy
import numpy as np

# name, parent, head, tail
BONES = (
    ("Hips", None, (0, 0, 1.0), (0, 0, 1.2)),
    ("Spine", "Hips", (0, 0, 1.2), (0, 0, 1.5)),
    ("Head", "Spine", (0, 0, 1.5), (0, 0.05, 1.75)),
    ("LeftArm", "Spine", (0.15, 0, 1.45), (0.45, 0.02, 1.40)),
    ("RightArm", "Spine", (-0.15, 0, 1.45), (-0.45, 0.02, 1.40)),
    ("LeftLeg", "Hips", (0.1, 0, 1.0), (0.12, 0.03, 0.55)),
    ("RightLeg", "Hips", (-0.1, 0, 1.0), (-0.12, -0.03, 0.55)),
)


def make_armature(name, bones=BONES, rotation_mode="QUATERNION"):
    """A linked armature object with the given bones, in object mode."""
    arm = bpy.data.armatures.new(name)
    obj = bpy.data.objects.new(name, arm)
    bpy.context.scene.collection.objects.link(obj)
    for o in list(bpy.context.selected_objects):
        o.select_set(False)
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    bpy.ops.object.mode_set(mode="EDIT")
    for bname, parent, head, tail in bones:
        eb = arm.edit_bones.new(bname)
        eb.head, eb.tail = head, tail
        if parent:
            eb.parent = arm.edit_bones[parent]
    bpy.ops.object.mode_set(mode="OBJECT")
    modes = rotation_mode if isinstance(rotation_mode, dict) else {}
    for pb in obj.pose.bones:
        pb.rotation_mode = modes.get(pb.name, rotation_mode if isinstance(rotation_mode, str) else "QUATERNION")
    return obj


def smooth_motion(frames, n_bones, seed=0, amplitude=0.8):
    """``(T, B, 4)`` smooth unit quaternions (random sums of sines as rotation vectors)."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 1, frames)[:, None, None]
    freq = rng.uniform(0.5, 2.0, (1, n_bones, 3))
    phase = rng.uniform(0, 2 * np.pi, (1, n_bones, 3))
    rv = amplitude * np.sin(2 * np.pi * freq * t + phase)
    angle = np.linalg.norm(rv, axis=-1, keepdims=True)
    axis = rv / np.where(angle > 0, angle, 1)
    return np.concatenate([np.cos(angle / 2), axis * np.sin(angle / 2)], axis=-1)


def key_take(obj, quats, root_loc=None, frame_start=1, name=None, step=1):
    """Key ``quats`` (T, B, 4) on ``obj``'s bones in their rotation modes with
    ``keyframe_insert`` (every ``step`` frames), like a user would; returns the action."""
    from mathutils import Quaternion
    obj.animation_data_create()
    names = [pb.name for pb in obj.pose.bones]
    last = quats.shape[0] - 1
    frames = sorted(set(range(0, quats.shape[0], step)) | {last})
    prev = {}
    for f in frames:
        for b, bname in enumerate(names):
            pb = obj.pose.bones[bname]
            q = Quaternion(quats[f, b])
            if pb.rotation_mode == "QUATERNION":
                if bname in prev and q.dot(prev[bname]) < 0:
                    q.negate()
                prev[bname] = q
                pb.rotation_quaternion = q
                pb.keyframe_insert("rotation_quaternion", frame=frame_start + f, group=bname)
            elif pb.rotation_mode == "AXIS_ANGLE":
                axis, angle = q.to_axis_angle()
                pb.rotation_axis_angle = (angle, *axis)
                pb.keyframe_insert("rotation_axis_angle", frame=frame_start + f, group=bname)
            else:
                e = q.to_euler(pb.rotation_mode, prev.get(bname)) if bname in prev else \
                    q.to_euler(pb.rotation_mode)
                prev[bname] = e
                pb.rotation_euler = e
                pb.keyframe_insert("rotation_euler", frame=frame_start + f, group=bname)
        if root_loc is not None:
            pb = obj.pose.bones[names[0]]
            pb.location = root_loc[f]
            pb.keyframe_insert("location", frame=frame_start + f, group=names[0])
    action = obj.animation_data.action
    if name:
        action.name = name
    return action


def copy_take(obj, name):
    """A second armature object with copied data and a copied action."""
    new = obj.copy()
    new.data = obj.data.copy()
    new.name = name
    bpy.context.scene.collection.objects.link(new)
    act = obj.animation_data.action.copy()
    act.name = name
    new.animation_data.action = act
    if hasattr(new.animation_data, "action_slot") and len(act.slots):
        new.animation_data.action_slot = act.slots[0]
    return new


def select(objs, active=None):
    for o in list(bpy.context.selected_objects):
        o.select_set(False)
    for o in objs:
        o.select_set(True)
    bpy.context.view_layer.objects.active = active or objs[0]


def scene_state():
    """Names of every object, action and armature in the file."""
    return (sorted(o.name for o in bpy.data.objects), sorted(a.name for a in bpy.data.actions),
            sorted(a.name for a in bpy.data.armatures))


def fcurves_hash(objs):
    """A hash of every input F-curve's keyframe points (and of the bones' rotation modes)."""
    from addon.blender import action_compat
    h = hashlib.sha256()
    for obj in objs:
        h.update(obj.name.encode())
        for pb in obj.pose.bones:
            h.update(f"{pb.name}:{pb.rotation_mode}".encode())
        fcs = sorted(action_compat.iter_fcurves(obj), key=lambda fc: (fc.data_path, fc.array_index))
        for fc in fcs:
            h.update(f"{fc.data_path}[{fc.array_index}]".encode())
            n = len(fc.keyframe_points)
            for attr in ("co", "handle_left", "handle_right"):
                buf = np.zeros(2 * n, dtype=np.float64)
                fc.keyframe_points.foreach_get(attr, buf)
                h.update(buf.tobytes())
            h.update(str([(k.interpolation, k.easing) for k in fc.keyframe_points]).encode())
        h.update(np.array([v for row in obj.matrix_world for v in row]).tobytes())
    return h.hexdigest()


def pose_rotations(obj, bone_names, frames):
    """``(T, B, 4)`` armature-space rotations and ``(T, B, 3)`` head positions from evaluated
    pose matrices."""
    scene = bpy.context.scene
    q = np.zeros((len(frames), len(bone_names), 4))
    p = np.zeros((len(frames), len(bone_names), 3))
    for i, f in enumerate(frames):
        scene.frame_set(f)
        for b, n in enumerate(bone_names):
            m = obj.pose.bones[n].matrix
            q[i, b] = m.to_quaternion()
            p[i, b] = m.translation
    return q, p


def quat_angle(a, b):
    """Rotation angle between unit quaternions, stable for tiny angles (no arccos near 1):
    |q1 - q2| = 2 sin(angle / 4) for the closer sign."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    d = np.minimum(np.linalg.norm(a - b, axis=-1), np.linalg.norm(a + b, axis=-1))
    return 4 * np.arcsin(np.clip(d / 2, 0.0, 1.0))


def blender_import(path, name=None, **kw):
    """``path`` through Blender's own BVH importer (File > Import > BVH, ``io_anim_bvh``, its
    defaults unless ``kw`` says otherwise); returns the new armature."""
    import addon_utils
    addon_utils.enable("io_anim_bvh", default_set=True)
    before = set(bpy.data.objects)
    bpy.ops.import_anim.bvh(filepath=str(path), **kw)
    new = [o for o in bpy.data.objects if o not in before and o.type == "ARMATURE"]
    assert len(new) == 1, new
    if name:
        new[0].name = name
    return new[0]
