"""The page of fixed real runs, normalized, compared with a copy stored in the repository.

Two real results (``addon.core.average_takes`` on tiny synthetic takes: one per-bone run and
one whole-body coarse-to-fine run; the page of ``sample_bvh/`` is tested in ``test_report.py``)
are kept in ``tests/report/snapshots/result-<name>.json`` (every array exactly, as JSON, so numpy 1
and 2 read the same numbers) and rendered with fixed stage times, a fixed title and one
embedded image. The only part of the page that changes from run to run, the "written <date>"
stamp, is normalized away, and the page must equal ``snapshots/report-<name>.snapshot`` (HTML,
one tag a line; named so that code tools do not read it as source): a change
to the report's code that changes the page fails here with the first differing lines. The
stored results keep changes in the core out of the comparison.

A change meant to alter the page: run with ``AVERAGE_ACTIONS_REPORT_SNAPSHOT_UPDATE=1`` to
store the new pages (and results that are missing), then read the difference in ``git diff``.
"""
from __future__ import annotations

import base64
import dataclasses
import difflib
import json
import os
import re
from pathlib import Path

import numpy as np
import pytest

from addon.core import AverageResult, average_takes
from addon.core.rotations import euler_to_quat
from addon.report import write_report

SNAPSHOTS = Path(__file__).resolve().parent / "snapshots"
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
    """``(result, orders)`` of the run ``name`` ("per-bone" or "whole-body")."""
    if name == "per-bone":
        bones = ["Hips", "LeftUpLeg", "RightUpLeg", "Spine", "LeftArm", "Head"]
        q, roots = synthetic_takes([40, 36, 44, 38], len(bones), seed=7)
        result = average_takes(q, root_positions=roots, bone_names=bones, window=5,
                               iterations=10, take_names=[f"kick_{k}.bvh" for k in range(len(q))])
        orders = ["XYZ", "ZYX", "XYZ", "YXZ", "XYZ", "ZXY"]
    else:
        bones = ["Hips", "RightArm", "Tail"]
        q, roots = synthetic_takes([60, 52, 57], len(bones), seed=8)
        result = average_takes(q, root_positions=roots, bone_names=bones, mode="whole-body",
                               schedule="coarse-to-fine", iterations=14, tolerance=0.0,
                               take_names=["a.bvh", "b.bvh", "c.bvh"])
        orders = None
    return dataclasses.replace(result, seconds=dict(SECONDS)), orders


def _encoded(value):
    """``value`` as JSON-ready data, arrays and tuples tagged so :func:`_decoded` restores them."""
    if isinstance(value, np.ndarray):
        return {"__array__": value.tolist(), "dtype": value.dtype.str}
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, tuple):
        return {"__tuple__": [_encoded(v) for v in value]}
    if isinstance(value, list):
        return [_encoded(v) for v in value]
    if isinstance(value, dict):
        return {k: _encoded(v) for k, v in value.items()}
    return value


def _decoded(value):
    if isinstance(value, list):
        return [_decoded(v) for v in value]
    if isinstance(value, dict):
        if "__array__" in value:
            return np.array(value["__array__"], dtype=np.dtype(value["dtype"]))
        if "__tuple__" in value:
            return tuple(_decoded(v) for v in value["__tuple__"])
        return {k: _decoded(v) for k, v in value.items()}
    return value


def stored_run(path: Path):
    """``(result, orders)`` read back from ``path``; fields added to AverageResult since it was
    stored take their defaults."""
    data = _decoded(json.loads(path.read_text(encoding="utf-8")))
    known = {f.name for f in dataclasses.fields(AverageResult)}
    return AverageResult(**{k: v for k, v in data["result"].items() if k in known}), data["orders"]


def store_run(path: Path, result: AverageResult, orders) -> None:
    data = {"result": {f.name: getattr(result, f.name) for f in dataclasses.fields(result)},
            "orders": orders}
    path.write_text(json.dumps(_encoded(data), separators=(",", ":")), encoding="utf-8")


def normalized_page(result: AverageResult, out_dir: Path, orders=None) -> str:
    """The page with its time stamp replaced and one tag a line (for readable differences)."""
    (out_dir / "frame_01.png").write_bytes(PNG)
    page = write_report(out_dir, result, images=["frame_01.png", "missing.png"], title="Snapshot",
                        orders=orders).read_text(encoding="utf-8")
    page = STAMP.sub("written <stamp>", page)
    return page.replace("><", ">\n<")


def test_stamp_is_the_only_varying_part(tmp_path):
    result, orders = snapshot_result("per-bone")
    page = write_report(tmp_path, result, title="Snapshot", orders=orders).read_text(encoding="utf-8")
    assert len(STAMP.findall(page)) == 1
    assert normalized_page(result, tmp_path, orders) == normalized_page(result, tmp_path, orders)


def test_stored_results_read_back_exactly(tmp_path):
    result, orders = snapshot_result("per-bone")
    store_run(tmp_path / "r.json", result, orders)
    back, back_orders = stored_run(tmp_path / "r.json")
    assert back_orders == orders
    for f in dataclasses.fields(AverageResult):
        a, b = getattr(result, f.name), getattr(back, f.name)
        if isinstance(a, np.ndarray):
            assert a.dtype == b.dtype and np.array_equal(a, b), f.name
        elif f.name != "paths":
            assert a == b, f.name
    assert all(np.array_equal(a, b) for a, b in zip(result.paths, back.paths, strict=True))


@pytest.mark.parametrize("name", ["per-bone", "whole-body"])
def test_page_equals_stored_copy(tmp_path, name):
    update = os.environ.get("AVERAGE_ACTIONS_REPORT_SNAPSHOT_UPDATE") == "1"
    stored, kept = SNAPSHOTS / f"report-{name}.snapshot", SNAPSHOTS / f"result-{name}.json"
    if not kept.is_file():
        assert update, f"{kept} is missing (AVERAGE_ACTIONS_REPORT_SNAPSHOT_UPDATE=1 stores it)"
        SNAPSHOTS.mkdir(exist_ok=True)
        store_run(kept, *snapshot_result(name))
    result, orders = stored_run(kept)
    page = normalized_page(result, tmp_path, orders)
    if update:
        stored.write_text(page, encoding="utf-8")
    old = stored.read_text(encoding="utf-8")
    if page != old:
        diff = list(difflib.unified_diff(old.splitlines(), page.splitlines(), str(stored),
                                         "now", lineterm="", n=1))
        pytest.fail(f"{len(diff)} diff lines against {stored} (AVERAGE_ACTIONS_REPORT_SNAPSHOT_UPDATE=1"
                    " stores the new page):\n" + "\n".join(diff[:60]))
