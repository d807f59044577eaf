"""Up axis, facing and travel directions, warnings, and turning takes to one heading."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from addon.core.bvh import read_bvh
from addon.core.heading import (
    _lateral_pairs, align_heading, ground, heading_warnings, initial_heading,
    rest_positions, rotate_about_up, travel_direction, up_axis, world_positions,
)
from addon.core.kinematics import forward_kinematics
from addon.core.rotations import quat_multiply, quat_to_matrix
from addon.core.takes import take_from_bvh
from tests.fixtures import realdata

SAMPLE = Path(__file__).resolve().parents[2] / "sample_bvh"


def load(paths):
    return [take_from_bvh(read_bvh(p), p.stem) for p in paths]


@pytest.fixture(scope="module")
def sets(tmp_path_factory):
    root = tmp_path_factory.mktemp("realdata")
    return {name: load(fn(root / name)) for name, fn in realdata.SETS.items()}


def deg(a):
    return math.degrees(math.atan2(math.sin(a), math.cos(a)))


def to_z_up(take):
    """The take stood in a Z-up world: every root turned +90 deg about X (Y -> Z)."""
    r = np.array([math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0])
    m = quat_to_matrix(r)
    quats = take.quats.copy()
    positions = take.positions.copy()
    for j, par in enumerate(take.parents):
        if par < 0:
            quats[:, j] = quat_multiply(r, quats[:, j])
            positions[:, j] = positions[:, j] @ m.T
    return dataclasses.replace(take, quats=quats, positions=positions, root_positions=positions[:, 0].copy())


# --- kinematics -------------------------------------------------------------------------------

def test_forward_kinematics_of_a_chain():
    parents = [-1, 0, 1]
    q = np.zeros((1, 3, 4))
    q[..., 0] = 1.0
    q[0, 1] = (math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4))  # 90 deg about Z
    offsets = np.array([[1.0, 2.0, 3.0], [0.0, 10.0, 0.0], [0.0, 5.0, 0.0]])
    p, _ = forward_kinematics(parents, q, offsets)
    np.testing.assert_allclose(p[0], [[1, 2, 3], [1, 12, 3], [-4, 12, 3]], atol=1e-12)
    np.testing.assert_allclose(rest_positions(parents, offsets), [[1, 2, 3], [1, 12, 3], [1, 17, 3]])


def test_forward_kinematics_checks_shapes():
    with pytest.raises(ValueError, match="positions must be"):
        forward_kinematics([-1, 0], np.zeros((2, 2, 4)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="2 parents for 3 joints"):
        forward_kinematics([-1, 0], np.zeros((2, 3, 4)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="does not come before"):
        forward_kinematics([1, -1], np.ones((1, 2, 4)), np.zeros((2, 3)))


# --- up axis ----------------------------------------------------------------------------------

def test_up_axis_of_the_generated_sets(sets):
    for name, takes in sets.items():
        for take in takes:
            assert up_axis(take) == "Y", (name, take.name)
            assert up_axis(to_z_up(take)) == "Z", (name, take.name)


def test_up_axis_of_a_skeleton_stood_up_by_its_root_rotation():
    """The sample (karate) skeleton: offsets Z up, but its Hips rotation stands it in Y up."""
    data = read_bvh(SAMPLE / "take_00.bvh")
    offsets = np.array([j.offset for j in data.joints])
    assert up_axis(offsets, parents=data.parents, names=data.joint_names) == "Z"  # rest pose
    assert up_axis(take_from_bvh(data)) == "Y"
    take = take_from_bvh(data)
    assert up_axis(take, world_positions(take, slice(0, 1))) == "Y"


def test_up_axis_without_a_head_uses_the_tallest_extent(sets):
    take = sets["walker_30fps"][0]
    anonymous = dataclasses.replace(take, bones=[f"j{i}" for i in range(len(take.bones))])
    assert up_axis(anonymous) == "Y"
    assert up_axis(to_z_up(anonymous)) == "Z"


def test_up_axis_setting():
    assert up_axis(np.zeros((2, 3)), parents=[-1, 0], up="z") == "Z"
    assert up_axis(np.zeros((2, 3)), parents=[-1, 0], up="Y") == "Y"
    with pytest.raises(ValueError, match="up axis must be one of Y, Z"):
        up_axis(np.zeros((2, 3)), parents=[-1, 0], up="X")


def test_lateral_pairs_by_name():
    names = ["Hips", "LeftUpLeg", "RightUpLeg", "l_hand", "r_hand", "LThigh", "RThigh", "lowerback", "Leg"]
    parents = [-1, 0, 0, 0, 0, 1, 2, 0, 0]
    pairs = _lateral_pairs(names, parents)
    assert pairs[:2] == [(1, 2), (3, 4)]
    assert (5, 6) in pairs
    assert all(names[i] not in ("lowerback", "Leg") for pair in pairs for i in pair)


# --- facing and travel ------------------------------------------------------------------------

def test_headings_of_the_opposite_set(sets):
    takes = sets["opposite_directions"]
    for take, expected in zip(takes, realdata.OPPOSITE_HEADINGS):
        assert abs(deg(initial_heading(take, "Y") - math.radians(expected))) < 3.0, take.name
        d = travel_direction(take, "Y")
        assert d is not None
        assert np.linalg.norm(d) == pytest.approx(1.0)
        assert abs(deg(math.atan2(d[1], d[0]) - math.radians(expected))) < 3.0, take.name


def test_heading_of_a_y_up_character_facing_plus_z_is_zero(sets):
    take = sets["long_hold"][0]  # heading 0, standing
    assert abs(deg(initial_heading(take, "Y"))) < 2.0
    assert travel_direction(take, "Y") is None  # it does not travel
    # Blender's convention: Z up, the character faces -Y, which is -90 deg from +X
    assert abs(deg(initial_heading(to_z_up(take), "Z")) + 90.0) < 2.0


def test_travel_of_a_static_root_with_a_walking_hips_child(sets):
    for take in sets["walker_30fps"]:
        d = travel_direction(take, "Y")
        assert d is not None and abs(deg(math.atan2(d[1], d[0]))) < 8.0
    take = sets["walker_30fps"][0]
    assert travel_direction(take, "Y", min_distance=1e4) is None


@pytest.mark.parametrize("angle", [0.3, -2.0, 3.0])
def test_turning_a_take_turns_its_heading_and_travel(sets, angle):
    for take in (sets["opposite_directions"][0], sets["walker_30fps"][0]):
        turned = rotate_about_up(take, angle, "Y")
        assert abs(deg(initial_heading(turned, "Y") - initial_heading(take, "Y") - angle)) < 1e-9
        d0, d1 = travel_direction(take, "Y"), travel_direction(turned, "Y")
        assert abs(deg(math.atan2(d1[1], d1[0]) - math.atan2(d0[1], d0[0]) - angle)) < 1e-9


def test_heading_without_left_right_names_uses_the_root_twist(sets):
    take = sets["opposite_directions"][0]
    anonymous = dataclasses.replace(take, bones=[f"j{i}" for i in range(len(take.bones))])
    turned = rotate_about_up(anonymous, 1.0, "Y")
    assert abs(deg(initial_heading(turned, "Y") - initial_heading(anonymous, "Y") - 1.0)) < 1e-9
    assert abs(deg(initial_heading(anonymous, "Y") - initial_heading(take, "Y"))) < 5.0


# --- warnings ---------------------------------------------------------------------------------

def test_warnings_for_the_opposite_take(sets):
    lines = heading_warnings(sets["opposite_directions"], "Y")
    assert len(lines) == 2
    assert lines[0].startswith("take direction_2 faces 17")
    assert lines[0].endswith("deg away from the first take (direction_0)")
    assert lines[1].startswith("take direction_2 travels the other way (17")


def test_no_warnings_for_takes_that_agree(sets):
    assert heading_warnings(sets["walker_30fps"], "Y") == []
    assert heading_warnings(sets["skeleton_100_joints_60fps"], "Y") == []
    assert heading_warnings(sets["long_hold"], "Y") == []  # standing takes: no travel to compare


def test_warnings_threshold(sets):
    a, b = sets["walker_30fps"][:2]
    turned = dataclasses.replace(rotate_about_up(b, math.radians(60), "Y"), name="turned")
    lines = heading_warnings([a, turned], "Y")
    assert len(lines) == 2
    assert lines[0].startswith("take turned faces ") and "deg away" in lines[0]
    assert lines[1].startswith("take turned travels ") and "other way" not in lines[1]
    assert heading_warnings([a, turned], "Y", threshold_deg=90) == []


# --- alignment --------------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["walker_30fps", "skeleton_100_joints_60fps", "opposite_directions"])
def test_align_an_exact_turned_copy_gives_the_first_take_back(sets, name):
    take = sets[name][0]
    copy = rotate_about_up(take, 2.0, "Y", shift=[300.0, 0.0, -200.0])
    assert np.abs(world_positions(copy) - world_positions(take)).max() > 100.0
    first, aligned = align_heading([take, copy], "Y")
    assert first is take
    np.testing.assert_allclose(world_positions(aligned), world_positions(take), atol=1e-8)


def test_align_the_opposite_set(sets):
    takes = sets["opposite_directions"]
    aligned = align_heading(takes, "Y")
    h0 = initial_heading(takes[0], "Y")
    hips = takes[0].bones.index("Hips")
    n = 3  # 0.1 s at 30 fps
    s0 = world_positions(takes[0], slice(0, n))[:, hips].mean(axis=0)
    for before, after in zip(takes, aligned):
        assert abs(deg(initial_heading(after, "Y") - h0)) < 1e-9
        start = world_positions(after, slice(0, n))[:, hips].mean(axis=0)
        np.testing.assert_allclose(ground(start, "Y"), ground(s0, "Y"), atol=1e-9)
        # turned and moved on the ground only: every joint keeps its height and bone lengths
        wb, wa = world_positions(before), world_positions(after)
        np.testing.assert_allclose(wa[..., 1], wb[..., 1], atol=1e-9)
        np.testing.assert_allclose(np.linalg.norm(wa[:, 1:] - wa[:, :1], axis=-1),
                                   np.linalg.norm(wb[:, 1:] - wb[:, :1], axis=-1), atol=1e-9)
        np.testing.assert_array_equal(after.root_positions, after.positions[:, 0])
    assert heading_warnings(aligned, "Y") == []
    d0 = travel_direction(aligned[0], "Y")
    d2 = travel_direction(aligned[2], "Y")
    assert math.degrees(math.acos(np.clip(np.dot(d0, d2), -1, 1))) < 6.0


def test_align_nothing():
    assert align_heading([], "Y") == []
