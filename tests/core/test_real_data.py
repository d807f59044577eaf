"""Real data: the average of ShoriunRiu_1/mae_geri_right against tslearn's DBA, bone by bone.

Both methods start from the same initial average (the first take, sign-aligned and resampled),
run 100 iterations on the same sign-aligned, resampled quaternions and are measured the same
way: our normalized DTW distance (cost 1 - |q . p|) of the average to every take, averaged over
the takes. tslearn averages 4-vectors (Euclidean DTW, arithmetic means), so its result is
renormalised to unit quaternions before it is measured.

The comparison runs our coarse-to-fine schedule, which reaches the issue's bar (no bone worse
than tslearn by more than 1 %). The paper's plain DBA (our default) is a local descent that
settles, from this start, in fixed points up to 2.4 % worse than tslearn's on two bones and
about equal on average; the last test states that.
"""

import warnings

import numpy as np
import pytest

from addon.core import average_takes
from addon.core.bvh import read_bvh
from addon.core.dtw import dtw, normalized_distance
from addon.core.takes import take_from_bvh

from tests.data_paths import karate_dir, require

ITERATIONS = 100
SLACK = 1.01


def _tslearn_dba():
    try:
        from tslearn.barycenters import dtw_barycenter_averaging
    except ImportError:
        require("TSLEARN", False, "tslearn is needed for the real-data comparison")
    return dtw_barycenter_averaging


def _group(name):
    folder = karate_dir() / "ShoriunRiu_1" / name
    files = sorted(folder.glob("sample*.bvh"))
    assert len(files) == 10, f"expected 10 takes in {folder}, found {len(files)}"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # every karate file says "Frame Time: 0.0"
        return [take_from_bvh(read_bvh(f), f.stem) for f in files]


def _tslearn_per_bone(resampled):
    """tslearn's distance per bone, from the first take, measured as ours are."""
    tslearn_dba = _tslearn_dba()
    n_k, n_l, n_b = resampled.shape[:3]
    theirs = np.empty(n_b)
    for b in range(n_b):
        series = np.ascontiguousarray(resampled[:, :, b])  # (K, L, 4)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            bary = tslearn_dba(series, init_barycenter=series[0].copy(), max_iter=ITERATIONS, tol=-1)
        bary = bary / np.linalg.norm(bary, axis=-1, keepdims=True)
        cost = dtw(np.broadcast_to(bary, (n_k, n_l, 4)), series, cost="abs", return_paths=False).cost
        theirs[b] = normalized_distance(cost, n_l, n_l).mean()
    return theirs


@pytest.fixture(scope="module")
def comparison():
    _tslearn_dba()
    takes = _group("mae_geri_right")
    result = average_takes(
        [t.quats for t in takes], mode="per-bone", iterations=ITERATIONS, tolerance=0, window=0,
        init="first", bone_names=takes[0].bones, take_names=[t.name for t in takes],
        schedule="coarse-to-fine",
    )
    return takes, result, _tslearn_per_bone(result.resampled)


def test_run_settings_are_honoured(comparison):
    takes, result, _ = comparison
    assert result.take_lengths == [t.n_frames for t in takes]
    assert result.frames == max(result.take_lengths)
    # tolerance 0 runs until the cost stops changing (a fixed point or a two-step cycle)
    assert result.iterations == ITERATIONS or result.stop_reason in ("unchanged", "cycle")
    assert result.converged == (result.stop_reason != "iterations")
    assert len(result.cost_history) == result.iterations + 1
    assert result.initial_take == 0
    assert result.settings["schedule"] == "coarse-to-fine"
    # no smoothing: the smoothed average is the raw one
    np.testing.assert_allclose(np.abs(np.sum(result.smoothed * result.raw, axis=-1)), 1.0, atol=1e-12)
    np.testing.assert_allclose(result.bone_mean, result.bone_mean_raw, rtol=0, atol=1e-15)
    # our distances are measured exactly as tslearn's are: normalized DTW of the raw average
    n_k, n_l, n_b = result.resampled.shape[:3]
    b = 0
    cost = dtw(np.broadcast_to(result.raw[:, b], (n_k, n_l, 4)), result.resampled[:, :, b],
               return_paths=False).cost
    np.testing.assert_allclose(normalized_distance(cost, n_l, n_l).mean(), result.bone_mean[b], rtol=1e-12)


def test_every_bone_is_no_worse_than_tslearn(comparison):
    _, result, theirs = comparison
    ours = result.bone_mean
    rows = [f"{name:14s} ours {o * 1e3:8.4f}e-3  tslearn {t * 1e3:8.4f}e-3  ratio {o / t:6.3f}"
            for name, o, t in zip(result.bone_names, ours, theirs)]
    worse = [row for row, o, t in zip(rows, ours, theirs) if o > SLACK * t]
    assert not worse, "bones worse than tslearn by more than 1 %:\n" + "\n".join(worse) + \
        "\nall bones:\n" + "\n".join(rows)


def test_plain_dba_is_close_to_tslearn(comparison):
    """The paper's DBA from the same start: about tslearn's quality, not better on every bone."""
    takes, _, theirs = comparison
    plain = average_takes(
        [t.quats for t in takes], mode="per-bone", iterations=ITERATIONS, tolerance=0, window=0,
        init="first", bone_names=takes[0].bones, schedule="plain",
    )
    ratio = plain.bone_mean / theirs
    # measured: mean ratio 0.999, worst bone 1.024 (RightThigh); a different fixed point, not
    # a defect (started from tslearn's average, plain DBA stays there)
    assert ratio.mean() <= 1.005, ratio
    assert ratio.max() <= 1.03, dict(zip(plain.bone_names, np.round(ratio, 3)))


def test_automatic_starts_bring_every_bone_of_the_hardest_group_to_tslearns_distance():
    """ShoriunRiu_1/empi_left: the automatic starts before their run from the Euclidean barycenter
    left a bone 8 % worse than tslearn (measured: 1.081); with it, 0.999."""
    _tslearn_dba()
    takes = _group("empi_left")
    auto = average_takes([t.quats for t in takes], iterations=ITERATIONS, tolerance=0, window=0, init="first",
                         levels=1, settle=False, starts="auto", bone_names=takes[0].bones)
    ratio = auto.bone_mean / _tslearn_per_bone(auto.resampled)
    assert ratio.max() <= 1.02, dict(zip(auto.bone_names, np.round(ratio, 3)))
    assert ratio.mean() <= 0.97, ratio
