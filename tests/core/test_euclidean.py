"""The Euclidean DBA (addon/core/euclidean.py): tslearn's rounds on the alignment engine, and the
automatic starts' run from its barycenter."""

import warnings

import numpy as np

from addon.core import dba as DBA
from addon.core import dtw as D
from addon.core.engine import Engine
from addon.core.euclidean import euclidean_dba
from tests.core.test_dba import warped_takes
from tests.data_paths import import_or_require, require

PLAIN = dict(schedule="plain", tolerance=0.0, iterations=40, levels=1, settle=False, step=1.0)


def tslearn_barycenter(series, rounds):
    """tslearn's DBA of ``series`` ``(K, T, d)`` from its first series, normalized per 4 features."""
    barycenters = import_or_require("tslearn.barycenters", "TSLEARN")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        bary = barycenters.dtw_barycenter_averaging(series, init_barycenter=series[0].copy(), max_iter=rounds,
                                                    tol=-1)
    bary = bary.reshape(len(bary), -1, 4)
    return bary / np.linalg.norm(bary, axis=-1, keepdims=True)


def test_per_bone_rounds_are_tslearns_dba_of_every_bone():
    takes = warped_takes(11, n_takes=5, n_bones=3, lengths=(40, 50), noise_deg=4.0)
    ours, cells = euclidean_dba(takes, takes[0], 6)
    n_k, n_l, n_b = takes.shape[:3]
    assert cells == 6 * n_k * n_l * n_l * n_b
    for b in range(n_b):
        theirs = tslearn_barycenter(np.ascontiguousarray(takes[:, :, b]), 6)[:, 0]
        np.testing.assert_allclose(ours[:, b], theirs, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(ours, axis=-1), 1.0, atol=1e-12)


def test_whole_body_rounds_are_tslearns_dba_of_all_bones_as_one_series():
    takes = warped_takes(12, n_takes=4, n_bones=3, lengths=(40, 50), noise_deg=4.0)
    ours, _ = euclidean_dba(takes, takes[0], 5, mode="whole-body")
    theirs = tslearn_barycenter(takes.reshape(*takes.shape[:2], -1), 5)
    np.testing.assert_allclose(ours, theirs, atol=1e-9)


def test_rounds_move_the_start_and_zero_rounds_keep_it():
    takes = warped_takes(13, n_takes=4, n_bones=2, noise_deg=4.0)
    same, cells = euclidean_dba(takes, takes[1], 0)
    np.testing.assert_allclose(same, takes[1], rtol=0, atol=1e-15)
    assert cells == 0
    moved, _ = euclidean_dba(takes, takes[1], 3)
    assert np.abs(moved - takes[1]).max() > 1e-3


def test_every_backend_and_thread_count_gives_the_same_barycenter():
    status = D.backend_status()
    if not status["available"]:
        require("NUMBA", False, f"numba does not import here: {status['reason']}")
    takes = warped_takes(14, n_takes=6, n_bones=3, lengths=(50, 60), noise_deg=3.0)
    for mode in ("per-bone", "whole-body"):
        runs = [euclidean_dba(takes, takes[0], 8, mode=mode, engine=e)[0]
                for e in (Engine("numpy"), Engine("numba", threads=1), Engine("numba", threads=2))]
        for r in runs[1:]:
            np.testing.assert_allclose(r, runs[0], atol=1e-12)


def test_automatic_starts_run_second_from_the_first_starts_euclidean_barycenter(monkeypatch):
    takes = warped_takes(15, n_takes=6, lengths=(50, 60), noise_deg=2.0)
    seen, messages = [], []
    real = DBA.euclidean_dba

    def spy(t, average, rounds, **kw):
        seen.append((average.copy(), rounds, kw["mode"]))
        return real(t, average, rounds, **kw)

    monkeypatch.setattr(DBA, "euclidean_dba", spy)
    first = DBA.dba(takes, **PLAIN, init="first")
    auto = DBA.dba(takes, **dict(PLAIN, init="first", starts=None),
                   progress=lambda e: messages.append(e.message))
    assert len(seen) == 1  # auto only, once
    start, rounds, mode = seen[0]
    np.testing.assert_array_equal(start, takes[0])
    assert rounds == DBA.EUCLIDEAN_ROUNDS and mode == "per-bone"
    assert any(m.startswith("run 2: Euclidean barycenter") for m in messages)
    assert any(m.startswith("run 2 (plain)") for m in messages)
    # its rounds are counted in the work, within the budget
    assert first.cells < auto.cells <= (1.0 + DBA.AverageOptions().budget) * first.cells
    fixed = DBA.dba(takes, **dict(PLAIN, init="first", starts=3))
    assert len(seen) == 1 and fixed.iterations > first.iterations  # a fixed number of starts has no such run


def test_a_budget_too_small_for_the_euclidean_run_leaves_it_out_not_the_other_starts(monkeypatch):
    takes = warped_takes(16, n_takes=4, lengths=(40, 50), noise_deg=2.0)
    calls = []
    monkeypatch.setattr(DBA, "euclidean_dba", lambda *a, **k: calls.append(1))
    first = DBA.dba(takes, **PLAIN)
    # a budget of fewer rounds than the Euclidean ones: a start from another take still runs
    budget = (DBA.EUCLIDEAN_ROUNDS / 2) * np.prod(takes.shape[:3]) * takes.shape[1] / first.cells
    auto = DBA.dba(takes, **dict(PLAIN, starts=None, budget=budget))
    assert not calls and auto.runs > 1 and first.cells < auto.cells <= (1 + budget) * first.cells
    monkeypatch.undo()
    # runs of no more rounds than the Euclidean ones: those do not count in the rounds, only in the work
    few = DBA.dba(takes, **dict(PLAIN, starts=None, iterations=DBA.EUCLIDEAN_ROUNDS))
    assert few.runs > 2  # the Euclidean run and starts from takes
    # a budget that fits nothing: the first run alone
    alone = DBA.dba(takes, **dict(PLAIN, starts=None, budget=1e-6))
    assert alone.runs == 1 and alone.cells == first.cells
    np.testing.assert_array_equal(alone.average, first.average)


def test_an_automatic_start_that_fits_no_further_run_says_so():
    from addon.core import average_takes

    takes = warped_takes(17, n_takes=3, lengths=(40, 50), noise_deg=2.0)
    r = average_takes(list(takes), starts="auto", budget=1e-6, window=0)
    assert any("fits no further run" in w and "1e-06" in w for w in r.warnings), r.warnings
    assert r.settings["runs"] == 1 and average_takes(list(takes), window=0, starts=2).settings["runs"] == 2
    assert not any("fits no further run" in w for w in average_takes(list(takes), starts="auto", window=0).warnings)
