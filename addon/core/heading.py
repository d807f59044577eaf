"""Which way is up, which way a take faces and travels, and turning takes to one heading.

Takes of one action are often recorded facing different ways (a walk there and back, a kick
towards another wall). Averaged as they are, their root rotations and paths cancel out. This
module measures every take's facing and travel direction on the ground, warns about takes that
disagree with the first one, and turns them about the up axis to the first take's heading.

Conventions
-----------
- Quaternions ``(w, x, y, z)``, each joint's rotation in its parent's frame; positions are
  joint translations in the parent's frame (a root's: the world), as in :class:`takes.Take`.
- ``up`` is ``"Y"`` or ``"Z"``, the world axis pointing up (positive direction).
- The ground plane has the basis ``(e1, e2)`` with ``e1 x e2 = up``: for ``"Y"`` up
  ``e1 = +Z, e2 = +X``; for ``"Z"`` up ``e1 = +X, e2 = +Y``. Ground 2-vectors are
  ``(v . e1, v . e2)`` and a heading is ``atan2(v . e2, v . e1)`` in radians: 0 faces ``e1``,
  positive angles turn counter-clockwise seen from above (a right-handed turn about up).
- The facing direction is ``left x up``, ``left`` the vector from a right joint to its left
  twin (``RightUpLeg`` -> ``LeftUpLeg``): a Y-up character with its left along +X faces +Z,
  a Z-up one (Blender) faces -Y.
"""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np

from .kinematics import forward_kinematics, rest_positions, world_positions  # noqa: F401
from .kinematics import local_translations as _take_positions
from .rotations import make_continuous, quat_multiply, quat_to_matrix
from .takes import take_from_bvh

UP_AXES = ("Y", "Z")
#: Facing and start positions are measured over the first 0.1 s of a take.
DEFAULT_SECONDS = 0.1
#: Takes whose facing or travel differs from the first take's by more than this are reported.
THRESHOLD_DEG = 45.0
#: A take travels when its travel joint moves more than this share of the skeleton's height.
TRAVEL_SHARE = 0.5

_HEAD = ("head",)
_HIPS = ("hips", "pelvis")


# ============================================================================================
# Joints by name
# ============================================================================================


def _find(names, keys) -> int | None:
    """The first joint named one of ``keys`` (any case), else whose name contains it.

    Names of a side (``LeftHip``) and end joints (``HeadTop_End``) do not count as containing.
    """
    lowered = [str(n).lower() for n in names]
    for key in keys:
        for i, name in enumerate(lowered):
            if name == key:
                return i
        for i, name in enumerate(lowered):
            if key in name and "end" not in name and not _SIDE.search(str(names[i])):
                return i
    return None


# "Left"/"left"/"LEFT" anywhere, or a lone L/l/R/r at a word start before "_", "-", ".", " "
# or a capital ("l_hip", "LThigh", "rShldr").
_SIDE = re.compile(r"(Left|LEFT|left|Right|RIGHT|right|(?<![A-Za-z])[LRlr](?=[_\-. ]|[A-Z]))")


def _lateral_pairs(names, parents):
    """(left index, right index) of joints whose names differ only by Left/Right (or L/R)."""
    def swap(name):
        def repl(m):
            s = m.group(0)
            table = {"left": "right", "right": "left", "l": "r", "r": "l"}
            out = table[s.lower()]
            if s.isupper():
                return out.upper()
            if s[0].isupper():
                return out.capitalize()
            return out
        return _SIDE.sub(repl, name, count=1)

    index = {n: i for i, n in enumerate(names)}
    depth = []
    for i, par in enumerate(parents):
        depth.append(0 if par < 0 else depth[par] + 1)
    pairs = []
    for i, name in enumerate(names):
        m = _SIDE.search(name)
        if not m or m.group(0).lower() not in ("left", "l"):
            continue
        other = swap(name)
        if other != name and other in index:
            pairs.append((depth[i], i, index[other]))
    pairs.sort()
    return [(i, j) for _, i, j in pairs]


# ============================================================================================
# Up axis and the ground plane
# ============================================================================================


def _check_up(up) -> str:
    u = str(up).upper()
    if u not in UP_AXES:
        raise ValueError(f"up axis must be one of {', '.join(UP_AXES)} (or 'auto' where allowed), got {up!r}")
    return u


def up_vector(up) -> np.ndarray:
    """The unit vector ``(3,)`` of an up axis ``"Y"`` or ``"Z"``."""
    v = np.zeros(3)
    v["XYZ".index(_check_up(up))] = 1.0
    return v


def _basis(up):
    u = _check_up(up)
    if u == "Y":
        return np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
    return np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])


def ground(vectors, up) -> np.ndarray:
    """Ground 2-vectors ``(..., 2)`` of 3-vectors ``(..., 3)``: ``(v . e1, v . e2)`` (see module doc)."""
    e1, e2 = _basis(up)
    v = np.asarray(vectors, dtype=np.float64)
    return np.stack([v @ e1, v @ e2], axis=-1)


def _skeleton(template_or_offsets, parents, names):
    """(parents, names, offsets or None, take or None, BvhData or None)."""
    obj = template_or_offsets
    if hasattr(obj, "quats") and hasattr(obj, "parents"):  # a Take
        return list(obj.parents), list(obj.bones), obj.offsets, obj, None
    if hasattr(obj, "joints") and hasattr(obj, "motion"):  # a BvhData
        offs = np.array([j.offset for j in obj.joints], dtype=np.float64).reshape(-1, 3)
        return [j.parent for j in obj.joints], [j.name for j in obj.joints], offs, None, obj
    offs = np.asarray(obj, dtype=np.float64)
    if offs.ndim != 2 or offs.shape[1] != 3:
        raise ValueError(f"up_axis needs a Take, a BvhData or offsets (joints, 3), got shape {offs.shape}")
    if parents is None:
        raise ValueError("up_axis with offsets needs the joints' parents (parents=...)")
    return list(parents), (list(names) if names is not None else [""] * len(offs)), offs, None, None


def up_axis(template_or_offsets, positions=None, *, parents=None, names=None, up="auto") -> str:
    """The world's up axis, ``"Y"`` or ``"Z"``, from the direction hips -> head.

    Parameters
    ----------
    template_or_offsets : Take, BvhData or array ``(J, 3)``
        The skeleton. With offsets, ``parents`` (and, to find the hips and head, ``names``)
        are needed.
    positions : array ``(T, J, 3)`` or ``(J, 3)``, optional
        World joint positions (e.g. :func:`world_positions`). Default: for a Take, its first
        0.1 s as recorded (rotations applied); for a BvhData, its first frame; for offsets,
        the rest pose. The recorded pose is what matters: a skeleton whose offsets are Z up
        can be stood upright in a Y-up world by its root rotation (the karate recordings are).
    up : ``"auto"``, ``"Y"`` or ``"Z"``
        The up-axis setting; anything but ``"auto"`` is returned as it is (validated).

    Returns
    -------
    str
        ``"Y"`` or ``"Z"``, whichever the hips -> head vector is most along. The hips are the
        joint named Hips/Pelvis (else joint 0), the head the joint named Head. Without a head,
        the axis along which the joints spread most (the standing height) decides.
    """
    if str(up).lower() != "auto":
        return _check_up(up)
    par, nms, offs, take, data = _skeleton(template_or_offsets, parents, names)
    if positions is None:
        if take is not None:
            n = max(1, int(round(DEFAULT_SECONDS * float(take.fps))))
            positions = world_positions(take, slice(0, n))
        elif data is not None:
            positions = world_positions(take_from_bvh(data), slice(0, 1))
        else:
            positions = rest_positions(par, offs)
    p = np.asarray(positions, dtype=np.float64)
    if p.ndim == 2:
        p = p[None]
    if p.ndim != 3 or p.shape[1:] != (len(par), 3):
        raise ValueError(f"positions must be (frames, {len(par)}, 3), got shape {p.shape}")
    head = _find(nms, _HEAD)
    hips = _find(nms, _HIPS)
    hips = 0 if hips is None else hips
    if head is not None and head != hips:
        v = (p[:, head] - p[:, hips]).mean(axis=0)
        if np.linalg.norm(v) > 1e-9:
            return "Y" if abs(v[1]) >= abs(v[2]) else "Z"
    spread = p.max(axis=1) - p.min(axis=1)  # (T, 3)
    s = spread.mean(axis=0)
    return "Y" if s[1] >= s[2] else "Z"


# ============================================================================================
# Facing and travel
# ============================================================================================


def _n_frames(take, seconds) -> int:
    return max(1, min(take.n_frames, int(round(float(seconds) * float(take.fps)))))


def _angle(v2) -> float:
    return float(math.atan2(v2[1], v2[0]))


def _twist(q, up) -> np.ndarray:
    """Angle (radians) of the rotation ``q (..., 4)`` about the up axis (swing-twist)."""
    k = "XYZ".index(_check_up(up))
    return 2.0 * np.arctan2(q[..., 1 + k], q[..., 0])


def initial_heading(take, up, seconds: float = DEFAULT_SECONDS) -> float:
    """The direction a take faces at its start, in radians (see the module doc for the angle).

    Parameters
    ----------
    take : takes.Take
    up : ``"Y"`` or ``"Z"``
    seconds : float
        The facing is averaged over the first ``seconds`` (at least one frame).

    Returns
    -------
    float
        ``atan2`` of the ground projection of ``left x up``, where ``left`` runs from the
        shallowest Right/Left joint pair (e.g. ``RightUpLeg`` -> ``LeftUpLeg``) in world
        space: the hips' sideways axis, so the root's rotation about the up axis. Without such a
        pair, the root's own rotation about the up axis (swing-twist; 0 = the rest pose facing).
    """
    up = _check_up(up)
    n = _n_frames(take, seconds)
    pairs = _lateral_pairs(list(take.bones), list(take.parents))
    if pairs:
        left, right = pairs[0]
        p = world_positions(take, slice(0, n))
        lateral = (p[:, left] - p[:, right]).mean(axis=0)
        facing = np.cross(lateral, up_vector(up))
        g = ground(facing, up)
        if np.linalg.norm(g) > 1e-9 * max(1.0, np.linalg.norm(lateral)):
            return _angle(g)
    roots = [j for j, par in enumerate(take.parents) if par < 0]
    angles = _twist(np.asarray(take.quats[:n, roots[0]], dtype=np.float64), up)
    return _angle([np.cos(angles).sum(), np.sin(angles).sum()])


def _travel_joint(take) -> int:
    """The joint whose path is the take's travel: named Hips/Pelvis, else joint 0."""
    hips = _find(list(take.bones), _HIPS)
    return 0 if hips is None else hips


def _height(take) -> float:
    offsets = take.offsets if take.offsets is not None else _take_positions(take)[0]
    rest = rest_positions(take.parents, offsets)
    return float((rest.max(axis=0) - rest.min(axis=0)).max())


def travel_direction(take, up, min_distance=None, seconds: float = DEFAULT_SECONDS):
    """The ground direction a take travels in, or None when it stays in place.

    Parameters
    ----------
    take : takes.Take
    up : ``"Y"`` or ``"Z"``
    min_distance : float, optional
        Travel (file units) below which the take counts as staying in place. Default: half
        the skeleton's rest-pose height (its largest extent), about 85 cm for a person.
    seconds : float
        Start and end positions are the mean over the first and the last ``seconds``.

    Returns
    -------
    ndarray ``(2,)`` or None
        Unit ground 2-vector ``(e1, e2)`` of the hips' (joint named Hips/Pelvis, else joint 0)
        world displacement from start to end; the hips, not joint 0, because a static root
        can carry a moving Hips child.
    """
    up = _check_up(up)
    if min_distance is None:
        min_distance = TRAVEL_SHARE * _height(take)
    min_distance = float(min_distance)
    if not (math.isfinite(min_distance) and min_distance >= 0):
        raise ValueError(f"minimum travel distance must be >= 0, got {min_distance!r}")
    p = world_positions(take)
    j = _travel_joint(take)
    n = _n_frames(take, seconds)
    d = ground(p[-n:, j].mean(axis=0) - p[:n, j].mean(axis=0), up)
    dist = float(np.linalg.norm(d))
    if dist <= min_distance or dist == 0.0:
        return None
    return d / dist


def heading_warnings(takes, up, threshold_deg: float = THRESHOLD_DEG) -> list[str]:
    """One line for every take that faces or travels away from the first take.

    Parameters
    ----------
    takes : list of takes.Take (at least one)
    up : ``"Y"`` or ``"Z"``
    threshold_deg : float
        Facing or travel directions that differ from the first take's by more than this many
        degrees are reported (the heading tolerance setting; default 45).

    Returns
    -------
    list of str
        e.g. ``"take walk_2 faces 178 deg away from the first take (walk_0)"`` and
        ``"take walk_2 travels the other way (178 deg from the first take)"`` (more than
        135 deg; ``"travels 60 deg away from the first take"`` below that).
    """
    takes = list(takes)
    if not takes:
        raise ValueError("no takes to compare headings")
    threshold_deg = float(threshold_deg)
    if not (math.isfinite(threshold_deg) and 0 <= threshold_deg <= 180):
        raise ValueError(f"heading threshold must be in [0, 180] degrees, got {threshold_deg!r}")
    up = _check_up(up)
    first = takes[0]
    h0 = initial_heading(first, up)
    d0 = travel_direction(first, up)
    out = []
    for take in takes[1:]:
        diff = abs(math.degrees((initial_heading(take, up) - h0 + math.pi) % (2.0 * math.pi) - math.pi))
        if diff > threshold_deg:
            out.append(f"take {take.name} faces {diff:.0f} deg away from the first take ({first.name})")
        d = travel_direction(take, up)
        if d is not None and d0 is not None:
            tdiff = math.degrees(math.acos(float(np.clip(np.dot(d, d0), -1.0, 1.0))))
            if tdiff > threshold_deg:
                how = (f"the other way ({tdiff:.0f} deg from the first take, {first.name})"
                       if tdiff > 135.0 else f"{tdiff:.0f} deg away from the first take ({first.name})")
                out.append(f"take {take.name} travels {how}")
    return out


# ============================================================================================
# Turning takes
# ============================================================================================


def _up_quat(angle: float, up) -> np.ndarray:
    q = np.zeros(4)
    q[0] = math.cos(angle / 2.0)
    q[1 + "XYZ".index(_check_up(up))] = math.sin(angle / 2.0)
    return q


def rotate_about_up(take, angle: float, up, shift=None):
    """A copy of ``take`` turned by ``angle`` radians about the world up axis through the origin.

    The root joints' rotations are pre-multiplied by the turn and their positions turned, so
    the whole body and its path turn rigidly; ``shift`` ``(3,)`` is then added to the root
    positions (a root without position channels has its offset there: the shift lives in
    ``positions`` but cannot be written to such a file).

    Returns
    -------
    takes.Take
        With new ``quats``, ``positions`` and ``root_positions`` (the other fields shared).
    """
    up = _check_up(up)
    r = _up_quat(float(angle), up)
    m = quat_to_matrix(r)
    quats = np.array(take.quats, dtype=np.float64, copy=True)
    positions = np.array(_take_positions(take), dtype=np.float64, copy=True)
    shift = np.zeros(3) if shift is None else np.asarray(shift, dtype=np.float64).reshape(3)
    for j, par in enumerate(take.parents):
        if par >= 0:
            continue
        quats[:, j] = quat_multiply(r, quats[:, j])
        positions[:, j] = positions[:, j] @ m.T + shift
    quats = make_continuous(quats, axis=0)
    root = positions[:, 0].copy() if take.root_positions is not None else None
    return dataclasses.replace(take, quats=quats, positions=positions, root_positions=root)


def align_heading(takes, up, seconds: float = DEFAULT_SECONDS) -> list:
    """Every take turned to the first take's initial heading and moved to its start.

    Parameters
    ----------
    takes : list of takes.Take
    up : ``"Y"`` or ``"Z"``
    seconds : float
        Facing and start are measured over the first ``seconds`` of each take.

    Returns
    -------
    list of takes.Take
        The first take unchanged; every other turned about the up axis by the difference of
        :func:`initial_heading` and shifted on the ground so its hips (joint named Hips/Pelvis,
        else joint 0) start, averaged over the first ``seconds``, where the first take's do.
        Heights are kept.
    """
    takes = list(takes)
    if not takes:
        return []
    up = _check_up(up)
    first = takes[0]
    h0 = initial_heading(first, up, seconds)
    e1, e2 = _basis(up)

    def start(take):
        n = _n_frames(take, seconds)
        p = world_positions(take, slice(0, n))
        return p[:, _travel_joint(take)].mean(axis=0)

    s0 = start(first)
    out = [first]
    for take in takes[1:]:
        turned = rotate_about_up(take, h0 - initial_heading(take, up, seconds), up)
        delta = s0 - start(turned)
        delta = (delta @ e1) * e1 + (delta @ e2) * e2  # on the ground only
        out.append(rotate_about_up(turned, 0.0, up, shift=delta))
    return out
