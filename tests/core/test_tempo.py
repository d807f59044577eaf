"""tempo="mean": the average lasts as long as the takes do on average, and plays like a take
recorded at the mean tempo."""
import json

import numpy as np

from addon.core import average_takes
from addon.core.rotations import euler_to_quat, quat_angle
from addon.core.tempo import mean_clock, retime_to_mean


def motion(n, seed=0):
    t = np.linspace(0.0, 1.0, n)
    rng = np.random.default_rng(seed)
    phases = rng.uniform(0, 2 * np.pi, size=(3, 3))
    ang = np.stack([np.stack([0.8 * np.sin(2 * np.pi * (k + 1) * t + phases[b, k]) for k in range(3)], axis=-1)
                    for b in range(3)], axis=1)  # (n, 3 bones, 3)
    return euler_to_quat(ang, "XYZ")


def test_uniformly_faster_and_slower_takes_average_to_the_mean_tempo():
    takes = [motion(n) for n in (80, 100, 120)]
    longest = average_takes(takes, iterations=10, window=0)
    mean = average_takes(takes, iterations=10, window=0, tempo="mean")
    assert longest.output.shape[0] == 120 and mean.output.shape[0] == 100
    # the same motion, played at the mean tempo: close to the take recorded at 100 frames
    err = np.degrees(quat_angle(mean.output, takes[1]))
    assert np.median(err) < 1.0 and err.max() < 5.0
    # played at the longest take's pace it is not
    n = 100
    assert np.median(np.degrees(quat_angle(longest.output[:n], takes[1]))) > 3 * np.median(err)
    m = mean.to_metrics()
    assert m["frames_written"] == 100 and m["frames"] == 120 and m["settings"]["tempo"] == "mean"
    json.dumps(m)


def test_the_clock_is_the_mean_take_time_and_the_retime_keeps_the_ends():
    paths = [np.array([[0, 0], [1, 1], [2, 2]]), np.array([[0, 0], [1, 0], [2, 2]])]
    clock = mean_clock(paths, [3, 5], 3)
    np.testing.assert_allclose(clock, [0.0, (1 * 1.0 + 0 * 2.0) / 2, (2 * 1.0 + 2 * 2.0) / 2])
    q = motion(30)
    out, pos, src = retime_to_mean(q, np.zeros((30, 1, 3)), [np.stack([np.arange(30)] * 2, 1)], [15])
    assert out.shape == (15, 3, 4) and pos.shape == (15, 1, 3)
    assert src[0] == 0.0 and src[-1] == 29.0 and np.all(np.diff(src) > 0)
    np.testing.assert_allclose(np.abs(np.sum(out[0] * q[0], axis=-1)), 1.0, atol=1e-12)
