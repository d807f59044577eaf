"""Rotations as arrays: Euler angles, axis-angle and unit quaternions, batched over any
leading axes.

Conventions (the same as Blender's):

- Quaternions are ``(..., 4)`` arrays ``(w, x, y, z)``.
- Euler angles are ``(..., 3)`` arrays in radians; component 0 is the angle about X, 1 about Y,
  2 about Z, whatever the order (like ``mathutils.Euler.x/.y/.z``).
- An order string is Blender's ``rotation_mode``: ``"XYZ"`` applies X first, then Y, then Z, so
  the matrix is ``Rz @ Ry @ Rx`` (scipy's extrinsic ``"xyz"``).
- A BVH joint with channels ``Zrotation Yrotation Xrotation`` has the matrix ``Rz @ Ry @ Rx``,
  which is order ``"XYZ"``: the BVH channel order read backwards.
"""

from __future__ import annotations

import numpy as np

EULER_ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
_AXIS = {"X": 0, "Y": 1, "Z": 2}
TWO_PI = 2.0 * np.pi


def _check_order(order: str) -> str:
    o = str(order).upper()
    if o not in EULER_ORDERS:
        raise ValueError(f"unknown Euler order {order!r}; expected one of {', '.join(EULER_ORDERS)}")
    return o


def normalize(q) -> np.ndarray:
    """Unit quaternions ``(..., 4)``; a zero quaternion is an error."""
    q = np.asarray(q, dtype=np.float64)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(n < 1e-12):
        raise ValueError("cannot normalize a zero quaternion")
    return q / n


def quat_multiply(a, b) -> np.ndarray:
    """Hamilton product ``a * b`` (apply ``b`` first, then ``a``), broadcast over leading axes."""
    aw, ax, ay, az = np.moveaxis(np.asarray(a, dtype=np.float64), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b, dtype=np.float64), -1, 0)
    return np.stack((aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw), axis=-1)


def quat_conjugate(q) -> np.ndarray:
    """The inverse of a unit quaternion."""
    q = np.array(q, dtype=np.float64, copy=True)
    q[..., 1:] *= -1.0
    return q


def quat_to_matrix(q) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` of (not necessarily unit) quaternions ``(..., 4)``."""
    w, x, y, z = np.moveaxis(normalize(q), -1, 0)
    rows = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def matrix_to_quat(m) -> np.ndarray:
    """Unit quaternions ``(..., 4)`` of rotation matrices ``(..., 3, 3)`` (w >= 0)."""
    m = np.asarray(m, dtype=np.float64)
    # the symmetric 4x4 matrix whose dominant eigenvector is the quaternion (Bar-Itzhack)
    m00, m01, m02 = m[..., 0, 0], m[..., 0, 1], m[..., 0, 2]
    m10, m11, m12 = m[..., 1, 0], m[..., 1, 1], m[..., 1, 2]
    m20, m21, m22 = m[..., 2, 0], m[..., 2, 1], m[..., 2, 2]
    rows = [[m00 + m11 + m22, m21 - m12, m02 - m20, m10 - m01],
            [m21 - m12, m00 - m11 - m22, m01 + m10, m02 + m20],
            [m02 - m20, m01 + m10, m11 - m00 - m22, m12 + m21],
            [m10 - m01, m02 + m20, m12 + m21, m22 - m00 - m11]]
    k = np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)
    _, vecs = np.linalg.eigh(k / 3.0)
    return canonical_sign(vecs[..., :, -1])


def canonical_sign(q) -> np.ndarray:
    """``q`` or ``-q``, whichever has ``w > 0`` (ties broken by the first non-zero component)."""
    q = np.asarray(q, dtype=np.float64)
    first = np.argmax(np.abs(q) > 1e-12, axis=-1)
    lead = np.take_along_axis(q, first[..., None], axis=-1)
    return np.where(lead < 0, -q, q)


def euler_to_quat(angles, order: str = "XYZ") -> np.ndarray:
    """Unit quaternions ``(..., 4)`` of Euler angles ``(..., 3)`` (radians, X/Y/Z components)."""
    o = _check_order(order)
    angles = np.asarray(angles, dtype=np.float64)
    q = None
    for letter in o:  # first applied axis first; later ones multiply on the left
        ax = _AXIS[letter]
        qa = np.zeros(angles.shape[:-1] + (4,))
        qa[..., 0], qa[..., 1 + ax] = np.cos(angles[..., ax] / 2), np.sin(angles[..., ax] / 2)
        q = qa if q is None else quat_multiply(qa, q)
    return q


def quat_to_euler(q, order: str = "XYZ", continuous: bool = True, axis: int = 0) -> np.ndarray:
    """Euler angles ``(..., 3)`` (radians) of quaternions ``(..., 4)``.

    ``continuous=False``: the principal angles (first and last in (-pi, pi], the middle one in
    [-pi/2, pi/2]); ``continuous=True``: along ``axis`` every frame takes the solution nearest
    the previous frame's, like Blender's ``to_euler(order, compat)``.
    """
    o = _check_order(order)
    m = quat_to_matrix(q)
    i, j, k = (_AXIS[c] for c in o)
    s = 1.0 if (j - i) % 3 == 1 else -1.0  # an even (cyclic) order or an odd one
    b = np.arcsin(np.clip(-s * m[..., k, i], -1.0, 1.0))
    cos_b = np.hypot(m[..., i, i], m[..., j, i])
    a = np.arctan2(s * m[..., k, j], m[..., k, k])
    c = np.arctan2(s * m[..., j, i], m[..., i, i])
    lock = cos_b < 1e-9
    if np.any(lock):  # gimbal lock: put the whole rotation about the first axis
        a = np.where(lock, np.arctan2(-s * m[..., j, k], m[..., j, j]), a)
        c = np.where(lock, 0.0, c)
    e = np.empty(m.shape[:-2] + (3,))
    e[..., i], e[..., j], e[..., k] = a, b, c
    if not continuous or e.ndim < 2 or e.shape[axis if axis >= 0 else axis - 1] < 2:
        return e
    ax = axis if axis >= 0 else e.ndim - 1 + axis
    both = np.stack([np.moveaxis(e, ax, 0), np.moveaxis(euler_alternative(e, o), ax, 0)], axis=1)
    out = np.empty_like(both[:, 0])
    out[0] = both[0, 0]
    for t in range(1, out.shape[0]):
        shifted = both[t] + TWO_PI * np.round((out[t - 1] - both[t]) / TWO_PI)
        d = np.abs(shifted - out[t - 1]).sum(axis=-1)
        out[t] = np.where((d[1] < d[0] - 1e-12)[..., None], shifted[1], shifted[0])
    return np.moveaxis(out, 0, ax)


def euler_alternative(e, order: str) -> np.ndarray:
    """The other Euler solution ``(a + pi, pi - b, c + pi)`` of the same rotations: ``e``
    ``(..., 3)`` radians, X/Y/Z components, ``a, b, c`` the angles in ``order``'s sequence."""
    i, j, k = (_AXIS[c] for c in order)
    alt = np.array(e, dtype=np.float64, copy=True)
    alt[..., i] += np.pi
    alt[..., j] = np.pi - alt[..., j]
    alt[..., k] += np.pi
    return alt


def axis_angle_to_quat(aa) -> np.ndarray:
    """Unit quaternions of Blender axis-angle values ``(..., 4)`` = (angle, x, y, z); a zero
    axis gives the identity rotation (as Blender does)."""
    aa = np.asarray(aa, dtype=np.float64)
    n = np.linalg.norm(aa[..., 1:], axis=-1)
    half = aa[..., :1] / 2
    q = np.concatenate([np.cos(half), aa[..., 1:] / np.where(n > 1e-12, n, 1.0)[..., None] * np.sin(half)], axis=-1)
    q[n <= 1e-12] = (1.0, 0.0, 0.0, 0.0)
    return q


def quat_to_axis_angle(q) -> np.ndarray:
    """Blender axis-angle values ``(..., 4)`` = (angle, x, y, z) of quaternions, angle in [0, pi]."""
    q = canonical_sign(normalize(q))
    s = np.linalg.norm(q[..., 1:], axis=-1)
    axis = np.where((s > 1e-12)[..., None], q[..., 1:] / np.where(s > 1e-12, s, 1.0)[..., None], 0.0)
    axis[s <= 1e-12] = (0.0, 1.0, 0.0)  # Blender's default axis for a zero rotation
    angle = 2.0 * np.arctan2(s, np.clip(q[..., 0], -1.0, 1.0))
    return np.concatenate([angle[..., None], axis], axis=-1)


def make_continuous(q, axis: int = 0) -> np.ndarray:
    """``q`` ``(..., 4)`` with signs flipped along ``axis`` so that neighbouring quaternions
    have a non-negative dot product (``q`` and ``-q`` are one rotation)."""
    q = np.asarray(q, dtype=np.float64)
    if axis in (-1, q.ndim - 1):
        raise ValueError("the continuity axis cannot be the quaternion axis")
    qm = np.moveaxis(q, axis, 0)
    if qm.shape[0] < 2:
        return q.copy()
    dots = np.sum(qm[1:] * qm[:-1], axis=-1)
    flips = np.where(dots < 0, -1.0, 1.0)
    signs = np.concatenate([np.ones((1,) + flips.shape[1:]), np.cumprod(flips, axis=0)], axis=0)
    return np.moveaxis(qm * signs[..., None], 0, axis)


def quat_angle(a, b) -> np.ndarray:
    """Angle (radians, in [0, pi]) of the rotation between unit quaternions ``a`` and ``b``."""
    d = np.abs(np.sum(np.asarray(a, dtype=np.float64) * np.asarray(b, dtype=np.float64), axis=-1))
    return 2.0 * np.arccos(np.clip(d, 0.0, 1.0))


_BVH_ROT = {"XROTATION": "X", "YROTATION": "Y", "ZROTATION": "Z"}


def bvh_channels_to_order(channels) -> str:
    """The Euler order of a BVH joint's rotation channels, read backwards (Z, Y, X -> ``"XYZ"``)."""
    letters = [_BVH_ROT[c.upper()] for c in channels if c.upper() in _BVH_ROT]
    if sorted(letters) != ["X", "Y", "Z"]:
        raise ValueError(f"BVH rotation channels must name X, Y and Z once each, got {list(channels)}")
    return "".join(reversed(letters))
