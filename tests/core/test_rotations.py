"""Tests of addon/core/rotations.py against scipy (which stores quaternions as x, y, z, w)."""

import itertools

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from addon.core import rotations as R

ORDERS = ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"]
AXIS = {"X": 0, "Y": 1, "Z": 2}


def to_scipy(q):
    return Rotation.from_quat(np.asarray(q)[..., [1, 2, 3, 0]])


def from_scipy(rot):
    return rot.as_quat()[..., [3, 0, 1, 2]]


def same_rotation(a, b, atol=1e-9):
    """|a . b| == 1 for unit quaternions a, b (q and -q are one rotation)."""
    d = np.abs(np.sum(np.asarray(a) * np.asarray(b), axis=-1))
    np.testing.assert_allclose(d, 1.0, rtol=0, atol=atol)


def scipy_angles(angles, order):
    """Core angles are stored X, Y, Z by component; scipy wants them in the order's sequence."""
    return angles[..., [AXIS[c] for c in order]]


def random_unit(rng, *shape):
    q = rng.normal(size=shape + (4,))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


@pytest.mark.parametrize("order", ORDERS)
def test_euler_to_quat_matches_scipy(order):
    rng = np.random.default_rng(0)
    angles = rng.uniform(-np.pi, np.pi, size=(200, 3))
    q = R.euler_to_quat(angles, order)
    ref = Rotation.from_euler(order.lower(), scipy_angles(angles, order))  # lowercase: extrinsic
    same_rotation(q, from_scipy(ref))
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-12)
    np.testing.assert_allclose(R.quat_to_matrix(q), ref.as_matrix(), atol=1e-12)


@pytest.mark.parametrize("order", ORDERS)
def test_order_means_first_letter_applied_first(order):
    # "XYZ" is Rz @ Ry @ Rx: build the product from single-axis rotations by hand
    rng = np.random.default_rng(1)
    angles = rng.uniform(-3, 3, size=3)
    m = np.eye(3)
    for letter in order:
        m = Rotation.from_euler(letter.lower(), angles[AXIS[letter]]).as_matrix() @ m
    np.testing.assert_allclose(R.quat_to_matrix(R.euler_to_quat(angles, order)), m, atol=1e-12)


@pytest.mark.parametrize("order", ORDERS)
def test_quat_to_euler_round_trip_and_matches_scipy(order):
    rng = np.random.default_rng(2)
    angles = rng.uniform(-np.pi, np.pi, size=(300, 3))
    angles[:, AXIS[order[1]]] = rng.uniform(-1.4, 1.4, size=300)  # away from gimbal lock
    q = R.euler_to_quat(angles, order)
    e = R.quat_to_euler(q, order, continuous=False)
    np.testing.assert_allclose(e, angles, atol=1e-9)  # principal ranges: the same angles back
    same_rotation(R.euler_to_quat(e, order), q)
    ref = to_scipy(q).as_euler(order.lower())
    np.testing.assert_allclose(scipy_angles(e, order), ref, atol=1e-9)
    # random rotations (any angles): still the same rotation back, middle angle in [-pi/2, pi/2]
    qr = random_unit(rng, 300)
    er = R.quat_to_euler(qr, order, continuous=False)
    same_rotation(R.euler_to_quat(er, order), qr)
    assert np.all(np.abs(er[:, AXIS[order[1]]]) <= np.pi / 2 + 1e-12)


@pytest.mark.parametrize("order", ORDERS)
def test_gimbal_lock_still_round_trips(order):
    angles = np.array([[0.3, 0.2, -0.5]])
    angles[0, AXIS[order[1]]] = np.pi / 2
    q = R.euler_to_quat(angles, order)
    same_rotation(R.euler_to_quat(R.quat_to_euler(q, order, continuous=False), order), q)


@pytest.mark.parametrize("order", ORDERS)
def test_continuous_euler_crosses_180_without_jumps(order):
    # first and last angles sweep through +-180 degrees; every step is ~1 degree
    n = 181
    t = np.linspace(0, 1, n)
    angles = np.zeros((n, 3))
    angles[:, AXIS[order[0]]] = np.radians(150 + 70 * t)  # 150 -> 220 degrees
    angles[:, AXIS[order[1]]] = np.radians(20 * np.sin(3 * t))
    angles[:, AXIS[order[2]]] = np.radians(-170 - 30 * t)  # -170 -> -200 degrees
    q = R.euler_to_quat(angles, order)
    principal = R.quat_to_euler(q, order, continuous=False)
    assert np.max(np.abs(np.diff(principal, axis=0))) > np.pi  # the wrapped angles do jump
    e = R.quat_to_euler(q, order, continuous=True)
    assert np.max(np.abs(np.diff(e, axis=0))) < np.pi
    same_rotation(R.euler_to_quat(e, order), q)
    np.testing.assert_allclose(e, angles, atol=1e-9)  # the very curves that made the rotations
    # batched over bones (time on axis 0) and with time on another axis
    qb = np.stack([q, q[::-1]], axis=1)  # (T, 2, 4)
    eb = R.quat_to_euler(qb, order, continuous=True, axis=0)
    np.testing.assert_allclose(eb[:, 0], e, atol=1e-12)
    assert np.max(np.abs(np.diff(eb, axis=0))) < np.pi
    et = R.quat_to_euler(np.swapaxes(qb, 0, 1), order, continuous=True, axis=1)
    np.testing.assert_allclose(np.swapaxes(et, 0, 1), eb, atol=1e-12)


def test_continuous_euler_on_random_smooth_rotations():
    rng = np.random.default_rng(3)
    rv = np.cumsum(rng.normal(scale=0.05, size=(400, 3)), axis=0)
    q = from_scipy(Rotation.from_rotvec(rv))
    for order in ORDERS:
        e = R.quat_to_euler(q, order)
        same_rotation(R.euler_to_quat(e, order), q)
        assert np.max(np.abs(np.diff(e, axis=0))) < np.pi


@pytest.mark.parametrize("channels", list(itertools.permutations(["Xrotation", "Yrotation", "Zrotation"])))
def test_bvh_channels_to_order(channels):
    # BVH: the listed rotations compose left to right, matrix = R_c1 @ R_c2 @ R_c3
    order = R.bvh_channels_to_order(list(channels))
    rng = np.random.default_rng(4)
    angles = rng.uniform(-3, 3, size=3)  # X, Y, Z
    m = np.eye(3)
    for ch in channels:
        m = m @ Rotation.from_euler(ch[0].lower(), angles[AXIS[ch[0]]]).as_matrix()
    np.testing.assert_allclose(R.quat_to_matrix(R.euler_to_quat(angles, order)), m, atol=1e-12)


def test_bvh_channels_examples_and_errors():
    assert R.bvh_channels_to_order(["Zrotation", "Yrotation", "Xrotation"]) == "XYZ"
    assert R.bvh_channels_to_order(["Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation",
                                    "Yrotation"]) == "YXZ"
    assert R.bvh_channels_to_order(["xrotation", "YROTATION", "Zrotation"]) == "ZYX"
    with pytest.raises(ValueError):
        R.bvh_channels_to_order(["Zrotation", "Yrotation"])
    with pytest.raises(ValueError):
        R.bvh_channels_to_order(["Zrotation", "Zrotation", "Xrotation"])
    with pytest.raises(ValueError):
        R.euler_to_quat(np.zeros(3), "XYX")


def test_axis_angle_round_trip():
    rng = np.random.default_rng(5)
    angle = rng.uniform(-2 * np.pi, 2 * np.pi, size=(50, 1))
    axis = rng.normal(size=(50, 3)) * rng.uniform(0.1, 3.0, size=(50, 1))  # not unit: normalised
    aa = np.concatenate([angle, axis], axis=1)
    q = R.axis_angle_to_quat(aa)
    unit_axis = axis / np.linalg.norm(axis, axis=1, keepdims=True)
    same_rotation(q, from_scipy(Rotation.from_rotvec(unit_axis * angle)))
    back = R.quat_to_axis_angle(q)
    assert np.all((back[:, 0] >= 0) & (back[:, 0] <= np.pi + 1e-12))
    np.testing.assert_allclose(np.linalg.norm(back[:, 1:], axis=1), 1.0, atol=1e-12)
    same_rotation(R.axis_angle_to_quat(back), q)
    # Blender's convention: (angle, x, y, z)
    np.testing.assert_allclose(R.axis_angle_to_quat([0.8, 0, 0, 2.0]),
                               [np.cos(0.4), 0, 0, np.sin(0.4)], atol=1e-15)
    # a zero axis is the identity
    np.testing.assert_array_equal(R.axis_angle_to_quat([1.0, 0, 0, 0]), [1.0, 0, 0, 0])
    ident = R.quat_to_axis_angle([[1.0, 0, 0, 0], [-1.0, 0, 0, 0]])
    np.testing.assert_allclose(ident[:, 0], 0.0, atol=1e-15)


def test_make_continuous():
    rng = np.random.default_rng(6)
    rv = np.cumsum(rng.normal(scale=0.1, size=(100, 3, 3)), axis=0)  # (T, B, 3)
    q = from_scipy(Rotation.from_rotvec(rv.reshape(-1, 3))).reshape(100, 3, 4)
    signs = np.where(rng.random((100, 3)) < 0.5, -1.0, 1.0)[..., None]
    flipped = q * signs
    assert np.any(np.sum(flipped[1:] * flipped[:-1], axis=-1) < 0)
    c = R.make_continuous(flipped, axis=0)
    assert np.all(np.sum(c[1:] * c[:-1], axis=-1) >= 0)
    # only signs change, and the first frame is kept
    same_rotation(c, q)
    np.testing.assert_array_equal(c[0], flipped[0])
    np.testing.assert_allclose(np.abs(c), np.abs(q), atol=0)
    # time on another axis
    c1 = R.make_continuous(np.swapaxes(flipped, 0, 1), axis=1)
    np.testing.assert_array_equal(np.swapaxes(c1, 0, 1), c)
    with pytest.raises(ValueError):
        R.make_continuous(q, axis=-1)
    np.testing.assert_array_equal(R.make_continuous(q[:1]), q[:1])


def test_quaternion_algebra_matches_scipy():
    rng = np.random.default_rng(7)
    a = random_unit(rng, 40)
    b = random_unit(rng, 40)
    same_rotation(R.quat_multiply(a, b), from_scipy(to_scipy(a) * to_scipy(b)))
    same_rotation(R.quat_conjugate(a), from_scipy(to_scipy(a).inv()))
    np.testing.assert_allclose(R.quat_to_matrix(a), to_scipy(a).as_matrix(), atol=1e-12)
    same_rotation(R.matrix_to_quat(to_scipy(a).as_matrix()), a)
    assert np.all(R.matrix_to_quat(to_scipy(a).as_matrix())[:, 0] >= 0)
    np.testing.assert_allclose(R.quat_angle(a, b), (to_scipy(a).inv() * to_scipy(b)).magnitude(),
                               atol=1e-7)
    np.testing.assert_allclose(R.quat_angle(a, -a), 0.0, atol=1e-7)
    # 180 degree rotations survive the matrix round trip
    half = R.axis_angle_to_quat([[np.pi, 1, 0, 0], [np.pi, 0, 1, 1]])
    same_rotation(R.matrix_to_quat(R.quat_to_matrix(half)), half)
