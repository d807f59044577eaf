"""Tests of the whole pipeline (addon/core/pipeline.py: average_takes) on synthetic takes."""

import inspect
import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from addon.core import Cancelled, average_takes
from addon.core.dtw import dtw, normalized_distance
from addon.core.rotations import quat_angle, quat_multiply

K_TAKES, N_BONES, NOISE_DEG = 8, 5, 1.0


def from_rotvec(rv):
    rv = np.asarray(rv, dtype=float)
    return Rotation.from_rotvec(rv.reshape(-1, 3)).as_quat()[:, [3, 0, 1, 2]].reshape(rv.shape[:-1] + (4,))


def warp_slope(a, b, u):
    return 1 + a * np.pi * np.cos(np.pi * u) + b * np.pi * np.cos(2 * np.pi * u)


def make_takes(seed=0, n_takes=K_TAKES, n_bones=N_BONES, noise_deg=NOISE_DEG, lengths=(170, 231)):
    """A smooth template (rotation vectors = offset + sum of slow sines, |rv| < 2 rad) and takes
    of it: each take plays the template through its own smooth monotone warp
    w(u) = u + a sin(pi u) + b sin(2 pi u) / 2 (|a|, |b| <= 0.1, so w' >= 0.37 > 0, w(0) = 0,
    w(1) = 1) at its own length, times a random rotation per frame and bone whose rotation
    vector has N(0, (noise / sqrt 3)^2) components (RMS angle = ``noise_deg``)."""
    rng = np.random.default_rng(seed)
    amp = rng.uniform(0.3, 0.6, (n_bones, 3))
    freq = rng.uniform(0.5, 1.5, (n_bones, 3))
    phase = rng.uniform(0, 2 * np.pi, (n_bones, 3))
    offset = rng.uniform(-0.5, 0.5, (n_bones, 3))

    def template(u):
        u = np.asarray(u, dtype=float)[..., None, None]
        return from_rotvec(offset + amp * np.sin(2 * np.pi * freq * u + phase))

    takes, warps = [], []
    for _ in range(n_takes):
        n = int(rng.integers(*lengths))
        a, b = rng.uniform(-0.1, 0.1, 2)
        u = np.linspace(0, 1, n)
        q = template(u + a * np.sin(np.pi * u) + b * np.sin(2 * np.pi * u) / 2)
        sigma = np.radians(noise_deg) / np.sqrt(3)
        takes.append(quat_multiply(q, from_rotvec(rng.normal(scale=sigma, size=(n, n_bones, 3)))))
        warps.append((a, b, n))
    return template, takes, warps


def error_to_template(seq, fine):
    """Mean angle (degrees) per bone from every frame of ``seq`` (T, B, 4) to the template, after
    aligning each bone of ``seq`` with DTW to the template sampled 10x finer than the takes (so
    the alignment's own frame quantization, <= 1/20 of a frame, is negligible); each frame
    counts once, at its best aligned template sample."""
    res = dtw(seq.transpose(1, 0, 2), fine.transpose(1, 0, 2))
    out = []
    for b, path in enumerate(res.paths()):
        ang = np.degrees(quat_angle(seq[path[:, 0], b], fine[path[:, 1], b]))
        best = np.full(seq.shape[0], np.inf)
        np.minimum.at(best, path[:, 0], ang)
        out.append(best.mean())
    return np.array(out)


@pytest.fixture(scope="module")
def synthetic():
    template, takes, warps = make_takes(seed=0)
    n_l = max(len(t) for t in takes)
    fine = template(np.linspace(0, 1, 10 * (n_l - 1) + 1))
    single = np.array([error_to_template(t, fine) for t in takes])  # (K, B) every take's error
    return template, takes, warps, fine, single


SCHEDULES = ["coarse-to-fine", "plain"] if "schedule" in inspect.signature(average_takes).parameters else [None]


@pytest.mark.parametrize("mode,schedule", [("per-bone", SCHEDULES[0]), ("whole-body", SCHEDULES[0]),
                                           ("per-bone", SCHEDULES[-1])])
def test_ground_truth_template_is_recovered(synthetic, mode, schedule):
    template, takes, warps, fine, single = synthetic
    kw = {} if schedule is None else {"schedule": schedule}
    result = average_takes(takes, mode=mode, window=10, iterations=30, **kw)
    n_l = result.frames
    assert n_l == max(len(t) for t in takes)
    coarse = template(np.linspace(0, 1, n_l))
    speed = np.degrees(quat_angle(coarse[1:], coarse[:-1])).mean(axis=0)  # deg per frame, (B,)
    # Take frames are spaced (in template frames) by at most s_max = max w' * (L-1) / (T_k-1).
    s_max = max(warp_slope(a, b, np.linspace(0, 1, 400)).max() * (n_l - 1) / (n - 1)
                for a, b, n in warps)
    # TOLERANCE, per bone, in degrees of mean angle error:
    #   noise: every average frame is the Markley mean of >= K aligned frames (one per take at
    #     least; repeats of one frame bring no new noise), each with independent noise of RMS
    #     angle 1 deg; the mean of K such rotations has RMS angle 1/sqrt(K) and, for a 3-D
    #     isotropic error, a mean angle 0.921 x RMS: 0.921 / sqrt(8) = 0.33 deg;
    #   timing: each take contributes its frame nearest in time, off by a uniform +-s/2 frame,
    #     an RMS of s/sqrt(12) frames; averaged over K takes: s_max * speed / sqrt(12 K);
    #   evaluation: the 10x finer template leaves <= 1/40 frame on average: speed / 40.
    # The three are added (not in quadrature), which leaves a margin for DBA's heuristic
    # alignment. The bound is below every single take's error (checked below), so a method that
    # does not average (e.g. returning one take) fails it.
    bound = 0.921 * NOISE_DEG / np.sqrt(K_TAKES) + s_max * speed / np.sqrt(12 * K_TAKES) + speed / 40
    raw = error_to_template(result.raw, fine)
    smoothed = error_to_template(result.smoothed, fine)
    assert np.all(single.min(axis=0) > bound), (single.min(axis=0), bound)  # the bound has teeth
    print(f"{mode} {schedule}: bound {np.round(bound, 3)} raw {np.round(raw, 3)} "
          f"smoothed {np.round(smoothed, 3)} best take {np.round(single.min(axis=0), 3)}")
    assert np.all(raw < bound), (raw, bound)
    assert np.all(smoothed < bound), (smoothed, bound)
    # The same in normalized DTW distance: the average is closer to the template than every take.
    def nd(seq, b):
        return normalized_distance(dtw(seq[None, :, b], coarse[None, :, b]).cost[0], len(seq), n_l)

    for b in range(N_BONES):
        best_take = min(nd(t, b) for t in takes)
        assert nd(result.raw, b) < best_take
        assert nd(result.smoothed, b) < best_take
    whole = [normalized_distance(dtw(t[None], coarse[None]).cost[0], len(t), n_l) for t in takes]
    assert normalized_distance(dtw(result.smoothed[None], coarse[None]).cost[0], n_l, n_l) < min(whole)


@pytest.mark.parametrize("cost", ["abs", "dot"])
@pytest.mark.parametrize("mode", ["per-bone", "whole-body"])
def test_random_sign_flips_do_not_change_the_result(mode, cost):
    _, takes, _ = make_takes(seed=3, n_takes=4, n_bones=3, lengths=(50, 71))
    rng = np.random.default_rng(11)
    flipped = [t * np.where(rng.random(t.shape[:2]) < 0.5, -1.0, 1.0)[..., None] for t in takes]
    assert any(np.any(f[..., 0] * t[..., 0] < 0) for f, t in zip(flipped, takes))
    kw = dict(mode=mode, cost=cost, iterations=15, window=6)
    a = average_takes(takes, **kw)
    b = average_takes(flipped, **kw)
    for x, y in ((a.raw, b.raw), (a.smoothed, b.smoothed)):
        np.testing.assert_allclose(np.abs(np.sum(x * y, axis=-1)), 1.0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.normalized_distance, a.normalized_distance, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(b.normalized_distance_raw, a.normalized_distance_raw, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(b.whole_body_distance, a.whole_body_distance, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(b.cost_history, a.cost_history, rtol=1e-9)
    np.testing.assert_allclose(b.spread_deg, a.spread_deg, atol=1e-6)
    assert a.iterations == b.iterations and a.initial_take == b.initial_take
    for pa, pb in zip(a.paths, b.paths):
        np.testing.assert_array_equal(pa, pb)


def test_result_shapes_paths_and_metrics():
    _, takes, _ = make_takes(seed=4, n_takes=3, n_bones=2, lengths=(40, 61))
    names = ["a.bvh", "b.bvh", "c.bvh"]
    r = average_takes(takes, iterations=5, window=4, bone_names=["Hips", "Spine"], take_names=names)
    k, n_l, n_b = 3, max(len(t) for t in takes), 2
    assert r.raw.shape == r.smoothed.shape == (n_l, n_b, 4)
    assert r.resampled.shape == (k, n_l, n_b, 4)
    assert r.normalized_distance.shape == r.normalized_distance_raw.shape == (k, n_b)
    assert r.bone_mean.shape == r.bone_std.shape == (n_b,)
    assert r.whole_body_distance.shape == (k,)
    assert r.spread_deg.shape == (n_l, n_b) and np.all(r.spread_deg >= 0)
    assert r.take_lengths == [len(t) for t in takes] and r.frames == n_l
    np.testing.assert_allclose(np.linalg.norm(r.raw, axis=-1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(r.smoothed, axis=-1), 1.0, atol=1e-12)
    # raw and smoothed are sign-continuous along time
    assert np.all(np.sum(r.raw[1:] * r.raw[:-1], axis=-1) >= 0)
    assert np.all(np.sum(r.smoothed[1:] * r.smoothed[:-1], axis=-1) >= 0)
    np.testing.assert_allclose(r.bone_mean, r.normalized_distance.mean(axis=0))
    np.testing.assert_allclose(r.bone_std, r.normalized_distance.std(axis=0, ddof=1))
    for path in r.paths:
        assert tuple(path[0]) == (0, 0) and tuple(path[-1]) == (n_l - 1, n_l - 1)
        assert {tuple(s) for s in np.diff(path, axis=0)} <= {(1, 0), (0, 1), (1, 1)}
    # the paths are the whole-body alignment of the smoothed average: their cost is the distance
    for kk, path in enumerate(r.paths):
        c = sum(np.sum(1 - np.abs(np.sum(r.smoothed[i] * r.resampled[kk, j], axis=-1))) for i, j in path)
        np.testing.assert_allclose(c / (2 * n_l) / n_b, r.whole_body_distance[kk], rtol=1e-9)
    m = json.loads(json.dumps(r.to_metrics()))
    for key in ("mode", "takes", "bones", "frames", "iterations", "converged", "normalized_distance",
                "normalized_distance_raw", "bone_mean", "bone_std", "whole_body_distance",
                "cost_history", "seconds"):
        assert key in m
    assert m["takes"] == names and m["bones"] == ["Hips", "Spine"] and m["frames"] == n_l
    assert np.array(m["normalized_distance"]).shape == (k, n_b)
    assert {"prepare", "dba", "smoothing", "measures"} <= set(m["seconds"])
    # window 0: the smoothed average is the raw one
    r0 = average_takes(takes, iterations=5, window=0)
    np.testing.assert_array_equal(r0.smoothed, r0.raw)


def test_progress_and_cancel():
    _, takes, _ = make_takes(seed=5, n_takes=3, n_bones=2, lengths=(30, 41))
    calls = []
    r = average_takes(takes, iterations=4, tolerance=0, progress=calls.append)
    rounds = [e for e in calls if e.stage == "average" and e.cost is not None]
    assert 1 <= r.iterations <= 4 and (r.iterations == 4 or r.stop_reason in ("unchanged", "cycle"))
    assert [(e.step, e.steps) for e in rounds] == [(i, 4) for i in range(1, r.iterations + 1)]
    np.testing.assert_allclose([e.cost for e in rounds], r.cost_history[1:])
    stages = [e.stage for e in calls]
    assert stages[0] in ("compile", "start") and stages[-1] == "measure" and calls[-1].fraction == 1.0
    assert "start" in stages
    assert all(0.0 <= e.fraction <= 1.0 for e in calls)
    # the chosen start is named as metrics.json names it: by its take's name
    named = []
    r = average_takes(takes, iterations=2, take_names=["walk_a", "walk_b", "walk_c"], progress=named.append)
    chosen = [e.message for e in named if e.stage == "start" and e.fraction == 1.0]
    assert chosen == [["walk_a", "walk_b", "walk_c"][r.initial_take]]
    with pytest.raises(Cancelled):
        average_takes(takes, iterations=4, should_stop=lambda: True)
    count = []
    with pytest.raises(Cancelled):  # cancelled in the middle of the iterations
        average_takes(takes, iterations=50, tolerance=0,
                      progress=lambda e: e.stage == "average" and count.append(e),
                      should_stop=lambda: len(count) >= 2)
    assert len(count) == 2


def test_bad_input_is_a_clear_error():
    _, takes, _ = make_takes(seed=6, n_takes=2, n_bones=2, lengths=(20, 25))
    with pytest.raises(ValueError):
        average_takes([])
    with pytest.raises(ValueError, match="bones"):
        average_takes([takes[0], takes[1][:, :1]])
    bad = takes[1].copy()
    bad[3, 1] = 0.0
    with pytest.raises(ValueError, match="zero quaternion"):
        average_takes([takes[0], bad], take_names=["a", "b"])
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        average_takes([takes[0], bad])
    for kw in (dict(mode="sideways"), dict(init="best"), dict(cost="l2"), dict(window=-1),
               dict(root_positions=[np.zeros((len(takes[0]), 3))]), dict(bone_names=["one"])):
        with pytest.raises(ValueError):
            average_takes(takes, **kw)
    # non-unit quaternions are normalised, not rejected
    r = average_takes([takes[0] * 3.0, takes[1]], iterations=2)
    np.testing.assert_allclose(np.linalg.norm(r.resampled, axis=-1), 1.0, atol=1e-12)


def test_the_start_search_has_its_own_time(monkeypatch):
    from test_dba import warped_takes

    from addon.core import medoid

    searches = []
    search = medoid.medoid
    monkeypatch.setattr(medoid, "medoid", lambda *a, **kw: searches.append(1) or search(*a, **kw))
    takes = list(warped_takes(12, n_takes=5, n_bones=3))
    r = average_takes(takes, iterations=5)
    assert searches == [1]
    assert set(r.seconds) >= {"start", "dba", "measures", "total"}
    assert 0.0 <= r.seconds["start"] <= r.seconds["total"]
    assert r.seconds["total"] == pytest.approx(sum(v for k, v in r.seconds.items() if k != "total"))
    first = average_takes(takes, iterations=5, init="first")
    assert searches == [1] and "start" in first.seconds  # no search, its (near zero) time kept


@pytest.mark.parametrize("backend", ["numpy", "numba"])
@pytest.mark.parametrize("mode,cost,levels", [("per-bone", "abs", 1), ("per-bone", "dot", 1),
                                              ("whole-body", "abs", 1), ("per-bone", "abs", 3)])
def test_measures_reuse_the_rounds_alignment_and_equal_fresh_ones(backend, mode, cost, levels):
    """The raw average's distances come from the alignment of its last round and the smoothed
    average's are bounded by it: both equal distances computed from scratch."""
    from addon.core.measures import bone_distances, measure

    if backend == "numba":
        pytest.importorskip("numba")
    from addon.core.engine import Engine

    _, takes, _ = make_takes(seed=5, n_takes=5, n_bones=3, lengths=(250, 300) if levels > 1 else (60, 80))
    r = average_takes(takes, mode=mode, cost=cost, levels=levels, window=5, backend=backend, iterations=6)
    kw = dict(cost=cost, engine=Engine(backend=backend))
    nd_raw = bone_distances(r.raw, r.resampled, **kw)[0]
    fresh = measure(r.smoothed, r.resampled, spread_mode=mode, **kw)
    np.testing.assert_allclose(r.normalized_distance_raw, nd_raw, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(r.normalized_distance, fresh.normalized_distance, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(r.spread_deg, fresh.spread_deg, rtol=1e-9, atol=1e-12)
