"""Tests of Markley's quaternion average (addon/core/markley.py) against scipy."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from addon.core.markley import markley_mean


def from_scipy(rot):
    return rot.as_quat()[..., [3, 0, 1, 2]]


def to_scipy(q):
    return Rotation.from_quat(np.asarray(q)[..., [1, 2, 3, 0]])


def cluster(rng, n, spread=0.4):
    centre = Rotation.random(random_state=int(rng.integers(1 << 31)))
    noise = Rotation.from_rotvec(rng.normal(scale=spread, size=(n, 3)))
    return from_scipy(noise * centre)


def assert_same_rotation(a, b, atol=1e-9):
    np.testing.assert_allclose(np.abs(np.sum(a * b, axis=-1)), 1.0, rtol=0, atol=atol)


def test_matches_scipy_mean_without_weights():
    rng = np.random.default_rng(0)
    for spread in (0.1, 0.5, 1.5):
        q = cluster(rng, 12, spread)
        assert_same_rotation(markley_mean(q), from_scipy(to_scipy(q).mean()))


def test_matches_scipy_mean_with_weights():
    rng = np.random.default_rng(1)
    q = cluster(rng, 9, 0.8)
    w = rng.uniform(0.0, 3.0, size=9)
    assert_same_rotation(markley_mean(q, weights=w), from_scipy(to_scipy(q).mean(weights=w)))
    # a zero weight is the same as leaving the quaternion out
    w[[2, 5]] = 0.0
    keep = w > 0
    np.testing.assert_allclose(markley_mean(q, weights=w), markley_mean(q[keep], weights=w[keep]),
                               atol=1e-12)
    # the weights' scale does not matter
    np.testing.assert_allclose(markley_mean(q, weights=7.5 * w), markley_mean(q, weights=w), atol=1e-12)


def test_invariant_to_sign_flips():
    rng = np.random.default_rng(2)
    q = cluster(rng, 15, 1.0)
    w = rng.uniform(0.1, 1.0, size=15)
    ref = markley_mean(q, weights=w)
    for _ in range(5):
        signs = np.where(rng.random(15) < 0.5, -1.0, 1.0)[:, None]
        np.testing.assert_allclose(markley_mean(q * signs, weights=w), ref, rtol=0, atol=1e-12)
    # a naive mean of the flipped quaternions would differ: the test above can fail
    signs = np.ones((15, 1))
    signs[::2] = -1
    naive = (q * signs).mean(axis=0)
    assert abs(np.dot(naive / np.linalg.norm(naive), ref)) < 0.99


def test_batched_shapes_and_axis():
    rng = np.random.default_rng(3)
    q = np.stack([np.stack([cluster(rng, 6, 0.6) for _ in range(4)]) for _ in range(3)])  # (3,4,6,4)
    w = rng.uniform(0.1, 1.0, size=(3, 4, 6))
    out = markley_mean(q, weights=w)  # default axis -2: the 6 quaternions
    assert out.shape == (3, 4, 4)
    for a in range(3):
        for b in range(4):
            np.testing.assert_allclose(out[a, b], markley_mean(q[a, b], weights=w[a, b]), atol=1e-12)
            assert_same_rotation(out[a, b], from_scipy(to_scipy(q[a, b]).mean(weights=w[a, b])))
    moved = np.moveaxis(q, 2, 0)  # (6, 3, 4, 4): average along axis 0
    np.testing.assert_allclose(markley_mean(moved, weights=np.moveaxis(w, 2, 0), axis=0), out, atol=1e-12)
    # weights broadcast: one weight per quaternion for every batch entry
    w1 = rng.uniform(0.1, 1.0, size=6)
    np.testing.assert_allclose(markley_mean(q, weights=w1),
                               markley_mean(q, weights=np.broadcast_to(w1, (3, 4, 6))), atol=1e-12)


def test_zero_total_weight_raises():
    rng = np.random.default_rng(4)
    q = cluster(rng, 5)
    with pytest.raises(ValueError):
        markley_mean(q, weights=np.zeros(5))
    with pytest.raises(ValueError):  # one batch entry without weight is enough
        markley_mean(np.stack([q, q]), weights=np.array([np.ones(5), np.zeros(5)]))
    with pytest.raises(ValueError):
        markley_mean(q, weights=-np.ones(5))
    with pytest.raises(ValueError):
        markley_mean(q, axis=-1)


def test_deterministic_sign():
    rng = np.random.default_rng(5)
    q = np.stack([cluster(rng, 7, 0.7) for _ in range(50)])  # (50, 7, 4)
    out = markley_mean(q)
    assert np.all(out[:, 0] > 0)  # w > 0 without a reference
    np.testing.assert_array_equal(markley_mean(q), out)
    np.testing.assert_array_equal(markley_mean(-q), out)
    ref = -out
    with_ref = markley_mean(q, reference=ref)
    assert np.all(np.sum(with_ref * ref, axis=-1) > 0)
    np.testing.assert_allclose(with_ref, -out, atol=1e-12)
    # w == 0: the first non-zero component decides
    half_turn = np.array([[0.0, 0.0, -1.0, 0.0]] * 3)
    np.testing.assert_allclose(markley_mean(half_turn), [0.0, 0.0, 1.0, 0.0], atol=1e-12)


def test_identical_inputs_and_two_rotations():
    q = from_scipy(Rotation.from_rotvec([0.3, -0.2, 0.5]))
    np.testing.assert_allclose(markley_mean(np.stack([q] * 4)), q * np.sign(q[0]), atol=1e-12)
    # two rotations about one axis, equal weights: the halfway rotation
    a = from_scipy(Rotation.from_rotvec([0, 0, 0.2]))
    b = from_scipy(Rotation.from_rotvec([0, 0, 1.0]))
    assert_same_rotation(markley_mean(np.stack([a, b])), from_scipy(Rotation.from_rotvec([0, 0, 0.6])))
