"""What an average keeps on its armature: its tag, its takes and warping paths (renders) and
its reference (Compare Take), ``reference.npz`` as base64 text in :data:`PROP`."""
import base64
import binascii
import dataclasses
import json
import os
import tempfile
import zipfile
from pathlib import Path

import numpy as np

from ..core.reference import Reference, ReferenceFileError, build_reference, load_reference, save_reference
from ..core.rotations import EULER_ORDERS
from .read_actions import bvh_pose, hierarchy_order, rest

PROP = "average_actions_reference"
RENDER_PROP = "average_actions_render"  # the takes and warping paths, for the renders
RESULT_TAG = "average_actions_result"  # marks an armature made by a run


def remember_result(average_obj, take_objs, paths=None, take_lengths=None, take_starts=None) -> None:
    """Keep what the renders need on the average: its takes (objects or names), the warping
    paths ``[average frame, take frame]`` in the resampled frames, and the scene frames of
    every take's averaged part (``take_starts``: its first; ``take_lengths``: frames spanned + 1)."""
    average_obj[RENDER_PROP] = json.dumps({
        "takes": [o if isinstance(o, str) else o.name for o in take_objs],
        "paths": None if paths is None else [[[int(a), int(b)] for a, b in p] for p in paths],
        "take_lengths": None if take_lengths is None else [float(n) for n in take_lengths],
        "take_starts": None if take_starts is None else [float(s) for s in take_starts],
    })


class ReferenceMissing(ValueError):
    """The object holds no (readable) reference; the message is one line naming it."""


def skeleton(obj, bone_names):
    """``(parents (B,), offsets (B, 3))`` of ``bone_names`` on ``obj``: the nearest ancestor among
    them (-1: the root) and the rest head from its head (armature axes); ``(None, None)`` unless
    they form one hierarchy in depth-first order, the root first."""
    if any(n not in obj.data.bones for n in bone_names):
        return None, None
    order, parents = hierarchy_order(obj, bone_names)
    if order != list(bone_names) or -1 in parents[1:]:
        return None, None
    return np.asarray(parents, dtype=np.int64), rest(obj, order, parents)[2]


def reference_of(obj, result, fps, bones=None) -> Reference:
    """The reference of ``result`` on the skeleton of ``obj`` (the average) at ``fps``, its
    rotations in pose-bone space as Compare Take reads armatures; ``bones``: the armature's
    bones of ``result.bone_names`` (default: those of the same names)."""
    names = [b.name for b in bones] if bones else list(result.bone_names)

    def posed(q):  # R_rest^-1 q R_rest per bone
        return bvh_pose(obj, names, [-1] * len(names), q)[0]

    posed_result = dataclasses.replace(result, raw=posed(result.raw), smoothed=posed(result.smoothed),
                                       resampled=posed(result.resampled), bone_names=names)
    parents, offsets = skeleton(obj, names)
    modes = [obj.pose.bones[n].rotation_mode for n in names]
    return build_reference(posed_result, offsets=offsets, parents=parents, fps=fps, per_bone=True,
                           orders=[m if m in EULER_ORDERS else "XYZ" for m in modes])


def store(obj, result, fps, bones=None) -> None:
    """Keep the reference of ``result`` (:func:`reference_of`) on ``obj``."""
    with tempfile.TemporaryDirectory(prefix="average-actions-ref-") as folder:
        path = os.path.join(folder, "reference.npz")
        save_reference(path, reference_of(obj, result, fps, bones))
        obj[PROP] = base64.b64encode(Path(path).read_bytes()).decode("ascii")


def has_reference(obj) -> bool:
    return obj is not None and PROP in obj.keys()


def load(obj) -> Reference:
    """The reference stored on ``obj``; ReferenceMissing saying why there is none."""
    if not has_reference(obj):
        raise ReferenceMissing(f"{obj.name} has no reference: make it with Average Actions")
    again = "make it again with Average Actions"
    value = obj[PROP]
    if not isinstance(value, str):
        raise ReferenceMissing(f"{obj.name}: its reference is damaged (not text); {again}")
    try:
        data = base64.b64decode(value.encode("ascii"), validate=True)
    except (binascii.Error, UnicodeEncodeError, ValueError):
        raise ReferenceMissing(f"{obj.name}: its reference is damaged (not base64 text); {again}") from None
    with tempfile.TemporaryDirectory(prefix="average-actions-ref-") as folder:
        path = os.path.join(folder, "reference.npz")
        Path(path).write_bytes(data)
        try:
            return load_reference(path)
        except (ReferenceFileError, zipfile.BadZipFile) as exc:
            reason = str(exc).split(": ", 1)[-1]
            raise ReferenceMissing(f"{obj.name}: its reference cannot be read ({reason}); {again}") from None
