"""The core's rotation conventions agree with Blender's mathutils."""
import numpy as np
import pytest

from tests.data_paths import import_or_require  # noqa: E402

bpy = import_or_require("bpy", "BPY")
from mathutils import Euler, Matrix, Quaternion, Vector  # noqa: E402

from addon.core import rotations  # noqa: E402

ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")


def _angles(n=200, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-np.pi, np.pi, (n, 3))


def _same_rotation(q1, q2):
    return min(np.abs(np.asarray(q1) - np.asarray(q2)).max(), np.abs(np.asarray(q1) + np.asarray(q2)).max())


@pytest.mark.parametrize("order", ORDERS)
def test_euler_to_quat_matches_mathutils(order):
    angles = _angles()
    ours = rotations.euler_to_quat(angles, order)
    for a, q in zip(angles, ours):
        ref = Euler(a, order).to_quaternion()
        assert _same_rotation(q, ref) < 1e-6, (order, a)


@pytest.mark.parametrize("order", ORDERS)
def test_quat_to_euler_matches_mathutils(order):
    angles = _angles(seed=1)
    quats = np.array([Euler(a, order).to_quaternion() for a in angles])
    ours = rotations.quat_to_euler(quats, order, continuous=False)
    for e, q in zip(ours, quats):
        # the same rotation back through mathutils (both Euler solutions are valid; mathutils
        # may pick the other one)
        assert _same_rotation(Euler(e, order).to_quaternion(), q) < 1e-6
        ref = Quaternion(q).to_euler(order)
        if abs(np.cos(ref["XYZ".index(order[1])])) < 0.05:
            continue  # mathutils works in float32: too imprecise next to gimbal lock
        assert _same_rotation(rotations.euler_to_quat(np.array(ref), order), q) < 1e-4  # float32 near gimbal lock


@pytest.mark.parametrize("order", ORDERS)
def test_euler_matrix_composition(order):
    """"XYZ" means X first, then Y, then Z: matrix = Rz @ Ry @ Rx (as in mathutils)."""
    a = np.array([0.3, -0.7, 1.1])
    mats = {ax: Matrix.Rotation(a["XYZ".index(ax)], 3, ax) for ax in "XYZ"}
    m = mats[order[2]] @ mats[order[1]] @ mats[order[0]]
    assert _same_rotation(rotations.euler_to_quat(a, order), m.to_quaternion()) < 1e-6
    assert np.allclose(np.array(Euler(a, order).to_matrix()), np.array(m), atol=1e-6)


def test_axis_angle_matches_mathutils():
    rng = np.random.default_rng(2)
    for _ in range(100):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = rng.uniform(-np.pi, np.pi)
        q = rotations.axis_angle_to_quat(np.array([angle, *axis]))
        assert _same_rotation(q, Quaternion(Vector(axis), angle)) < 1e-6
        back = rotations.quat_to_axis_angle(np.asarray(q))
        assert _same_rotation(rotations.axis_angle_to_quat(back), q) < 1e-6


def test_continuous_euler_matches_mathutils_compat():
    """Continuous Euler angles stay within a small step, like ``to_euler(order, compat)``."""
    t = np.linspace(0, 4 * np.pi, 300)
    angles = np.stack([t, 0.3 * np.sin(t), 0.2 * np.cos(t)], axis=-1)
    quats = rotations.euler_to_quat(angles, "XYZ")
    ours = rotations.quat_to_euler(quats, "XYZ", continuous=True)
    assert np.abs(np.diff(ours, axis=0)).max() < 0.2
    prev = None
    for e, q in zip(ours, quats):
        ref = Quaternion(q).to_euler("XYZ", prev) if prev is not None else Quaternion(q).to_euler("XYZ")
        prev = ref
        assert _same_rotation(Euler(e, "XYZ").to_quaternion(), q) < 1e-6
