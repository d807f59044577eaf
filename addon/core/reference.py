"""The reference a new take is compared against: the average and how far its takes stray from it,
stored as ``reference.npz`` (``numpy.savez_compressed``, no pickles; keys and shapes in
:data:`KEYS`; the method in ``docs/COMPARE.md``)."""

from __future__ import annotations

import json
import os
import zipfile
from dataclasses import dataclass, field

import numpy as np

from . import kinematics
from .atomic import replacing
from .dba import align
from .measures import aligned_angles, bone_statistics
from .resample import nearest_indices
from .rotations import EULER_ORDERS, euler_alternative, make_continuous, quat_to_euler

SCHEMA_VERSION = 1

# key -> (required, kind, shape): kind the dtype family checked on load; shape in L frames,
# B bones and K takes (None: not checked)
KEYS = {
    "schema_version": (True, "i", None),
    "average": (True, "f", "LB4"),
    "fps": (True, "f", ""),
    "bone_names": (True, "U", "B"),
    "orders": (True, "U", "B"),
    "take_names": (True, "U", "K"),
    "take_lengths": (True, "i", "K"),
    "distances": (True, "f", "KB"),
    "spread_mean_deg": (True, "f", "LB"),
    "spread_std_deg": (True, "f", "LB"),
    "take_time_s": (True, "f", "KL"),
    "euler_average_deg": (True, "f", "LB3"),
    "euler_mean_deg": (True, "f", "LB3"),
    "euler_std_deg": (True, "f", "LB3"),
    "settings_json": (True, "U", None),
    "root_positions": (False, "f", "L3"),
    "joint_positions": (False, "f", "LB3"),
    "parents": (False, "i", "B"),
    "offsets": (False, "f", "B3"),
    "spread_mean_bone_deg": (False, "f", "LB"),
    "spread_std_bone_deg": (False, "f", "LB"),
}
_KIND_NAMES = {"f": "numbers", "i": "integers", "U": "text"}


class ReferenceFileError(ValueError):
    """A ``reference.npz`` that cannot be used; the message is one line naming the file."""


@dataclass
class Reference:
    """The average of K reference takes and their spread around it; L frames, B bones.

    Every field is a key of ``reference.npz`` with the shape in :data:`KEYS` (meanings in
    ``docs/COMPARE.md``); ``settings``: the averaging's settings plus ``per_bone`` (bool).
    """

    average: np.ndarray
    fps: float
    bone_names: list
    orders: list
    take_names: list
    take_lengths: np.ndarray
    distances: np.ndarray
    spread_mean_deg: np.ndarray
    spread_std_deg: np.ndarray
    take_time_s: np.ndarray
    euler_average_deg: np.ndarray
    euler_mean_deg: np.ndarray
    euler_std_deg: np.ndarray
    root_positions: np.ndarray | None = None
    joint_positions: np.ndarray | None = None
    parents: np.ndarray | None = None
    offsets: np.ndarray | None = None
    spread_mean_bone_deg: np.ndarray | None = None
    spread_std_bone_deg: np.ndarray | None = None
    settings: dict = field(default_factory=dict)
    schema_version: int = SCHEMA_VERSION

    @property
    def frames(self) -> int:
        """L, the number of frames of the average."""
        return int(self.average.shape[0])

    @property
    def n_takes(self) -> int:
        """K, the number of reference takes."""
        return int(self.distances.shape[0])


def _shift_near(curve: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """``curve`` (L, 3) with each component shifted by a whole turn to lie nearest ``ref``."""
    d = np.median(curve - ref, axis=0)
    return curve - 2 * np.pi * np.round(d / (2 * np.pi))


def euler_near(q, reference_euler, order: str) -> np.ndarray:
    """Euler angles (radians, (L, 3)) of ``q`` (L, 4), continuous in time, on the Euler branch
    and whole turn nearest ``reference_euler`` (L, 3): what to draw beside the reference curve.
    Many curves at once: ``q`` (L, N, 4) and ``reference_euler`` (L, N, 3), each on its own."""
    e = np.unwrap(quat_to_euler(q, order, continuous=True), axis=0)
    a = _shift_near(e, reference_euler)
    b = _shift_near(euler_alternative(e, order), reference_euler)
    # switch branch only for a clear gain (0.5 degree mean) so ordinary curves keep their angles
    gain = np.mean(np.abs(a - reference_euler), axis=(0, -1)) - np.mean(np.abs(b - reference_euler), axis=(0, -1))
    return np.where(np.reshape(gain > np.radians(0.5), np.shape(gain) + (1,)), b, a)


def euler_curves(q, orders) -> np.ndarray:
    """Continuous Euler angles (radians) ``(L, B, 3)`` of ``q`` (L, B, 4), bone ``b`` in
    ``orders[b]`` (the bones of one order converted together)."""
    q = np.asarray(q, dtype=np.float64)
    out = np.empty(q.shape[:2] + (3,))
    for order, idx in _by_order(orders):
        out[:, idx] = np.unwrap(quat_to_euler(q[:, idx], order, continuous=True), axis=0)
    return out


def _by_order(orders) -> list:
    """``[(order, bone indices)]``: the bones of every Euler order."""
    return [(o, np.array([b for b, x in enumerate(orders) if x == o])) for o in sorted(set(orders))]


def middle_frames(i, j, n_l: int) -> np.ndarray:
    """``(L,)`` per average frame the middle one of the take frames aligned to it by the path
    steps ``(i, j)`` (average frame, take frame)."""
    order = np.lexsort((j, i))
    i_s, j_s = i[order], j[order]
    starts = np.searchsorted(i_s, np.arange(n_l))
    return j_s[np.minimum(starts + np.bincount(i_s, minlength=n_l) // 2, len(j_s) - 1)]


def build_reference(result, *, offsets=None, parents=None, orders=None, fps,
                    per_bone: bool = False) -> Reference:
    """The reference of an averaging run: the average and the spread of its takes around it.

    Parameters
    ----------
    result : AverageResult (``smoothed`` (L, B, 4), ``resampled`` (K, L, B, 4), ...)
    offsets, parents : (B, 3) rest offsets and (B,) parent indices (-1: root), optional; with
        both, the joint positions by forward kinematics (the kick phases need them).
    orders : B Euler orders (Blender's ``rotation_mode``; "XYZ" when not given).
    fps : frame rate of the reference takes and of the average.
    per_bone : also measure the spread along per-bone warps (``spread_*_bone_deg``).
    """
    fps = float(fps)
    avg = make_continuous(np.asarray(result.smoothed, dtype=np.float64), axis=0)
    takes = np.asarray(result.resampled, dtype=np.float64)
    n_k, n_l, n_b = takes.shape[:3]
    orders = ["XYZ"] * n_b if orders is None else [str(o).upper() for o in orders]
    settings = dict(getattr(result, "settings", {}) or {})
    cost = settings.get("cost", "abs")
    band = settings.get("band")
    lengths = np.asarray(result.take_lengths, dtype=np.int64)
    root = getattr(result, "root_smoothed", None)
    root = None if root is None else np.asarray(root, dtype=np.float64)
    par = None if parents is None else np.asarray(parents, dtype=np.int64)
    off = None if offsets is None else np.asarray(offsets, dtype=np.float64)
    joints = None
    if par is not None and off is not None:
        local = np.repeat(off[None], n_l, axis=0)
        if root is not None:
            local[:, 0] = root
        joints = kinematics.forward_kinematics(par, avg, local)[0]

    whole = align(avg, takes, mode="whole-body", cost=cost, band=band)
    mean, std = bone_statistics(aligned_angles(avg, takes, whole, per_take=True))
    mean_b = std_b = None
    if per_bone:
        al = align(avg, takes, mode="per-bone", cost=cost, band=band)
        mean_b, std_b = bone_statistics(aligned_angles(avg, takes, al, per_take=True))

    # every reference take's own clock at every average frame (mean of its aligned frames)
    take_time = np.empty((n_k, n_l))
    middle = np.empty((n_k, n_l), dtype=np.int64)  # for the Euler band
    for k in range(n_k):
        sel = whole.take == k
        i, j = whole.i[sel], whole.j[sel]
        orig = nearest_indices(int(lengths[k]), n_l)[j]
        counts = np.bincount(i, minlength=n_l)
        take_time[k] = np.bincount(i, weights=orig, minlength=n_l) / np.maximum(counts, 1) / fps
        middle[k] = middle_frames(i, j, n_l)

    e_avg = euler_curves(avg, orders)
    e_takes = np.empty((n_k, n_l, n_b, 3))
    retimed = takes[np.arange(n_k)[:, None], middle]  # (K, L, B, 4)
    for order, idx in _by_order(orders):  # every take and bone of one order at once
        q = np.moveaxis(retimed[:, :, idx], 0, 1).reshape(n_l, n_k * len(idx), 4)
        ref = np.broadcast_to(e_avg[:, None, idx], (n_l, n_k, len(idx), 3)).reshape(n_l, -1, 3)
        e = euler_near(q, ref, order).reshape(n_l, n_k, len(idx), 3)
        e_takes[:, :, idx] = np.moveaxis(e, 1, 0)
    e_mean, e_std = bone_statistics(np.degrees(e_takes))

    settings["per_bone"] = bool(per_bone)
    return Reference(
        average=avg, fps=fps, bone_names=list(result.bone_names), orders=orders,
        take_names=[str(t) for t in result.take_names], take_lengths=lengths,
        distances=np.asarray(result.normalized_distance, dtype=np.float64).reshape(n_k, n_b),
        spread_mean_deg=mean, spread_std_deg=std, take_time_s=take_time,
        euler_average_deg=np.degrees(e_avg), euler_mean_deg=e_mean, euler_std_deg=e_std,
        root_positions=root, joint_positions=joints, parents=par, offsets=off,
        spread_mean_bone_deg=mean_b, spread_std_bone_deg=std_b, settings=settings,
    )


def save_reference(path, ref: Reference) -> str:
    """Write ``ref`` to ``path`` (a name ending in ``.npz``) with ``numpy.savez_compressed``,
    through a temporary file beside it. Returns the path written."""
    path = os.fspath(path)
    if not path.endswith(".npz"):
        raise ValueError(f"{path}: a reference file name must end in .npz")
    arrays = {}
    for key, (_, kind, _) in KEYS.items():
        value = SCHEMA_VERSION if key == "schema_version" else getattr(ref, key, None)
        if key == "settings_json":
            arrays[key] = np.array(json.dumps(  # numpy scalars and arrays as plain JSON values
                ref.settings, sort_keys=True,
                default=lambda v: v.tolist() if isinstance(v, (np.generic, np.ndarray)) else str(v)))
        elif kind == "U":
            arrays[key] = np.array([str(v) for v in value], dtype=str)
        elif value is not None:
            arrays[key] = np.asarray(value, dtype=np.int64 if kind == "i" else np.float64)
    with replacing(path) as fh:  # a file object: numpy adds no suffix; a reader never sees half a file
        np.savez_compressed(fh, **arrays)
    return path


def load_reference(path) -> Reference:
    """Read a ``reference.npz`` written by :func:`save_reference`.

    Raises
    ------
    ReferenceFileError
        One line naming the file (as given) and what is wrong.
    """
    name = os.fspath(path)

    def bad(reason):
        return ReferenceFileError(f"{name}: {reason}")

    if not os.path.exists(name):
        raise bad("no such reference file")
    try:
        with np.load(name, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise bad(f"not a reference file (cannot read it as .npz: {reason})") from None
    if "schema_version" not in data:
        raise bad("not a reference file (no schema_version)")
    try:
        version = int(data["schema_version"])
    except (TypeError, ValueError):
        raise bad("not a reference file (schema_version is not a number)") from None
    if version != SCHEMA_VERSION:
        raise bad(f"reference schema version {version}; this version of Average Actions reads "
                  f"version {SCHEMA_VERSION} (build the reference again)")
    for key, (required, kind, _) in KEYS.items():
        if key not in data:
            if required:
                raise bad(f"reference file lacks '{key}'")
            continue
        allowed = ("f", "i") if kind == "f" else (kind,)
        if data[key].dtype.kind not in allowed and data[key].size:
            raise bad(f"'{key}' has the wrong type ({data[key].dtype}), expected {_KIND_NAMES[kind]}")

    avg = data["average"].astype(np.float64)
    if avg.ndim != 3 or avg.shape[-1] != 4 or avg.shape[0] < 1:
        raise bad(f"'average' must be (frames, bones, 4), got shape {avg.shape}")
    n_l, n_b = avg.shape[:2]
    n_k = int(data["take_lengths"].size)
    size = {"L": n_l, "B": n_b, "K": n_k, "3": 3, "4": 4}
    for key, (_, _, spec) in KEYS.items():
        shape = None if spec is None else tuple(size[c] for c in spec)
        if key in data and shape is not None and data[key].shape != shape:
            raise bad(f"'{key}' has shape {data[key].shape}, expected {shape} "
                      f"for {n_l} frames, {n_b} bones and {n_k} takes")
    for key in ("average", "fps", "distances", "spread_mean_deg", "spread_std_deg", "take_time_s"):
        if not np.all(np.isfinite(data[key])):
            raise bad(f"'{key}' holds NaN or infinite values")
    fps = float(data["fps"])
    if fps <= 0:
        raise bad(f"frame rate {fps} is not positive")
    orders = [str(o) for o in data["orders"]]
    for b, o in enumerate(orders):
        if o not in EULER_ORDERS:
            raise bad(f"bone {data['bone_names'][b]}: unknown Euler order {o!r}")
    try:
        settings = json.loads(str(data["settings_json"]))
    except ValueError:
        raise bad("'settings_json' is not JSON") from None
    if "parents" in data:
        par = data["parents"]
        if par.size and (par[0] != -1 or np.any(par[1:] < 0) or np.any(par[1:] >= np.arange(1, n_b))):
            raise bad("'parents' must list the root first (-1) and every parent before its children")

    values = {key: data[key].astype(np.int64 if kind == "i" else np.float64)
              for key, (_, kind, _) in KEYS.items() if key in data and kind != "U"}
    values.update(schema_version=version, fps=fps, orders=orders, settings=settings,
                  bone_names=[str(n) for n in data["bone_names"]],
                  take_names=[str(n) for n in data["take_names"]])
    return Reference(**values)
