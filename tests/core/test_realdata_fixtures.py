"""The generated real-data-shaped sets (tests/fixtures/realdata.py) have the properties they state."""

import math

import numpy as np
import pytest

from addon.core.bvh import read_bvh
from addon.core.rotations import euler_to_quat, quat_to_matrix
from addon.core.takes import take_from_bvh
from tests.fixtures import realdata

SIX = ["Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"]


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    return realdata.generate_all(tmp_path_factory.mktemp("realdata"))


@pytest.fixture(scope="module")
def data(files):
    return {name: [read_bvh(p) for p in paths] for name, paths in files.items()}


def world_rotation(d, joint, frame):
    """World rotation matrix of ``joint`` at ``frame`` (product of the local rotations up the chain)."""
    from addon.core.rotations import bvh_channels_to_order

    chain = []
    j = d.joint_index(joint) if isinstance(joint, str) else joint
    while j >= 0:
        chain.append(j)
        j = d.joints[j].parent
    m = np.eye(3)
    for j in reversed(chain):
        order = bvh_channels_to_order(d.rotation_channels(j))
        q = euler_to_quat(np.radians(d.rotations_deg(j)[frame]), order)
        m = m @ quat_to_matrix(q)
    return m


def still_runs(motion):
    """(first frame, length) of every run of identical frames (length >= 2)."""
    same = np.all(motion[1:] == motion[:-1], axis=1)
    runs, i = [], 0
    while i < same.size:
        if same[i]:
            j = i
            while j < same.size and same[j]:
                j += 1
            runs.append((i, j - i + 1))
            i = j
        else:
            i += 1
    return runs


def test_every_set_is_small(files, data):
    assert set(files) == {"walker_30fps", "skeleton_100_joints_60fps", "opposite_directions",
                          "multi_rate", "long_hold"}
    for name, paths in files.items():
        assert 3 <= len(paths) <= 5, name
        for path, d in zip(paths, data[name]):
            assert path.stat().st_size < 300 * 1024, path.name
            assert d.n_frames < 200, path.name


def test_generation_is_deterministic(files, tmp_path):
    again = realdata.generate_all(tmp_path)
    for name in files:
        for a, b in zip(files[name], again[name]):
            assert a.read_bytes() == b.read_bytes(), (name, a.name)


def test_walker_30fps(data):
    takes = data["walker_30fps"]
    assert len(takes) == 5
    for d in takes:
        assert d.file_frame_time == 0.033333 and d.fps == pytest.approx(30.0, rel=1e-4)
        assert all(j.channels == SIX for j in d.joints), "every joint carries 6 channels"
        assert d.joints[0].name == "Root" and d.joints[1].name == "Hips" and d.joints[1].parent == 0
        root = d.motion[:, d.channel_columns(0)]
        assert np.all(root == 0.0), "the root joint is static at the origin"
        hips = d.motion[:, d.position_columns("Hips")]
        travel = np.linalg.norm(hips[-1, [0, 2]] - hips[0, [0, 2]])
        assert 300.0 < travel < 1000.0, travel  # 3 to 10 m (cm)
        speed = travel / 100.0 / ((d.n_frames - 1) * d.frame_time)
        assert 1.1 < speed < 1.45, speed  # m/s, a walk
        for j in range(2, len(d.joints)):  # the other joints' position channels hold their OFFSET
            np.testing.assert_array_equal(d.motion[:, d.position_columns(j)],
                                          np.tile(d.joints[j].offset, (d.n_frames, 1)))
    travels = [np.ptp(d.motion[:, d.position_columns("Hips")][:, 2]) for d in takes]
    assert max(travels) - min(travels) > 50.0  # the takes differ


def test_skeleton_100_joints_60fps(data):
    takes = data["skeleton_100_joints_60fps"]
    assert len(takes) == 5
    _, still = realdata._hundred_joints()
    for d in takes:
        assert len(d.joints) == 100
        assert d.fps == pytest.approx(60.0, rel=1e-4)
        rot_cols = np.concatenate([d.rotation_columns(j) for j in range(100)])
        assert np.all(d.motion[0, rot_cols] == 0.0), "frame 0 is the T-pose"
        root = d.motion[:, d.position_columns(0)]
        np.testing.assert_array_equal(root[0], [0.0, realdata.HIP_HEIGHT, 0.0])
        assert np.linalg.norm(root[1, [0, 2]]) > 200.0  # the walk starts elsewhere
        constant = [d.joints[j].name for j in range(100)
                    if np.all(d.motion[:, d.channel_columns(j)] == d.motion[:1, d.channel_columns(j)])]
        assert sorted(constant) == sorted(still) and len(constant) == 33
        finger_tips = [n for n in constant if "Hand" in n]
        assert len(finger_tips) == 18


@pytest.mark.parametrize("name", ["walker_30fps", "skeleton_100_joints_60fps"])
def test_the_walks_plant_each_foot_in_its_stance_and_swing_it_between(files, name):
    from addon.core import feet as F
    from addon.core.kinematics import world_positions

    for path in files[name]:
        take = take_from_bvh(read_bvh(path))
        w = world_positions(take)[1 if name.startswith("skeleton") else 0:]  # after the T-pose
        for side in ("Left", "Right"):
            ankle, toe = (take.bones.index(side + n) for n in ("Foot", "ToeBase"))
            height = w[:, ankle, 1]
            planted = np.isclose(height, realdata.PLANT_Y, atol=1e-3)
            pair = planted[1:] & planted[:-1]
            assert 0.25 < planted.mean() < 0.5, path.name  # STANCE (0.36) of every cycle, 2 s or more
            for j in (ankle, toe):  # the ankle and the toes stand still on the ground
                slide = np.linalg.norm(np.diff(w[:, j][:, [0, 2]], axis=0), axis=-1)
                assert slide[pair].max() < 1e-3, (path.name, take.bones[j])  # cm, the file's rounding
            for s, e in F.runs(~planted):  # every swing lifts the ankle
                if s > 0 and e < len(height) - 1:
                    assert height[s:e + 1].max() > realdata.PLANT_Y + 0.9 * realdata.SWING_LIFT
        g = F.ground_of(w, take.bones, take.parents, "Y")
        assert F.skating(w, g, take.fps)["slide"] < 0.01  # m per contact frame: under 1 cm


def test_opposite_directions(data):
    takes = data["opposite_directions"]
    assert len(takes) == 3
    for d, heading in zip(takes, realdata.OPPOSITE_HEADINGS):
        p = d.motion[:, d.position_columns(0)]
        travel = p[-1] - p[0]
        assert abs(math.degrees(math.atan2(travel[0], travel[2])) - heading) < 3.0
        assert np.linalg.norm(travel[[0, 2]]) > 400.0
        facing = world_rotation(d, 0, 0) @ np.array([0.0, 0.0, 1.0])  # the hips' forward axis
        angle = math.degrees(math.atan2(facing[0], facing[2]))
        assert abs((angle - heading + 180.0) % 360.0 - 180.0) < 8.0


def test_multi_rate(data):
    takes = data["multi_rate"]
    assert [round(d.fps, 3) for d in takes] == [30.0, 59.999, 120.005]  # frame times of 6 decimals
    assert [d.n_frames for d in takes] == [46, 91, 181]
    for d, fps in zip(takes, realdata.MULTI_RATES):
        assert (d.n_frames - 1) / fps == pytest.approx(realdata.MULTI_RATE_SECONDS)
    # one motion: the frames at the same instants are the same
    m30, m60, m120 = (d.motion for d in takes)
    np.testing.assert_array_equal(m60[::2], m30)
    np.testing.assert_array_equal(m120[::4], m30)
    assert np.abs(m60[1::2] - m30[:-1]).max() > 1.0  # in between, the motion goes on


def test_long_hold(data):
    takes = data["long_hold"]
    assert len(takes) == 4
    for k, d in enumerate(takes):
        assert d.fps == pytest.approx(60.0, rel=1e-4)
        arm = d.rotations_deg("RightArm")
        assert arm[:, 2].min() < -80.0  # every take raises the arm above the head
        raised = [(s, n) for s, n in still_runs(d.motion) if arm[s, 2] < -60.0]
        if k == realdata.HOLD_TAKE:
            assert len(raised) == 1
            assert raised[0][1] / d.fps == pytest.approx(realdata.HOLD_SECONDS, abs=1.5 / d.fps)
        else:
            assert raised == []
    assert takes[realdata.HOLD_TAKE].n_frames - max(d.n_frames for k, d in enumerate(takes)
                                                    if k != realdata.HOLD_TAKE) > 20


def test_takes_read_back_as_takes(files):
    for name, paths in files.items():
        takes = [take_from_bvh(read_bvh(p)) for p in paths]
        assert len({tuple(t.bones) for t in takes}) == 1, name
        for t in takes:
            assert np.isfinite(t.quats).all() and np.isfinite(t.positions).all()


def test_bad_take_counts():
    with pytest.raises(ValueError, match="n must be"):
        realdata.walker_30fps("/nonexistent", n=0)
    with pytest.raises(ValueError, match="n must be"):
        realdata.long_hold("/nonexistent", n=2)
