"""The reference of an average, kept on the averaged armature so that a saved .blend keeps it.

Every run of Average Actions builds a :class:`addon.core.reference.Reference` from its result
(the average and the spread of its takes around it along the whole-body and the per-bone
warps, ``docs/COMPARE.md``) and stores it here:
the ``reference.npz`` bytes (``numpy.savez_compressed``, no pickled objects), base64 encoded,
in the object's string property ``average_actions_reference``. The property is declared on
``bpy.types.Object`` so that the Custom Properties panel does not list a megabyte of text; the
value itself is an ordinary ID property, saved with the file and copied with the object.

    store(obj, result, inputs)   # after baking (run.finish)
    load(obj) -> Reference       # ReferenceMissing when the object has none
"""
import base64
import binascii
import os
import tempfile
import zipfile

import bpy
import numpy as np

from ..core.reference import Reference, ReferenceFileError, build_reference, load_reference, save_reference
from ..core.rotations import EULER_ORDERS

PROP = "average_actions_reference"


class ReferenceMissing(ValueError):
    """The object holds no (readable) reference; the message is one line naming it."""


def skeleton(obj, bone_names):
    """``(parents, offsets)`` of ``bone_names`` on armature ``obj``, or ``(None, None)``.

    ``parents[b]``: the index of the nearest ancestor of bone ``b`` among ``bone_names`` (-1
    for the root); ``offsets[b]``: the bone's rest head relative to that ancestor's head, in
    armature space (the root's: its head). ``(None, None)`` when the bones do not form one
    hierarchy with the root first and every parent before its children (what forward
    kinematics needs)."""
    index = {n: b for b, n in enumerate(bone_names)}
    bones = obj.data.bones
    parents = np.full(len(bone_names), -1, dtype=np.int64)
    offsets = np.zeros((len(bone_names), 3))
    for b, name in enumerate(bone_names):
        bone = bones.get(name)
        if bone is None:
            return None, None
        up = bone.parent
        while up is not None and up.name not in index:
            up = up.parent
        head = np.array(bone.head_local, dtype=np.float64)
        if up is None:
            offsets[b] = head
        else:
            parents[b] = index[up.name]
            offsets[b] = head - np.array(up.head_local, dtype=np.float64)
    if parents[0] != -1 or np.any(parents[1:] < 0) or np.any(parents[1:] >= np.arange(1, len(parents))):
        return None, None
    return parents, offsets


def orders_of(inputs) -> list:
    """Every bone's Euler order (XYZ for quaternion and axis-angle bones)."""
    return [m if m in EULER_ORDERS else "XYZ"
            for m in (inputs.rotation_modes[n] for n in inputs.bone_names)]


def scene_fps(scene) -> float:
    return scene.render.fps / scene.render.fps_base


def reference_of(obj, result, inputs, fps=None) -> Reference:
    """The reference of a run: ``result`` (an ``AverageResult``) on ``obj``'s skeleton (the
    averaged armature, a copy of the lead take's), every bone in its rotation order, at ``fps``
    (default: the scene's frame rate)."""
    if fps is None:
        scene = obj.users_scene[0] if obj.users_scene else bpy.context.scene
        fps = scene_fps(scene)
    parents, offsets = skeleton(obj, list(inputs.bone_names))
    return build_reference(result, offsets=offsets, parents=parents, orders=orders_of(inputs), fps=fps,
                           per_bone=True)


def encode(ref: Reference) -> str:
    """``ref`` as base64 text of its ``reference.npz`` bytes."""
    folder = tempfile.mkdtemp(prefix="average-actions-ref-")
    path = os.path.join(folder, "reference.npz")
    try:
        save_reference(path, ref)
        with open(path, "rb") as fh:
            data = fh.read()
    finally:
        if os.path.exists(path):
            os.remove(path)
        os.rmdir(folder)
    return base64.b64encode(data).decode("ascii")


def decode(text: str, label: str) -> Reference:
    """The reference in base64 ``text``; ReferenceMissing (naming ``label``) when unreadable."""
    try:
        data = base64.b64decode(text.encode("ascii"), validate=True)
    except (binascii.Error, UnicodeEncodeError, ValueError):
        raise ReferenceMissing(f"{label}: its reference is damaged (not base64 text); "
                               "make it again with Average Actions") from None
    folder = tempfile.mkdtemp(prefix="average-actions-ref-")
    path = os.path.join(folder, "reference.npz")
    try:
        with open(path, "wb") as fh:
            fh.write(data)
        try:
            return load_reference(path)
        except (ReferenceFileError, zipfile.BadZipFile) as exc:
            reason = str(exc).split(": ", 1)[-1]
            raise ReferenceMissing(f"{label}: its reference cannot be read ({reason}); "
                                   "make it again with Average Actions") from None
    finally:
        if os.path.exists(path):
            os.remove(path)
        os.rmdir(folder)


def store(obj, result, inputs, fps=None) -> int:
    """Build the reference of ``result`` and keep it on ``obj``; returns its size in bytes
    (base64 text)."""
    text = encode(reference_of(obj, result, inputs, fps))
    obj[PROP] = text
    return len(text)


def has_reference(obj) -> bool:
    return obj is not None and PROP in obj.keys()


def size(obj) -> int:
    """Bytes the stored reference takes in the file (0 without one)."""
    return len(obj[PROP]) if has_reference(obj) else 0


def load(obj) -> Reference:
    """The reference stored on ``obj``.

    Raises
    ------
    ReferenceMissing
        ``"<name> has no reference: make it with Average Actions"`` (or why it cannot be read).
    """
    if not has_reference(obj):
        raise ReferenceMissing(f"{obj.name} has no reference: make it with Average Actions")
    value = obj[PROP]
    if not isinstance(value, str):
        raise ReferenceMissing(f"{obj.name}: its reference is damaged (not text); "
                               "make it again with Average Actions")
    return decode(value, obj.name)


def register():
    # declared so the Custom Properties panel leaves the long text out (it lists only ID
    # properties without a declaration, unless the Developer Extras are on)
    bpy.types.Object.average_actions_reference = bpy.props.StringProperty(
        name="Average Reference", default="", options={"HIDDEN"},
        description="The average and its takes' spread, for Compare Take (base64 of reference.npz)")


def unregister():
    if hasattr(bpy.types.Object, "average_actions_reference"):
        del bpy.types.Object.average_actions_reference
