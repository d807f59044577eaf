"""Tests of the batched DTW (addon/core/dtw.py) against a plain double loop."""

import tracemalloc

import numpy as np
import pytest

from addon.core import dtw as D
from addon.core import dtw_diagonals as N
from addon.core.dtw import Cancelled, dtw, normalized_distance


def random_quats(rng, *shape):
    q = rng.normal(size=shape + (4,))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def local_costs_loop(x, y, cost):
    """C[i, j] = sum over channels of 1 - |x_i . y_j| (abs) or 1 - x_i . y_j (dot)."""
    n_x, n_y = x.shape[0], y.shape[0]
    c = np.zeros((n_x, n_y))
    for i in range(n_x):
        for j in range(n_y):
            for b in range(x.shape[1]):
                d = float(np.dot(x[i, b], y[j, b]))
                c[i, j] += 1.0 - (abs(d) if cost == "abs" else d)
    return c


def in_band(i, j, n_x, n_y, radius):
    """Sakoe-Chiba band around the straight line from (0, 0) to (n_x - 1, n_y - 1)."""
    if radius is None:
        return True
    centre = i * (n_y - 1) / max(n_x - 1, 1)
    return abs(j - centre) <= radius + 1e-9


def dtw_loop(x, y, cost="abs", radius=None):
    """Textbook DTW: x (L, B, 4), y (T, B, 4); returns the accumulated cost D[L-1, T-1] and C."""
    c = local_costs_loop(x, y, cost)
    n_x, n_y = c.shape
    acc = np.full((n_x + 1, n_y + 1), np.inf)
    acc[0, 0] = 0.0
    for i in range(n_x):
        for j in range(n_y):
            if not in_band(i, j, n_x, n_y, radius):
                continue
            acc[i + 1, j + 1] = c[i, j] + min(acc[i, j], acc[i, j + 1], acc[i + 1, j])
    return acc[n_x, n_y], c


# (L, T, channels): L != T both ways, 1-frame sequences, one and several channels
SHAPES = [(1, 1, 1), (1, 6, 1), (6, 1, 2), (2, 2, 1), (5, 9, 3), (12, 7, 1), (9, 23, 2),
          (17, 17, 4), (30, 11, 1)]
BANDS = [None, 0.1, 0.3, 0.7]


@pytest.mark.parametrize("cost", ["abs", "dot"])
@pytest.mark.parametrize("band", BANDS)
@pytest.mark.parametrize("shape", SHAPES)
def test_dtw_equals_double_loop(shape, band, cost):
    n_x, n_y, n_b = shape
    rng = np.random.default_rng(hash((shape, band, cost)) % 2**32)
    n_p = 3
    x = random_quats(rng, n_p, n_x, n_b)
    y = random_quats(rng, n_p, n_y, n_b)
    res = dtw(x, y, cost=cost, band=band)
    radius = D.band_radius(n_x, n_y, band)
    paths = res.paths()
    assert res.cost.shape == (n_p,)
    for p in range(n_p):
        ref, c = dtw_loop(x[p], y[p], cost, radius)
        assert np.isfinite(ref), "the band must always leave a path"
        assert abs(res.cost[p] - ref) <= 1e-9
        path = paths[p]
        assert path.dtype.kind == "i"
        assert tuple(path[0]) == (0, 0)
        assert tuple(path[-1]) == (n_x - 1, n_y - 1)
        steps = {tuple(s) for s in np.diff(path, axis=0)}
        assert steps <= {(1, 0), (0, 1), (1, 1)}, steps
        assert len(path) == len({tuple(s) for s in path})
        assert all(in_band(i, j, n_x, n_y, radius) for i, j in path)
        # the local costs along the path add up to the accumulated cost
        assert abs(c[path[:, 0], path[:, 1]].sum() - res.cost[p]) <= 1e-9
    # without paths: the same costs
    res2 = dtw(x, y, cost=cost, band=band, return_paths=False)
    np.testing.assert_array_equal(res2.cost, res.cost)
    with pytest.raises(ValueError):
        res2.paths()


@pytest.mark.parametrize("band", [0.05, 0.2, 0.5])
@pytest.mark.parametrize("n_x,n_y", [(2, 40), (40, 2), (3, 50), (10, 60), (60, 10), (1, 30), (25, 25)])
def test_band_radius_always_leaves_a_path_and_is_at_least_the_fraction(n_x, n_y, band):
    radius = D.band_radius(n_x, n_y, band)
    if radius is not None:
        assert radius >= max(1.0, band * max(n_x, n_y))
    rng = np.random.default_rng(n_x * 100 + n_y)
    x = random_quats(rng, n_x, 1)
    y = random_quats(rng, n_y, 1)
    ref, _ = dtw_loop(x, y, "abs", radius)
    assert np.isfinite(ref)
    res = dtw(x[None], y[None], band=band)
    assert abs(res.cost[0] - ref) <= 1e-9


def test_band_narrows_the_search():
    # a band can only raise the cost; a tight band on a warped copy raises it strictly
    rng = np.random.default_rng(5)
    n = 60
    base = random_quats(rng, n, 1)
    warped = base[np.minimum(np.arange(n) + 12, n - 1)]
    free = dtw(base[None], warped[None]).cost[0]
    banded = dtw(base[None], warped[None], band=0.05).cost[0]
    assert banded > free + 1e-6
    assert abs(dtw(base[None], warped[None], band=1.0).cost[0] - free) <= 1e-12


def test_abs_cost_is_sign_invariant_and_dot_is_not():
    rng = np.random.default_rng(1)
    x = random_quats(rng, 2, 15, 3)
    y = random_quats(rng, 2, 11, 3)
    flips = np.where(rng.random((2, 11, 3)) < 0.5, -1.0, 1.0)[..., None]
    a = dtw(x, y, cost="abs").cost
    b = dtw(x, y * flips, cost="abs").cost
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
    d1 = dtw(x, y, cost="dot").cost
    d2 = dtw(x, y * flips, cost="dot").cost
    assert np.all(np.abs(d1 - d2) > 1e-6)
    # identical sequences cost nothing with either cost
    assert np.all(np.abs(dtw(x, x, cost="dot").cost) <= 1e-12)


@pytest.mark.parametrize("return_paths", [True, False])
def test_chunking_gives_identical_results(return_paths):
    rng = np.random.default_rng(2)
    x = random_quats(rng, 11, 14, 2)
    y = random_quats(rng, 11, 19, 2)
    whole = dtw(x, y, return_paths=return_paths)
    for chunk in (1, 14 * 32 * 9 * 3, 14 * 32 * 9 * 4 + 5):  # 1 problem, 3 and 4 problems a chunk
        part = dtw(x, y, return_paths=return_paths, chunk_bytes=chunk)
        np.testing.assert_allclose(part.cost, whole.cost, rtol=0, atol=1e-12)
        if return_paths:
            np.testing.assert_array_equal(part.path_i, whole.path_i)
            np.testing.assert_array_equal(part.path_j, whole.path_j)
            np.testing.assert_array_equal(part.path_valid, whole.path_valid)


def test_pairs_match_paths():
    rng = np.random.default_rng(3)
    res = dtw(random_quats(rng, 4, 9, 1), random_quats(rng, 4, 13, 1))
    p, i, j = res.pairs()
    paths = res.paths()
    for k in range(4):
        got = sorted(zip(i[p == k].tolist(), j[p == k].tolist()))
        assert got == sorted(map(tuple, paths[k].tolist()))


def test_identical_sequences_align_on_the_diagonal():
    rng = np.random.default_rng(4)
    x = random_quats(rng, 1, 25, 2)
    res = dtw(x, x)
    path = res.paths()[0]
    np.testing.assert_array_equal(path, np.stack([np.arange(25), np.arange(25)], axis=1))


def test_should_stop_raises_cancelled():
    rng = np.random.default_rng(6)
    x = random_quats(rng, 3, 40, 1)
    y = random_quats(rng, 3, 40, 1)
    with pytest.raises(Cancelled):
        dtw(x, y, should_stop=lambda: True)
    # polled during the run too, not only before it (the numpy backend polls between row
    # blocks; the numba backend between its calls, see test_dtw_backends.py)
    calls = []

    def stop_later():
        calls.append(1)
        return len(calls) > 3

    with pytest.raises(Cancelled):
        dtw(x, y, should_stop=stop_later, backend="numpy")
    assert len(calls) == 4
    # a callback that never asks to stop changes nothing
    np.testing.assert_array_equal(dtw(x, y, should_stop=lambda: False).cost, dtw(x, y).cost)


def test_normalized_distance_divides_by_both_lengths():
    np.testing.assert_allclose(normalized_distance(np.array([3.0, 6.0]), 10, np.array([20, 50])),
                               [0.1, 0.1])


def test_bad_inputs():
    rng = np.random.default_rng(7)
    x = random_quats(rng, 2, 5, 1)
    with pytest.raises(ValueError):
        dtw(x, random_quats(rng, 3, 5, 1))  # problem counts differ
    with pytest.raises(ValueError):
        dtw(x, random_quats(rng, 2, 5, 2))  # channel counts differ
    with pytest.raises(ValueError):
        dtw(x, x, cost="euclid")
    with pytest.raises(ValueError):
        dtw(x, x, band=0.0)
    with pytest.raises(ValueError):
        dtw(x, np.zeros((2, 0, 1, 4)))


def test_steps_are_stored_as_int8():
    # white-box: the step codes of a chunk are one byte per skewed cell
    rng = np.random.default_rng(8)
    n_p, n_x, n_y = 3, 20, 31
    x = random_quats(rng, n_p, n_x, 1)
    y = random_quats(rng, n_p, n_y, 1)
    lo_d, hi_d = N.diagonal_ranges(np.zeros(n_x, np.int64), np.full(n_x, n_y - 1, np.int64), n_y)
    _, steps = N.accumulate(x, y, True, lo_d, hi_d, True, None)
    assert steps.dtype == np.int8
    assert steps.nbytes == n_p * n_x * (n_x + n_y - 1)


def _peak(fn):
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


@pytest.mark.parametrize("return_paths", [True, False])
def test_memory_does_not_grow_with_the_number_of_problems(return_paths):
    """With a chunk smaller than the batch, more problems only add their O(L + T) results.

    A chunk is capped by ``chunk_bytes``; here it is worth 8 problems' int8 steps (L x (L+T-1)
    bytes each), so 16 and 64 problems both run in full chunks. The only memory that may grow
    with the batch is what is returned: the cost (8 bytes) and, with paths, i and j (int32) and a
    validity flag (bool) per step of the longest possible path (L + T - 1 steps): 9 bytes a step.
    A 64 KiB allowance covers allocator noise. Without chunking, 48 more problems would add
    48 x 44.9 KB = 2.2 MB of steps (and more of costs), far above the allowance. At the issue's
    scale (10 takes x 19 bones x 4000 frames = 190 problems, default chunk) the growing part is
    190 x 7999 x 9 B = 14 MB, so the total stays one chunk plus the cost blocks: inside 2 GB.
    """
    rng = np.random.default_rng(9)
    n = 150
    n_d = 2 * n - 1
    chunk = 8 * n * n_d
    x = random_quats(rng, 64, n, 1)
    y = random_quats(rng, 64, n, 1)
    # the numpy backend's chunks (the numba kernels' memory is outside tracemalloc's view)
    small = _peak(lambda: dtw(x[:16], y[:16], chunk_bytes=chunk, return_paths=return_paths, backend="numpy"))
    large = _peak(lambda: dtw(x, y, chunk_bytes=chunk, return_paths=return_paths, backend="numpy"))
    per_problem = 8 + (9 * n_d if return_paths else 0)
    allowance = 48 * per_problem + 64 * 1024
    assert large - small <= allowance, (
        f"48 more problems added {(large - small) / 1e6:.2f} MB > {allowance / 1e6:.2f} MB")
