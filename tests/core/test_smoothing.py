"""Tests of the Gaussian Markley smoothing (addon/core/smoothing.py, paper section 2.3)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from addon.core.markley import markley_mean
from addon.core.rotations import quat_angle
from addon.core.smoothing import gaussian_window, smooth_positions, smooth_quaternions


def from_rotvec(rv):
    return Rotation.from_rotvec(np.asarray(rv).reshape(-1, 3)).as_quat()[:, [3, 0, 1, 2]].reshape(
        np.shape(rv)[:-1] + (4,))


def test_window_spans_two_standard_deviations():
    for window in (3, 5, 9):  # odd: the end taps sit at +-2 sigma
        offsets, w = gaussian_window(window)
        assert offsets.tolist() == list(range(-(window // 2), window // 2 + 1))
        np.testing.assert_allclose(w.sum(), 1.0)
        np.testing.assert_allclose(w, w[::-1])
        np.testing.assert_allclose(w[0] / w[window // 2], np.exp(-2.0))
    offsets, w = gaussian_window(10)  # even: 11 taps, the two end taps at half weight
    assert offsets.tolist() == list(range(-5, 6))
    np.testing.assert_allclose(w[0] / w[5], 0.5 * np.exp(-2.0))
    for window in (0, 1):
        offsets, w = gaussian_window(window)
        assert offsets.tolist() == [0] and w.tolist() == [1.0]
    with pytest.raises(ValueError):
        gaussian_window(-1)


def test_constant_signal_stays_constant():
    q = from_rotvec([0.4, -1.1, 0.7])
    signal = np.repeat(q[None, None], 40, axis=0).repeat(3, axis=1)  # (40, 3, 4)
    signal[::3] *= -1  # sign flips do not matter either
    out = smooth_quaternions(signal, 10)
    assert out.shape == signal.shape
    np.testing.assert_allclose(quat_angle(out, signal), 0.0, atol=1e-7)


@pytest.mark.parametrize("window", [5, 10])
def test_removes_a_one_frame_spike(window):
    # constant signal with one frame rotated by 40 degrees: the smoothed frame keeps only the
    # spike's share of the window. For two unit quaternions at half-angle alpha with weights
    # (1 - a, a), Markley's average sits at beta from the majority with
    # tan(2 beta) = a sin(2 alpha) / (1 - a + a cos(2 alpha)).
    n, k, spike = 30, 15, np.radians(40.0)
    signal = np.zeros((n, 4))
    signal[:, 0] = 1.0
    signal[k] = [np.cos(spike / 2), np.sin(spike / 2), 0.0, 0.0]
    out = smooth_quaternions(signal, window)
    assert out.shape == signal.shape
    _, w = gaussian_window(window)
    a = w[len(w) // 2]
    alpha = spike / 2
    beta = 0.5 * np.arctan2(a * np.sin(2 * alpha), 1 - a + a * np.cos(2 * alpha))
    np.testing.assert_allclose(quat_angle(out[k], signal[0]), 2 * beta, atol=1e-9)
    # about the centre tap's share of the spike is left (a = 0.40 for W=5, 0.16 for W=10)
    assert np.degrees(quat_angle(out[k], signal[0])) <= 1.05 * a * 40.0
    assert a < 0.5
    # frames beyond the window are untouched
    far = np.abs(np.arange(n) - k) > len(w) // 2
    np.testing.assert_allclose(quat_angle(out[far], signal[far]), 0.0, atol=1e-7)


@pytest.mark.parametrize("window", [0, 1])
def test_window_0_and_1_are_no_ops(window):
    rng = np.random.default_rng(0)
    q = from_rotvec(rng.normal(size=(20, 2, 3)))
    out = smooth_quaternions(q, window)
    np.testing.assert_array_equal(out, q)
    assert out is not q
    p = rng.normal(size=(20, 3))
    np.testing.assert_array_equal(smooth_positions(p, window), p)


@pytest.mark.parametrize("window", [4, 7, 10])
def test_ends_are_smoothed_with_end_padding(window):
    rng = np.random.default_rng(1)
    n = 25
    q = from_rotvec(np.cumsum(rng.normal(scale=0.2, size=(n, 2, 3)), axis=0))
    out = smooth_quaternions(q, window)
    offsets, w = gaussian_window(window)
    for t in (0, 1, n - 2, n - 1, n // 2):
        idx = np.clip(t + offsets, 0, n - 1)  # the window, padded with the end frames
        ref = markley_mean(q[idx], weights=w[:, None], axis=0)
        np.testing.assert_allclose(np.abs(np.sum(out[t] * ref, axis=-1)), 1.0, atol=1e-12)
    # the first and last frames did change (they are smoothed too)
    assert np.all(np.degrees(quat_angle(out[[0, -1]], q[[0, -1]])) > 0.1)


def test_uniform_rotation_is_unchanged_inside():
    # a constant angular velocity: a symmetric window is centred, no lag
    n = 40
    rv = np.zeros((n, 3))
    rv[:, 2] = np.linspace(0, 2.0, n)
    q = from_rotvec(rv)
    out = smooth_quaternions(q, 10)
    np.testing.assert_allclose(quat_angle(out[5:-5], q[5:-5]), 0.0, atol=1e-7)


def test_smooth_positions():
    n = 30
    line = np.stack([np.linspace(0, 1, n), np.full(n, 2.0), np.linspace(3, -3, n)], axis=1)
    out = smooth_positions(line, 10)
    assert out.shape == line.shape
    np.testing.assert_allclose(out[5:-5], line[5:-5], atol=1e-12)  # symmetric kernel: no lag
    np.testing.assert_allclose(out[:, 1], 2.0, atol=1e-12)
    spike = np.zeros((n, 3))
    spike[10] = 1.0
    _, w = gaussian_window(10)
    np.testing.assert_allclose(smooth_positions(spike, 10)[10], w[5], atol=1e-12)


@pytest.mark.parametrize("window", [10, 37, 240])
def test_chunks_equal_one_piece(window):
    # the taps are summed chunk by chunk: any chunking gives the same numbers as one chunk
    rng = np.random.default_rng(3)
    q = from_rotvec(np.cumsum(rng.normal(scale=0.05, size=(300, 3, 3)), axis=0))
    p = rng.normal(size=(300, 2, 3))
    whole_q = smooth_quaternions(q, window, chunk_frames=10**6)
    whole_p = smooth_positions(p, window, chunk_frames=10**6)
    for chunk in (1, 7, 64, 299):
        np.testing.assert_array_equal(smooth_quaternions(q, window, chunk_frames=chunk), whole_q)
        np.testing.assert_array_equal(smooth_positions(p, window, chunk_frames=chunk), whole_p)
    np.testing.assert_array_equal(smooth_quaternions(q, window), whole_q)  # the default chunks


def test_matches_the_windowed_sum():
    # the direct formula: every frame the Markley average of its edge-padded window
    rng = np.random.default_rng(4)
    q = from_rotvec(np.cumsum(rng.normal(scale=0.1, size=(50, 2, 3)), axis=0))
    offsets, w = gaussian_window(9)
    idx = np.clip(np.arange(50)[:, None] + offsets[None], 0, 49)
    expected = markley_mean(q[idx], weights=w[None, :, None], axis=1, reference=q)
    out = smooth_quaternions(q, 9, chunk_frames=8)
    np.testing.assert_allclose(np.abs(np.sum(out * expected, axis=-1)), 1.0, atol=1e-12)
