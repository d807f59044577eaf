#!/usr/bin/env python3
"""Generate the sample BVH files of Average Actions (deterministic, numpy only).

    python sample_bvh/generate.py            # writes into sample_bvh/
    python sample_bvh/generate.py --out DIR  # writes somewhere else

Writes ``template.bvh`` (a right-leg roundhouse kick, mawashi-geri, 240 frames at 100 Hz),
``take_00.bvh`` ... ``take_09.bvh`` (the same kick with its own timing, small smooth noise and
226..249 frames each) and ``truth.json`` (the time warp of every take).

The skeleton is the one of the Shorin-Ryu karate recordings the project is tested on (joint
names, offsets and channels copied from them): offsets are Z up, the world is Y up (the Hips
rotation turns the skeleton upright, about -90 degrees around X, as in the recordings), the
character faces +Z, its left is +X, units are centimetres.

All values are rounded to 1e-6 before writing, so the files are identical on every platform.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from addon.core.bvh import BvhData, BvhJoint, write_bvh  # noqa: E402

FPS = 100.0
TEMPLATE_FRAMES = 240
N_TAKES = 10
SEED = 20240607
DECIMALS = 6
GROUND = 7.0  # height of the ankle joint above the floor when standing (cm)
WRAP_TAKES = (3, 7)  # takes whose Hips Euler angles are written in the other Euler branch

ROOT_CHANNELS = ["Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation"]
JOINT_CHANNELS = ["Zrotation", "Yrotation", "Xrotation"]

# name, parent, offset (parent frame, cm, Z up), End Site offset or None
SKELETON = [
    ("Hips", None, (0.0, 0.0, 0.0), None),
    ("LeftThigh", "Hips", (8.409438, 0.0, -5.917753), None),
    ("LeftLeg", "LeftThigh", (0.0, 0.0, -42.358652), None),
    ("LeftFoot", "LeftLeg", (0.0, 0.0, -39.357303), None),
    ("RightThigh", "Hips", (-8.409438, 0.0, -5.917753), None),
    ("RightLeg", "RightThigh", (0.0, 0.0, -42.358652), None),
    ("RightFoot", "RightLeg", (0.0, 0.0, -39.357303), None),
    ("SpineLow", "Hips", (0.0, 0.0, 4.719101), None),
    ("SpineMid", "SpineLow", (0.0, 0.0, 12.899191), None),
    ("Chest", "SpineMid", (0.0, 0.0, 12.899191), None),
    ("LeftShoulder", "Chest", (7.550562, 1.41573, 9.438202), None),
    ("LeftArm", "LeftShoulder", (9.155056, 0.0, 4.247191), None),
    ("LeftForearm", "LeftArm", (0.0, 0.0, 25.771955), None),
    ("LeftHand", "LeftForearm", (0.0, 0.0, 25.197169), None),
    ("RightShoulder", "Chest", (-7.550562, 1.41573, 9.438202), None),
    ("RightArm", "RightShoulder", (-9.155056, 0.0, 4.247191), None),
    ("RightForearm", "RightArm", (0.0, 0.0, -25.771955), None),
    ("RightHand", "RightForearm", (0.0, 0.0, -25.197169), None),
    ("Neck", "Chest", (0.0, 0.0, 15.101124), None),
    ("Head", "Neck", (0.0, 0.0, 11.325843), (0.0, 0.0, 14.157303)),
]
NAMES = [s[0] for s in SKELETON]
INDEX = {name: i for i, name in enumerate(NAMES)}
PARENTS = [-1 if s[1] is None else INDEX[s[1]] for s in SKELETON]
OFFSETS = np.array([s[2] for s in SKELETON], dtype=np.float64)

# Template frames of the phases of the kick.
PHASES = {
    "guard": 0.0,
    "chamber_start": 35.0,
    "knee_up": 68.0,
    "chamber": 92.0,
    "extension": 108.0,
    "rechamber": 128.0,
    "lowering": 160.0,
    "landing": 188.0,
    "end": TEMPLATE_FRAMES - 1.0,
}


# ============================================================================================
# Platform-independent arithmetic
#
# numpy's own sin/cos/exp loops (SIMD, chosen per CPU), its BLAS-backed matrix products and
# its pairwise sums can differ in the last bits between numpy versions and machines. Here only
# IEEE-exact element-wise operations (+ - * / sqrt) and the C library's math functions (through
# the math module) are used, so the files come out the same everywhere.
# ============================================================================================


def _elementwise(fn, nargs=1):
    ufunc = np.frompyfunc(fn, nargs, 1)

    def apply(*args):
        return np.asarray(ufunc(*[np.asarray(a, dtype=np.float64) for a in args]), dtype=np.float64)

    return apply


sin = _elementwise(math.sin)
cos = _elementwise(math.cos)
exp = _elementwise(math.exp)
asin = _elementwise(math.asin)
atan2 = _elementwise(math.atan2, 2)
DEG = math.pi / 180.0


def mm(*matrices) -> np.ndarray:
    """Product of (..., 3, 3) matrices, left to right, with a fixed summation order."""
    out = np.asarray(matrices[0], dtype=np.float64)
    for b in matrices[1:]:
        a, b = np.broadcast_arrays(out, np.asarray(b, dtype=np.float64))
        out = np.empty(a.shape)
        for i in range(3):
            for j in range(3):
                out[..., i, j] = a[..., i, 0] * b[..., 0, j] + a[..., i, 1] * b[..., 1, j] + a[..., i, 2] * b[..., 2, j]
    return out


def mv(m, v) -> np.ndarray:
    """(..., 3, 3) @ (..., 3) with a fixed summation order."""
    m = np.asarray(m, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    return np.stack([m[..., i, 0] * v[..., 0] + m[..., i, 1] * v[..., 1] + m[..., i, 2] * v[..., 2] for i in range(3)], -1)


def transpose(m) -> np.ndarray:
    return np.swapaxes(m, -1, -2)


def dot(a, b) -> np.ndarray:
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def cross(a, b) -> np.ndarray:
    return np.stack(
        [a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
         a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
         a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], -1)


def norm(v) -> np.ndarray:
    return np.sqrt(dot(v, v))


def unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / norm(v)[..., None]


# ============================================================================================
# Rotation helpers (matrices act on column vectors; BVH "Zrotation Yrotation Xrotation" means
# local matrix = Rz @ Ry @ Rx)
# ============================================================================================


def axis_rotation(axis: str, degrees) -> np.ndarray:
    a = np.asarray(degrees, dtype=np.float64) * DEG
    c, s = cos(a), sin(a)
    m = np.zeros(a.shape + (3, 3))
    i = "XYZ".index(axis)
    j, k = (i + 1) % 3, (i + 2) % 3
    m[..., i, i] = 1.0
    m[..., j, j] = c
    m[..., k, k] = c
    m[..., j, k] = -s
    m[..., k, j] = s
    return m


def rx(d):
    return axis_rotation("X", d)


def ry(d):
    return axis_rotation("Y", d)


def rz(d):
    return axis_rotation("Z", d)


def rotvec_to_matrix(v: np.ndarray) -> np.ndarray:
    """Rodrigues: rotation vectors (..., 3) in radians to matrices (..., 3, 3)."""
    v = np.asarray(v, dtype=np.float64)
    angle = norm(v)
    safe = np.where(angle > 1e-12, angle, 1.0)
    k = v / safe[..., None]
    kx, ky, kz = k[..., 0], k[..., 1], k[..., 2]
    zero = np.zeros_like(kx)
    K = np.stack(
        [np.stack([zero, -kz, ky], -1), np.stack([kz, zero, -kx], -1), np.stack([-ky, kx, zero], -1)],
        -2,
    )
    s = sin(angle)[..., None, None]
    c = (1.0 - cos(angle))[..., None, None]
    return np.eye(3) + s * K + c * mm(K, K)


def rotation_between(a, b) -> np.ndarray:
    """Smallest rotation taking direction(s) a to direction(s) b (not opposite)."""
    a, b = np.broadcast_arrays(unit(a), unit(b))
    axis = cross(a, b)
    s = norm(axis)
    angle = atan2(s, dot(a, b))
    safe = np.where(s > 1e-12, s, 1.0)
    return rotvec_to_matrix(axis / safe[..., None] * angle[..., None])


def matrix_to_zyx(m: np.ndarray, other_branch: bool = False) -> np.ndarray:
    """Euler angles in degrees (..., 3) as [Z, Y, X] with m = Rz(Z) @ Ry(Y) @ Rx(X).

    The usual branch has Y in [-90, 90]; ``other_branch`` gives the equivalent triple
    (Z + 180, 180 - Y, X + 180). Angles are wrapped to (-180, 180].
    """
    y = asin(np.clip(-m[..., 2, 0], -1.0, 1.0)) / DEG
    z = atan2(m[..., 1, 0], m[..., 0, 0]) / DEG
    x = atan2(m[..., 2, 1], m[..., 2, 2]) / DEG
    if other_branch:
        z, y, x = z + 180.0, 180.0 - y, x + 180.0
    out = np.stack([z, y, x], axis=-1)
    return 180.0 - np.mod(180.0 - out, 360.0)


def zyx_to_matrix(zyx_deg: np.ndarray) -> np.ndarray:
    zyx_deg = np.asarray(zyx_deg, dtype=np.float64)
    return mm(rz(zyx_deg[..., 0]), ry(zyx_deg[..., 1]), rx(zyx_deg[..., 2]))


# ============================================================================================
# Smooth curves
# ============================================================================================


def curve(keys, t) -> np.ndarray:
    """Cubic Hermite through (frame, value) keys with clamped Catmull-Rom tangents.

    The tangent is zero at the first and last key and at every local extremum (like Blender's
    auto-clamped handles), so the curve never overshoots its keys.
    """
    frames = np.array([k[0] for k in keys], dtype=np.float64)
    values = np.array([k[1] for k in keys], dtype=np.float64)
    n = len(frames)
    tangents = np.zeros(n)
    for i in range(1, n - 1):
        before, after = values[i] - values[i - 1], values[i + 1] - values[i]
        if before * after > 0:
            tangents[i] = (values[i + 1] - values[i - 1]) / (frames[i + 1] - frames[i - 1])
            # keep monotone between keys
            limit = 3.0 * min(abs(before) / (frames[i] - frames[i - 1]), abs(after) / (frames[i + 1] - frames[i]))
            tangents[i] = np.sign(tangents[i]) * min(abs(tangents[i]), limit)
    t = np.clip(np.asarray(t, dtype=np.float64), frames[0], frames[-1])
    seg = np.clip(np.searchsorted(frames, t, side="right") - 1, 0, n - 2)
    h = frames[seg + 1] - frames[seg]
    u = (t - frames[seg]) / h
    u2 = u * u
    u3 = u2 * u
    h00 = 2 * u3 - 3 * u2 + 1
    h10 = u3 - 2 * u2 + u
    h01 = -2 * u3 + 3 * u2
    h11 = u3 - u2
    return h00 * values[seg] + h10 * h * tangents[seg] + h01 * values[seg + 1] + h11 * h * tangents[seg + 1]


def keys(*pairs):
    """keys("guard", 0, "chamber", 80, ...) -> [(frame, value), ...] using PHASES names."""
    out = []
    for name, value in zip(pairs[0::2], pairs[1::2]):
        out.append((PHASES[name] if isinstance(name, str) else float(name), float(value)))
    return out


def smooth_noise(rng: np.random.Generator, n: int, sigma: float, shape=()) -> np.ndarray:
    """Gaussian-filtered white noise (n, *shape), unit standard deviation per series."""
    pad = int(4 * sigma) + 1
    white = rng.standard_normal((n + 2 * pad,) + tuple(shape))
    x = np.arange(-pad, pad + 1, dtype=np.float64)
    kernel = exp(-0.5 * (x / sigma) * (x / sigma))
    kernel = kernel / math.fsum(kernel.tolist())
    flat = white.reshape(white.shape[0], -1)
    out = np.zeros((n, flat.shape[1]))
    for k in range(kernel.shape[0]):  # fixed summation order (no BLAS)
        out = out + kernel[k] * flat[k : k + n]
    for c in range(out.shape[1]):
        column = out[:, c].tolist()
        mean = math.fsum(column) / n
        std = math.sqrt(math.fsum((v - mean) * (v - mean) for v in column) / n)
        out[:, c] = out[:, c] / std
    return out.reshape((n,) + tuple(shape))


# ============================================================================================
# The kick: local joint rotations as functions of template time
# ============================================================================================

# Curves in degrees; template frames as keys.
C = {
    # pelvis: turn to the left (about the body's vertical axis), roll with the right hip up
    "pelvis_yaw": keys("guard", -20, "chamber_start", -20, "knee_up", 20, "chamber", 62,
                       "extension", 72, "rechamber", 62, "lowering", 20, "landing", -18, "end", -20),
    "pelvis_roll": keys("guard", 0, "chamber_start", 0, "knee_up", 6, "chamber", 14,
                        "extension", 18, "rechamber", 14, "lowering", 6, "landing", 0, "end", 0),
    "pelvis_pitch": keys("guard", 4, "chamber_start", 4, "chamber", -4, "extension", -8,
                         "rechamber", -4, "landing", 4, "end", 4),
    # kicking (right) leg
    "r_flex": keys("guard", -8, "chamber_start", -8, "knee_up", 50, "chamber", 20,
                   "extension", 15, "rechamber", 25, "lowering", 45, "landing", -8, "end", -8),
    "r_abduct": keys("guard", 4, "chamber_start", 4, "knee_up", 35, "chamber", 78,
                     "extension", 80, "rechamber", 76, "lowering", 30, "landing", 4, "end", 4),
    "r_swing": keys("guard", 0, "chamber_start", 0, "chamber", 20, "extension", 18,
                    "rechamber", 20, "landing", 0, "end", 0),
    "r_knee": keys("guard", 2, "chamber_start", 2, "knee_up", 110, "chamber", 125,
                   "extension", 8, "rechamber", 125, "lowering", 90, "landing", 4, "end", 2),
    # supporting (left) leg
    "l_flex": keys("guard", 20, "chamber_start", 20, "knee_up", 8, "chamber", 5, "extension", 5,
                   "rechamber", 5, "lowering", 10, "landing", 20, "end", 20),
    "l_abduct": keys("guard", -4, "chamber_start", -4, "chamber", 0, "extension", 0,
                     "rechamber", 0, "landing", -4, "end", -4),
    "l_knee": keys("guard", 25, "chamber_start", 25, "knee_up", 18, "chamber", 15,
                   "extension", 18, "rechamber", 15, "lowering", 20, "landing", 25, "end", 25),
    # upper body: lean back and away from the kick, chest turns less than the pelvis
    "spine_side": keys("guard", 0, "chamber_start", 0, "chamber", -3, "extension", -5,
                       "rechamber", -3, "landing", 0, "end", 0),
    "spine_pitch": keys("guard", -2, "chamber_start", -2, "chamber", 4, "extension", 7,
                        "rechamber", 4, "landing", -2, "end", -2),
    "spine_yaw": keys("guard", 4, "chamber_start", 4, "chamber", -8, "extension", -12,
                      "rechamber", -8, "landing", 4, "end", 4),
    "head_yaw": keys("guard", 8, "chamber_start", 8, "chamber", -12, "extension", -16,
                     "rechamber", -12, "landing", 8, "end", 8),
    # arms: guard, the right fist pulls back a little at the extension
    "arm_sway": keys("guard", 0, "chamber_start", 0, "chamber", 0.6, "extension", 1.0,
                     "rechamber", 0.6, "landing", 0, "end", 0),
    "breath": keys("guard", 0, 60, 1, 120, 0, 180, 1, "end", 0),
}


def step_curve(t) -> np.ndarray:
    """Forward slide of the supporting foot as a fraction of the step (0 -> 1)."""
    return curve(keys("guard", 0, "knee_up", 0, "extension", 0.8, "rechamber", 1.0, "end", 1.0), t)


def arm_rotations(t, side: str):
    """Local rotations (T, 3, 3) of <side>Arm and <side>Forearm for the guard."""
    sway = curve(C["arm_sway"], t)
    breath = curve(C["breath"], t)
    sign = 1.0 if side == "Left" else -1.0
    if side == "Left":  # lead hand: further forward, a bit lower
        upper = np.stack([0.35 + 0.05 * breath, -0.55 - 0.1 * sway, -0.75 + 0.25 * sway], -1)
        fore = np.stack([-0.45 + 0.0 * sway, -0.65 + 0.05 * breath, 0.60 + 0.10 * sway], -1)
    else:  # rear hand near the chin, pulls back as the kick extends
        upper = np.stack([-0.30 - 0.05 * breath, -0.35 + 0.45 * sway, -0.89 + 0.05 * sway], -1)
        fore = np.stack([0.60 + 0.05 * sway, -0.45 + 0.25 * sway, 0.65 + 0.05 * breath], -1)
    upper, fore = unit(upper), unit(fore)
    rest_upper = unit(OFFSETS[INDEX[f"{side}Forearm"]])
    rest_fore = unit(OFFSETS[INDEX[f"{side}Hand"]])
    down = np.array([0.0, 0.0, -1.0])
    # Bring the rest direction to "down" first (turning about Y keeps the arm's front axis),
    # then to the target: no rotation is ever near 180 degrees.
    pre = np.eye(3) if rest_upper[2] < 0 else ry(180.0 * sign)
    r_upper = mm(rotation_between(down, upper), pre)
    local_fore = mv(transpose(r_upper), fore)
    r_fore = rotation_between(rest_fore, local_fore)
    return r_upper, r_fore


def local_rotations(t) -> np.ndarray:
    """Local rotation matrices (T, J, 3, 3) of the template pose at template frames ``t``.

    The Hips entry is the pelvis rotation in the skeleton's own (Z up) frame; the upright
    turn and the heading are applied by :func:`build_motion`.
    """
    t = np.atleast_1d(np.asarray(t, dtype=np.float64))
    T = t.shape[0]
    R = np.broadcast_to(np.eye(3), (T, len(NAMES), 3, 3)).copy()
    v = {name: curve(k, t) for name, k in C.items()}

    # Forward is -Y in the skeleton frame, left is +X, up is +Z.
    R[:, INDEX["Hips"]] = mm(rz(v["pelvis_yaw"]), ry(v["pelvis_roll"]), rx(v["pelvis_pitch"]))

    # Thigh: Rz(swing) @ Ry(abduction) @ Rx(-flexion); knee: Rx(+flexion) (shin folds back).
    R[:, INDEX["RightThigh"]] = mm(rz(v["r_swing"]), ry(v["r_abduct"]), rx(-v["r_flex"]))
    R[:, INDEX["RightLeg"]] = rx(v["r_knee"])
    R[:, INDEX["RightFoot"]] = rx(-0.3 * v["r_knee"])  # ankle extends with the knee
    # The supporting leg cancels the pelvis roll so it stays under the body.
    R[:, INDEX["LeftThigh"]] = mm(ry(-v["pelvis_roll"] + v["l_abduct"]), rx(-v["l_flex"]))
    R[:, INDEX["LeftLeg"]] = rx(v["l_knee"])
    R[:, INDEX["LeftFoot"]] = rx(-0.5 * v["l_knee"])

    spine = mm(rz(v["spine_yaw"] / 3), ry(v["spine_side"] - v["pelvis_roll"] / 4),
               rx(v["spine_pitch"] + 0.5 * v["breath"]))
    for name in ("SpineLow", "SpineMid", "Chest"):
        R[:, INDEX[name]] = spine
    R[:, INDEX["Neck"]] = mm(rz(v["head_yaw"] / 2), ry(v["pelvis_roll"] / 4), rx(-3.0 - 0.5 * v["breath"]))
    R[:, INDEX["Head"]] = mm(rz(v["head_yaw"] / 2), rx(-2.0 + 2.0 * v["arm_sway"]))
    for side in ("Left", "Right"):
        upper, fore = arm_rotations(t, side)
        R[:, INDEX[f"{side}Arm"]] = upper
        R[:, INDEX[f"{side}Forearm"]] = fore
        # fists: a slight wrist bend
        R[:, INDEX[f"{side}Hand"]] = rx(np.full(T, -10.0))
    return R


UPRIGHT = rx(-90.0)  # skeleton Z up -> world Y up, forward -Y -> +Z


def forward_kinematics(R_local: np.ndarray, root_position: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World joint positions (T, J, 3) and rotations (T, J, 3, 3); Hips rotation is world."""
    T, J = R_local.shape[:2]
    G = np.empty_like(R_local)
    P = np.empty((T, J, 3))
    for j in range(J):
        p = PARENTS[j]
        if p < 0:
            G[:, j] = R_local[:, j]
            P[:, j] = root_position + OFFSETS[j]
        else:
            G[:, j] = mm(G[:, p], R_local[:, j])
            P[:, j] = P[:, p] + mv(G[:, p], OFFSETS[j])
    return P, G


def build_motion(t, heading=0.0, step=25.0, noise=None, anchor=None):
    """World local rotations (T, J, 3, 3) and root positions (T, 3) for template frames t.

    The root is placed so that the left (supporting) ankle stays at ``GROUND`` height and at
    ``anchor`` + a forward slide of ``step`` cm during the kick; ``noise`` (T, J, 3) rotation
    vectors in radians perturb every local rotation.
    """
    R = local_rotations(t)
    heading_m = ry(heading)
    R[:, 0] = mm(heading_m, UPRIGHT, R[:, 0])
    if noise is not None:
        R = mm(R, rotvec_to_matrix(noise))
    P, _ = forward_kinematics(R, np.zeros(3))
    rel = P[:, INDEX["LeftFoot"]]
    forward = mv(heading_m, np.array([0.0, 0.0, 1.0]))
    if anchor is None:
        anchor = rel[0] * np.array([1.0, 0.0, 1.0])
    target = anchor + step_curve(t)[:, None] * step * forward
    root = np.empty_like(rel)
    root[:, 0] = target[:, 0] - rel[:, 0]
    root[:, 2] = target[:, 2] - rel[:, 2]
    root[:, 1] = GROUND - rel[:, 1]
    return R, root, anchor


def to_bvh_motion(R: np.ndarray, root: np.ndarray, wrap_hips: bool = False) -> np.ndarray:
    cols = [root]
    for j in range(len(NAMES)):
        cols.append(matrix_to_zyx(R[:, j], other_branch=(wrap_hips and j == 0)))
    motion = np.concatenate(cols, axis=1)
    motion = np.round(motion, DECIMALS)
    motion[motion == 0.0] = 0.0  # no "-0.0"
    return motion


def skeleton_joints() -> list[BvhJoint]:
    joints = []
    for i, (name, _parent, offset, end_site) in enumerate(SKELETON):
        joints.append(
            BvhJoint(
                name=name,
                parent=PARENTS[i],
                offset=np.array(offset),
                channels=list(ROOT_CHANNELS if PARENTS[i] < 0 else JOINT_CHANNELS),
                end_site=None if end_site is None else np.array(end_site),
                children=[c for c in range(len(SKELETON)) if PARENTS[c] == i],
            )
        )
    return joints


def time_warp(rng: np.random.Generator, n: int) -> np.ndarray:
    """Smooth random monotone map from take frames 0..n-1 to template frames 0..239."""
    rate = exp(0.3 * smooth_noise(rng, n, sigma=22.0))
    w = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]))])
    w = w / w[-1] * (TEMPLATE_FRAMES - 1)
    return np.round(w, DECIMALS)


def generate(out_dir: Path) -> dict:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    joints = skeleton_joints()

    t0 = np.arange(TEMPLATE_FRAMES, dtype=np.float64)
    R, root, anchor = build_motion(t0)
    write_bvh(out_dir / "template.bvh", BvhData(None, joints, to_bvh_motion(R, root), 1.0 / FPS))

    rng = np.random.default_rng(SEED)
    lengths = 226 + rng.permutation(24)[:N_TAKES]
    takes = []
    for k in range(N_TAKES):
        take_rng = np.random.default_rng([SEED, k])
        n = int(lengths[k])
        warp = time_warp(take_rng, n)
        heading = float(np.round(take_rng.uniform(-6.0, 6.0), 3))
        step = float(np.round(take_rng.uniform(21.0, 29.0), 3))
        noise = DEG * smooth_noise(take_rng, n, sigma=6.0, shape=(len(NAMES), 3))
        R, root, _ = build_motion(warp, heading=heading, step=step, noise=noise, anchor=anchor)
        wrap = k in WRAP_TAKES
        name = f"take_{k:02d}.bvh"
        write_bvh(out_dir / name, BvhData(None, joints, to_bvh_motion(R, root, wrap), 1.0 / FPS))
        takes.append({
            "file": name,
            "frames": n,
            "heading_deg": heading,
            "step_cm": step,
            "hips_other_euler_branch": wrap,
            "warp": [float(x) for x in warp],
        })

    truth = {
        "description": "warp[i] is the template frame (float) shown at frame i of the take",
        "fps": FPS,
        "seed": SEED,
        "template": {"file": "template.bvh", "frames": TEMPLATE_FRAMES, "phases": PHASES},
        "takes": takes,
    }
    text = "{\n"
    for key in ("description", "fps", "seed", "template"):
        text += f"  {json.dumps(key)}: {json.dumps(truth[key])},\n"
    text += '  "takes": [\n'
    text += ",\n".join("    " + json.dumps(take) for take in takes)
    text += "\n  ]\n}\n"
    (out_dir / "truth.json").write_text(text, encoding="utf-8")
    return truth


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parent,
                        help="output folder (default: the folder of this script)")
    args = parser.parse_args(argv)
    truth = generate(args.out)
    print(f"wrote template.bvh and {len(truth['takes'])} takes to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
