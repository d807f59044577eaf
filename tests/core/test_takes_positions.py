"""Every joint's positions in a Take, and writing them back with bvh_from_average."""

import numpy as np
import pytest

from addon.core.bvh import BvhData, BvhJoint, read_bvh, write_bvh
from addon.core.takes import bvh_from_average, take_from_bvh
from tests.fixtures import realdata

ROOT6 = ["Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation"]
ROT3 = ["Zrotation", "Yrotation", "Xrotation"]


@pytest.fixture(scope="module")
def walker(tmp_path_factory):
    return realdata.walker_30fps(tmp_path_factory.mktemp("walker"), n=2)


def small_bvh(frames=4):
    """Root (6 channels), Hips (Yposition only + rotations), Leg (rotations only)."""
    joints = [
        BvhJoint("Root", -1, [1.0, 2.0, 3.0], ROOT6, children=[1]),
        BvhJoint("Hips", 0, [0.5, 90.0, -0.5], ["Yposition"] + ROT3, children=[2]),
        BvhJoint("Leg", 1, [0.0, -40.0, 0.0], ROT3, end_site=[0.0, -40.0, 0.0]),
    ]
    rng = np.random.default_rng(3)
    motion = np.round(rng.uniform(-30, 30, size=(frames, 6 + 4 + 3)), 4)
    return BvhData(None, joints, motion, 1.0 / 30.0)


def test_positions_of_every_joint():
    data = small_bvh()
    take = take_from_bvh(data, "small")
    assert take.positions.shape == (4, 3, 3)
    assert take.position_joints == [0, 1]
    assert not np.isnan(take.positions).any()
    np.testing.assert_array_equal(take.positions[:, 0], data.motion[:, 0:3])
    # Hips: only Yposition is a channel; X and Z keep the OFFSET
    np.testing.assert_array_equal(take.positions[:, 1, 1], data.motion[:, 6])
    np.testing.assert_array_equal(take.positions[:, 1, [0, 2]], np.tile([0.5, -0.5], (4, 1)))
    # Leg: no position channels, its OFFSET at every frame
    np.testing.assert_array_equal(take.positions[:, 2], np.tile([0.0, -40.0, 0.0], (4, 1)))
    np.testing.assert_array_equal(take.offsets, [[1, 2, 3], [0.5, 90, -0.5], [0, -40, 0]])


def test_root_positions_are_joint_0_positions():
    take = take_from_bvh(small_bvh())
    np.testing.assert_array_equal(take.root_positions, take.positions[:, 0])
    assert take.root_positions is not take.positions  # an independent array


def test_root_without_position_channels_has_no_root_positions():
    data = small_bvh()
    data.joints[0].channels = ROT3
    data.motion = data.motion[:, 3:]
    take = take_from_bvh(data)
    assert take.root_positions is None
    assert take.position_joints == [1]
    np.testing.assert_array_equal(take.positions[:, 0], np.tile([1.0, 2.0, 3.0], (4, 1)))


def test_walker_hips_carries_the_walk(walker):
    take = take_from_bvh(read_bvh(walker[0]))
    assert take.position_joints == list(range(len(take.bones)))
    hips = take.bones.index("Hips")
    travel = np.linalg.norm(take.positions[-1, hips, [0, 2]] - take.positions[0, hips, [0, 2]])
    assert 300.0 < travel < 1000.0
    # the root is static: root_positions (what the old pipeline averaged) never moves
    assert np.ptp(take.root_positions, axis=0).max() == 0.0


def test_write_every_joint_position_round_trip(walker, tmp_path):
    data = read_bvh(walker[0])
    take = take_from_bvh(data)
    out = bvh_from_average(data, take.quats, take.positions)
    write_bvh(tmp_path / "avg.bvh", out)
    back = take_from_bvh(read_bvh(tmp_path / "avg.bvh"))
    np.testing.assert_allclose(back.positions, take.positions, atol=1e-9)
    sign = np.sign(np.sum(back.quats * take.quats, axis=-1, keepdims=True))
    np.testing.assert_allclose(back.quats * sign, take.quats, atol=1e-9)
    # the Hips' position channels are written, not frozen to frame 0
    hips = take.bones.index("Hips")
    assert np.ptp(back.positions[:, hips, 2]) > 300.0


def test_positions_fill_the_position_channels():
    data = small_bvh()
    take = take_from_bvh(data)
    full = bvh_from_average(data, take.quats, take.positions + 7.0)
    np.testing.assert_allclose(full.motion[:, 0:3], data.motion[:, 0:3] + 7.0)
    np.testing.assert_allclose(full.motion[:, 6], data.motion[:, 6] + 7.0)


def test_joint_not_carried_keeps_the_template_first_frame():
    data = small_bvh()
    take = take_from_bvh(data)
    positions = take.positions + 1.0
    positions[:, 1] = np.nan  # the average does not carry the Hips' position
    out = bvh_from_average(data, take.quats, positions)
    np.testing.assert_array_equal(out.motion[:, 6], np.full(4, data.motion[0, 6]))
    np.testing.assert_allclose(out.motion[:, 0:3], data.motion[:, 0:3] + 1.0)


def test_without_positions_every_position_channel_is_the_first_frame():
    data = small_bvh()
    take = take_from_bvh(data)
    out = bvh_from_average(data, take.quats)
    np.testing.assert_array_equal(out.motion[:, [0, 1, 2, 6]], np.tile(data.motion[0, [0, 1, 2, 6]], (4, 1)))


def test_the_root_alone_moves_only_the_root():
    data = small_bvh()
    take = take_from_bvh(data)
    positions = np.full(take.positions.shape, np.nan)
    positions[:, 0] = take.root_positions + 5.0
    out = bvh_from_average(data, take.quats, positions)
    np.testing.assert_allclose(out.motion[:, 0:3], data.motion[:, 0:3] + 5.0)
    np.testing.assert_array_equal(out.motion[:, 6], np.full(4, data.motion[0, 6]))


@pytest.mark.parametrize("fps", [30.0, 60.0, 120.0, 24.0, 100.0, 30000.0 / 1001.0, 25.0, 50.0])
def test_fps_sets_the_frame_time_and_round_trips(fps, tmp_path):
    data = small_bvh()
    data.frame_time = 0.033333  # as files write it: 30.00003 fps
    take = take_from_bvh(data)
    out = bvh_from_average(data, take.quats, fps=fps)
    assert out.frame_time == 1.0 / fps
    write_bvh(tmp_path / "a.bvh", out)
    assert abs(read_bvh(tmp_path / "a.bvh").fps - fps) < 1e-6
    assert abs(read_bvh(tmp_path / "a.bvh").fps - fps) / fps < 1e-12


def test_default_frame_time_is_the_template_one():
    data = small_bvh()
    out = bvh_from_average(data, take_from_bvh(data).quats)
    assert out.frame_time == data.frame_time


@pytest.mark.parametrize("kwargs, message", [
    (dict(fps=0), "fps"), (dict(fps=-30), "fps"), (dict(fps=float("nan")), "fps"), (dict(fps="fast"), "fps"),
])
def test_bad_arguments_name_the_setting(kwargs, message):
    data = small_bvh()
    take = take_from_bvh(data)
    with pytest.raises(ValueError, match=message):
        bvh_from_average(data, take.quats, **kwargs)


def test_wrong_joint_count_is_an_error():
    data = small_bvh()
    with pytest.raises(ValueError, match="2 bones in the average, 3 joints"):
        bvh_from_average(data, take_from_bvh(data).quats[:, :2])
