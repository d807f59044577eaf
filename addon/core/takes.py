"""Takes as arrays: BVH motion <-> quaternions per frame and bone, and every joint's position
(file units, in the parent joint's frame; a root's: the world), as :class:`Take` states."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .bvh import BvhData
from .rotations import bvh_channels_to_order, euler_to_quat, make_continuous, quat_to_euler
from .timebase import frame_rate


@dataclass
class Take:
    """One recording; T frames, B bones (the file's joints), ``fps`` ``1 / frame time``.

    ``quats`` (T, B, 4) unit quaternions (w, x, y, z), each joint's rotation in its parent's
    frame, continuous in time; ``positions`` (T, B, 3) every joint's translation in its parent's
    frame (its OFFSET with its position channels; None only for takes built by hand);
    ``root_positions`` (T, 3) joint 0's when it has position channels, else None; ``parents``
    (B,) (-1: a root); ``orders`` (B,) the Euler orders the rotations came in;
    ``position_joints`` the joints with position channels; ``offsets`` (B, 3) or None.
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


def take_from_bvh(data: BvhData, name: str | None = None) -> Take:
    """The :class:`Take` of a BVH file named ``name`` (default: the file's path, else "take"):
    ``quats`` continuous in time (the identity for joints without rotation channels),
    ``positions`` every joint's OFFSET with its position channels' values on their axes (as BVH
    players do), ``root_positions`` joint 0's when it has position channels."""
    n = data.n_frames
    quats = np.tile([1.0, 0.0, 0.0, 0.0], (n, len(data.joints), 1))
    orders = []
    for b in range(len(data.joints)):
        channels = data.rotation_channels(b)
        orders.append(bvh_channels_to_order(channels) if channels else "XYZ")
        if channels:
            quats[:, b] = euler_to_quat(np.radians(data.rotations_deg(b)), orders[-1])
    offsets = np.array([j.offset for j in data.joints], dtype=np.float64).reshape(-1, 3)
    positions = np.repeat(offsets[None], n, axis=0)
    position_joints = [j for j in range(len(data.joints)) if data.position_channels(j)]
    for j in position_joints:
        for ch, col in zip(data.position_channels(j), data.position_columns(j)):
            positions[:, j, "XYZ".index(ch[0])] = data.motion[:, col]
    root_positions = positions[:, 0].copy() if 0 in position_joints else None
    if name is None:
        name = str(data.path) if data.path else "take"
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


def bvh_from_average(template: BvhData, quats, positions=None, fps=None) -> BvhData:
    """A BVH file on ``template``'s skeleton and channels playing ``quats (L, J, 4)`` as
    continuous Euler angles and ``positions (L, J, 3)`` (optional; a joint with NaN is not
    carried) at ``fps`` (default the template's); a channel not carried keeps its first value."""
    quats = np.asarray(quats, dtype=np.float64)
    positions = None if positions is None else np.asarray(positions, dtype=np.float64)
    n_l, n_b = quats.shape[:2]
    if n_b != len(template.joints):
        raise ValueError(f"{n_b} bones in the average, {len(template.joints)} joints in the skeleton")
    frame_time = template.frame_time if fps is None else 1.0 / frame_rate(fps)
    out = template.copy()
    first = template.motion[:1] if template.n_frames else np.zeros((1, template.n_channels))
    motion = np.repeat(first, n_l, axis=0)
    for b in range(n_b):
        channels = template.rotation_channels(b)
        if channels:
            euler = np.degrees(quat_to_euler(quats[:, b], bvh_channels_to_order(channels), continuous=True))
            for ch, col in zip(channels, template.rotation_columns(b)):
                motion[:, col] = euler[:, "XYZ".index(ch[0])]
        if positions is not None and not np.isnan(positions[:, b]).any():
            for ch, col in zip(template.position_channels(b), template.position_columns(b)):
                motion[:, col] = positions[:, b, "XYZ".index(ch[0])]
    out.motion = motion
    out.frame_time = out.file_frame_time = frame_time
    out.warnings = []
    return out
