"""Takes as arrays: BVH motion <-> quaternions per frame and bone, and every joint's position.

A :class:`Take` is what the pipeline consumes: one unit quaternion per frame and bone (in the
bone's parent space, as BVH and Blender store them) and every joint's translation per frame
(its position channels where the file has them, its OFFSET otherwise).

Conventions: quaternions ``(w, x, y, z)``; positions in file units, in the parent joint's frame
(for a root joint, the world); Euler orders are Blender's ``rotation_mode`` strings (BVH channels
``Zrotation Yrotation Xrotation`` are order ``"XYZ"``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .bvh import BvhData
from .rotations import bvh_channels_to_order, euler_to_quat, make_continuous, quat_to_euler
from .timebase import frame_rate

@dataclass
class Take:
    """One recording. Shapes: T frames, B bones (= J joints of the BVH file).

    Attributes
    ----------
    name : str
    bones : list of str, ``(B,)`` joint names.
    parents : list of int, ``(B,)`` parent indices (-1 for a root).
    quats : ndarray ``(T, B, 4)``
        Unit quaternions (w, x, y, z), each joint's rotation in its parent's frame, continuous
        in time (neighbouring frames have a non-negative dot product).
    root_positions : ndarray ``(T, 3)`` or None
        Joint 0's positions (``positions[:, 0]``) when joint 0 has position channels, else None.
        Kept for the callers that average the root path only.
    fps : float
        Frames per second (``1 / frame time``).
    orders : list of str, ``(B,)`` the Euler orders the rotations came in ("XYZ", ...).
    positions : ndarray ``(T, B, 3)`` or None
        Every joint's translation in its parent's frame, float64 without NaN: the values of its
        position channels (axes without a channel keep the OFFSET's value), or its OFFSET,
        constant in time, for joints without position channels. None only for takes built by
        hand without positions.
    position_joints : list of int
        Indices of the joints that have position channels in the file (ascending).
    offsets : ndarray ``(B, 3)`` or None
        Every joint's OFFSET (rest translation in the parent's frame).
    """

    name: str
    bones: list
    parents: list
    quats: np.ndarray
    root_positions: np.ndarray | None
    fps: float
    orders: list
    positions: np.ndarray | None = None
    position_joints: list = field(default_factory=list)
    offsets: np.ndarray | None = None

    @property
    def n_frames(self) -> int:
        return int(self.quats.shape[0])

    @property
    def n_bones(self) -> int:
        return int(self.quats.shape[1])


def joint_positions(data: BvhData) -> tuple[np.ndarray, list]:
    """Every joint's translation per frame, and the joints that have position channels.

    Parameters
    ----------
    data : BvhData

    Returns
    -------
    positions : ndarray ``(T, J, 3)`` float64
        Joint ``j``'s translation in its parent's frame at every frame: the position channel
        values on the axes the joint has channels for, its OFFSET on the others (as BVH players
        do: a position channel replaces the offset on its axis).
    position_joints : list of int
        Indices of the joints with at least one position channel.
    """
    n = data.n_frames
    offsets = np.array([j.offset for j in data.joints], dtype=np.float64).reshape(-1, 3)
    positions = np.repeat(offsets[None], n, axis=0)
    position_joints = []
    for j in range(len(data.joints)):
        channels = data.position_channels(j)
        if not channels:
            continue
        position_joints.append(j)
        for ch, col in zip(channels, data.position_columns(j)):
            positions[:, j, "XYZ".index(ch[0])] = data.motion[:, col]
    return positions, position_joints


def take_from_bvh(data: BvhData, name: str | None = None) -> Take:
    """The rotations of every joint of a BVH file as quaternions, and every joint's positions.

    Parameters
    ----------
    data : BvhData
    name : str, optional
        The take's name (default: the file's path, else ``"take"``).

    Returns
    -------
    Take
        ``quats (T, J, 4)`` (w, x, y, z), continuous in time; joints without rotation channels
        get the identity. ``positions (T, J, 3)``: see :func:`joint_positions` (joints without
        position channels get their OFFSET, constant). ``root_positions (T, 3)`` is joint 0's
        positions when joint 0 has position channels, else None. ``fps = 1 / frame time``;
        ``orders`` the Euler order (Blender's ``rotation_mode``) of every joint's channels.
    """
    n = data.n_frames
    quats = np.empty((n, len(data.joints), 4))
    orders = []
    for b, joint in enumerate(data.joints):
        channels = data.rotation_channels(b)
        if channels:
            order = bvh_channels_to_order(channels)
            quats[:, b] = euler_to_quat(np.radians(data.rotations_deg(b)), order)
        else:
            order = "XYZ"
            quats[:, b] = (1.0, 0.0, 0.0, 0.0)
        orders.append(order)
    positions, position_joints = joint_positions(data)
    # axes without a channel keep the rest offset's value, as BVH readers do
    root_positions = positions[:, 0].copy() if 0 in position_joints else None
    if name is None:
        name = str(data.path) if data.path else "take"
    offsets = np.array([j.offset for j in data.joints], dtype=np.float64).reshape(-1, 3)
    return Take(name, data.joint_names, data.parents, make_continuous(quats, axis=0), root_positions,
                data.fps, orders, positions=positions, position_joints=position_joints,
                offsets=offsets)


def unit_quaternions(quats, name: str, bone_names=None, min_frames: int = 1) -> np.ndarray:
    """One take's rotations ``(T, B, 4)`` checked and normalized, float64.

    Raises ``ValueError`` naming the take (and the frame and bone): not ``(frames, bones, 4)``,
    fewer than ``min_frames`` frames, NaN or infinite values, a zero quaternion.
    """
    q = np.asarray(quats, dtype=np.float64)
    if q.ndim != 3 or q.shape[-1] != 4:
        raise ValueError(f"{name}: quaternions must be (frames, bones, 4), got shape {q.shape}")
    if q.shape[0] < min_frames:
        raise ValueError(f"{name}: has no frames" if min_frames == 1 else
                         f"{name}: needs at least {min_frames} frames, has {q.shape[0]}")
    if not np.all(np.isfinite(q)):
        raise ValueError(f"{name}: contains NaN or infinite rotations")
    n = np.linalg.norm(q, axis=-1)
    if np.any(n < 1e-8):
        f, b = np.argwhere(n < 1e-8)[0]
        bone = bone_names[b] if bone_names is not None and b < len(bone_names) else f"bone {b}"
        raise ValueError(f"{name}: zero quaternion at frame {f}, {bone}")
    return q / n[..., None]


def _as_positions(value, what: str, n_frames: int, shape: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim != shape.count(",") + 1 or arr.shape[-1] != 3:
        raise ValueError(f"{what} must be {shape}, got shape {arr.shape}")
    if arr.shape[0] != n_frames:
        raise ValueError(f"{what} has {arr.shape[0]} frames, the rotations {n_frames}")
    return arr


def bvh_from_average(template: BvhData, quats, positions=None, root_positions=None,
                     fps=None) -> BvhData:
    """A BVH file on ``template``'s skeleton that plays ``quats`` (and positions).

    Parameters
    ----------
    template : BvhData
        The skeleton (joints, channels and their order) and the values of the channels the
        average does not carry (its first frame).
    quats : array ``(L, J, 4)``
        Every joint's rotation (w, x, y, z); written in each joint's own channel order, the
        Euler angles continuous from frame to frame.
    positions : array ``(L, J, 3)`` or ``(L, P, 3)``, optional
        Joint translations in the parent's frame: for every joint (``J``), or only for the
        ``P`` joints that have position channels in ``template`` (in joint order). They fill
        the position channels; a joint whose values are NaN (at any frame) is not carried and
        keeps the template's first-frame values.
    root_positions : array ``(L, 3)``, optional
        Joint 0's positions; they take precedence over ``positions[:, 0]``.
    fps : float, optional
        Frames per second of the result; the frame time is ``1 / fps`` exactly (written with
        round-trip precision, so reading it back gives ``fps`` to within 1e-12 relative).
        Default: the template's frame time.

    Returns
    -------
    BvhData
        Every channel that the average does not carry keeps the template's first-frame value.
    """
    quats = np.asarray(quats, dtype=np.float64)
    if quats.ndim != 3 or quats.shape[-1] != 4:
        raise ValueError(f"the average's rotations must be (frames, joints, 4), got shape {quats.shape}")
    n_l, n_b = quats.shape[:2]
    if n_b != len(template.joints):
        raise ValueError(f"{n_b} bones in the average, {len(template.joints)} joints in the skeleton")
    if n_l < 1:
        raise ValueError("the average has no frames")
    if positions is not None:
        positions = _as_positions(positions, "positions", n_l, "(frames, joints, 3)")
    if root_positions is not None:
        root_positions = _as_positions(root_positions, "root_positions", n_l, "(frames, 3)")
    frame_time = template.frame_time if fps is None else 1.0 / frame_rate(fps)

    out = template.copy()
    first = template.motion[:1] if template.n_frames else np.zeros((1, template.n_channels))
    motion = np.repeat(first, n_l, axis=0)
    for b in range(n_b):
        channels = template.rotation_channels(b)
        if not channels:
            continue
        order = bvh_channels_to_order(channels)
        euler = np.degrees(quat_to_euler(quats[:, b], order, continuous=True))
        for ch, col in zip(channels, template.rotation_columns(b)):
            motion[:, col] = euler[:, "XYZ".index(ch[0])]

    carried: dict[int, np.ndarray] = {}
    if positions is not None:
        pos_joints = [j for j in range(n_b) if template.position_channels(j)]
        if positions.shape[1] == n_b:
            rows = range(n_b)
        elif positions.shape[1] == len(pos_joints):
            rows = pos_joints
        else:
            raise ValueError(
                f"positions has {positions.shape[1]} joints; expected {n_b} (every joint) or "
                f"{len(pos_joints)} (the joints with position channels)")
        for k, j in enumerate(rows):
            values = positions[:, k]
            if np.isnan(values).any():
                continue  # not carried by the average
            if not np.isfinite(values).all():
                raise ValueError(f"positions of joint {template.joints[j].name!r} are not finite")
            carried[j] = values
    if root_positions is not None:
        if not np.isfinite(root_positions).all():
            raise ValueError("root_positions contains NaN or infinite values")
        carried[0] = root_positions
    for j, values in carried.items():
        for ch, col in zip(template.position_channels(j), template.position_columns(j)):
            motion[:, col] = values[:, "XYZ".index(ch[0])]
    out.motion = motion
    out.frame_time = frame_time
    out.file_frame_time = frame_time
    out.warnings = []
    return out
