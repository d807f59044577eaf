"""Coarse levels (``levels``), settled bones (``settle``) and automatic starts within a work
budget (``starts=None``, ``budget``) of addon/core/dba.py."""

import numpy as np
import pytest

from addon.core import dba as DBA
from addon.core import dtw as D
from addon.core.engine import Engine
from addon.core.markley import markley_mean
from tests.core.test_dba import from_rotvec, warped_takes
from tests.data_paths import require

STATUS = D.backend_status()
PLAIN = dict(schedule="plain", tolerance=0.0, iterations=60, levels=1, settle=False, step=1.0)  # the paper's
EXACT = dict(PLAIN, tolerance=1e-12)  # stops at a fixed point; bones settle at theirs


def fast_takes(seed, n=520, n_takes=4, n_bones=2):
    """Takes of a fast motion with little noise and no warping: every alignment is the
    diagonal, so DBA from any nearby start reaches the one fixed point, the frames' mean."""
    rng = np.random.default_rng(seed)
    u = np.linspace(0, 1, n)
    rv = rng.uniform(0.8, 1.2, (n_bones, 3)) * np.sin(16 * np.pi * u[:, None, None] + rng.uniform(0, 6, (n_bones, 3)))
    return np.stack([from_rotvec(rv + rng.normal(scale=0.002, size=rv.shape)) for _ in range(n_takes)])


def engines():
    out = [Engine("numpy")]
    if STATUS["available"]:
        out += [Engine("numba", threads=1), Engine("numba", threads=2)]
    return out


def test_with_levels_the_start_is_the_medoid_of_the_takes_the_first_level_aligns(monkeypatch):
    takes = fast_takes(0, n=520, n_takes=5)  # 520 frames: levels at 1/4 (130) and 1/2 (260)
    seen = []
    medoid_of = DBA.initial_take
    monkeypatch.setattr(DBA, "initial_take", lambda t, *a, **k: seen.append(np.shape(t)) or medoid_of(t, *a, **k))
    res = DBA.dba(takes, **dict(PLAIN, levels=3, iterations=3))
    assert [f for f, _n in res.levels] == [4, 2]
    assert seen == [(5, 130, 2, 4)]
    assert res.initial_take == medoid_of(takes[:, ::4])
    seen.clear()
    DBA.dba(takes, **dict(PLAIN, levels=1, iterations=3))
    assert seen == [takes.shape]  # without levels: the takes themselves


@pytest.mark.parametrize("seed", range(3))
def test_levels_and_settled_bones_reach_the_plain_fixed_point(seed):
    takes = fast_takes(seed)
    plain = DBA.dba(takes, **EXACT)
    assert plain.stop_reason == "unchanged"
    np.testing.assert_allclose(plain.average, markley_mean(takes, axis=0, reference=plain.average), atol=1e-12)
    for kw in (dict(levels=3), dict(settle=True), dict(levels=3, settle=True)):
        res = DBA.dba(takes, **dict(EXACT, **kw))
        assert res.stop_reason == "unchanged", kw
        np.testing.assert_array_equal(res.average, plain.average)
    assert DBA.dba(takes, **dict(EXACT, levels=3)).levels == [(4, 2), (2, 2)]


@pytest.mark.parametrize("seed", range(4))
def test_settled_bones_give_the_plain_average_when_it_reaches_its_fixed_point(seed):
    # with tolerance 0 nothing settles (every round runs); just above, bones settle at their own
    # fixed points
    takes = warped_takes(seed, n_takes=6, lengths=(70, 90), noise_deg=0.5)
    plain = DBA.dba(takes, **EXACT)
    assert plain.stop_reason == "unchanged"
    res = DBA.dba(takes, **dict(EXACT, settle=True))
    np.testing.assert_array_equal(res.average, plain.average)
    assert res.cost_history == plain.cost_history  # the history is every bone's total


def test_settled_bones_keep_their_average_and_the_history_stays_the_total():
    takes = warped_takes(0, n_takes=6, lengths=(70, 90), noise_deg=2.0)
    # bone 0 holds still (noise only): it settles while the others still improve
    rng = np.random.default_rng(0)
    takes[:, :, 0] = from_rotvec(rng.normal(scale=0.01, size=takes.shape[:2] + (3,)))
    opts = dict(PLAIN, tolerance=0.025, iterations=30)  # bone 0 improves 2.2 % in round 2
    plain = DBA.dba(takes, **opts)
    res = DBA.dba(takes, **dict(opts, settle=True))
    assert res.iterations >= 3
    same_rounds = DBA.dba(takes, **dict(PLAIN, iterations=res.iterations))
    assert res.cells < same_rounds.cells  # bone 0 was not aligned again
    assert res.cost_history[:2] == plain.cost_history[:2]
    # the returned average's total over every bone and take is the least of the history
    assert DBA.align(res.average, takes).total == pytest.approx(min(res.cost_history), rel=1e-12)


def test_the_full_length_cost_after_the_last_level_is_no_higher_than_after_the_one_before():
    takes = warped_takes(5, n_takes=4, n_bones=2, lengths=(520, 530), noise_deg=1.0)
    opts = dict(PLAIN, tolerance=1e-5, iterations=50)
    res = DBA.dba(takes, **dict(opts, levels=3))
    assert [f for f, _ in res.levels] == [4, 2]
    # the level before the last: the same two coarse levels, its average carried to full length
    half = DBA.dba(takes[:, ::2], **dict(opts, levels=2), initial_average=takes[res.initial_take][::2])
    carried = DBA.carry_up(half.average, takes.shape[1], 2)
    before = DBA.align(carried, takes).total
    assert res.cost_history[0] == pytest.approx(before, rel=1e-12)
    assert DBA.align(res.average, takes).total <= before


def test_carry_up_interpolates_between_the_coarse_frames():
    takes = warped_takes(1, n_takes=1, lengths=(41, 42))[0]
    up = DBA.carry_up(takes[::2], takes.shape[0], 2)
    assert up.shape == takes.shape
    np.testing.assert_allclose(np.abs(np.sum(up[::2] * takes[::2], axis=-1)), 1.0, atol=1e-12)
    assert DBA.level_factors(3, 600) == [4, 2]
    assert DBA.level_factors(4, 600) == [4, 2]  # 1/8 would keep 75 frames: too few
    assert DBA.level_factors(4, 1100) == [8, 4, 2]
    assert DBA.level_factors(3, 250) == []  # short takes: full length only
    assert DBA.level_factors(1, 1100) == []


def test_automatic_starts_stay_within_the_budget_and_never_do_worse():
    takes = warped_takes(2, n_takes=6, lengths=(60, 70), noise_deg=2.0)
    first = DBA.dba(takes, **PLAIN)
    auto = DBA.dba(takes, **dict(PLAIN, starts=None))
    budget = DBA.AverageOptions().budget  # the first run, then the further ones within the budget
    assert first.cells < auto.cells <= (1.0 + budget) * first.cells
    assert auto.iterations > first.iterations  # further runs were made
    cost = lambda r: DBA.align(r.average, takes).cost.sum(axis=0)  # noqa: E731
    assert cost(auto).sum() <= cost(first).sum()  # the bones keep their closest fits of one start


def test_several_starts_keep_the_bones_of_one_start_so_they_stay_in_step():
    # bones from runs that began at different takes keep those takes' timings: the whole body
    # then fits the takes several times worse (the sample takes: 10 x) though every bone fits better
    from pathlib import Path

    from addon.core import average_takes
    from addon.core.bvh import read_bvh
    from addon.core.takes import take_from_bvh

    files = sorted((Path(__file__).resolve().parents[2] / "sample_bvh").glob("take_*.bvh"))
    q = [take_from_bvh(read_bvh(f)).quats for f in files]
    one = average_takes(q, fps=100)
    auto = average_takes(q, fps=100, starts="auto")
    assert auto.iterations > one.iterations
    # every bone keeps its closest run as the result reports it (smoothed): never farther than one start's
    assert np.all(auto.bone_mean <= one.bone_mean * (1 + 1e-9)), auto.bone_mean / one.bone_mean
    assert auto.bone_mean.mean() < one.bone_mean.mean()
    assert auto.whole_body_distance.mean() < 1.1 * one.whole_body_distance.mean()
    assert auto.converged == one.converged and auto.stop_reason == one.stop_reason == "tolerance"


def test_automatic_starts_give_the_same_result_on_every_backend_and_thread_count():
    takes = warped_takes(4, n_takes=6, lengths=(50, 60), noise_deg=2.0)
    results = [DBA.dba(takes, **dict(PLAIN, starts="auto", budget=2.0, step=2.0), engine=e) for e in engines()]
    if len(results) == 1:
        require("NUMBA", False, f"numba does not import here: {STATUS['reason']}")
    for r in results[1:]:
        assert r.cells == results[0].cells and r.iterations == results[0].iterations
        np.testing.assert_allclose(r.average, results[0].average, atol=1e-12)


def test_the_update_step_moves_every_frame_step_times_as_far_along_the_same_arc():
    from addon.core.rotations import quat_angle

    rng = np.random.default_rng(3)
    average = from_rotvec(rng.normal(size=(50, 3, 3)))
    update = DBA.slerp(average, from_rotvec(rng.normal(size=(50, 3, 3))), 0.05)
    update[7, 1] = average[7, 1]
    out = DBA._stepped(average, update, 1.5)
    moving = np.ones((50, 3), dtype=bool)
    moving[7, 1] = False
    moved = quat_angle(average, update)[moving]
    np.testing.assert_allclose(quat_angle(average, out)[moving], 1.5 * moved, rtol=1e-9)
    np.testing.assert_allclose(quat_angle(update, out)[moving], 0.5 * moved, rtol=1e-9)
    np.testing.assert_array_equal(out[7, 1], average[7, 1])
    np.testing.assert_allclose(np.linalg.norm(out, axis=-1), 1.0, atol=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_a_larger_update_step_reaches_and_keeps_the_plain_fixed_point(seed):
    def same_rotations(a, b, atol):
        np.testing.assert_allclose(a * np.sign(np.sum(a * b, axis=-1, keepdims=True)), b, atol=atol)

    takes = fast_takes(seed)
    plain = DBA.dba(takes, **EXACT)
    assert plain.stop_reason == "unchanged"
    stepped = DBA.dba(takes, **dict(EXACT, step=1.5))
    assert stepped.iterations > 1
    same_rotations(stepped.average, plain.average, 1e-6)
    kept = DBA.dba(takes, **dict(EXACT, step=1.5), initial_average=plain.average)
    same_rotations(kept.average, plain.average, 1e-12)


def test_the_update_step_gives_the_same_average_on_every_backend_and_thread_count():
    takes = warped_takes(2, n_takes=5, lengths=(70, 90), noise_deg=1.0)
    results = [DBA.dba(takes, iterations=12, step=1.5, engine=e) for e in engines()]
    for r in results[1:]:
        np.testing.assert_allclose(r.average, results[0].average, atol=1e-9)
        np.testing.assert_allclose(r.cost_history, results[0].cost_history, rtol=1e-9)


@pytest.mark.parametrize("settle", [False, True])
def test_a_bone_s_step_grows_while_its_fit_improves_and_starts_again_at_one_after_an_overshoot(settle, monkeypatch):
    # warped takes: the steps grow by STEP_GROWTH every round the cost falls (up to the
    # setting), an overshoot raises the cost, and the run goes on from the paper's update
    # (neither stopped by the tolerance nor the bones settled there)
    takes = warped_takes(0, n_takes=6, n_bones=3, lengths=(60, 80), noise_deg=2.0)
    seen = []
    stepped = DBA._stepped
    monkeypatch.setattr(DBA, "_stepped", lambda a, u, step: seen.append(np.array(step)) or stepped(a, u, step))
    res = DBA.dba(takes, **dict(EXACT, tolerance=1e-9, settle=settle, step=3.0))
    history = res.cost_history
    rise = next(k for k, (a, b) in enumerate(zip(history, history[1:])) if b > a)  # round rise + 1 rose
    growth = DBA.STEP_GROWTH ** np.arange(1, rise + 1)
    np.testing.assert_allclose([s_.max() for s_ in seen[:rise]], np.minimum(growth, 3.0), rtol=1e-12)
    assert res.iterations > rise + 2  # it went on: a round of step 1, then growing again
    np.testing.assert_allclose(seen[rise], DBA.STEP_GROWTH)  # the round after step 1
    assert res.best_iteration != rise + 1 and min(history) == pytest.approx(history[res.best_iteration])
    # capped at the setting; step 1 is the paper's update (no step taken)
    seen.clear()
    DBA.dba(takes, **dict(EXACT, tolerance=1e-9, settle=settle, step=1.5))
    assert max(s_.max() for s_ in seen) == 1.5 and seen[0].max() == DBA.STEP_GROWTH
    seen.clear()
    DBA.dba(takes, **dict(EXACT, tolerance=1e-9, settle=settle, step=1.0))
    assert seen == []


def test_automatic_starts_run_the_chosen_schedule_first():
    takes = warped_takes(6, n_takes=4, lengths=(40, 50), noise_deg=2.0)
    for schedule, first in (("plain", "plain"), ("coarse-to-fine", "coarse-to-fine"), ("best", "plain")):
        seen = []
        DBA.dba(takes, **dict(PLAIN, iterations=12, schedule=schedule, starts=None),
                progress=lambda e: seen.append(e.message))
        assert next(m for m in seen if m.startswith("run 1 ")).startswith(f"run 1 ({first})"), schedule
        one = DBA.dba(takes, **dict(PLAIN, iterations=12, schedule=first))
        auto_first = [m for m in seen if m.startswith("run 1 (")]
        assert auto_first[-1].endswith(f"{one.iterations} round{'s' if one.iterations != 1 else ''}")
