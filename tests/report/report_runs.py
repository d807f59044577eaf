"""The core pipeline run for the report tests (imported by name: several test folders have
their own conftest.py, so tests never import ``conftest`` itself)."""
from __future__ import annotations

import warnings
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "sample_bvh"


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
