"""schedule="best": plain and coarse-to-fine DBA from the same start, every bone keeping the
lower cost, so no bone ends worse than with either schedule alone."""
import numpy as np
import pytest

from addon.core import average_takes, dba as DBA
from addon.core.engine import Engine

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
