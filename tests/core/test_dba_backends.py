"""The compiled DBA update (addon/core/dba_kernels.py) against the numpy update.

The numpy update (outer products gathered along the paths, bincount, batched eigh) is the
reference. The compiled one sums the same products in the same order and solves the 4 x 4
eigenproblems with Jacobi rotations: the averages agree to rounding (1e-12 where the largest
eigenvalue is well separated), the sign rules are the same, and whole DBA runs on both backends
give the same costs and averages. numba tests skip when numba does not import, or fail with
AVERAGE_ACTIONS_REQUIRE_NUMBA=1.
"""

import numpy as np
import pytest

from addon.core import dtw as D
from addon.core.dba import _Updater, align, dba
from addon.core.engine import Engine
from addon.core.markley import average_from_matrices, markley_mean
from tests.data_paths import karate_takes, require

STATUS = D.backend_status()
NUMBA, NUMPY = Engine("numba"), Engine("numpy")


@pytest.fixture
def kernels():
    require("NUMBA", STATUS["available"], f"numba does not import here: {STATUS['reason']}")
    return D.update_kernels()


def random_quats(rng, *shape):
    q = rng.normal(size=shape + (4,))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def clustered_takes(rng, n_k, n_t, n_b, spread=0.3):
    """Takes near one smooth motion: the averages' eigenvalue gaps are wide, as in real data."""
    centre = random_quats(rng, 1, n_b)
    steps = random_quats(rng, n_t, n_b) * 0.05 + np.array([1.0, 0, 0, 0])
    path = centre + np.cumsum(steps, axis=0) * 0.1
    q = path[None] + rng.normal(scale=spread * 0.1, size=(n_k, n_t, n_b, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return q * np.where(q[..., :1] < 0, -1.0, 1.0)


def dominant(kernels, frames, reference, use_ref):
    """The update kernel's average of every bone's ``frames (N, K, 4)``, the K frames aligned to
    one average frame (matrix ``sum_k q q^T``; the frames need not be unit)."""
    n, k = frames.shape[:2]
    step = np.zeros((1, n * k), np.int32)
    out = np.empty((1, n, 4))
    kernels.update_kernel(np.ascontiguousarray(frames.transpose(1, 0, 2)[:, None]), step, step,
                          np.ones((1, n * k), bool), 1, True, False, np.asarray(reference)[None], use_ref, out)
    return out[0]


def test_jacobi_eigenvector_equals_eigh(kernels):
    rng = np.random.default_rng(3)
    q = random_quats(rng, 500, 12) * np.sqrt(rng.uniform(0.1, 2.0, size=(500, 12, 1)))  # weights
    # make the dominant eigenvalue clearly separated for half of them (real averages are)
    q = np.concatenate([q, np.sqrt(5.0) * q[:, :1] * (np.arange(500) < 250)[:, None, None]], axis=1)
    m = np.einsum("nka,nkb->nab", q, q)
    ref = rng.normal(size=(500, 4))
    for use_ref in (True, False):
        out = dominant(kernels, q, ref, use_ref)
        expect = average_from_matrices(m, reference=ref if use_ref else None)
        vals = np.linalg.eigvalsh(m)
        gap = (vals[:, -1] - vals[:, -2]) / vals[:, -1]
        well = gap > 1e-3
        assert well.sum() > 300
        np.testing.assert_allclose(out[well], expect[well], atol=1e-11)
        # every result is a unit eigenvector of the largest eigenvalue, even with small gaps
        np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1.0, atol=1e-14)
        rayleigh = np.einsum("na,nab,nb->n", out, m, out)
        np.testing.assert_allclose(rayleigh, vals[:, -1], rtol=1e-12)


def test_sign_rules(kernels):
    rng = np.random.default_rng(4)
    q = random_quats(rng, 200, 6)
    out = dominant(kernels, q, q[:, 0], False)
    lead = out[np.arange(200), np.argmax(np.abs(out) > 1e-12, axis=1)]
    assert np.all(lead > 0)  # w > 0, or the first significant component
    ref = -out.copy()
    out = dominant(kernels, q, ref, True)
    assert np.all(np.sum(out * ref, axis=1) >= 0)
    # a degenerate matrix (one quaternion with w = 0): the first significant component decides
    out = dominant(kernels, np.array([[[0.0, -0.6, 0.8, 0.0]]]), np.zeros((1, 4)), False)
    np.testing.assert_allclose(out[0], [0.0, 0.6, -0.8, 0.0], atol=1e-15)


@pytest.mark.parametrize("mode", ["per-bone", "whole-body"])
@pytest.mark.parametrize("weighting", ["per-pair", "per-take"])
@pytest.mark.parametrize("band", [None, 0.2])
def test_update_equals_numpy(kernels, mode, weighting, band):
    rng = np.random.default_rng(5)
    takes = clustered_takes(rng, 7, 45, 6)
    average = takes[2]
    al = align(average, takes, mode=mode, band=band, engine=NUMBA)
    ref_al = align(average, takes, mode=mode, band=band, engine=NUMPY)
    np.testing.assert_array_equal(al.paths.path_i, ref_al.paths.path_i)
    got = _Updater(takes, weighting=weighting, engine=NUMBA).average(al, 45, reference=average)
    expect = _Updater(takes, weighting=weighting, engine=NUMPY).average(ref_al, 45, reference=average)
    np.testing.assert_allclose(got, expect, atol=1e-12)
    assert np.all(np.sum(got * average, axis=-1) >= 0)


def test_update_is_markleys_mean_along_the_paths(kernels):
    """Independent of the numpy update: frame i of bone b is the Markley mean of the take frames
    its paths align to it."""
    rng = np.random.default_rng(6)
    takes = clustered_takes(rng, 4, 20, 3)
    al = align(takes[0], takes, mode="per-bone", engine=NUMBA)
    got = _Updater(takes, engine=NUMBA).average(al, 20, reference=takes[0])
    for b in range(3):
        for i in (0, 7, 19):
            sel = (al.bone == b) & (al.i == i)
            frames = takes[al.take[sel], al.j[sel], b]
            np.testing.assert_allclose(got[i, b], markley_mean(frames, axis=0, reference=takes[0][i, b]),
                                       atol=1e-12)


def test_threads_do_not_change_the_update(kernels):
    rng = np.random.default_rng(7)
    takes = clustered_takes(rng, 5, 60, 9)
    al = align(takes[0], takes, mode="per-bone", engine=NUMBA)
    one = _Updater(takes, engine=Engine("numba", threads=1)).average(al, 60, reference=takes[0])
    two = _Updater(takes, engine=Engine("numba", threads=2)).average(al, 60, reference=takes[0])
    np.testing.assert_array_equal(one, two)


@pytest.mark.parametrize("mode", ["per-bone", "whole-body"])
@pytest.mark.parametrize("weighting", ["per-pair", "per-take"])
def test_whole_dba_runs_agree_on_karate(kernels, mode, weighting):
    takes, _ = karate_takes(n_takes=6)
    kw = dict(mode=mode, weighting=weighting, iterations=15, tolerance=0, init="first")
    got = dba(takes, engine=NUMBA, **kw)
    expect = dba(takes, engine=NUMPY, **kw)
    np.testing.assert_allclose(got.cost_history, expect.cost_history, rtol=1e-9)
    np.testing.assert_allclose(got.average, expect.average, atol=1e-9)
    assert got.best_iteration == expect.best_iteration


def test_unchanged_bones_reuse_last_rounds_alignment():
    """Bones whose average did not change keep last round's paths: the alignment equals a full
    one, bit for bit (both backends)."""
    rng = np.random.default_rng(8)
    takes = clustered_takes(rng, 5, 30, 6)
    for engine in ([NUMPY, NUMBA] if STATUS["available"] else [NUMPY]):
        old = align(takes[0], takes, engine=engine)
        new_average = takes[0].copy()
        new_average[:, [1, 4]] = takes[1][:, [1, 4]]
        unchanged = np.all(new_average == takes[0], axis=(0, 2))
        assert unchanged.tolist() == [True, False, True, True, False, True]
        got = align(new_average, takes, engine=engine, previous=old, unchanged=unchanged)
        full = align(new_average, takes, engine=engine)
        np.testing.assert_array_equal(got.cost, full.cost)
        assert got.total == full.total
        for a in ("path_i", "path_j", "path_valid", "cost"):
            np.testing.assert_array_equal(getattr(got.paths, a), getattr(full.paths, a))


def test_bounded_dba_equals_unbounded(kernels, monkeypatch):
    """The DBA loop's bounds (last round's paths) change no cost of any round; reusing the
    alignment of bones their update moved by rounding only changes costs by rounding."""
    import addon.core.dba as dba_module

    takes, _ = karate_takes(n_takes=6)
    kw = dict(iterations=25, tolerance=0, init="first")
    bounded = dba(takes, engine=NUMBA, **kw)
    monkeypatch.setattr(dba_module, "_bounds", lambda *a, **k: None)
    unbounded = dba(takes, engine=NUMBA, **kw)
    assert bounded.cost_history == unbounded.cost_history
    np.testing.assert_array_equal(bounded.average, unbounded.average)
    monkeypatch.setattr(dba_module, "_align_changed", lambda average, takes, unchanged, cost, band, engine, previous:
                        align(average, takes, cost=cost, band=band, engine=engine))
    plain = dba(takes, engine=NUMBA, **kw)
    np.testing.assert_allclose(plain.cost_history, bounded.cost_history, rtol=1e-12)
    np.testing.assert_allclose(plain.average, bounded.average, atol=1e-12)
