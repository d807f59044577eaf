"""Rest-pose frames at the ends of takes, trimming, and trim settings."""

import warnings

import numpy as np
import pytest

from addon.core.bvh import read_bvh
from addon.core.posefix import MAX_POSE_SECONDS, REST_TOLERANCE_DEG, detect_pose_frames, trim
from addon.core.rotations import euler_to_quat, quat_angle
from addon.core.takes import take_from_bvh
from tests.data_paths import karate_dir
from tests.fixtures import realdata


@pytest.fixture(scope="module")
def sets(tmp_path_factory):
    root = tmp_path_factory.mktemp("realdata")
    return {name: [take_from_bvh(read_bvh(p), p.stem) for p in fn(root / name)]
            for name, fn in realdata.SETS.items()}


def rest_share(quats):
    """Share ``(T,)`` of the joints within the rule's tolerance of the identity (a BVH rest pose)."""
    return np.mean(np.degrees(quat_angle(quats, np.array([1.0, 0.0, 0.0, 0.0]))) <= REST_TOLERANCE_DEG, axis=1)


def moving_take(n=60, bones=20, seed=0):
    """A take with every bone moving smoothly, 20 to 60 degrees away from the identity."""
    rng = np.random.default_rng(seed)
    t = np.arange(n)[:, None, None]
    base = rng.uniform(20, 60, size=(1, bones, 3)) * rng.choice([-1, 1], size=(1, bones, 3))
    angles = np.radians(base + 8.0 * np.sin(0.15 * t + rng.uniform(0, 6, size=(1, bones, 3))))
    quats = euler_to_quat(angles, "XYZ")
    positions = np.zeros((n, bones, 3))
    positions[:, 0] = np.c_[np.linspace(200, 260, n), np.full(n, 90.0), np.linspace(-50, 10, n)]
    positions[:, 1:] = [0.0, 10.0, 0.0]
    return quats, positions


def with_rest(quats, positions, lead=1, trail=0):
    q = quats.copy()
    p = positions.copy()
    if lead:
        q[:lead] = (1, 0, 0, 0)
        p[:lead, 0] = (0.0, 95.0, 0.0)
    if trail:
        q[-trail:] = (1, 0, 0, 0)
        p[-trail:, 0] = (0.0, 95.0, 0.0)
    return q, p


def test_the_100_joint_walks_start_with_one_t_pose_frame(sets):
    for take in sets["skeleton_100_joints_60fps"]:
        lead, trail, reason = detect_pose_frames(take.quats, take.positions, take.fps)
        assert (lead, trail) == (1, 0), take.name
        assert reason.startswith("frame 0 is a rest pose (100 % of joints within 5 deg)")
        assert "jump" in reason


@pytest.mark.parametrize("name", ["walker_30fps", "opposite_directions", "multi_rate", "long_hold"])
def test_sets_without_a_pose_frame_are_kept_whole(sets, name):
    for take in sets[name]:
        assert detect_pose_frames(take.quats, take.positions, take.fps) == (0, 0, None), take.name


def test_the_rule_is_met_by_the_figures_of_the_100_joint_walks(sets):
    """The margins the thresholds leave on the fixture (the figures in the module docstring)."""
    for take in sets["skeleton_100_joints_60fps"]:
        share = rest_share(take.quats)
        rot = np.degrees(quat_angle(take.quats[1:], take.quats[:-1])).mean(axis=1)  # mean over the joints
        pos = np.linalg.norm(np.diff(take.positions, axis=0), axis=-1).max(axis=1)  # the joint moving most
        assert share[0] == 1.0
        assert share[1:].max() < 0.75  # walk frames: far from the 90 % of a rest pose
        assert rot[0] > 20 * np.median(rot)  # the T-pose jump: far above 5 x the median step
        assert pos[0] > 50 * np.median(pos)


def test_no_pose_frames_in_real_karate_takes():
    folder = karate_dir() / "ShoriunRiu_1"
    files = sorted(folder.glob("*_right/sample0.bvh"))
    assert len(files) == 6
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the files say Frame Time: 0.0
        takes = [take_from_bvh(read_bvh(f)) for f in files]
    for take in takes:
        assert detect_pose_frames(take.quats, take.positions, take.fps) == (0, 0, None), take.name


def test_leading_and_trailing_pose_frames():
    q, p = with_rest(*moving_take(), lead=1, trail=1)
    lead, trail, reason = detect_pose_frames(q, p, 30.0)
    assert (lead, trail) == (1, 1)
    assert "frame 0 is a rest pose" in reason and "frame 59 is a rest pose" in reason


def test_a_run_up_to_0_1_seconds():
    q, p = moving_take(n=120)
    fps = 60.0
    limit = int(round(MAX_POSE_SECONDS * fps))
    for run in (2, limit):
        q2, p2 = with_rest(q, p, lead=run)
        assert detect_pose_frames(q2, p2, fps)[:2] == (run, 0)
    q2, p2 = with_rest(q, p, lead=limit + 1)  # a longer rest is part of the take
    assert detect_pose_frames(q2, p2, fps) == (0, 0, None)


def test_a_rest_pose_the_take_moves_off_smoothly_is_kept():
    n = 90
    angles = np.zeros((n, 10, 3))
    angles[:, :, 0] = np.radians(np.clip(np.arange(n) - 3, 0, None) * 0.8)[:, None]  # eases away
    q = euler_to_quat(angles, "XYZ")
    assert rest_share(q)[:4].min() == 1.0
    assert detect_pose_frames(q, None, 30.0) == (0, 0, None)


def test_a_jump_in_position_alone_counts():
    n, bones = 60, 20
    angles = np.zeros((n, bones, 3))
    angles[:, :3, 0] = np.radians(10.0 * np.arange(n))[:, None]  # 3 of 20 bones spin 10 deg a frame
    q = euler_to_quat(angles, "XYZ")
    _, p = moving_take(n=n, bones=bones)
    p[0, 0] = (0.0, 95.0, 0.0)  # frame 0 at the origin, then the actor's place
    rot = np.degrees(quat_angle(q[1:], q[:-1])).mean(axis=1)
    assert np.allclose(rot, rot[0])  # the rotation step is no jump
    lead, trail, reason = detect_pose_frames(q, p, 30.0)
    assert (lead, trail) == (1, 0)
    assert "in position" in reason
    assert detect_pose_frames(q, None, 30.0) == (0, 0, None)  # without positions, no jump


def test_takes_too_short_or_all_rest():
    q, p = moving_take(n=2)
    assert detect_pose_frames(q, p, 30.0) == (0, 0, None)
    rest = np.zeros((40, 5, 4))
    rest[..., 0] = 1.0
    assert detect_pose_frames(rest, None, 100.0) == (0, 0, None)


@pytest.mark.parametrize("args, message", [
    ((np.zeros((5, 3, 4)), None, 0.0), "fps"),
    ((np.zeros((5, 3, 4)), None, "fast"), "fps"),
])
def test_bad_input(args, message):
    with pytest.raises(ValueError, match=message):
        detect_pose_frames(*args)


# --- trimming ---------------------------------------------------------------------------------

def test_trim_a_take(sets):
    take = sets["skeleton_100_joints_60fps"][0]
    lead, trail, _ = detect_pose_frames(take.quats, take.positions, take.fps)
    cut = trim(take, lead, trail)
    assert cut.n_frames == take.n_frames - 1
    np.testing.assert_array_equal(cut.quats, take.quats[1:])
    np.testing.assert_array_equal(cut.positions, take.positions[1:])
    np.testing.assert_array_equal(cut.root_positions, take.root_positions[1:])
    assert cut.bones == take.bones and cut.fps == take.fps and cut.name == take.name
    assert detect_pose_frames(cut.quats, cut.positions, cut.fps) == (0, 0, None)
    end = trim(take, 0, 5)
    np.testing.assert_array_equal(end.quats, take.quats[:-5])
    assert trim(take, 0, 0) is take


def test_trim_leaves_at_least_one_frame(sets):
    take = sets["multi_rate"][0]
    assert trim(take, take.n_frames - 1, 0).n_frames == 1

