"""Common frame rate, resampling between rates, and durations in seconds."""


import numpy as np
import pytest

from addon.core.bvh import read_bvh
from addon.core.rotations import euler_to_quat, quat_angle
from addon.core.takes import take_from_bvh
from addon.core.timebase import (
    common_rate, nominal_rate, resample_to_rate, resampled_length, same_rate, slerp,
)
from tests.fixtures import realdata


@pytest.fixture(scope="module")
def rates(tmp_path_factory):
    paths = realdata.multi_rate(tmp_path_factory.mktemp("rates"))
    return {fps: take_from_bvh(read_bvh(p)) for fps, p in zip(realdata.MULTI_RATES, paths)}


def angle_err(a, b):
    """Largest difference of two quaternion arrays once their signs agree (radians, small)."""
    sign = np.where(np.sum(a * b, axis=-1, keepdims=True) < 0, -1.0, 1.0)
    return np.linalg.norm(a * sign - b, axis=-1).max() * 2.0


def spin(n, deg_per_frame, axis=2):
    """A rotation about one axis at a constant rate (n, 1, 4), plus a bone at rest."""
    angles = np.zeros((n, 2, 3))
    angles[:, 0, axis] = np.radians(deg_per_frame) * np.arange(n)
    return euler_to_quat(angles, "XYZ")


# --- rates ------------------------------------------------------------------------------------

def test_nominal_rate_of_rounded_frame_times():
    assert nominal_rate(1 / 0.033333) == 30.0
    assert nominal_rate(1 / 0.016667) == 60.0
    assert nominal_rate(1 / 0.008333) == 120.0
    assert nominal_rate(1 / 0.041667) == 24.0
    assert nominal_rate(1 / 0.033367) == pytest.approx(30000 / 1001, rel=1e-12)
    assert nominal_rate(1 / 0.01) == 100.0
    assert nominal_rate(47.3) == 47.3  # not near a whole or NTSC rate: unchanged


def test_common_rate_is_the_highest_or_the_one_asked_for():
    assert common_rate([30.00003, 59.9988, 120.0048]) == 120.0
    assert common_rate([100.0]) == 100.0
    assert common_rate([30.0, 60.0], resample_fps=50) == 50.0
    assert common_rate([30.0, 60.0], resample_fps=24.5) == 24.5


@pytest.mark.parametrize("rates, kwargs, message", [
    ([], {}, "no takes"),
    ([30.0, 0.0], {}, "take 1"),
    ([30.0, float("nan")], {}, "take 1"),
    ([30.0], dict(resample_fps=-5), "resample fps"),
    ([30.0], dict(resample_fps="fast"), "resample fps"),
])
def test_common_rate_rejects_bad_rates(rates, kwargs, message):
    with pytest.raises(ValueError, match=message):
        common_rate(rates, **kwargs)


def test_same_rate_tolerance():
    assert same_rate(30.0, 30.00003)
    assert not same_rate(30.0, 29.97)


# --- resampling -------------------------------------------------------------------------------

@pytest.mark.parametrize("n, fin, fout, expected", [
    (46, 30, 120, 181), (46, 30, 60, 91), (181, 120, 30, 46), (100, 100, 30, 31), (10, 30, 30, 10),
    (1, 30, 120, 1), (91, 60, 30.00003, 46), (46, 30.00003, 30, 46),
])
def test_resampled_length(n, fin, fout, expected):
    assert resampled_length(n, fin, fout) == expected
    assert resampled_length(n, fin, fout) == (n if same_rate(fin, fout) else round((n - 1) * fout / fin) + 1)
    q, _ = resample_to_rate(spin(n, 2.0), None, fin, fout)
    assert q.shape == (expected, 2, 4)


def test_equal_rates_are_the_identity():
    q = spin(20, 3.0)
    p = np.random.default_rng(1).normal(size=(20, 3, 3))
    q2, p2 = resample_to_rate(q, p, 30.0, 30.00003)
    np.testing.assert_array_equal(q2, q)
    np.testing.assert_array_equal(p2, p)
    assert q2 is not q and p2 is not p


def test_slerp_of_a_constant_spin_is_exact():
    q = spin(31, 4.0)  # 4 degrees per frame at 30 fps
    up, _ = resample_to_rate(q, None, 30.0, 120.0)
    expected = spin(121, 1.0)  # 1 degree per frame at 120 fps
    assert up.shape == expected.shape
    assert angle_err(up, expected) < 1e-9
    assert np.allclose(np.linalg.norm(up, axis=-1), 1.0)


def test_downsampling_picks_the_frames_at_the_new_times():
    q = spin(121, 1.0)
    down, _ = resample_to_rate(q, None, 120.0, 30.0)
    assert angle_err(down, q[::4]) < 1e-9


def test_output_is_sign_continuous_across_input_sign_flips():
    q = spin(40, 7.0)
    flipped = q.copy()
    flipped[1::2] *= -1.0  # every other frame on the other cover
    out, _ = resample_to_rate(flipped, None, 30.0, 90.0)
    dots = np.sum(out[1:] * out[:-1], axis=-1)
    assert dots.min() > 0.99
    ref, _ = resample_to_rate(q, None, 30.0, 90.0)
    assert angle_err(out, ref) < 1e-9


def test_slerp_takes_the_short_way():
    a = euler_to_quat(np.radians([0.0, 0.0, 170.0]), "XYZ")
    b = -euler_to_quat(np.radians([0.0, 0.0, -170.0]), "XYZ")  # 20 degrees further on, other sign
    mid = slerp(a, b, 0.5)
    expected = euler_to_quat(np.radians([0.0, 0.0, 180.0]), "XYZ")
    assert np.degrees(quat_angle(mid, expected)) < 1e-6


def test_positions_are_interpolated_linearly():
    p = np.zeros((4, 2, 3))
    p[:, 0, 0] = [0.0, 3.0, 6.0, 9.0]
    p[:, 1, 2] = [1.0, 1.0, 5.0, 5.0]
    _, out = resample_to_rate(spin(4, 1.0), p, 30.0, 60.0)
    np.testing.assert_allclose(out[:, 0, 0], np.arange(7) * 1.5)
    np.testing.assert_allclose(out[:, 1, 2], [1, 1, 1, 3, 5, 5, 5])


def test_the_last_frame_never_extrapolates():
    q = spin(10, 5.0)
    p = np.arange(10, dtype=float)[:, None, None] * np.ones((1, 1, 3))
    # 9 * 48.6667 / 30 = 14.6 -> 16 frames; the last one at source frame 9.25 is held at 9
    out_q, out_p = resample_to_rate(q, p, 30.0, 48.6667)
    assert out_q.shape[0] == 16
    np.testing.assert_allclose(out_p[:-1, 0, 0], np.arange(15) * 30.0 / 48.6667)
    assert out_p[-1, 0, 0] == 9.0
    assert angle_err(out_q[-1], q[-1]) < 1e-12


def test_the_multi_rate_recordings_agree_after_resampling(rates):
    """The 30 and 60 fps files brought to 120 fps match the 120 fps file."""
    ref = rates[120.0]
    for fps in (30.0, 60.0):
        take = rates[fps]
        q, p = resample_to_rate(take.quats, take.positions, nominal_rate(take.fps), 120.0)
        assert q.shape == ref.quats.shape
        err = np.degrees(quat_angle(q, ref.quats))
        # measured: 0.44 deg and 0.035 cm from 30 fps, 0.19 deg and 0.009 cm from 60 fps
        assert err.max() < (0.8 if fps == 30.0 else 0.4), (fps, err.max())
        assert np.abs(p - ref.positions).max() < (0.1 if fps == 30.0 else 0.03)
    # frame for frame at the native rates they differ much more: that is why rates matter
    n = rates[30.0].n_frames
    naive = np.degrees(quat_angle(rates[30.0].quats, ref.quats[:n])).max()
    assert naive > 20.0
