"""What an average keeps on its armature, saved with the .blend: the tag that marks it, its
takes and warping paths (for the renders), and its reference (for Compare Take).

Every run of Average Actions builds a :class:`addon.core.reference.Reference` from its result
(the average and the spread of its takes around it along the whole-body and the per-bone
warps, ``docs/COMPARE.md``) and stores it here:
the ``reference.npz`` bytes (``numpy.savez_compressed``, no pickled objects), base64 encoded,
in the object's string property ``average_actions_reference``. The property is declared on
``bpy.types.Object`` so that the Custom Properties panel does not list a megabyte of text; the
value itself is an ordinary ID property, saved with the file and copied with the object.

    remember_result(obj, takes, paths, lengths)   # the renders' inputs
    store(obj, result, fps)                       # after baking
    load(obj) -> Reference                        # ReferenceMissing when the object has none
"""
import base64
import binascii
import dataclasses
import json
import os
import tempfile
import zipfile

import bpy
import numpy as np

from ..core import rotations
from ..core.reference import Reference, ReferenceFileError, build_reference, load_reference, save_reference
from ..core.rotations import EULER_ORDERS

PROP = "average_actions_reference"
RENDER_PROP = "average_actions_render"  # the takes and warping paths, for the renders
RESULT_TAG = "average_actions_result"  # marks an armature made by a run


def remember_result(average_obj, take_objs, paths=None, take_lengths=None, take_starts=None) -> None:
    """Store what the render operators need on the average object (saved with the file):
    its takes (objects or names), the warping paths ``[average frame, take frame]`` in the
    averaged (resampled) frames, and where the averaged part of every take lies in the scene:
    ``take_starts`` (its first kept frame, default the action's start) and ``take_lengths``
    (scene frames it spans, plus one)."""
    average_obj[RENDER_PROP] = json.dumps({
        "takes": [o if isinstance(o, str) else o.name for o in take_objs],
        "paths": None if paths is None else [[[int(a), int(b)] for a, b in p] for p in paths],
        "take_lengths": None if take_lengths is None else [float(n) for n in take_lengths],
        "take_starts": None if take_starts is None else [float(s) for s in take_starts],
    })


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


def scene_fps(scene) -> float:
    return scene.render.fps / scene.render.fps_base


def pose_space_result(result, bones):
    """``result`` with its rotations (joint convention: the BVH reader's and ``read_actions``')
    in pose-bone space, ``R_rest^-1 q R_rest`` per bone of ``bones`` (the armature's bones of
    ``result.bone_names``, in order), bones named as in Blender: what Compare Take reads from
    armatures. Angles between rotations, so every distance and spread, are the same."""
    rest = np.stack([rotations.matrix_to_quat(np.array(b.matrix_local, dtype=np.float64)[:3, :3])
                     for b in bones])
    inv = rotations.quat_conjugate(rest)

    def conv(q):
        return rotations.quat_multiply(rotations.quat_multiply(inv, q), rest)

    return dataclasses.replace(result, raw=conv(result.raw), smoothed=conv(result.smoothed),
                               resampled=conv(result.resampled), bone_names=[b.name for b in bones])


def reference_of(obj, result, fps, bones=None) -> Reference:
    """The reference of a run: ``result`` on ``obj``'s skeleton (the averaged armature), every
    bone in its rotation order, at ``fps``; ``bones``: see :func:`pose_space_result` (default:
    ``obj``'s bones named like the result's)."""
    posed = pose_space_result(result, bones or [obj.data.bones[n] for n in result.bone_names])
    modes = [obj.pose.bones[n].rotation_mode for n in posed.bone_names]
    parents, offsets = skeleton(obj, list(posed.bone_names))
    return build_reference(posed, offsets=offsets, parents=parents, fps=fps, per_bone=True,
                           orders=[m if m in EULER_ORDERS else "XYZ" for m in modes])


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


def store(obj, result, fps, bones=None) -> int:
    """Build the reference of ``result`` (see :func:`reference_of`) and keep it on ``obj``;
    returns its size in bytes (base64 text)."""
    text = encode(reference_of(obj, result, fps, bones))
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
