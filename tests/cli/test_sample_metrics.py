"""Sample_bvh/ with the defaults gives the numbers version 1 gave (a stored copy), but for
what settled bones change.

The copy was made by version 1 of the command line before the options model and the run
pipeline were restructured; timings and input paths aside, every value must be equal (floats to
1e-9 relative: the alignment backends agree to about 1e-13). Settings may gain keys, never
change one. Since then settled bones stop by default (``settle``, docs/PERFORMANCE.md): on these
takes the bone Neck improves by less than the tolerance two rounds before the run stops, keeps
its average, and so the last two costs are those stated in ``SETTLED_COSTS`` (1.7e-7 above
version 1's, which ran every bone every round) and Neck's distances (and the whole-body and mean
distances that include it) move by less than 1e-4 relative. Coarse levels do not apply: 248
frames are too few.
"""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
STORED = Path(__file__).with_name("data") / "sample_metrics_v1.json"
# the rounds as version 1 ran them: the update step and the tolerance defaults changed since
# (docs/PERFORMANCE.md, "Fewer rounds"); --paper keeps these two as well
PAPER_ROUNDS = ("--step", "1", "--tolerance", "1e-5")
SETTLED_COSTS = [3.870945976638, 3.870920222485]  # the last two of the 25 (version 1: ...808237, ...054084)


def _equal(a, b, where):
    if isinstance(a, dict):
        assert isinstance(b, dict), where
        for k in a:
            assert k in b, f"{where}.{k} is missing"
            _equal(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, list) and a and isinstance(a[0], list) and len({len(x) for x in a}) > 1:
        assert isinstance(b, list) and len(b) == len(a), where
        for k, (x, y) in enumerate(zip(a, b)):
            _equal(x, y, f"{where}[{k}]")
    elif isinstance(a, list) and a and isinstance(a[0], (int, float, list)) and not isinstance(a[0], bool):
        np.testing.assert_allclose(np.asarray(b, dtype=float), np.asarray(a, dtype=float), rtol=1e-9,
                                   atol=1e-15, err_msg=where)
    elif isinstance(a, float):
        np.testing.assert_allclose(b, a, rtol=1e-9, err_msg=where)
    else:
        assert a == b, f"{where}: {b!r} != {a!r}"


def test_sample_metrics_equal_version_1(tmp_path):
    out = tmp_path / "out"
    takes = sorted(str(p) for p in (REPO / "sample_bvh").glob("take_*.bvh"))
    proc = subprocess.run([sys.executable, "-m", "addon.cli", *takes, "-o", str(out), "--quiet",
                           "--runner", "numpy", *PAPER_ROUNDS], cwd=REPO, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    new = json.loads((out / "metrics.json").read_text())
    old = json.loads(STORED.read_text())
    assert old["paths"] and old["normalized_distance"]
    for key in ("seconds", "inputs"):
        old.pop(key, None)
    assert new["settings"]["settle"] is True and new["settings"]["level_rounds"] == []
    np.testing.assert_allclose(new["cost_history"][-2:], SETTLED_COSTS, rtol=1e-9)
    old["cost_history"][-2:] = SETTLED_COSTS
    neck = new["bones"].index("Neck")
    for key in ("bone_mean", "bone_std", "bone_mean_raw", "bone_std_raw", "normalized_distance",
                "normalized_distance_raw", "whole_body_distance", "mean_distance"):
        a, b = np.asarray(old[key]), np.asarray(new[key])
        cols = (..., neck) if key.startswith("bone_") or key.startswith("normalized") else (...,)
        np.testing.assert_allclose(b[cols], a[cols], rtol=1e-4, err_msg=key)
        a[cols] = b[cols]  # Neck's (and the whole body's) moved; everything else is version 1's
        old[key] = a.tolist()
    _equal(old, new, "metrics")
