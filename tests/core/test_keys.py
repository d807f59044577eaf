"""Reduced keys (core.keys): Blender's Bezier evaluation, the bound on every frame for rotations
and locations on kick-like and walk-like curves, 5 x fewer keys, contact frames kept."""
import warnings
from pathlib import Path

import numpy as np
import pytest

from addon.core import bvh, keys, rotations
from addon.core.smoothing import smooth_positions, smooth_quaternions
from addon.core.takes import take_from_bvh
from tests.fixtures import realdata

SAMPLE = Path(__file__).resolve().parents[2] / "sample_bvh"


def _bezier_by_bisection(p0, p1, p2, p3, x):
    """y of the cubic Bezier (points (x, y)) where x(t) = x, t found by bisection."""
    def at(t, i):
        s = 1 - t
        return s**3 * p0[i] + 3 * s * s * t * p1[i] + 3 * s * t * t * p2[i] + t**3 * p3[i]
    lo, hi = 0.0, 1.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if at(mid, 0) < x else (lo, mid)
    return at(0.5 * (lo + hi), 1)


def test_evaluate_solves_x_on_the_cubic_like_blender():
    rng = np.random.default_rng(1)
    kx = np.array([0.0, 7.0, 10.0, 25.0])
    ky = rng.normal(size=4)
    # handles of different lengths (x(t) is a true cubic), inside each segment
    lx = kx - np.array([1.0, 4.5, 0.4, 6.0])
    rx = kx + np.array([2.0, 0.5, 9.0, 1.0])
    ly, ry = ky + rng.normal(size=4), ky + rng.normal(size=4)
    co = np.stack([kx, ky], -1)[:, None]
    left, right = np.stack([lx, ly], -1)[:, None], np.stack([rx, ry], -1)[:, None]
    x = np.linspace(-3.0, 28.0, 125)
    got = keys.evaluate(co, left, right, x)[:, 0]
    for xi, g in zip(x, got):
        if xi <= kx[0] or xi >= kx[-1]:
            assert g == pytest.approx(ky[0] if xi <= kx[0] else ky[-1], abs=1e-6)  # constant ends
            continue
        s = np.searchsorted(kx, xi, side="right") - 1
        want = _bezier_by_bisection((kx[s], ky[s]), (rx[s], ry[s]), (lx[s + 1], ly[s + 1]),
                                    (kx[s + 1], ky[s + 1]), xi)
        assert g == pytest.approx(want, abs=2e-5), xi
    assert keys.evaluate(co, left, right, kx)[:, 0] == pytest.approx(ky.astype(np.float32), abs=0)


def _smoothed(path):
    """A take's rotations and locations smoothed like the average (0.1 s)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bvh.BvhWarning)
        t = take_from_bvh(bvh.read_bvh(str(path)))
    w = int(round(0.1 * t.fps))
    q = rotations.make_continuous(smooth_quaternions(t.quats, w), axis=0)
    return t, q, smooth_positions(t.positions, w)


def _check(path, mode, bones=None):
    """Fit every bone (rotations in ``mode``, locations of the position joints); assert the
    bound on every frame by :func:`keys.evaluate`; returns (keys kept, keys on every frame)."""
    take, q, pos = _smoothed(path)
    x = 1.0 + np.arange(len(q))
    err_len = 0.5 * keys.units_per_cm(take)
    kept = every = 0
    for b in range(q.shape[1]) if bones is None else bones:
        rot = q[:, b] if mode == "QUATERNION" else rotations.quat_to_euler(q[:, b], mode)
        loc = pos[:, b] if b in take.position_joints else None
        fit = keys.fit_bone(x, rot, mode, loc, error_deg=0.5, error_len=err_len)
        ev = np.stack([keys.evaluate(co[:, None], left[:, None], right[:, None], x)[:, 0]
                       for co, left, right in keys.channel_curves(fit, x)], axis=1)
        r = 3 if mode != "QUATERNION" else 4
        deg = keys.angle_deg(keys.rotation_quats(ev[:, :r], mode), q[:, b])
        assert deg.max() <= 0.5, (take.bones[b], deg.max())
        if loc is not None:
            assert np.linalg.norm(ev[:, r:] - loc, axis=1).max() <= err_len
        assert fit.index[0] == 0 and fit.index[-1] == len(x) - 1
        kept += sum(len(c[0]) for c in keys.channel_curves(fit, x))
        every += fit.values.shape[1] * len(x)
    return kept, every


def test_kick_within_the_bound_with_5x_fewer_keys():
    kept, every = _check(SAMPLE / "take_00.bvh", "QUATERNION")
    assert kept * 5 <= every, (kept, every)


def test_kick_euler_channels_within_the_bound():
    kept, every = _check(SAMPLE / "take_03.bvh", "ZYX", bones=range(0, 20, 3))  # Hips near +-180
    assert kept * 5 <= every, (kept, every)


def test_walk_30fps_with_a_travelling_hips_within_the_bound(tmp_path):
    path = realdata.walker_30fps(tmp_path, n=1)[0]
    kept, every = _check(path, "QUATERNION")
    assert kept * 5 <= every, (kept, every)


def test_contact_frames_keep_their_keys():
    take, q, _pos = _smoothed(SAMPLE / "take_00.bvh")
    x = np.arange(len(q), dtype=np.float64)
    free = keys.fit_bone(x, q[:, 3], error_deg=0.5)
    fixed = [f for f in (40, 41, 97, 150) if f not in free.index]
    assert fixed  # some of them would not be keys on their own
    fit = keys.fit_bone(x, q[:, 3], fixed=fixed, error_deg=0.5)
    assert set(fixed) <= set(fit.index.tolist())


def test_contact_frames_of_a_result_hold_the_legs_only():
    class Result:
        fps, played = 100.0, None
        bone_names = ["Hips", "LeftUpLeg", "LeftLeg", "LeftFoot", "RightUpLeg", "RightLeg",
                      "RightFoot", "Spine"]
        parents = [-1, 0, 1, 2, 0, 4, 5, 0]
        feet = {"contacts": {"average": {"LeftFoot": [[0.0, 0.58], [1.88, 2.44]], "RightFoot": []}}}
    got = keys.contact_frames(Result())
    assert got == {n: [0, 58, 188, 244] for n in ("LeftUpLeg", "LeftLeg", "LeftFoot")}
    Result.played = np.zeros((3, 1, 4))  # retimed: the contacts are not in the output's frames
    assert keys.contact_frames(Result()) == {}


def test_a_still_bone_needs_two_keys_and_handles_follow_the_slope():
    x = np.arange(50, dtype=np.float64)
    still = keys.fit_bone(x, np.tile([1.0, 0.0, 0.0, 0.0], (50, 1)))
    assert still.index.tolist() == [0, 49]
    assert [len(c[0]) for c in keys.channel_curves(still, x)] == [1, 1, 1, 1]  # held by Blender
    line = np.stack([x * 0.01, np.zeros(50), np.zeros(50)], -1)
    fit = keys.fit_bone(x, np.tile([1.0, 0, 0, 0], (50, 1)), location=line, error_len=1e-4)
    _, left, right = keys.curves(fit, x)
    assert fit.index.tolist() == [0, 49]
    assert [len(c[0]) for c in keys.channel_curves(fit, x)] == [1, 1, 1, 1, 2, 1, 1]
    assert right[0, 4] == pytest.approx([49 / 3, 0.49 / 3])  # a third of the way, along the slope
    assert left[1, 4] == pytest.approx([49 - 49 / 3, 0.49 - 0.49 / 3])


def test_centimetre_rule_measures_the_rest_pose_along_no_axis(tmp_path):
    """The sample takes stand along Z at rest while their motion is Y up: still centimetres
    (183 units tall); the same skeletons in metres are not."""
    import dataclasses

    files = [Path(__file__).resolve().parents[2] / "sample_bvh" / "take_00.bvh",
             *realdata.walker_30fps(tmp_path, n=1), *realdata.skeleton_100_joints_60fps(tmp_path, n=1)]
    for f in files:
        take = take_from_bvh(bvh.read_bvh(str(f)))
        assert keys.centimetres(take), f
        assert not keys.centimetres(dataclasses.replace(take, offsets=take.offsets * 0.01)), f
