"""schedule="best": plain and coarse-to-fine DBA from the same start, every bone keeping the
lower cost, so no bone ends worse than with either schedule alone."""
import numpy as np
import pytest

from addon.core import average_takes, dba as DBA
from addon.core.engine import Engine
from addon.core.timebase import at_times

from test_dba import warped_takes


@pytest.mark.parametrize("mode", ["per-bone", "whole-body"])
def test_no_bone_worse_than_either_schedule(mode):
    takes = warped_takes(5, n_takes=5, n_bones=4)
    runs = {s: DBA.dba(takes, iterations=15, tolerance=0, schedule=s, mode=mode, init="medoid")
            for s in ("plain", "coarse-to-fine", "best")}
    def costs(avg):
        al = DBA.align(avg, takes, mode=mode, paths=False)
        return al.cost.sum(axis=0) if mode == "per-bone" else np.array([al.total])
    best = costs(runs["best"].average)
    for s in ("plain", "coarse-to-fine"):
        if mode == "per-bone":
            assert np.all(best <= costs(runs[s].average) + 1e-12)
        else:
            assert best[0] <= costs(runs[s].average)[0] + 1e-12
    assert runs["best"].initial_take == runs["plain"].initial_take
    assert runs["best"].cost_history[-1] == pytest.approx(float(best.sum()))


def test_best_through_the_pipeline_with_progress():
    takes = warped_takes(6, n_takes=4, n_bones=3)
    events = []
    r = average_takes(list(takes), iterations=6, schedule="best", progress=events.append)
    rounds = [e for e in events if e.stage == "average"]
    assert rounds and all(0.0 <= e.fraction <= 1.0 for e in rounds)
    assert max(e.fraction for e in rounds) == 1.0
    assert r.settings["schedule"] == "best"


def test_start_takes_are_the_first_then_the_closest_along_the_diagonal():
    from addon.core.medoid import diagonal_costs

    takes = warped_takes(8, n_takes=6, n_bones=3)
    order = [int(k) for k in np.argsort(diagonal_costs(takes).sum(axis=1), kind="stable")]
    starts = DBA.start_takes(takes, 4, 3)
    assert starts[0] == 4 and len(starts) == 3 and len(set(starts)) == 3
    assert starts[1:] == [k for k in order if k != 4][:2]
    assert DBA.start_takes(takes, 2, 1) == [2]
    assert len(DBA.start_takes(takes, 0, 10)) == 6  # no more starts than takes


@pytest.mark.parametrize("mode", ["per-bone", "whole-body"])
@pytest.mark.parametrize("schedule", ["plain", "best"])
def test_more_starts_are_never_worse_than_each_run(mode, schedule):
    takes = warped_takes(9, n_takes=5, n_bones=4)
    kw = dict(iterations=12, tolerance=0, mode=mode, init="first")
    many = DBA.dba(takes, schedule=schedule, starts=3, **kw)
    starts = DBA.start_takes(takes, 0, 3)
    schedules = ("plain", "coarse-to-fine") if schedule == "best" else ("plain",)
    singles = [DBA.dba(takes, schedule=s, initial_average=takes[k], **kw) for k in starts for s in schedules]

    def costs(avg):
        al = DBA.align(avg, takes, mode=mode, paths=False)
        return al.cost.sum(axis=0) if mode == "per-bone" else np.array([al.total])

    got = costs(many.average)
    if mode == "per-bone":  # every run on the first run's timeline, then the least, bone by bone
        lead = singles[0].average
        each = np.stack([costs(at_times(r.average, DBA._timeline(lead, r.average, "abs", Engine()))[0])
                         for r in singles[1:]])
        each = np.concatenate([costs(lead)[None], each])
    else:
        each = np.stack([costs(r.average) for r in singles])
    np.testing.assert_allclose(got, each.min(axis=0), rtol=1e-12)
    assert np.all(got <= costs(singles[0].average) * (1 + 1e-12))  # never worse than the first run
    assert many.initial_take == 0
    assert many.iterations == sum(r.iterations for r in singles)
    assert many.cost_history[-1] == pytest.approx(float(got.sum()))


def test_starts_from_the_command_line_and_metrics(tmp_path):
    from addon.core.options import AverageOptions

    assert AverageOptions().starts == 1  # the paper's single start stays the default
    takes = warped_takes(10, n_takes=4, n_bones=3)
    one = average_takes(list(takes), iterations=8)
    three = average_takes(list(takes), iterations=8, starts=3)
    assert three.settings["starts"] == 3
    assert float(np.sum(three.bone_mean)) <= float(np.sum(one.bone_mean)) + 1e-12


def test_more_starts_than_takes_is_said():
    takes = warped_takes(11, n_takes=3, n_bones=2)
    r = average_takes(list(takes), iterations=4, starts=5)
    assert any(w.startswith("starts: 5 asked for, but there are only 3 takes") for w in r.warnings), r.warnings
    assert not any(w.startswith("starts:") for w in average_takes(list(takes), iterations=4, starts=3).warnings)
