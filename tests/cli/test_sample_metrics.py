"""The paper's method on sample_bvh/ gives the numbers version 1 gave (a stored copy).

The copy was made by version 1 of the command line before the options model and the run
pipeline were restructured; timings and input paths aside, every value must be equal (floats to
1e-9 relative: the alignment backends agree to about 1e-13). Settings may gain keys, never
change one. The run uses ``--no-settle``: by default a bone whose own cost improves by less than
the tolerance stops (docs/PERFORMANCE.md), which on these takes stops one bone two rounds early
and moves the last two costs by 1.7e-7 (3.870920222 instead of 3.870920054); the stored numbers
are those of every bone running every round. (Levels do not apply: 245 frames are too short.)
"""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
STORED = Path(__file__).with_name("data") / "sample_metrics_v1.json"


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
                           "--runner", "numpy", "--no-settle"], cwd=REPO, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    new = json.loads((out / "metrics.json").read_text())
    old = json.loads(STORED.read_text())
    assert old["paths"] and old["normalized_distance"]
    for key in ("seconds", "inputs"):
        old.pop(key, None)
    _equal(old, new, "metrics")
