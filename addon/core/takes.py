"""Takes as arrays: BVH motion <-> quaternions per frame and bone.

A :class:`Take` is what the pipeline consumes: one unit quaternion per frame and bone (in the
bone's parent space, as BVH and Blender store them) and the root's position per frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .bvh import BvhData
from .rotations import bvh_channels_to_order, euler_to_quat, make_continuous, quat_to_euler


@dataclass
class Take:
    """One recording. Shapes: T frames, B bones."""

    name: str
    bones: list  # B bone names
    parents: list  # B parent indices (-1 for the root)
    quats: np.ndarray  # (T, B, 4) unit quaternions (w, x, y, z)
    root_positions: np.ndarray | None  # (T, 3)
    fps: float
    orders: list  # B Euler orders ("XYZ", ...) the rotations came in

    @property
    def n_frames(self) -> int:
        return int(self.quats.shape[0])


def take_from_bvh(data: BvhData, name: str | None = None) -> Take:
    """The rotations of every joint of a BVH file as quaternions, and the root's positions.

    Joints without rotation channels get the identity rotation.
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
    root_positions = None
    if data.position_channels(0):
        root_positions = np.zeros((n, 3))
        for ch, col in zip(data.position_channels(0), data.position_columns(0)):
            root_positions[:, "XYZ".index(ch[0])] = data.motion[:, col]
        # axes without a channel keep the rest offset's value, as BVH readers do
    if name is None:
        name = str(data.path) if data.path else "take"
    return Take(name, data.joint_names, data.parents, make_continuous(quats, axis=0), root_positions,
                data.fps, orders)


def bvh_from_average(template: BvhData, quats, root_positions=None) -> BvhData:
    """A BVH file on ``template``'s skeleton that plays ``quats`` ``(L, B, 4)``.

    Every joint keeps its channels in their original order; Euler angles are continuous from
    frame to frame. Root positions ``(L, 3)`` fill the root's position channels; other position
    channels keep the template's first-frame values.
    """
    quats = np.asarray(quats, dtype=np.float64)
    n_l, n_b = quats.shape[:2]
    if n_b != len(template.joints):
        raise ValueError(f"{n_b} bones in the average, {len(template.joints)} joints in the skeleton")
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
    if root_positions is not None and template.position_channels(0):
        root_positions = np.asarray(root_positions, dtype=np.float64)
        for ch, col in zip(template.position_channels(0), template.position_columns(0)):
            motion[:, col] = root_positions[:, "XYZ".index(ch[0])]
    out.motion = motion
    out.warnings = []
    return out
