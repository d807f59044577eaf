"""Forward kinematics in one module: world positions and rotations of every joint."""

import numpy as np
import pytest

from addon.core import heading, kinematics
from addon.core.kinematics import forward_kinematics, local_translations, rest_positions, world_positions
from addon.core.rotations import axis_angle_to_quat, quat_to_matrix
from addon.core.takes import Take


def test_a_chain_turned_at_its_root_and_its_middle():
    parents = [-1, 0, 1]
    offsets = np.array([[1.0, 2.0, 3.0], [0.0, 10.0, 0.0], [0.0, 5.0, 0.0]])
    q = np.zeros((2, 3, 4))
    q[..., 0] = 1.0
    q[1, 1] = axis_angle_to_quat([np.pi / 2, 0.0, 0.0, 1.0])  # the middle joint turns 90 deg about Z
    p, w = forward_kinematics(parents, q, offsets)
    np.testing.assert_allclose(p[0], [[1, 2, 3], [1, 12, 3], [1, 17, 3]], atol=1e-12)
    np.testing.assert_allclose(p[1, 2], [1 - 5, 12, 3], atol=1e-12)  # the child swings to -X
    np.testing.assert_allclose(quat_to_matrix(w[1, 2]) @ [0, 1, 0], [-1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(rest_positions(parents, offsets), p[0], atol=1e-12)


def test_a_take_without_positions_uses_its_offsets_and_heading_uses_this_module():
    offsets = np.array([[0.0, 1.0, 0.0], [0.0, 2.0, 0.0]])
    q = np.zeros((3, 2, 4))
    q[..., 0] = 1.0
    take = Take("t", ["Hips", "Head"], [-1, 0], q, None, 30.0, ["XYZ"] * 2, offsets=offsets)
    assert local_translations(take).shape == (3, 2, 3)
    np.testing.assert_allclose(world_positions(take, slice(0, 2))[:, 1], [[0, 3, 0]] * 2)
    assert heading.world_positions is kinematics.world_positions
    with pytest.raises(ValueError, match="neither positions nor offsets"):
        local_translations(Take("t", ["a"], [-1], q[:, :1], None, 30.0, ["XYZ"]))
    with pytest.raises(ValueError, match="does not come before"):
        forward_kinematics([1, -1], q, offsets)
