"""Fixtures of the report tests: the core pipeline run on ``sample_bvh/`` (once per session)."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from report_runs import run_core, sample_files

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "sample_bvh"
OUT = REPO / "out" / "report"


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
