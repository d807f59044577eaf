"""Fixtures of the report tests: the core pipeline run on ``sample_bvh/`` (once per session)."""
from __future__ import annotations

import json
import warnings
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "sample_bvh"
OUT = REPO / "out" / "report"


def sample_files():
    return sorted(p for p in SAMPLE.glob("take_*.bvh"))


def run_core(files, **kw):
    """Read BVH files, average them with the core, return (result, takes)."""
    from addon.core import average_takes
    from addon.core.bvh import read_bvh
    from addon.core.takes import take_from_bvh

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "Frame Time: 0.0" in recordings
        takes = [take_from_bvh(read_bvh(f, fps=100.0), Path(f).name) for f in files]
    result = average_takes([t.quats for t in takes], bone_names=takes[0].bones,
                           take_names=[t.name for t in takes], **kw)
    return result, takes


@pytest.fixture(scope="session")
def sample_report():
    """``sample_bvh/`` averaged by the core and reported into ``out/report/`` (kept)."""
    files = sample_files()
    if len(files) < 2:
        pytest.skip("sample_bvh/ has no takes yet (run sample_bvh/generate.py)")
    from addon.report import write_report

    result, takes = run_core(files)
    OUT.mkdir(parents=True, exist_ok=True)
    metrics = json.loads(json.dumps(result.to_metrics()))
    (OUT / "metrics.json").write_text(json.dumps(metrics, indent=1))
    page = write_report(OUT, result, orders=takes[0].orders, title="Average of sample_bvh")
    return {"page": page, "result": result, "takes": takes, "metrics": metrics}
