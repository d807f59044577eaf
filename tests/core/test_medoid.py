"""The medoid start (addon/core/medoid.py): the early-stopping search picks the take the full
pairwise matrix picks, with either backend."""

import sys
import warnings

import numpy as np
import pytest

from addon.core import dtw as D
from addon.core import medoid as M
from addon.core.dtw import Cancelled
from addon.core.engine import Engine
from tests.data_paths import karate_dir, require

STATUS = D.backend_status()


@pytest.fixture
def numba_backend():
    require("NUMBA", STATUS["available"], f"numba does not import here: {STATUS['reason']}")


def random_quats(rng, *shape):
    q = rng.normal(size=shape + (4,))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def full_argmin(takes, backend, **kw):
    return int(np.argmin(M.pairwise_costs(takes, backend=backend, **kw).sum(axis=1)))


def test_search_picks_the_full_matrix_choice(numba_backend):
    rng = np.random.default_rng(1)
    for trial in range(30):
        n_k, n_t, n_b = int(rng.integers(3, 9)), int(rng.integers(3, 25)), int(rng.integers(1, 4))
        takes = random_quats(rng, n_k, n_t, n_b)
        if trial % 3 == 0:
            takes[-1] = takes[0]  # an exact duplicate: two equal totals, the first one wins
        for mode in ("per-bone", "whole-body"):
            for cost, band in (("abs", None), ("dot", 0.3)):
                kw = dict(mode=mode, cost=cost, band=band)
                want = full_argmin(takes, "numpy", **kw)
                assert full_argmin(takes, "numba", **kw) == want
                assert M.medoid(takes, backend="numba", **kw) == want
                assert M.medoid(takes, backend="numpy", **kw) == want
                assert M.initial_take(takes, "medoid", backend="numba", threads=1, **kw) == want


def test_far_takes_are_skipped_and_the_choice_is_unchanged(numba_backend, monkeypatch):
    """Five takes of one motion and four unrelated ones: pairs among the unrelated takes cannot
    matter once a good take's total is known, and are skipped or abandoned."""
    monkeypatch.setattr(M, "SEARCH_BATCH_CELLS", 1.0)  # batches of 64 problems: 21 pairs of 3 bones
    rng = np.random.default_rng(2)
    n_t = 40
    t = np.linspace(0, 1, n_t)[:, None]
    base = np.concatenate([np.cos(2 * t), np.sin(2 * t), 0.3 * np.cos(5 * t), 0.2 * np.sin(3 * t)], axis=1)
    close = []
    for k in range(5):
        q = base[np.clip(np.arange(n_t) + k - 2, 0, n_t - 1)] + rng.normal(scale=0.02, size=(n_t, 4))
        close.append(q / np.linalg.norm(q, axis=1, keepdims=True))
    far = random_quats(rng, 4, n_t)
    takes = np.concatenate([np.stack(close), far])[:, :, None, :].repeat(3, axis=2)
    takes = takes[[5, 0, 6, 1, 7, 2, 8, 3, 4]]  # far and close takes mixed
    stats = {}
    got = M.medoid(takes, backend="numba", stats=stats)
    assert got == full_argmin(takes, "numpy")
    assert got in (1, 3, 5, 7, 8)
    assert stats["pairs"] == 36
    assert stats["skipped"] + stats["abandoned"] >= 3, stats
    assert stats["computed"] + stats["skipped"] == stats["pairs"]


def test_pairwise_costs_agree_between_backends(numba_backend):
    rng = np.random.default_rng(3)
    takes = random_quats(rng, 6, 30, 4)
    for mode in ("per-bone", "whole-body"):
        a = M.pairwise_costs(takes, mode=mode, backend="numpy")
        b = M.pairwise_costs(takes, mode=mode, backend="numba", threads=2)
        np.testing.assert_allclose(b, a, rtol=1e-9)
        np.testing.assert_array_equal(a, a.T)
        assert np.all(np.diag(a) == 0)


@pytest.mark.parametrize("backend", ["numpy", "auto"])
def test_pairs_in_small_groups_give_the_same_matrix(backend):
    """Long takes: the pairs' frame copies go in groups of at most half the chunk memory."""
    rng = np.random.default_rng(7)
    takes = random_quats(rng, 5, 20, 3)
    for mode in ("per-bone", "whole-body"):
        whole = M.pairwise_costs(takes, mode=mode, engine=Engine(backend=backend))
        one_by_one = M.pairwise_costs(takes, mode=mode, engine=Engine(backend=backend, chunk_bytes=1))
        if Engine(backend=backend).name() == "numba":
            np.testing.assert_array_equal(one_by_one, whole)  # every problem on its own
        else:  # numpy's einsum may round differently for other batch shapes
            np.testing.assert_allclose(one_by_one, whole, rtol=1e-13)
        assert M.medoid(takes, mode=mode, engine=Engine(backend=backend, chunk_bytes=1)) == \
            int(np.argmin(whole.sum(axis=1)))


def test_start_band_is_used_for_the_start_only():
    rng = np.random.default_rng(4)
    takes = random_quats(rng, 7, 30, 2)
    banded = full_argmin(takes, "numpy", band=0.1)
    assert M.initial_take(takes, "medoid", start_band=0.1) == banded
    assert M.initial_take(takes, "medoid", band=0.1) == banded
    assert M.initial_take(takes, "medoid") == full_argmin(takes, "numpy")


def test_engine_settings_and_cancel():
    rng = np.random.default_rng(5)
    takes = random_quats(rng, 5, 12, 2)
    want = full_argmin(takes, "numpy")
    assert M.medoid(takes, engine=Engine(backend="numpy", threads=1)) == want
    assert M.initial_take(takes, engine=Engine(backend="numpy"), threads=2) == want
    for backend in ("numpy", "auto"):
        with pytest.raises(Cancelled):
            M.medoid(takes, engine=Engine(backend=backend, should_stop=lambda: True))
    with pytest.raises(ValueError, match="unknown mode"):
        M.medoid(takes, mode="per-joint")
    assert M.medoid(takes[:2]) == 0 and M.medoid(takes[:1]) == 0


def test_without_numba_the_medoid_uses_numpy(monkeypatch):
    rng = np.random.default_rng(6)
    takes = random_quats(rng, 6, 15, 2)
    want = full_argmin(takes, "numpy")
    monkeypatch.setitem(sys.modules, "numba", None)
    monkeypatch.delitem(sys.modules, "addon.core.dtw_kernels", raising=False)
    monkeypatch.setattr("addon.core.dtw_backends._kernel_state", {})
    assert Engine().name() == "numpy"
    assert M.medoid(takes) == want
    with pytest.raises(ValueError, match="backend: numba is not available"):
        M.medoid(takes, backend="numba")


@pytest.mark.parametrize("folder", ["ShoriunRiu_1/mae_geri_right", "ShoriunRiu_2/age_uke_right"])
def test_karate_medoid_is_the_full_matrix_choice(numba_backend, folder):
    from addon.core.bvh import read_bvh
    from addon.core.resample import resample_nearest
    from addon.core.rotations import make_continuous
    from addon.core.takes import take_from_bvh

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # every karate file says "Frame Time: 0.0"
        takes = [make_continuous(take_from_bvh(read_bvh(p)).quats, axis=0)
                 for p in sorted((karate_dir() / folder).glob("*.bvh"))]
    n = max(len(t) for t in takes)
    takes = np.stack([resample_nearest(t, n) for t in takes])
    for mode in ("per-bone", "whole-body"):
        want = full_argmin(takes, "numpy", mode=mode)
        assert M.medoid(takes, mode=mode, backend="numba") == want


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_candidates_are_exact_among_themselves(backend):
    if backend == "numba":
        require("NUMBA", STATUS["available"], f"numba does not import here: {STATUS['reason']}")
    rng = np.random.default_rng(8)
    for trial in range(10):
        takes = random_quats(rng, int(rng.integers(4, 9)), int(rng.integers(5, 20)), 2)
        totals = M.pairwise_costs(takes, backend="numpy").sum(axis=1)
        cand = rng.permutation(len(takes))[:3]
        stats = {}
        got = M.medoid(takes, backend=backend, candidates=cand, stats=stats)
        assert got in cand
        assert totals[got] == pytest.approx(totals[cand].min(), rel=1e-12)
        assert stats["computed"] <= 3 * (len(takes) - 1)  # the pairs of two others are never aligned


def test_the_shortlist_ranks_on_shortened_takes():
    rng = np.random.default_rng(9)
    takes = random_quats(rng, 6, 30, 2)
    want = np.argsort(M.pairwise_costs(takes[:, ::3], backend="numpy").sum(axis=1), kind="stable")[:2]
    np.testing.assert_array_equal(M.shortlist(takes, 2, 3, engine=Engine("numpy")), want)


def test_many_or_long_takes_start_from_the_shortlist(monkeypatch):
    rng = np.random.default_rng(10)
    takes = random_quats(rng, 6, 40, 2)
    seen = {}
    real = M.medoid

    def spy(*args, **kw):
        seen["candidates"] = kw.get("candidates")
        return real(*args, **kw)
    monkeypatch.setattr(M, "medoid", spy)
    M.initial_take(takes, engine=Engine("numpy"))
    assert seen["candidates"] is None  # few short takes: the exact medoid
    monkeypatch.setattr(M, "START_FRAMES", 20)
    monkeypatch.setattr(M, "SHORT_FRAMES", 10)
    got = M.initial_take(takes, engine=Engine("numpy"))
    np.testing.assert_array_equal(seen["candidates"], M.shortlist(takes, M.START_CANDIDATES, 4,
                                                                   engine=Engine("numpy")))
    assert got in seen["candidates"]


def test_karate_groups_start_from_the_same_take_with_the_shortlist():
    # the cheaper start (ranked on takes shortened to every 4th frame, exact among the
    # START_CANDIDATES closest) picks the full search's take on every karate group
    groups = sorted(f"{p.name}/{a.name}" for p in karate_dir().iterdir() if p.is_dir()
                    for a in p.iterdir() if a.is_dir())
    assert len(groups) == 24
    from tests.data_paths import karate_takes

    for group in groups:
        takes, _lengths = karate_takes(group)
        cand = M.shortlist(takes, M.START_CANDIDATES, 4)
        assert M.medoid(takes, candidates=cand) == M.medoid(takes), group
