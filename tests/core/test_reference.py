"""The reference a take is compared against: its spread statistics, forward kinematics and file.

The spread is checked against a plain double loop over takes, frames and path steps; the joints
against forward kinematics of the average and the sample template's known geometry (the
kicking ankle at about 1.15 x hip height at the extension frame); the file against a round
trip and against every kind of bad file, each of which must give one line naming the file.
"""

import json
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest

from addon.core import average_takes
from addon.core.bvh import read_bvh
from addon.core.dba import align
from addon.core.kinematics import forward_kinematics, world_positions
from addon.core.reference import (KEYS, SCHEMA_VERSION, Reference, ReferenceFileError,
                                  build_reference, euler_near, load_reference, save_reference)
from addon.core.resample import nearest_indices
from addon.core.rotations import axis_angle_to_quat, euler_to_quat, quat_angle, quat_multiply
from addon.core.takes import take_from_bvh

SAMPLE = Path(__file__).resolve().parents[2] / "sample_bvh"


@pytest.fixture(scope="module")
def sample():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        datas = [read_bvh(SAMPLE / f"take_{k:02d}.bvh") for k in range(10)]
    takes = [take_from_bvh(d, f"take_{k:02d}") for k, d in enumerate(datas)]
    result = average_takes([t.quats for t in takes[:9]], root_positions=[t.root_positions for t in takes[:9]],
                           bone_names=takes[0].bones, take_names=[t.name for t in takes[:9]], iterations=30)
    offsets = np.stack([j.offset for j in datas[0].joints])
    ref = build_reference(result, offsets=offsets, parents=takes[0].parents, orders=takes[0].orders,
                          fps=takes[0].fps, per_bone=True)
    return datas, takes, result, ref


# --------------------------------------------------------------------------- spread statistics


def _loop_spread(avg, takes, al, n_k, n_l, n_b):
    """Mean angle (degrees) per take, average frame and bone by explicit loops over path steps."""
    sums = np.zeros((n_k, n_l, n_b))
    counts = np.zeros((n_k, n_l, n_b))
    for s in range(al.i.size):
        k, i, j = al.take[s], al.i[s], al.j[s]
        bones = range(n_b) if al.bone is None else [al.bone[s]]
        for b in bones:
            sums[k, i, b] += np.degrees(quat_angle(avg[i, b], takes[k, j, b]))
            counts[k, i, b] += 1
    return sums / counts


def test_spread_equals_a_double_loop_over_the_warping_paths():
    rng = np.random.default_rng(4)
    n_k, n_l, n_b = 4, 23, 3
    base = euler_to_quat(np.cumsum(rng.normal(0, 0.08, (n_l, n_b, 3)), axis=0), "XYZ")
    noise = [axis_angle_to_quat(np.concatenate([rng.uniform(0, 0.2, (n_l, n_b, 1)),
                                                rng.normal(size=(n_l, n_b, 3))], -1)) for _ in range(n_k)]
    takes = np.stack([quat_multiply(base, n) for n in noise])
    avg = base

    class R:  # the AverageResult fields build_reference reads
        smoothed = avg
        resampled = takes
        bone_names = ["a", "b", "c"]
        take_names = [f"t{k}" for k in range(n_k)]
        take_lengths = [n_l] * n_k
        normalized_distance = rng.uniform(size=(n_k, n_b))
        root_smoothed = None
        settings = {"cost": "abs", "band": None}

    ref = build_reference(R, fps=50.0, per_bone=True)
    for mode, mean, std in (("whole-body", ref.spread_mean_deg, ref.spread_std_deg),
                            ("per-bone", ref.spread_mean_bone_deg, ref.spread_std_bone_deg)):
        per_take = _loop_spread(avg, takes, align(avg, takes, mode=mode), n_k, n_l, n_b)
        np.testing.assert_allclose(mean, per_take.mean(axis=0), atol=1e-9)
        np.testing.assert_allclose(std, per_take.std(axis=0, ddof=1), atol=1e-9)
    assert ref.joint_positions is None and ref.parents is None and ref.offsets is None
    np.testing.assert_array_equal(ref.distances, R.normalized_distance)


def test_identical_takes_have_no_spread_and_the_euler_band_is_the_average():
    rng = np.random.default_rng(5)
    q = euler_to_quat(np.cumsum(rng.normal(0, 0.1, (30, 2, 3)), axis=0), "ZXY")

    class R:
        smoothed = q
        resampled = np.stack([q, q, q])
        bone_names = ["a", "b"]
        take_names = ["x", "y", "z"]
        take_lengths = [30, 30, 30]
        normalized_distance = np.zeros((3, 2))
        root_smoothed = None
        settings = {}

    ref = build_reference(R, fps=30.0, orders=["ZXY", "ZXY"])
    assert np.abs(ref.spread_mean_deg).max() < 1e-5
    assert np.abs(ref.spread_std_deg).max() < 1e-5
    np.testing.assert_allclose(ref.euler_mean_deg, ref.euler_average_deg, atol=1e-7)
    assert np.abs(ref.euler_std_deg).max() < 1e-7
    # every take's own clock: frame / fps along the diagonal path
    np.testing.assert_allclose(ref.take_time_s, np.broadcast_to(np.arange(30) / 30.0, (3, 30)), atol=1e-12)


def test_sample_reference_contents(sample):
    datas, takes, result, ref = sample
    n_l, n_b = result.smoothed.shape[:2]
    assert ref.frames == n_l == max(t.n_frames for t in takes[:9])
    assert ref.n_takes == 9 and ref.bone_names == takes[0].bones and ref.orders == takes[0].orders
    assert ref.fps == 100.0
    assert ref.spread_mean_deg.shape == ref.spread_std_deg.shape == (n_l, n_b)
    assert ref.spread_mean_bone_deg.shape == (n_l, n_b)
    # about 1 degree of noise per joint: the takes stay a few degrees from the average, the
    # Hips (heading within +-6 degrees) farther
    bone_mean = ref.spread_mean_deg.mean(axis=0)
    assert np.all(bone_mean > 0.5) and np.all(bone_mean < 6), bone_mean
    assert int(np.argmax(bone_mean)) == takes[0].bones.index("Hips")
    # a bone's own warp fits it at least as well as the shared one (on average over the motion)
    assert np.all(ref.spread_mean_bone_deg.mean(axis=0) <= bone_mean + 1e-9)
    # every reference take's clock runs forward from 0 to its own duration
    assert np.all(np.diff(ref.take_time_s, axis=1) >= -1e-12)
    np.testing.assert_allclose(ref.take_time_s[:, 0], 0.0, atol=0.02)
    np.testing.assert_allclose(ref.take_time_s[:, -1], (np.asarray(ref.take_lengths) - 1) / 100.0, atol=0.02)
    assert ref.take_lengths.tolist() == [t.n_frames for t in takes[:9]]
    # Euler band: the mean of the retimed takes lies near the average's own curve (it departs
    # from it only where smoothing rounds the snap of the kick, by at most ~10 degrees)
    gap = np.abs(ref.euler_mean_deg - ref.euler_average_deg)
    assert gap.mean() < 1.0 and np.percentile(gap, 99) < 3.0, (gap.mean(), np.percentile(gap, 99))
    # joint positions by forward kinematics from the average and its root path
    assert ref.joint_positions.shape == (n_l, n_b, 3)
    np.testing.assert_allclose(ref.joint_positions[:, 0], result.root_smoothed, atol=1e-9)


# --------------------------------------------------------------------------- kinematics


def test_the_reference_joints_are_the_average_posed_on_the_skeleton(sample):
    takes, ref = sample[1], sample[3]
    local = np.repeat(np.asarray(takes[0].offsets)[None], ref.frames, axis=0)
    local[:, 0] = ref.root_positions
    np.testing.assert_allclose(ref.joint_positions, forward_kinematics(ref.parents, ref.average, local)[0])


def test_forward_kinematics_puts_the_sample_kick_where_the_template_says():
    data = read_bvh(SAMPLE / "template.bvh")
    t = take_from_bvh(data)
    p = world_positions(t)
    truth = json.loads((SAMPLE / "truth.json").read_text())["template"]["phases"]
    rf = t.bones.index("RightFoot")
    # world Y up; the right ankle peaks at the extension frame, about 1.15 x hip height
    assert int(np.argmax(p[:, rf, 1])) == int(truth["extension"])
    assert p[int(truth["extension"]), rf, 1] / p[0, 0, 1] == pytest.approx(1.15, abs=0.03)
    # the supporting left ankle stays near the ground the whole time
    lf = t.bones.index("LeftFoot")
    assert np.ptp(p[:, lf, 1]) < 3.0


def test_euler_near_picks_the_branch_and_turn_of_the_reference():
    rng = np.random.default_rng(2)
    e = np.cumsum(rng.normal(0, 0.02, (40, 3)), axis=0) + [0.3, 0.2, -0.1]
    q = euler_to_quat(e, "XYZ")
    # the reference curve one full turn away on X: the result follows it, same rotations
    ref = e + [2 * np.pi, 0, 0]
    out = euler_near(q, ref, "XYZ")
    np.testing.assert_allclose(out, ref, atol=1e-9)
    # the other Euler solution of the same rotations as reference: the result switches to it
    alt = np.stack([e[:, 0] + np.pi, np.pi - e[:, 1], e[:, 2] + np.pi], axis=1)
    np.testing.assert_allclose(euler_near(q, alt, "XYZ"), alt, atol=1e-9)


# --------------------------------------------------------------------------- file


def _assert_equal_refs(a: Reference, b: Reference):
    for name in ("average", "take_lengths", "distances", "spread_mean_deg", "spread_std_deg", "take_time_s",
                 "euler_average_deg", "euler_mean_deg", "euler_std_deg", "root_positions", "joint_positions",
                 "parents", "offsets", "spread_mean_bone_deg", "spread_std_bone_deg"):
        x, y = getattr(a, name), getattr(b, name)
        if x is None:
            assert y is None, name
        else:
            np.testing.assert_array_equal(np.asarray(x), np.asarray(y), err_msg=name)
    assert a.fps == b.fps and a.bone_names == b.bone_names and a.orders == b.orders
    assert a.take_names == b.take_names and a.settings == b.settings


def test_round_trip_without_pickle(sample, tmp_path):
    ref = sample[3]
    path = tmp_path / "reference.npz"
    assert save_reference(path, ref) == str(path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["reference.npz"]  # no temporary left
    with np.load(path, allow_pickle=False) as z:
        keys = set(z.files)
        assert int(z["schema_version"]) == SCHEMA_VERSION == 1
        assert all(z[k].dtype.kind != "O" for k in keys)
    assert keys <= set(KEYS) and {k for k, (req, _, _) in KEYS.items() if req} <= keys
    back = load_reference(path)
    _assert_equal_refs(ref, back)
    assert back.settings["per_bone"] is True and back.settings["cost"] == "abs"


def test_round_trip_of_a_reference_without_skeleton(tmp_path):
    rng = np.random.default_rng(9)
    q = euler_to_quat(rng.normal(0, 0.3, (12, 2, 3)), "XYZ")

    class R:
        smoothed = q
        resampled = np.stack([q, q])
        bone_names = ["a", "b"]
        take_names = ["x", "y"]
        take_lengths = [12, 10]
        normalized_distance = np.zeros((2, 2))
        root_smoothed = None
        settings = {}

    ref = build_reference(R, fps=24.0)
    save_reference(tmp_path / "r.npz", ref)
    back = load_reference(tmp_path / "r.npz")
    _assert_equal_refs(ref, back)
    assert back.joint_positions is None and back.spread_mean_bone_deg is None


def _rewrite(src, dst, drop=(), **replace):
    with np.load(src, allow_pickle=False) as z:
        data = {k: z[k] for k in z.files if k not in drop}
    data.update(replace)
    np.savez_compressed(dst, **data)


def _one_line_error(path_arg, match):
    with pytest.raises(ReferenceFileError) as err:
        load_reference(path_arg)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith(f"{path_arg}: "), msg
    assert match in msg, msg
    return msg


def test_bad_files_give_one_line_naming_the_file(sample, tmp_path, monkeypatch):
    ref = sample[3]
    monkeypatch.chdir(tmp_path)
    good = tmp_path / "good.npz"
    save_reference(good, ref)
    _one_line_error("missing.npz", "no such reference file")
    Path("text.npz").write_text("HIERARCHY\n")
    _one_line_error("text.npz", "not a reference file")
    with zipfile.ZipFile("broken.npz", "w") as z:
        z.writestr("average.npy", b"not an array")
    _one_line_error("broken.npz", "not a reference file")
    _rewrite(good, "noversion.npz", drop=("schema_version",))
    _one_line_error("noversion.npz", "no schema_version")
    _rewrite(good, "old.npz", schema_version=np.array(0))
    _one_line_error("old.npz", "schema version 0")
    _rewrite(good, "new.npz", schema_version=np.array(2))
    msg = _one_line_error("new.npz", "schema version 2")
    assert "reads version 1" in msg
    _rewrite(good, "nokey.npz", drop=("spread_std_deg",))
    _one_line_error("nokey.npz", "lacks 'spread_std_deg'")
    _rewrite(good, "shape.npz", spread_mean_deg=np.zeros((3, 3)))
    _one_line_error("shape.npz", "'spread_mean_deg' has shape (3, 3)")
    _rewrite(good, "nan.npz", distances=np.full(ref.distances.shape, np.nan))
    _one_line_error("nan.npz", "'distances' holds NaN")
    _rewrite(good, "order.npz", orders=np.array(["QUATERNION"] * len(ref.bone_names)))
    _one_line_error("order.npz", "unknown Euler order 'QUATERNION'")
    _rewrite(good, "type.npz", bone_names=np.arange(len(ref.bone_names)))
    _one_line_error("type.npz", "'bone_names' has the wrong type")
    # a pickled object array is refused by numpy's loader without running it
    _rewrite(good, "obj.npz", bone_names=np.array([object()] * len(ref.bone_names), dtype=object))
    _one_line_error("obj.npz", "not a reference file")


def test_a_reference_file_name_ends_in_npz(sample):
    with pytest.raises(ValueError, match="file name must end in .npz"):
        save_reference("reference.bin", sample[3])


def test_nearest_resampling_matches_what_the_pipeline_did(sample):
    # the reference keeps the takes' own clocks through the pipeline's nearest resampling
    _, takes, result, ref = sample
    k = int(np.argmin(result.take_lengths))
    idx = nearest_indices(result.take_lengths[k], result.frames)
    np.testing.assert_allclose(result.resampled[k], takes[k].quats[idx] * np.sign(
        np.sum(result.resampled[k] * takes[k].quats[idx], axis=-1, keepdims=True)), atol=1e-12)
