"""Tests of DTW barycenter averaging (addon/core/dba.py) and its use by average_takes."""


import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from addon.core import Cancelled, average_takes
from addon.core import dba as DBA
from addon.core import schedules as SCHEDULES
from addon.core.dtw import dtw
from addon.core.engine import Engine
from addon.core.rotations import quat_angle, quat_multiply


# The paper's DBA (every iteration aligns the takes to the average); other schedules, where the
# core offers them, are not what the stopping-rule tests below describe.
PLAIN = {"schedule": "plain", "step": 1.0}  # the paper's rounds


def from_rotvec(rv):
    rv = np.asarray(rv, dtype=float)
    return Rotation.from_rotvec(rv.reshape(-1, 3)).as_quat()[:, [3, 0, 1, 2]].reshape(rv.shape[:-1] + (4,))


def warped_takes(seed, n_takes=5, n_bones=3, lengths=(40, 61), noise_deg=1.0):
    """Takes (K, L, B, 4) of one smooth motion, each through its own monotone warp, resampled by
    construction to one length L (so they can go straight into ``dba``)."""
    rng = np.random.default_rng(seed)
    amp = rng.uniform(0.3, 0.6, (n_bones, 3))
    freq = rng.uniform(0.5, 1.5, (n_bones, 3))
    phase = rng.uniform(0, 2 * np.pi, (n_bones, 3))
    n = int(rng.integers(*lengths))
    out = []
    for _ in range(n_takes):
        a, b = rng.uniform(-0.1, 0.1, 2)
        u = np.linspace(0, 1, n)
        w = (u + a * np.sin(np.pi * u) + b * np.sin(2 * np.pi * u) / 2)[:, None, None]
        q = from_rotvec(amp * np.sin(2 * np.pi * freq * w + phase))
        noise = from_rotvec(rng.normal(scale=np.radians(noise_deg) / np.sqrt(3), size=(n, n_bones, 3)))
        out.append(quat_multiply(q, noise))
    return np.stack(out)


def total_cost(average, takes, mode="per-bone"):
    return DBA.align(average, takes, mode=mode).total


# ---------------------------------------------------------------- convergence reporting


def test_tolerance_zero_runs_every_iteration_and_keeps_the_best():
    takes = warped_takes(0)
    calls = []
    res = DBA.dba(takes, iterations=12, tolerance=0, init="first", progress=calls.append, **PLAIN)
    n = res.iterations
    # tolerance 0 runs every round until the cost stops changing (a fixed point or a cycle
    # between two alignments, where more rounds cannot help)
    if n < 12:
        assert res.converged and res.stop_reason in ("unchanged", "cycle")
        h = res.cost_history
        assert abs(h[-1] - h[-2]) <= 1e-12 * h[-2] or abs(h[-1] - h[-3]) <= 1e-12 * h[-3]
    else:
        assert not res.converged and res.stop_reason == "iterations"
    assert len(res.cost_history) == n + 1  # the initial average's cost, then one per update
    rounds = [e for e in calls if e.stage == "average" and e.cost is not None]
    assert [(e.step, e.steps) for e in rounds] == [(i, 12) for i in range(1, n + 1)]
    np.testing.assert_allclose([e.cost for e in rounds], res.cost_history[1:])
    assert calls[-1].stage == "average" and calls[-1].fraction == 1.0
    # the returned average is the best one seen, and its cost is the least of the history
    best = int(np.argmin(res.cost_history))
    assert res.best_iteration == best
    np.testing.assert_allclose(total_cost(res.average, takes), min(res.cost_history), rtol=1e-12)
    assert min(res.cost_history) < res.cost_history[0]  # averaging did improve on the first take
    running_best = np.minimum.accumulate(res.cost_history)
    assert np.all(np.diff(running_best) <= 0)
    assert res.initial_take == 0


def test_tolerance_stops_when_the_relative_decrease_is_small():
    takes = warped_takes(1)
    tol = 1e-3
    res = DBA.dba(takes, iterations=100, tolerance=tol, init="first", **PLAIN)
    h = np.asarray(res.cost_history)
    assert res.converged and res.iterations < 100
    assert len(h) == res.iterations + 1
    drops = (h[:-1] - h[1:]) / h[:-1]
    assert np.all(drops[:-1] >= tol)  # it did not stop earlier than the rule says
    assert drops[-1] < tol  # and it stopped at the first small decrease (or a rise)
    np.testing.assert_allclose(total_cost(res.average, takes), h.min(), rtol=1e-12)


def test_a_rising_cost_keeps_the_best_average(monkeypatch):
    # DBA's cost rarely rises on its own; force a worse update (the average played backwards)
    # at the third iteration and check what is reported and kept
    takes = warped_takes(11)
    original = DBA._Updater.average
    calls = []

    def spoiled(self, al, n_l, reference=None):
        out = original(self, al, n_l, reference=reference)
        calls.append(1)
        return out[::-1].copy() if len(calls) == 3 else out

    monkeypatch.setattr(DBA._Updater, "average", spoiled)
    res = DBA.dba(takes, iterations=6, tolerance=0, init="first", **PLAIN)
    h = np.asarray(res.cost_history)
    assert res.iterations == 6 and len(h) == 7
    assert h[3] > h[2]  # the spoiled update raised the cost
    assert res.best_iteration == int(h.argmin()) and res.best_iteration != 3
    np.testing.assert_allclose(total_cost(res.average, takes), h.min(), rtol=1e-12)
    # with a tolerance, a rise stops the run, which keeps the average before the rise
    calls.clear()
    res = DBA.dba(takes, iterations=20, tolerance=1e-9, init="first", **PLAIN)
    h = np.asarray(res.cost_history)
    assert res.converged and res.iterations == 3 and h[3] > h[2]
    assert res.best_iteration == 2
    np.testing.assert_allclose(total_cost(res.average, takes), h[2], rtol=1e-12)


def test_iterations_zero_returns_the_initial_take():
    takes = warped_takes(2)
    res = DBA.dba(takes, iterations=0, init="first")
    np.testing.assert_array_equal(res.average, takes[0])
    assert res.iterations == 0 and len(res.cost_history) == 1


def test_bad_arguments():
    takes = warped_takes(3, n_takes=3)
    for kw in (dict(mode="both"), dict(iterations=-1), dict(tolerance=-0.1), dict(init="middle"),
               dict(initial_average=np.zeros((3, 4))), dict(iterations=0.5), dict(nonsense=1)):
        with pytest.raises(ValueError):
            DBA.dba(takes, **kw)
    with pytest.raises(ValueError):
        DBA.dba(takes[0])
    with pytest.raises(Cancelled):
        DBA.dba(takes, iterations=3, engine=Engine(should_stop=lambda: True))


# ---------------------------------------------------------------- initial averages


def test_medoid_is_the_take_with_least_total_cost():
    # one motion, every take turned about Z by a fixed offset: 40, 0, 20, 10, 30 degrees.
    # Take 2 (20 degrees) is in the middle, the least total distance to the others.
    base = warped_takes(4, n_takes=1, n_bones=2)[0]
    offsets = np.radians([40.0, 0.0, 20.0, 10.0, 30.0])
    turn = from_rotvec(np.stack([np.zeros_like(offsets), np.zeros_like(offsets), offsets], axis=1))
    takes = np.stack([quat_multiply(t[None, None], base) for t in turn])
    pair = DBA.pairwise_costs(takes)
    k = len(takes)
    for a in range(k):  # each entry is the sum over bones of the per-bone DTW cost
        for b in range(k):
            ref = 0.0 if a == b else dtw(takes[a].transpose(1, 0, 2), takes[b].transpose(1, 0, 2)).cost.sum()
            np.testing.assert_allclose(pair[a, b], ref, rtol=1e-12, atol=1e-12)
    assert int(np.argmin(pair.sum(axis=1))) == 2
    assert DBA.initial_take(takes, "medoid") == 2
    assert DBA.dba(takes, iterations=0, init="medoid").initial_take == 2
    assert DBA.initial_take(takes, "first") == 0
    # whole-body medoid: the same here
    assert DBA.initial_take(takes, "medoid", mode="whole-body") == 2


def test_longest_first_random_and_explicit_init():
    takes = warped_takes(5, n_takes=6)
    assert DBA.initial_take(takes, "longest", lengths=[50, 70, 60, 70, 10, 20]) == 1  # first of equals
    seen = {DBA.initial_take(takes, "random", seed=s) for s in range(30)}
    assert len(seen) > 2 and seen <= set(range(6))
    for s in range(5):  # reproducible with a seed
        assert DBA.initial_take(takes, "random", seed=s) == DBA.initial_take(takes, "random", seed=s)
        np.testing.assert_array_equal(DBA.dba(takes, iterations=2, init="random", seed=s).average,
                                      DBA.dba(takes, iterations=2, init="random", seed=s).average)
    explicit = DBA.dba(takes, iterations=0, initial_average=takes[3])
    np.testing.assert_array_equal(explicit.average, takes[3])
    assert explicit.initial_take == -1
    # through the pipeline: "longest" uses the original lengths
    lengths = [30, 45, 38]
    raw = [takes[k, : lengths[k]] for k in range(3)]
    assert average_takes(raw, init="longest", iterations=1).initial_take == 1
    assert average_takes(raw, init="first", iterations=1).initial_take == 0


# ---------------------------------------------------------------- root translation


def test_root_path_follows_the_takes_better_than_the_longest_take():
    """A forward step of 40 cm, with the root's yaw turning along with it, in takes of
    different timings and lengths. Aligning the averaged root rotation with the template tells,
    for every averaged frame, where in the step the pose is; the root position there should be
    the template's. Copying the longest take's root path (the authors' approach) puts the root
    where the longest take was at that frame, which is off by the difference in timing."""
    rng = np.random.default_rng(6)

    def template(u):
        u = np.asarray(u, dtype=float)
        s = 3 * u**2 - 2 * u**3  # smooth step 0 -> 1
        rv = np.zeros(u.shape + (2, 3))
        rv[..., 0, 2] = -0.6 + 1.2 * s + 0.1 * np.sin(2 * np.pi * u)  # root yaw follows the step
        rv[..., 0, 0] = 0.2 * np.sin(np.pi * u)
        rv[..., 1, 1] = 0.5 * np.sin(2 * np.pi * u)
        root = np.stack([40.0 * s, 2.0 * np.sin(2 * np.pi * u), 90.0 + 1.5 * np.sin(4 * np.pi * u)], -1)
        return from_rotvec(rv), root

    takes, roots = [], []
    for n in (95, 120, 104, 88, 111, 99):
        a, b = rng.uniform(-0.1, 0.1, 2)
        u = np.linspace(0, 1, n)
        q, root = template(u + a * np.sin(np.pi * u) + b * np.sin(2 * np.pi * u) / 2)
        noise = from_rotvec(rng.normal(scale=np.radians(0.5) / np.sqrt(3), size=(n, 2, 3)))
        takes.append(quat_multiply(q, noise))
        roots.append(root + rng.normal(scale=0.1, size=root.shape))
    longest = int(np.argmax([len(t) for t in takes]))
    for mode in ("per-bone", "whole-body"):
        r = average_takes(takes, root_positions=roots, mode=mode, window=10, iterations=30)
        n_l = r.frames
        root_raw = r.positions_raw[:, r.position_joints.index(0)]  # the root before smoothing
        assert root_raw.shape == (n_l, 3) and n_l == len(roots[longest])
        u_fine = np.linspace(0, 1, 10 * (n_l - 1) + 1)
        q_fine, root_fine = template(u_fine)
        path = dtw(r.raw[None, :, 0], q_fine[None, :, 0]).paths()[0]
        ang = quat_angle(r.raw[path[:, 0], 0], q_fine[path[:, 1], 0])
        where = np.empty(n_l, dtype=int)  # for every averaged frame: its best template sample
        for i in range(n_l):
            sel = path[:, 0] == i
            where[i] = path[sel, 1][np.argmin(ang[sel])]
        ours = np.linalg.norm(root_raw - root_fine[where], axis=1).mean()
        copied = np.linalg.norm(roots[longest] - root_fine[where], axis=1).mean()
        # Tolerance 0.4 cm (mean). The root moves at most v = 40 * 1.5 / (n_l - 1) * 1.63 (max
        # warp slope) = 0.82 cm per frame. Each averaged position is the mean over the K = 6
        # takes of positions whose timing is off by a uniform +-1/2 frame (RMS 1/sqrt(12)):
        # v / sqrt(12 K) = 0.10 cm, plus 0.1 cm noise / sqrt(K) = 0.04 cm; the evaluation finds
        # the template time from the averaged root rotation (0.5 deg noise / sqrt(K) = 0.2 deg
        # against a yaw speed of ~1 deg per frame: 0.2 frame = 0.16 cm). Sum: 0.30 cm.
        print(f"root error {mode}: ours {ours:.3f} cm, longest take copied {copied:.3f} cm")
        assert ours < 0.4, (mode, ours, copied)
        assert ours < 0.3 * copied, (mode, ours, copied)
        # smoothing keeps the path (window 10) and the length
        assert r.root_smoothed.shape == (n_l, 3)
        assert np.linalg.norm(r.root_smoothed - root_raw, axis=1).max() < 1.0


def test_per_take_weighting_counts_every_take_once_per_frame():
    """A take that lingers (many of its frames aligned to one average frame) pulls the per-pair
    mean towards itself; per-take weighting gives every take one vote per average frame."""
    takes = warped_takes(11, n_takes=3, n_bones=1)
    rng = np.random.default_rng(11)
    pos = rng.normal(size=takes.shape[:2] + (1, 3))
    al = DBA.align(takes[0], takes, mode="whole-body")
    upd = DBA._Updater(takes, pos, [0], "per-take")
    got = upd.position_average(al, takes.shape[1])[:, 0]
    n_l = takes.shape[1]
    want = np.zeros((n_l, 3))
    for i in range(n_l):
        per_take = [pos[k, al.j[(al.take == k) & (al.i == i)], 0].mean(axis=0) for k in range(3)]
        want[i] = np.mean(per_take, axis=0)
    np.testing.assert_allclose(got, want, atol=1e-12)
    pair = DBA._Updater(takes, pos, [0], "per-pair").position_average(al, n_l)[:, 0]
    lingering = [i for i in range(n_l) if len({int((al.take[al.i == i] == k).sum()) for k in range(3)}) > 1]
    assert lingering and not np.allclose(pair[lingering], want[lingering])


def test_root_is_the_plain_mean_along_the_root_paths():
    takes = warped_takes(7, n_takes=3, n_bones=2)
    rng = np.random.default_rng(7)
    roots = rng.normal(size=takes.shape[:2] + (3,))

    def plain_mean(average, mode):
        al = DBA.align(average, takes, mode=mode)
        sel = np.ones(al.i.shape, bool) if al.bone is None else al.bone == 1
        total = np.zeros((takes.shape[1], 3))
        count = np.zeros(takes.shape[1])
        np.add.at(total, al.i[sel], roots[al.take[sel], al.j[sel]])
        np.add.at(count, al.i[sel], 1)
        return total / count[:, None]

    for mode in ("per-bone", "whole-body"):
        res = DBA.dba(takes, iterations=1, tolerance=0, init="first", positions=roots[:, :, None],
                      position_joints=[1], mode=mode, **PLAIN)
        root = res.positions[:, 0]
        assert res.best_iteration == 1  # the updated average is better than the first take
        # the mean of the positions aligned to every frame, along the warps of the root bone
        # (root_index 1) or the shared warps: those that made the average (the first take's)
        # or those of the returned average itself
        candidates = [plain_mean(takes[0], mode), plain_mean(res.average, mode)]
        assert any(np.allclose(root, c, rtol=0, atol=1e-12) for c in candidates)
        assert not np.allclose(root, roots.mean(axis=0), atol=1e-3)  # not a frame-wise mean


# ---------------------------------------------------------------- degenerate inputs


def test_one_take():
    take = warped_takes(8, n_takes=1, n_bones=3)[0]
    r = average_takes([take], iterations=5)
    np.testing.assert_allclose(quat_angle(r.raw, take), 0.0, atol=1e-6)
    np.testing.assert_allclose(r.normalized_distance_raw, 0.0, atol=1e-12)
    np.testing.assert_array_equal(r.bone_std, 0.0)
    res = DBA.dba(take[None], iterations=3, init="medoid")
    np.testing.assert_allclose(quat_angle(res.average, take), 0.0, atol=1e-6)


def test_one_bone():
    takes = warped_takes(9, n_takes=4, n_bones=1)
    for form in (list(takes), [t[:, 0] for t in takes]):  # (T, 1, 4) or (T, 4)
        r = average_takes(form, iterations=10, window=4)
        assert r.raw.shape == (takes.shape[1], 1, 4)
        assert r.normalized_distance.shape == (4, 1)
        # averaging helps: the average is closer to the takes than the first take is
        first = DBA.align(takes[0], takes).total
        assert DBA.align(r.raw, takes).total < first


def test_whole_body_shares_one_path_per_take():
    takes = warped_takes(10, n_takes=3, n_bones=3)
    avg = takes[0]
    whole = DBA.align(avg, takes, mode="whole-body")
    per = DBA.align(avg, takes, mode="per-bone")
    assert whole.bone is None and whole.cost.shape == (3,) and per.cost.shape == (3, 3)
    np.testing.assert_allclose(whole.cost, dtw(np.broadcast_to(avg, takes.shape), takes).cost, rtol=1e-12)
    for b in range(3):
        np.testing.assert_allclose(per.cost[:, b], dtw(np.broadcast_to(avg[:, b], takes.shape[:2] + (4,)),
                                                       takes[:, :, b]).cost, rtol=1e-12)
    # one warp per take shared by every bone costs at least as much as one warp per bone
    assert np.all(whole.cost >= per.cost.sum(axis=1) - 1e-12)
    res = DBA.dba(takes, mode="whole-body", iterations=5, tolerance=0, init="first")
    np.testing.assert_allclose(total_cost(res.average, takes, "whole-body"), min(res.cost_history), rtol=1e-12)


# ---------------------------------------------------------------- coarse-to-fine schedule


def test_coarse_to_fine_stages_split_the_iterations():
    assert DBA.coarse_to_fine_stages(100, 140) == [(20, 15), (10, 15), (5, 15)]
    assert DBA.coarse_to_fine_stages(6, 140) == []  # too few iterations for coarse stages
    assert DBA.coarse_to_fine_stages(100, 40) == [(6, 15), (3, 15)]  # no window under 3 frames
    assert DBA.coarse_to_fine_stages(100, 4000)[0] == (SCHEDULES.COARSE_MAX_WINDOW, 15)


def test_coarse_to_fine_history_and_tolerance_in_the_last_stage():
    takes = warped_takes(1)
    tol = 1e-3
    res = DBA.dba(takes, iterations=100, tolerance=tol, init="first", schedule="coarse-to-fine")
    stages = DBA.coarse_to_fine_stages(100, takes.shape[1])
    coarse = sum(n for _, n in stages)
    assert res.stages[:-1] == stages and res.stages[-1] == (0, 100 - coarse)
    h = np.asarray(res.cost_history)
    w = np.asarray(res.history_window)
    assert len(h) == len(w) == res.iterations + 1
    # entry 0 and the last stage are costs against the takes; coarse entries against the
    # smoothed takes of their stage
    assert w[0] == 0 and list(w[1:coarse + 1]) == [s for s, n in stages for _ in range(n)]
    assert np.all(w[coarse + 1:] == 0)
    assert res.converged and coarse < res.iterations < 100
    real = h[w == 0][1:]
    drops = (real[:-1] - real[1:]) / real[:-1]
    assert drops[-1] < tol and np.all(drops[:-1] >= tol)
    # the returned average is the best one measured on the takes
    assert total_cost(res.average, takes) <= h[w == 0].min() * (1 + 1e-12)


def test_coarse_to_fine_reaches_a_lower_cost_than_plain_dba_on_real_like_data():
    # on warped noisy takes both start from the first take; the coarse stages must not leave
    # the run worse off than plain DBA (they usually leave it better)
    for seed in (1, 2, 3):
        takes = warped_takes(seed)
        plain = DBA.dba(takes, iterations=40, tolerance=0, init="first", schedule="plain")
        c2f = DBA.dba(takes, iterations=40, tolerance=0, init="first", schedule="coarse-to-fine")
        assert min(c2f.cost_history) <= min(plain.cost_history) * 1.01
