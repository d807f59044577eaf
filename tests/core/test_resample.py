"""Tests of the nearest-neighbour resampling (addon/core/resample.py)."""

import numpy as np
import pytest

from addon.core.resample import nearest_indices, resample_nearest


def resample_to_longest(takes, axis: int = 0):
    """All takes resampled (nearest neighbour) to the longest one's length:
    ``(array (K, L, ...), L)``."""
    if len(takes) == 0:
        raise ValueError("no takes to resample")
    length = max(np.asarray(t).shape[axis] for t in takes)
    return np.stack([resample_nearest(t, length, axis=axis) for t in takes]), length


@pytest.mark.parametrize("n_src,n_dst", [(1, 1), (1, 5), (5, 1), (2, 9), (110, 134), (134, 134),
                                         (133, 134), (50, 200), (200, 50)])
def test_nearest_indices(n_src, n_dst):
    idx = nearest_indices(n_src, n_dst)
    assert idx.shape == (n_dst,)
    assert idx.min() >= 0 and idx.max() <= n_src - 1
    assert idx[0] == 0
    if n_dst > 1:
        assert idx[-1] == n_src - 1  # ends kept
        # every target frame takes the source frame nearest to its time
        t = np.arange(n_dst) * (n_src - 1) / (n_dst - 1)
        assert np.all(np.abs(idx - t) <= 0.5 + 1e-9)
    assert np.all(np.diff(idx) >= 0)  # order of time kept
    if n_dst >= n_src:
        assert set(idx.tolist()) == set(range(n_src))  # upsampling drops no frame


def test_identity_when_lengths_are_equal():
    seq = np.random.default_rng(0).normal(size=(37, 3, 4))
    np.testing.assert_array_equal(nearest_indices(37, 37), np.arange(37))
    np.testing.assert_array_equal(resample_nearest(seq, 37), seq)


def test_resample_picks_existing_frames_and_keeps_ends():
    rng = np.random.default_rng(1)
    seq = rng.normal(size=(23, 2, 4))
    out = resample_nearest(seq, 61)
    assert out.shape == (61, 2, 4)
    np.testing.assert_array_equal(out[0], seq[0])
    np.testing.assert_array_equal(out[-1], seq[-1])
    flat = seq.reshape(23, -1)
    for frame in out.reshape(61, -1):
        assert np.any(np.all(flat == frame, axis=1))  # a frame of the input, not a blend
    # along another axis
    out1 = resample_nearest(np.swapaxes(seq, 0, 1), 61, axis=1)
    np.testing.assert_array_equal(np.swapaxes(out1, 0, 1), out)


def test_resample_to_longest():
    rng = np.random.default_rng(2)
    takes = [rng.normal(size=(n, 2, 4)) for n in (10, 17, 13)]
    stacked, length = resample_to_longest(takes)
    assert length == 17 and stacked.shape == (3, 17, 2, 4)
    np.testing.assert_array_equal(stacked[1], takes[1])
    for k in (0, 2):
        np.testing.assert_array_equal(stacked[k, 0], takes[k][0])
        np.testing.assert_array_equal(stacked[k, -1], takes[k][-1])
    with pytest.raises(ValueError):
        resample_to_longest([])
    with pytest.raises(ValueError):
        nearest_indices(0, 4)
