"""Recordings from other sources through the Blender batch (the bpy module): the same
preparation and averaging as the numpy command line, so the same figures."""
import json
import warnings

import numpy as np
import pytest

from tests.data_paths import import_or_require  # noqa: E402

bpy = import_or_require("bpy", "BPY")

from addon.blender import batch  # noqa: E402
from addon.core.bvh import read_bvh  # noqa: E402
from addon.core.options import AverageOptions  # noqa: E402
from addon.core.takes import take_from_bvh  # noqa: E402
from tests.fixtures import realdata  # noqa: E402


def _travel(take):
    hips = take.bones.index("Hips")
    p = take.positions[:, hips]
    return float(np.linalg.norm(p[-1, [0, 2]] - p[0, [0, 2]]))


def test_walker_travels_and_carries_its_rate(clean, tmp_path):
    files = realdata.walker_30fps(tmp_path / "in", n=3)
    out = tmp_path / "out"
    assert batch.run_batch(files, out, AverageOptions(iterations=10), quiet=True) == 0
    avg = take_from_bvh(read_bvh(out / "average.bvh"))
    travel = np.mean([_travel(take_from_bvh(read_bvh(f))) for f in files])
    assert abs(_travel(avg) - travel) <= 0.10 * travel
    assert avg.fps == pytest.approx(30.0, abs=1e-6)
    m = json.loads((out / "metrics.json").read_text())
    assert m["settings"]["window"] == 3 and "Hips" in m["position_joints"]
    assert (out / "reference.npz").is_file() and (out / "average.blend").is_file()
    # the averaged armature in the scene walks too
    avg_obj = next(o for o in bpy.data.objects if o.name.endswith("_average"))
    hips = avg_obj.pose.bones["Hips"]
    from addon.blender import action_compat
    paths = {fc.data_path for fc in action_compat.iter_fcurves(avg_obj)}
    assert hips.path_from_id("location") in paths


def test_t_pose_trimmed_and_rates_resampled(clean, tmp_path, capfd):
    files = realdata.skeleton_100_joints_60fps(tmp_path / "a", n=3)
    assert batch.run_batch(files, tmp_path / "out", AverageOptions(iterations=5)) == 0
    err = capfd.readouterr().err
    assert err.count("trimmed its 1 first frame") == len(files)
    rates = realdata.multi_rate(tmp_path / "b")
    assert batch.run_batch(rates, tmp_path / "out2", AverageOptions(iterations=5)) == 0
    assert "to 120 fps" in capfd.readouterr().err
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert read_bvh(tmp_path / "out2" / "average.bvh").fps == pytest.approx(120.0, abs=1e-6)


def test_headings_are_reported(clean, tmp_path, capfd):
    files = realdata.opposite_directions(tmp_path / "in")
    assert batch.run_batch(files, tmp_path / "out", AverageOptions(iterations=5)) == 0
    err = capfd.readouterr().err
    assert "faces 178 deg away" in err
