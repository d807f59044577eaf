"""Translations averaged along the takes' time maps: no steps where a take lingers in the warp."""

import numpy as np
import pytest

from addon.core.dba import Alignment
from addon.core.timemap import average_along_time_maps, sample_at, take_time_maps, time_map


def _path_with_stretch(n=60, start=25, run=15):
    """A warping path of a take of ``n`` frames to an average of ``n``: diagonal, then ``run``
    take frames on one average frame (the stretch), then the average catches up."""
    i, j = [], []
    a = b = 0
    while a < n - 1 or b < n - 1:
        i.append(a)
        j.append(b)
        if a == start and b < start + run - 1:
            b += 1  # the stretch: the take runs on while the average stays on one frame
        elif b >= n - 1:
            a += 1
        elif a >= n - 1:
            b += 1
        elif b > a and (a - start) % 2 == 0:
            a += 1  # catching up: the average moves, the take waits every other frame
        else:
            a, b = a + 1, b + 1
    i.append(n - 1)
    j.append(n - 1)
    return np.array(i), np.array(j)


def test_time_map_is_non_decreasing_through_the_middles_of_runs():
    i, j = _path_with_stretch()
    tau = time_map(i, j, 60)
    assert np.all(np.diff(tau) >= 0)
    assert tau[0] == 0 and tau[-1] == 59
    assert tau[25] == pytest.approx(25 + 7)  # the middle of the 15 take frames on frame 25
    lone = time_map([0, 1, 2, 3], [0, 0, 0, 1], 4)  # three average frames on take frame 0
    np.testing.assert_allclose(lone, [0.0, 0.0, 0.5, 1.0])
    with pytest.raises(ValueError, match="every frame"):
        time_map([0, 2], [0, 1], 3)


def test_a_stretch_in_the_warping_path_gives_no_step():
    n = 60
    i, j = _path_with_stretch(n)
    positions = np.zeros((n, 1, 3))
    positions[:, 0, 0] = np.arange(n)  # one unit per frame
    al = Alignment(np.zeros(1), 0.0, np.zeros(len(i), dtype=np.intp), None, i, j)
    # the mean of the aligned frames: the stretch averages to its middle, then the next frame
    mean = np.array([positions[j[i == f], 0, 0].mean() for f in range(n)])
    assert np.abs(np.diff(mean)).max() >= 7.0
    maps = take_time_maps(al, 1, n, window=12)
    assert np.all(np.diff(maps[0]) >= 0)
    avg = average_along_time_maps(maps, [positions])
    steps = np.abs(np.diff(avg[:, 0, 0]))
    assert steps.max() < 0.35 * np.abs(np.diff(mean)).max()
    assert 0 <= avg[0, 0, 0] < 2 and n - 3 < avg[-1, 0, 0] <= n - 1  # near the ends, inside


def test_per_bone_time_maps_average_the_chosen_bones_and_sample_the_takes_own_frames():
    n = 5
    # two bones: bone 0 diagonal, bone 1 with a plateau; take frames resampled from 9 frames
    i = np.r_[np.arange(n), [0, 1, 2, 3, 4, 4]]
    j = np.r_[np.arange(n), [0, 0, 1, 2, 3, 4]]
    bone = np.r_[np.zeros(n, int), np.ones(6, int)]
    al = Alignment(np.zeros((1, 2)), 0.0, np.zeros(len(i), dtype=np.intp), bone, i, j)
    np.testing.assert_allclose(take_time_maps(al, 1, n, bones=[0])[0], np.arange(n))
    both = take_time_maps(al, 1, n)[0]
    np.testing.assert_allclose(both, 0.5 * (np.arange(n) + time_map(i[bone == 1], j[bone == 1], n)))
    own = np.arange(9.0)[:, None, None] * np.ones((1, 1, 3))  # 9 frames: resampled frame r = 2 r
    np.testing.assert_allclose(average_along_time_maps([np.arange(n)], [own])[:, 0, 0], 2 * np.arange(n))
    np.testing.assert_allclose(sample_at(own[:, 0], [0.25, 8.0, 9.5])[:, 0], [0.25, 8.0, 8.0])


def test_identical_takes_give_back_their_path_to_the_ends():
    from addon.core import average_takes

    rng = np.random.default_rng(4)
    n = 60
    q = np.zeros((n, 3, 4))
    q[..., 0] = 1.0
    q[:, 1:, 1] = 0.3 * np.sin(np.linspace(0, 6, n))[:, None] + 0.01 * rng.normal(size=(n, 2))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    root = np.stack([np.linspace(0, 3, n), np.sin(np.linspace(0, 4, n)), np.zeros(n)], axis=-1)
    res = average_takes([q, q, q], root_positions=[root] * 3, fps=30.0, window=0)
    np.testing.assert_allclose(res.positions_raw[:, 0], root, atol=1e-12)
    np.testing.assert_allclose(take_time_maps(Alignment(np.zeros(1), 0.0, np.zeros(30, dtype=np.intp), None,
                                                        np.arange(30), np.arange(30)), 1, 30, 12)[0],
                               np.arange(30.0), atol=1e-12)
    slope = Alignment(np.zeros(1), 0.0, np.zeros(30, dtype=np.intp), None, np.arange(30), 2 + 2 * np.arange(30))
    np.testing.assert_allclose(take_time_maps(slope, 1, 30, 12)[0], 2 + 2 * np.arange(30.0), atol=1e-12)  # stays
