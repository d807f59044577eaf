"""The compiled (numba) DTW backend against the numpy one and a textbook double loop.

Both backends must give the same costs (to 1e-9 relative) and the same warping paths with the
same tie-breaking; where the inputs have exact ties (repeated frames) the two paths may differ,
and then both must be optimal. numba tests skip when numba does not import, or fail with
AVERAGE_ACTIONS_REQUIRE_NUMBA=1.
"""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from addon.core import dtw as D
from addon.core import dtw_backends as B
from addon.core import dtw_diagonals as N
from addon.core.dtw import Cancelled, dtw
from tests.data_paths import karate_takes, require

REPO = Path(__file__).resolve().parents[2]
STATUS = D.backend_status()


@pytest.fixture
def numba_backend():
    require("NUMBA", STATUS["available"], f"numba does not import here: {STATUS['reason']}")
    return "numba"


def random_quats(rng, *shape):
    q = rng.normal(size=shape + (4,))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def cost_matrix(x, y, cost):
    """C[i, j] = sum over channels of 1 - |x_i . y_j| (abs) or 1 - x_i . y_j (dot)."""
    d = np.einsum("ibc,jbc->ijb", x, y)
    if cost == "abs":
        d = np.abs(d)
    return (1.0 - d).sum(axis=2)


def dtw_loop(c, radius=None):
    """Textbook accumulated cost D[L-1, T-1] of a local cost matrix, inside the band."""
    n_x, n_y = c.shape
    acc = np.full((n_x + 1, n_y + 1), np.inf)
    acc[0, 0] = 0.0
    for i in range(n_x):
        centre = i * (n_y - 1) / max(n_x - 1, 1)
        for j in range(n_y):
            if radius is not None and abs(j - centre) > radius + 1e-9:
                continue
            acc[i + 1, j + 1] = c[i, j] + min(acc[i, j], acc[i, j + 1], acc[i + 1, j])
    return acc[n_x, n_y]


def check_path(path, c, optimum, n_x, n_y):
    """A warping path: from (0, 0) to the end, steps (1,0) (0,1) (1,1), costing the optimum."""
    assert tuple(path[0]) == (0, 0) and tuple(path[-1]) == (n_x - 1, n_y - 1)
    steps = {tuple(s) for s in np.diff(path, axis=0)}
    assert steps <= {(1, 0), (0, 1), (1, 1)}, steps
    total = c[path[:, 0], path[:, 1]].sum()
    assert abs(total - optimum) <= 1e-9 * max(1.0, abs(optimum)), (total, optimum)


def assert_same(a, b, paths=True):
    np.testing.assert_allclose(b.cost, a.cost, rtol=1e-9, atol=1e-12)
    if paths:
        np.testing.assert_array_equal(b.path_valid, a.path_valid)
        np.testing.assert_array_equal(b.path_i, a.path_i)
        np.testing.assert_array_equal(b.path_j, a.path_j)


# (L, T, channels): L != T both ways, single frames, one and several channels
SHAPES = [(1, 1, 1), (1, 7, 1), (7, 1, 3), (2, 2, 1), (5, 9, 3), (13, 6, 1), (9, 23, 2),
          (17, 17, 4), (31, 12, 1), (40, 57, 1), (64, 50, 19)]
BANDS = [None, 0.05, 0.1, 0.3, 0.7]


@pytest.mark.parametrize("cost", ["abs", "dot"])
@pytest.mark.parametrize("band", BANDS)
@pytest.mark.parametrize("shape", SHAPES)
def test_numba_equals_numpy_on_random_problems(numba_backend, shape, band, cost):
    n_x, n_y, n_b = shape
    rng = np.random.default_rng(abs(hash((shape, band, cost))) % 2**32)
    for n_p in (1, 3, 9):  # fewer, as many and more problems than a block holds
        x = random_quats(rng, n_p, n_x, n_b)
        y = random_quats(rng, n_p, n_y, n_b)
        ref = dtw(x, y, cost=cost, band=band, backend="numpy")
        for threads in (1, 2):
            got = dtw(x, y, cost=cost, band=band, backend="numba", threads=threads)
            assert_same(ref, got)
            only = dtw(x, y, cost=cost, band=band, backend="numba", threads=threads, return_paths=False)
            assert only.path_i is None
            np.testing.assert_array_equal(only.cost, got.cost)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
@pytest.mark.parametrize("band", [None, 0.1, 0.4])
def test_both_backends_equal_the_double_loop(request, backend, band):
    if backend == "numba":
        request.getfixturevalue("numba_backend")
    rng = np.random.default_rng(11)
    for n_x, n_y, n_b in [(6, 11, 1), (23, 14, 3), (30, 30, 2)]:
        x = random_quats(rng, 4, n_x, n_b)
        y = random_quats(rng, 4, n_y, n_b)
        radius = D.band_radius(n_x, n_y, band)
        for cost in ("abs", "dot"):
            res = dtw(x, y, cost=cost, band=band, backend=backend)
            for p, path in enumerate(res.paths()):
                c = cost_matrix(x[p], y[p], cost)
                ref = dtw_loop(c, radius)
                assert abs(res.cost[p] - ref) <= 1e-9 * max(1.0, ref)
                check_path(path, c, ref, n_x, n_y)


@pytest.mark.parametrize("band", [None, 0.1])
@pytest.mark.parametrize("cost", ["abs", "dot"])
def test_numba_equals_numpy_on_karate_takes(numba_backend, cost, band):
    takes, _ = karate_takes(n_takes=4)
    n_k, n_t, n_b = takes.shape[:3]
    average = takes[0]
    per_bone = (np.ascontiguousarray(np.broadcast_to(average.transpose(1, 0, 2)[:, None], (n_b, n_k, n_t, 4))
                                     .reshape(-1, n_t, 4)),
                takes.transpose(2, 0, 1, 3).reshape(-1, n_t, 4))
    whole = (np.broadcast_to(average[None], takes.shape), takes)
    for x, y in (per_bone, whole):
        ref = dtw(x, y, cost=cost, band=band, backend="numpy")
        got = dtw(x, y, cost=cost, band=band, backend="numba")
        np.testing.assert_allclose(got.cost, ref.cost, rtol=1e-9, atol=1e-12)
        xs = x if x.ndim == 4 else x[:, :, None]
        ys = y if y.ndim == 4 else y[:, :, None]
        radius = D.band_radius(n_t, n_t, band)
        differ = [p for p, (pa, pb) in enumerate(zip(ref.paths(), got.paths()))
                  if pa.shape != pb.shape or not np.array_equal(pa, pb)]
        for p in differ[:3]:  # say whether a differing path is at least optimal
            c = cost_matrix(xs[p], ys[p], cost)
            optimum = dtw_loop(c, radius)
            check_path(ref.paths()[p], c, optimum, n_t, n_t)
            check_path(got.paths()[p], c, optimum, n_t, n_t)
        assert differ == [], f"{len(differ)} of {len(ref.cost)} paths differ (both optimal)"


def test_exact_ties_give_optimal_paths_on_both_backends(numba_backend):
    """Repeated frames and constant stretches make many cells cost exactly the same."""
    rng = np.random.default_rng(5)
    base = random_quats(rng, 6, 2)
    x = base[np.repeat(np.arange(6), 4)]          # every frame 4 times
    y = base[np.repeat(np.arange(6), [1, 5, 2, 7, 3, 2])]
    still = np.broadcast_to(base[:1], (15, 2, 4))  # one frame all along
    problems = [(x, y), (y, x), (x, x), (still, y), (y, still)]
    for cost in ("abs", "dot"):
        for band in (None, 0.3):
            for xp, yp in problems:
                n_x, n_y = len(xp), len(yp)
                c = cost_matrix(xp, yp, cost)
                optimum = dtw_loop(c, D.band_radius(n_x, n_y, band))
                for backend in ("numpy", "numba"):
                    res = dtw(xp[None], yp[None], cost=cost, band=band, backend=backend)
                    assert abs(res.cost[0] - optimum) <= 1e-9 * max(1.0, optimum)
                    check_path(res.paths()[0], c, optimum, n_x, n_y)


def test_threads_do_not_change_results(numba_backend, monkeypatch):
    monkeypatch.setattr(N, "THREAD_MIN_CELLS", 1)  # numpy's thread pool for few problems too
    rng = np.random.default_rng(2)
    x = random_quats(rng, 21, 37, 2)
    y = random_quats(rng, 21, 44, 2)
    for backend in ("numba", "numpy"):
        one = dtw(x, y, backend=backend, threads=1, band=0.2)
        for threads in (2, 3, 0):
            other = dtw(x, y, backend=backend, threads=threads, band=0.2)
            if backend == "numba":  # every problem on its own: the same floats
                np.testing.assert_array_equal(other.cost, one.cost)
            else:  # numpy's einsum may round differently for other chunk shapes
                np.testing.assert_allclose(other.cost, one.cost, rtol=1e-13)
            np.testing.assert_array_equal(other.path_i, one.path_i)
            np.testing.assert_array_equal(other.path_j, one.path_j)
            np.testing.assert_array_equal(other.path_valid, one.path_valid)


def test_numpy_thread_pool_stops_every_chunk_when_asked(monkeypatch):
    monkeypatch.setattr(N, "THREAD_MIN_CELLS", 1)
    rng = np.random.default_rng(12)
    x = random_quats(rng, 8, 40, 1)
    calls = []

    def stop_later():
        calls.append(1)
        return len(calls) > 3

    with pytest.raises(Cancelled):
        dtw(x, x[::-1], backend="numpy", threads=2, should_stop=stop_later)
    assert len(calls) == 4  # once one chunk is told to stop, the other stops without asking


def test_small_chunks_give_identical_results(numba_backend):
    # a chunk smaller than one block of problems runs one thread: same numbers
    rng = np.random.default_rng(3)
    x = random_quats(rng, 10, 30, 1)
    y = random_quats(rng, 10, 25, 1)
    whole = dtw(x, y, backend="numba")
    tiny = dtw(x, y, backend="numba", chunk_bytes=1)
    np.testing.assert_array_equal(tiny.cost, whole.cost)
    np.testing.assert_array_equal(tiny.path_i, whole.path_i)


def test_broadcast_read_only_and_three_dimensional_inputs(numba_backend):
    rng = np.random.default_rng(4)
    avg = random_quats(rng, 20, 3)
    y = random_quats(rng, 5, 26, 3)
    shared = np.broadcast_to(avg[None], (5, 20, 3, 4))  # stride 0 over problems, read-only
    copied = np.ascontiguousarray(shared)
    a = dtw(shared, y, backend="numba")
    b = dtw(copied, y, backend="numba")
    assert_same(a, b)
    assert_same(dtw(copied, y, backend="numpy"), a)
    frozen = y.copy()
    frozen.flags.writeable = False
    assert_same(dtw(copied, frozen, backend="numba"), a)
    # (P, N, 4): one channel per problem
    assert_same(dtw(copied[:, :, 0], y[:, :, 0], backend="numpy"), dtw(copied[:, :, 0], y[:, :, 0], backend="numba"))


def test_no_problems(numba_backend):
    for backend in ("numba", "numpy"):
        res = dtw(np.zeros((0, 5, 4)), np.zeros((0, 7, 4)), backend=backend)
        assert res.cost.shape == (0,) and res.paths() == []


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_abandon_gives_inf_above_the_limit_and_exact_costs_below(request, backend):
    if backend == "numba":
        request.getfixturevalue("numba_backend")
    rng = np.random.default_rng(6)
    x = random_quats(rng, 17, 40, 2)
    y = random_quats(rng, 17, 35, 2)
    exact = dtw(x, y, backend="numpy", return_paths=False).cost
    limit = np.quantile(exact, 0.5)
    got = dtw(x, y, backend=backend, return_paths=False, abandon=limit).cost
    below = exact <= limit
    assert below.any() and (~below).any()
    np.testing.assert_allclose(got[below], exact[below], rtol=1e-9)
    assert np.all(np.isinf(got[~below]))
    # one limit per problem; +inf abandons nothing
    per = np.where(np.arange(17) % 2 == 0, np.inf, 0.0)
    got = dtw(x, y, backend=backend, return_paths=False, abandon=per).cost
    np.testing.assert_allclose(got[::2], exact[::2], rtol=1e-9)
    assert np.all(np.isinf(got[1::2]))
    np.testing.assert_allclose(dtw(x, y, backend=backend, return_paths=False, abandon=np.inf).cost,
                               exact, rtol=1e-9)


def test_abandon_needs_costs_only_and_numbers():
    rng = np.random.default_rng(7)
    x = random_quats(rng, 2, 5, 1)
    with pytest.raises(ValueError, match="return_paths=False"):
        dtw(x, x, abandon=1.0)
    with pytest.raises(ValueError, match="NaN"):
        dtw(x, x, return_paths=False, abandon=np.nan)
    with pytest.raises(ValueError, match=r"one number or one per problem \(2\), got shape \(3,\)"):
        dtw(x, x, return_paths=False, abandon=[1.0, 2.0, 3.0])


def test_numba_polls_should_stop_between_its_calls(numba_backend, monkeypatch):
    rng = np.random.default_rng(8)
    x = random_quats(rng, 40, 30, 1)
    y = random_quats(rng, 40, 30, 1)
    monkeypatch.setattr(B, "NUMBA_CALL_CELLS", 1)  # one block per thread and call
    calls = []

    def stop_later():
        calls.append(1)
        return len(calls) > 2

    with pytest.raises(Cancelled):
        dtw(x, y, backend="numba", threads=1, should_stop=stop_later)
    assert len(calls) == 3
    with pytest.raises(Cancelled):
        dtw(x, y, backend="numba", should_stop=lambda: True, return_paths=False)
    np.testing.assert_array_equal(dtw(x, y, backend="numba", should_stop=lambda: False).cost,
                                  dtw(x, y, backend="numba").cost)


def test_bad_backend_and_threads():
    rng = np.random.default_rng(9)
    x = random_quats(rng, 2, 5, 1)
    with pytest.raises(ValueError, match="backend: unknown DTW backend 'gpu'"):
        dtw(x, x, backend="gpu")
    with pytest.raises(ValueError, match="backend: unknown DTW backend"):
        D.resolve_backend("numba ")
    with pytest.raises(ValueError, match="threads must be a whole number >= 0"):
        dtw(x, x, threads=-1)
    with pytest.raises(ValueError, match="threads must be a whole number >= 0"):
        dtw(x, x, threads=1.5)
    assert D.BACKENDS == ("auto", "numba", "numpy")
    assert D.resolve_backend("numpy") == "numpy"


def test_status_and_warm_up(numba_backend):
    assert STATUS["available"] is True and STATUS["reason"] == ""
    import numba

    assert STATUS["version"] == numba.__version__
    assert D.resolve_backend("auto") == "numba" and D.resolve_backend("numba") == "numba"
    messages = []
    seconds = D.warm_up(messages.append)
    assert seconds >= 0.0
    assert D.backend_status()["compiled"] is True
    messages.clear()
    assert D.warm_up(messages.append) >= 0.0
    assert messages == []  # already compiled in this process: nothing to say


@pytest.fixture
def numba_missing(monkeypatch):
    """numba cannot be imported (as if it were not installed)."""
    monkeypatch.setitem(sys.modules, "numba", None)
    monkeypatch.delitem(sys.modules, "addon.core.dtw_kernels", raising=False)
    monkeypatch.setattr(B, "_kernel_state", {})


def test_without_numba_everything_falls_back_to_numpy(numba_missing):
    status = D.backend_status()
    assert status["available"] is False and status["compiled"] is False
    assert status["version"] is None
    assert "numba" in status["reason"]
    assert D.resolve_backend("auto") == "numpy"
    with pytest.raises(ValueError, match=r"^backend: numba is not available \(.*numba.*\)$"):
        D.resolve_backend("numba")
    rng = np.random.default_rng(10)
    x = random_quats(rng, 3, 12, 2)
    y = random_quats(rng, 3, 9, 2)
    assert_same(dtw(x, y, backend="numpy"), dtw(x, y))
    with pytest.raises(ValueError, match=r"^backend: numba is not available"):
        dtw(x, y, backend="numba")
    messages = []
    assert D.warm_up(messages.append) >= 0.0 and messages == []


def test_a_broken_numba_is_reported_with_its_error(monkeypatch):
    class Broken:
        def __getattr__(self, name):
            raise RuntimeError("numba and numpy versions do not match")

    monkeypatch.setitem(sys.modules, "numba", Broken())
    monkeypatch.delitem(sys.modules, "addon.core.dtw_kernels", raising=False)
    monkeypatch.setattr(B, "_kernel_state", {})
    assert D.resolve_backend() == "numpy"
    with pytest.raises(ValueError, match=r"backend: numba is not available \(.*versions do not match\)"):
        D.resolve_backend("numba")


def test_cache_folder_falls_back_to_a_temporary_one_when_nothing_is_writable(numba_backend, monkeypatch, tmp_path):
    from addon.core import dtw_kernels as K

    class Config:
        CACHE_DIR = ""

    writable = {str(tmp_path)}
    monkeypatch.setattr(K, "_writable", lambda path: any(str(path).startswith(w) for w in writable))
    monkeypatch.setattr(K, "_user_cache_dir", lambda: "/nonexistent/home/.cache/numba")
    monkeypatch.setattr(K.tempfile, "gettempdir", lambda: str(tmp_path))
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    config = Config()
    assert K.prepare_cache("/read-only/site-packages/addon/core", config) is True
    assert config.CACHE_DIR.startswith(str(tmp_path)) and "average-actions-numba" in config.CACHE_DIR
    # a writable package folder or user cache needs nothing
    config = Config()
    writable.add("/pkg")
    assert K.prepare_cache("/pkg", config) is True and config.CACHE_DIR == ""
    # a folder the user chose is kept, even when the fallback would be needed
    config = Config()
    config.CACHE_DIR = "/chosen/by/user"
    writable.discard("/pkg")
    assert K.prepare_cache("/read-only", config) is False and config.CACHE_DIR == "/chosen/by/user"


def test_a_real_compile_says_so(numba_backend, tmp_path):
    """In a fresh process with an empty cache folder, warm_up announces the compile once; a
    second process loads the kernels from that cache and says nothing."""
    code = ("import sys; sys.path.insert(0, sys.argv[1]); from addon.core import dtw as D;"
            "m = []; s = D.warm_up(m.append); print(repr(m)); assert D.backend_status()['compiled']")
    env = {"NUMBA_CACHE_DIR": str(tmp_path), "PATH": "/usr/bin:/bin"}
    first = subprocess.run([sys.executable, "-c", code, str(REPO)], capture_output=True, text=True, env=env)
    assert first.returncode == 0, first.stderr[-2000:]
    assert first.stdout.strip().splitlines()[-1] == repr([D.COMPILE_MESSAGE])
    assert any(tmp_path.rglob("*.nbi")), "nothing was cached"
    second = subprocess.run([sys.executable, "-c", code, str(REPO)], capture_output=True, text=True, env=env)
    assert second.returncode == 0, second.stderr[-2000:]
    assert second.stdout.strip().splitlines()[-1] == "[]"


def _warped_pair(rng, n_p, n_x, n_y, n_ch):
    """Problems whose second sequences are noisy warped copies of the first (real alignments)."""
    x = random_quats(rng, n_p, n_x, n_ch)
    idx = np.clip(np.round(np.linspace(0, n_x - 1, n_y) + rng.normal(scale=2, size=n_y)).astype(int), 0, n_x - 1)
    y = x[:, idx] + rng.normal(scale=0.1, size=(n_p, n_y, n_ch, 4))
    return x, y / np.linalg.norm(y, axis=-1, keepdims=True)


@pytest.mark.parametrize("shape", [(1, 1, 1), (1, 7, 1), (7, 1, 2), (5, 9, 1), (13, 6, 3), (40, 57, 1),
                                   (64, 50, 2), (100, 100, 1), (30, 90, 1), (90, 30, 1)])
@pytest.mark.parametrize("band", [None, 0.1, 0.3])
def test_upper_bounds_change_nothing(numba_backend, shape, band):
    """Pruned rows (upper bounds: exact, loose, none, too low, another path's cost) give the
    same costs and paths as the full recursion, with and without paths and abandoning."""
    rng = np.random.default_rng(sum(shape) + int(100 * (band or 0)))
    x, y = _warped_pair(rng, 9, *shape)
    ref = dtw(x, y, band=band, backend="numpy")
    other = dtw(x, np.ascontiguousarray(y[::-1]), band=band, backend="numba")  # paths of other problems
    bounds = [ref.cost, ref.cost * 1.5, np.full(9, np.inf), ref.cost * 0.5, D.path_costs(x, y, other)]
    for upper in bounds:
        assert_same(ref, dtw(x, y, band=band, backend="numba", upper=upper))
        got = dtw(x, y, band=band, backend="numba", upper=upper, return_paths=False)
        np.testing.assert_allclose(got.cost, ref.cost, rtol=1e-12)
        for limit in (ref.cost * 0.9, ref.cost * 1.1):
            got = dtw(x, y, band=band, backend="numba", upper=upper, return_paths=False, abandon=limit)
            expect = np.where(ref.cost > limit, np.inf, ref.cost)
            np.testing.assert_array_equal(np.isinf(got.cost), np.isinf(expect))
            np.testing.assert_allclose(got.cost[np.isfinite(expect)], expect[np.isfinite(expect)], rtol=1e-12)


def test_the_numpy_backend_gives_the_same_results_with_any_upper_bound():
    """numpy does not take ``upper`` (pruning saves its diagonals nothing): with a bound that is
    exact, too low or infinite its results are those of the full recursion, as on numba."""
    rng = np.random.default_rng(13)
    x, y = _warped_pair(rng, 5, 20, 27, 2)
    ref = dtw(x, y, backend="numpy")
    for upper in (ref.cost, ref.cost * 0.5, np.inf):
        assert_same(ref, dtw(x, y, backend="numpy", upper=upper))
        got = dtw(x, y, backend="numpy", upper=upper, return_paths=False, abandon=np.median(ref.cost))
        np.testing.assert_allclose(got.cost, np.where(ref.cost > np.median(ref.cost), np.inf, ref.cost), rtol=1e-12)


def test_upper_bounds_on_karate_takes(numba_backend):
    takes, _ = karate_takes(n_takes=4)
    n_k, n_t, n_b = takes.shape[:3]
    x = np.broadcast_to(takes[0][None], takes.shape)
    ref = dtw(x, takes, backend="numba")
    moved = np.roll(takes[0], 3, axis=0)  # last round's paths for a slightly different average
    bound = D.path_costs(np.broadcast_to(moved[None], takes.shape), takes, ref)
    assert np.all(bound >= ref.cost - 1e-9)
    assert_same(dtw(np.broadcast_to(moved[None], takes.shape), takes, backend="numpy"),
                dtw(np.broadcast_to(moved[None], takes.shape), takes, backend="numba", upper=bound))


@pytest.mark.parametrize("cost", ["abs", "dot"])
def test_path_costs_equal_on_both_backends_and_the_optimum(numba_backend, cost):
    rng = np.random.default_rng(11)
    x, y = _warped_pair(rng, 6, 30, 41, 3)
    res = dtw(x, y, cost=cost, backend="numpy")
    for backend in ("numpy", "numba"):
        np.testing.assert_allclose(D.path_costs(x, y, res, cost=cost, backend=backend), res.cost, rtol=1e-12)
    with pytest.raises(ValueError, match="paths were not computed"):
        D.path_costs(x, y, dtw(x, y, return_paths=False))


def test_upper_must_be_numbers_per_problem():
    rng = np.random.default_rng(12)
    x, y = _warped_pair(rng, 3, 5, 5, 1)
    with pytest.raises(ValueError, match="upper must be one number or one per problem"):
        dtw(x, y, upper=np.ones(2))
    with pytest.raises(ValueError, match="not NaN"):
        dtw(x, y, upper=np.nan)
