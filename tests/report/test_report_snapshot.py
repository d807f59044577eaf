"""The page of fixed real runs, normalized, compared with a stored copy.

Three real results (``addon.core.average_takes`` on tiny synthetic takes: one per-bone run and
one whole-body coarse-to-fine run; and on ``sample_bvh/``, whose takes wrap at 180 degrees) are
rendered with fixed stage times, a fixed title and one
embedded image. The only part of the page that changes from run to run, the "written <date>"
stamp, is normalized away.

Always: two renders of the same result are equal once normalized (nothing else in the page
depends on the clock or on dict or set order).

With ``AVERAGE_ACTIONS_REPORT_SNAPSHOT=<folder>``: the first run stores the results (pickled)
and their normalized pages in that folder; every later run renders the stored results again and
compares with the stored pages, failing with the first differing lines. Store a copy before
changing the report's code and compare after, to see exactly what the change does to the page;
the stored results keep changes in the core out of the comparison. The folder is a scratch
location, never part of the repository (and a pickle is only read back by the numpy it was
written with: use one folder per environment).
"""
from __future__ import annotations

import base64
import dataclasses
import difflib
import os
import pickle
import re
from pathlib import Path

import numpy as np
import pytest

from addon.core import AverageResult, average_takes
from addon.core.rotations import euler_to_quat
from addon.report import render_report

from report_runs import run_core, sample_files

STAMP = re.compile(r"written \d{4}-\d{2}-\d{2} \d{2}:\d{2}")
PNG = base64.b64decode(
    "iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR42mP8z8BQDwAEhQGAhKmMIQAAAABJRU5ErkJggg==")
SECONDS = {"prepare": 0.0125, "dba": 0.5, "smoothing": 0.03125, "measures": 0.25, "total": 0.79375}


def synthetic_takes(lengths, n_bones, seed):
    """Smooth synthetic takes ``[(T_k, B, 4)]`` and root paths ``[(T_k, 3)]``: one motion per
    bone (sines in X, Y, Z), every take time-warped a little, with small noise."""
    rng = np.random.default_rng(seed)
    amp = rng.uniform(0.2, 1.2, (1, n_bones, 3))
    phase = rng.uniform(0, 2 * np.pi, (1, n_bones, 3))
    quats, roots = [], []
    for n in lengths:
        t = np.linspace(0.0, 1.0, n)[:, None, None]
        warp = t + 0.05 * np.sin(np.pi * t) * rng.uniform(-1, 1)
        e = amp * np.sin(2 * np.pi * warp + phase) + rng.normal(0, 0.01, (n, n_bones, 3))
        quats.append(euler_to_quat(e, "XYZ"))
        roots.append(np.concatenate([np.sin(2 * np.pi * warp[:, 0]), np.zeros((n, 1)),
                                     np.linspace(0, 1, n)[:, None]], axis=1))
    return quats, roots


def snapshot_result(name: str):
    """``(result, orders)`` of the run ``name`` ("per-bone", "whole-body" or "sample"; None for
    "sample" when ``sample_bvh/`` holds no takes)."""
    if name == "per-bone":
        bones = ["Hips", "LeftUpLeg", "RightUpLeg", "Spine", "LeftArm", "Head"]
        q, roots = synthetic_takes([40, 36, 44, 38], len(bones), seed=7)
        result = average_takes(q, root_positions=roots, bone_names=bones, window=5,
                               iterations=10, take_names=[f"kick_{k}.bvh" for k in range(len(q))])
        orders = ["XYZ", "ZYX", "XYZ", "YXZ", "XYZ", "ZXY"]
    elif name == "whole-body":
        bones = ["Hips", "RightArm", "Tail"]
        q, roots = synthetic_takes([60, 52, 57], len(bones), seed=8)
        result = average_takes(q, root_positions=roots, bone_names=bones, mode="whole-body",
                               schedule="coarse-to-fine", iterations=14, tolerance=0.0,
                               take_names=["a.bvh", "b.bvh", "c.bvh"])
        orders = None
    else:
        files = sample_files()
        if len(files) < 2:
            return None
        result, takes = run_core(files)
        orders = takes[0].orders
    return dataclasses.replace(result, seconds=dict(SECONDS)), orders


def rebuilt(result) -> AverageResult:
    """A stored result made again through today's dataclass: fields added to AverageResult
    since it was stored take their defaults."""
    known = {f.name for f in dataclasses.fields(AverageResult)}
    return AverageResult(**{k: v for k, v in vars(result).items() if k in known})


def normalized_page(result: AverageResult, out_dir: Path, orders=None) -> str:
    """The page with its time stamp replaced and one tag a line (for readable differences)."""
    (out_dir / "frame_01.png").write_bytes(PNG)
    page = render_report(result, images=["frame_01.png", "missing.png"], title="Snapshot",
                         out_dir=out_dir, orders=orders)
    page = STAMP.sub("written <stamp>", page)
    return page.replace("><", ">\n<")


def test_stamp_is_the_only_varying_part(tmp_path):
    result, orders = snapshot_result("per-bone")
    page = render_report(result, title="Snapshot", out_dir=tmp_path, orders=orders)
    assert len(STAMP.findall(page)) == 1
    assert normalized_page(result, tmp_path, orders) == normalized_page(result, tmp_path, orders)


@pytest.mark.parametrize("name", ["per-bone", "whole-body", "sample"])
def test_page_equals_stored_copy(tmp_path, name):
    folder = os.environ.get("AVERAGE_ACTIONS_REPORT_SNAPSHOT")
    if not folder:
        pytest.skip("set AVERAGE_ACTIONS_REPORT_SNAPSHOT=<folder> to store or compare pages")
    folder = Path(folder)
    stored, kept = folder / f"report-{name}.html", folder / f"result-{name}.pickle"
    if not (stored.is_file() and kept.is_file()):
        run = snapshot_result(name)
        if run is None:
            pytest.skip("sample_bvh/ has no takes yet (run sample_bvh/generate.py)")
        folder.mkdir(parents=True, exist_ok=True)
        kept.write_bytes(pickle.dumps(run))
        result, orders = run
        stored.write_text(normalized_page(result, tmp_path, orders), encoding="utf-8")
        pytest.skip(f"stored {stored} and {kept.name}; run again to compare")
    result, orders = pickle.loads(kept.read_bytes())
    page = normalized_page(rebuilt(result), tmp_path, orders)
    old = stored.read_text(encoding="utf-8")
    if page != old:
        diff = list(difflib.unified_diff(old.splitlines(), page.splitlines(), str(stored),
                                         "now", lineterm="", n=1))
        pytest.fail(f"{len(diff)} diff lines against {stored}:\n" + "\n".join(diff[:60]))
