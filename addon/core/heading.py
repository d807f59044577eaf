"""Which way is up, which way a take faces and travels, and turning takes to one heading.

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

from .kinematics import local_translations, rest_positions, world_positions
from .rotations import make_continuous, quat_multiply, quat_to_matrix

UP_AXES = ("Y", "Z")
#: Facing and start positions are measured over the first 0.1 s of a take.
DEFAULT_SECONDS = 0.1
#: Takes whose facing or travel differs from the first take's by more than this are reported.
THRESHOLD_DEG = 45.0
#: A take travels when its travel joint moves more than this share of the skeleton's height.
TRAVEL_SHARE = 0.5

# "Left"/"left"/"LEFT" anywhere, or a lone L/l/R/r at a word start before "_", "-", ".", " "
# or a capital ("l_hip", "LThigh", "rShldr").
_SIDE = re.compile(r"(Left|LEFT|left|Right|RIGHT|right|(?<![A-Za-z])[LRlr](?=[_\-. ]|[A-Z]))")
_SWAP = {"left": "right", "right": "left", "l": "r", "r": "l"}


def _find(names, keys) -> int | None:
    """The first joint named one of ``keys`` (any case), else whose name contains it (names of
    a side, ``LeftHip``, and end joints, ``HeadTop_End``, do not count as containing)."""
    lowered = [str(n).lower() for n in names]
    for key in keys:
        if key in lowered:
            return lowered.index(key)
        for i, name in enumerate(lowered):
            if key in name and "end" not in name and not _SIDE.search(str(names[i])):
                return i
    return None


def _hips(names) -> int:
    """The joint named Hips/Pelvis, else joint 0: the take's travel joint."""
    hips = _find(names, ("hips", "pelvis"))
    return 0 if hips is None else hips


def _swap_side(m) -> str:
    s = m.group(0)
    out = _SWAP[s.lower()]
    return out.upper() if s.isupper() else out.capitalize() if s[0].isupper() else out


def _lateral_pairs(names, parents):
    """(left index, right index) of joints whose names differ only by Left/Right (or L/R),
    the shallowest first."""
    index = {n: i for i, n in enumerate(names)}
    depth = []
    for par in parents:
        depth.append(0 if par < 0 else depth[par] + 1)
    pairs = []
    for i, name in enumerate(names):
        m = _SIDE.search(name)
        if m and m.group(0).lower() in ("left", "l"):
            other = _SIDE.sub(_swap_side, name, count=1)
            if other != name and other in index:
                pairs.append((depth[i], i, index[other]))
    return [(i, j) for _, i, j in sorted(pairs)]


def up_vector(up) -> np.ndarray:
    """The unit vector ``(3,)`` of an up axis ``"Y"`` or ``"Z"``."""
    return np.eye(3)["XYZ".index(up)]


def _basis(up):
    return (np.eye(3)[2], np.eye(3)[0]) if up == "Y" else (np.eye(3)[0], np.eye(3)[1])


def ground(vectors, up) -> np.ndarray:
    """Ground 2-vectors ``(..., 2)`` of 3-vectors ``(..., 3)``: ``(v . e1, v . e2)`` (see module doc)."""
    e1, e2 = _basis(up)
    v = np.asarray(vectors, dtype=np.float64)
    return np.stack([v @ e1, v @ e2], axis=-1)


def up_axis(template_or_offsets, positions=None, *, parents=None, names=None, up="auto") -> str:
    """The up axis, ``"Y"`` or ``"Z"``, the hips -> head vector is most along (without a head:
    the one the joints spread most along).

    Parameters
    ----------
    template_or_offsets : Take, or offsets ``(J, 3)`` with ``parents (J,)`` and ``names``
    positions : ``(T, J, 3)`` or ``(J, 3)`` world positions; default a Take's first 0.1 s, else the rest pose
    up : ``"auto"``, or ``"Y"`` / ``"Z"`` (returned, checked)
    """
    if str(up).lower() != "auto":
        if str(up).upper() not in UP_AXES:
            raise ValueError(f"up axis must be one of {', '.join(UP_AXES)} (or 'auto' where allowed), got {up!r}")
        return str(up).upper()
    obj = template_or_offsets
    if hasattr(obj, "quats"):  # a Take
        par, nms = list(obj.parents), list(obj.bones)
        if positions is None:
            positions = world_positions(obj, slice(0, _n_frames(obj)))
    else:
        par, nms = list(parents), (list(names) if names is not None else [""] * len(obj))
        if positions is None:
            positions = rest_positions(par, obj)
    p = np.asarray(positions, dtype=np.float64).reshape(-1, len(par), 3)
    head, hips = _find(nms, ("head",)), _hips(nms)
    if head is not None and head != hips:
        v = (p[:, head] - p[:, hips]).mean(axis=0)
        if np.linalg.norm(v) > 1e-9:
            return "Y" if abs(v[1]) >= abs(v[2]) else "Z"
    s = (p.max(axis=1) - p.min(axis=1)).mean(axis=0)
    return "Y" if s[1] >= s[2] else "Z"


def _n_frames(take) -> int:
    return max(1, min(take.n_frames, int(round(DEFAULT_SECONDS * float(take.fps)))))


def initial_heading(take, up) -> float:
    """The heading (radians, see the module doc) of ``left x up`` over a take's first 0.1 s,
    ``left`` from the shallowest Right -> Left joint pair; without one, the root's twist about up."""
    n = _n_frames(take)
    pairs = _lateral_pairs(list(take.bones), list(take.parents))
    if pairs:
        left, right = pairs[0]
        p = world_positions(take, slice(0, n))
        lateral = (p[:, left] - p[:, right]).mean(axis=0)
        g = ground(np.cross(lateral, up_vector(up)), up)
        if np.linalg.norm(g) > 1e-9 * max(1.0, np.linalg.norm(lateral)):
            return float(math.atan2(g[1], g[0]))
    root = [j for j, par in enumerate(take.parents) if par < 0][0]
    q = np.asarray(take.quats[:n, root], dtype=np.float64)
    angles = 2.0 * np.arctan2(q[..., 1 + "XYZ".index(up)], q[..., 0])
    return float(math.atan2(np.sin(angles).sum(), np.cos(angles).sum()))


def travel_direction(take, up, min_distance=None):
    """The unit ground 2-vector ``(2,)`` of the hips' (Hips/Pelvis, else joint 0) displacement
    from the first to the last 0.1 s, or None within ``min_distance`` (file units; default half
    the skeleton's rest-pose extent)."""
    if min_distance is None:
        offsets = take.offsets if take.offsets is not None else local_translations(take)[0]
        rest = rest_positions(take.parents, offsets)
        min_distance = TRAVEL_SHARE * float((rest.max(axis=0) - rest.min(axis=0)).max())
    p = world_positions(take)[:, _hips(list(take.bones))]
    n = _n_frames(take)
    d = ground(p[-n:].mean(axis=0) - p[:n].mean(axis=0), up)
    dist = float(np.linalg.norm(d))
    return None if dist <= float(min_distance) or dist == 0.0 else d / dist


def heading_warnings(takes, up, threshold_deg: float = THRESHOLD_DEG) -> list[str]:
    """One line for every take that faces or travels more than ``threshold_deg`` away from
    the first take (``"take walk_2 faces 178 deg away from the first take (walk_0)"``)."""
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


def rotate_about_up(take, angle: float, up, shift=(0.0, 0.0, 0.0)):
    """A copy of ``take``, its roots turned by ``angle`` radians about the up axis through the
    origin, then moved by ``shift (3,)``."""
    r = np.zeros(4)
    r[0], r[1 + "XYZ".index(up)] = math.cos(float(angle) / 2.0), math.sin(float(angle) / 2.0)
    m = quat_to_matrix(r)
    quats = np.array(take.quats, dtype=np.float64, copy=True)
    positions = np.array(local_translations(take), dtype=np.float64, copy=True)
    shift = np.asarray(shift, dtype=np.float64).reshape(3)
    for j, par in enumerate(take.parents):
        if par < 0:
            quats[:, j] = quat_multiply(r, quats[:, j])
            positions[:, j] = positions[:, j] @ m.T + shift
    root = positions[:, 0].copy() if take.root_positions is not None else None
    return dataclasses.replace(take, quats=make_continuous(quats, axis=0), positions=positions,
                               root_positions=root)


def align_heading(takes, up) -> list:
    """Every take turned about the up axis to the first take's :func:`initial_heading` and
    shifted on the ground so its hips start (mean over the first 0.1 s) where the first
    take's do; heights kept, the first take unchanged."""
    takes = list(takes)
    if not takes:
        return []
    first = takes[0]
    h0 = initial_heading(first, up)
    e1, e2 = _basis(up)

    def start(take):
        return world_positions(take, slice(0, _n_frames(take)))[:, _hips(list(take.bones))].mean(axis=0)

    s0 = start(first)
    out = [first]
    for take in takes[1:]:
        turned = rotate_about_up(take, h0 - initial_heading(take, up), up)
        delta = s0 - start(turned)
        delta = (delta @ e1) * e1 + (delta @ e2) * e2  # on the ground only
        out.append(rotate_about_up(turned, 0.0, up, shift=delta))
    return out
