"""Bones that never move, and the mean over the moving bones."""

import numpy as np

from addon.core.bvh import read_bvh
from addon.core.resample import resample_nearest
from addon.core.rotations import euler_to_quat
from addon.core.stillness import moving_bones
from addon.core.takes import take_from_bvh
from tests.fixtures import realdata


def resample_to_longest(takes, axis: int = 0):
    """All takes resampled (nearest neighbour) to the longest one's length:
    ``(array (K, L, ...), L)``."""
    if len(takes) == 0:
        raise ValueError("no takes to resample")
    length = max(np.asarray(t).shape[axis] for t in takes)
    return np.stack([resample_nearest(t, length, axis=axis) for t in takes]), length


def resampled_set(paths):
    takes = [take_from_bvh(read_bvh(p)) for p in paths]
    stacked, _ = resample_to_longest([t.quats for t in takes])
    return takes, stacked


def test_the_100_joint_walks_have_33_still_joints(tmp_path):
    takes, stacked = resampled_set(realdata.skeleton_100_joints_60fps(tmp_path, n=3))
    moving = moving_bones(stacked)
    assert moving.shape == (100,)
    _, still_names = realdata._hundred_joints()
    assert sorted(np.array(takes[0].bones)[~moving]) == sorted(still_names)
    assert moving.sum() == 67
    assert not moving_bones(stacked, 0.0)[~moving].any()  # the still bones do not move at all
    assert moving_bones(stacked, 5.0)[moving].all()  # far from the threshold either way


def test_the_static_root_of_the_walker_is_still(tmp_path):
    takes, stacked = resampled_set(realdata.walker_30fps(tmp_path, n=2))
    moving = moving_bones(stacked)
    assert list(np.array(takes[0].bones)[~moving]) == ["Root"]


def rotations(deg_x):
    """(K, L, B) angles about X in degrees -> (K, L, B, 4) quaternions."""
    a = np.zeros(np.shape(deg_x) + (3,))
    a[..., 0] = np.radians(deg_x)
    return euler_to_quat(a, "XYZ")


def test_threshold_over_time():
    deg = np.zeros((2, 50, 2))
    deg[:, :, 1] = 0.5 * np.sin(np.arange(50) / 5.0)  # jitters by up to 0.5 deg
    q = rotations(deg)
    np.testing.assert_array_equal(moving_bones(q, 1.0), [False, False])
    np.testing.assert_array_equal(moving_bones(q, 0.2), [False, True])


def test_a_bone_that_differs_only_between_takes_moves():
    deg = np.zeros((3, 20, 2))
    deg[2, :, 1] = 3.0  # constant in every take, but take 2 holds it 3 deg away
    np.testing.assert_array_equal(moving_bones(rotations(deg)), [False, True])


def test_the_sign_of_a_quaternion_is_no_motion():
    q = rotations(np.full((2, 10, 1), 40.0))
    q[1, ::2] *= -1.0
    assert not moving_bones(q)[0]
    assert not moving_bones(q, 1e-5)[0]
