"""The files of an averaging run, written into one folder (no ``bpy``), the same by every front
end (numpy command line, Blender batch, sidebar button); the folder is normally an
:class:`addon.outputs.OutputSet`'s staging folder. :data:`SET_MEMBERS` are all the names an output
set may hold (what each is: docs/CLI.md).
"""

from __future__ import annotations

import json
from pathlib import Path

from .core.atomic import write_text

AVERAGE_BVH = "average.bvh"
AVERAGE_BLEND = "average.blend"
METRICS = "metrics.json"
DISTANCES = "distances.csv"
REPORT = "report.html"
REFERENCE = "reference.npz"
RENDERS = "renders"
COMPARE_JSON = "compare.json"
COMPARE_HTML = "compare.html"
#: every name a run may write into its output folder
SET_MEMBERS = (AVERAGE_BVH, AVERAGE_BLEND, METRICS, DISTANCES, REPORT, REFERENCE, RENDERS, COMPARE_JSON,
               COMPARE_HTML)
FOLDER_MEMBERS = frozenset({RENDERS})  #: the members that are folders


def write_report_files(folder, result, extra: dict | None = None, images=None, orders=None) -> Path:
    """``metrics.json`` (the result's metrics and ``extra``), ``distances.csv`` and ``report.html``
    of ``result`` in ``folder``; ``orders``: every bone's Euler order, ``images``: rendered images
    for the report. Returns the report's path."""
    from .report import write_report

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    write_text(folder / METRICS, json.dumps({**result.to_metrics(), **(extra or {})}, indent=1))
    return Path(write_report(folder, result, images=images, orders=orders))


def average_bvh(template, result, *, fps=None):
    """The smoothed average as ``BvhData`` (``average.bvh``) on ``template``'s skeleton (a
    ``BvhData``, normally the lead take's), every joint in its original channel order, the averaged
    joints' translations in their position channels, at ``fps`` (default: the template's rate)."""
    from .core.prepare import bone_positions_for_writing
    from .core.takes import bvh_from_average

    positions = bone_positions_for_writing(result, len(template.joint_names))
    return bvh_from_average(template, result.output, positions=positions, fps=fps)


def write_reference(folder, result, take) -> None:
    """``folder/reference.npz``: the average and the spread of its takes along whole-body and
    per-bone warps (docs/COMPARE.md, both compare modes), on
    ``take``'s skeleton (a :class:`core.takes.Take`, normally the lead take)."""
    from .core.reference import build_reference, save_reference

    ref = build_reference(result, offsets=take.offsets, parents=take.parents, orders=take.orders,
                          fps=result.fps or take.fps, per_bone=True)
    save_reference(Path(folder) / REFERENCE, ref)


def write_numpy_run(folder, inputs, run) -> None:
    """The numpy command line's set of ``run`` (a ``file_run.FileRun`` of the files ``inputs``)
    in ``folder``: ``average.bvh``, ``metrics.json``, ``distances.csv``, ``report.html`` and
    ``reference.npz``."""
    from .core.bvh import write_bvh

    takes = run.prep.takes
    extra = {"backend": "numpy", "inputs": [str(p) for p in inputs], "fps": round(run.prep.fps, 6),
             "warnings": run.warnings}
    write_bvh(Path(folder) / AVERAGE_BVH, average_bvh(run.datas[0], run.result, fps=run.prep.fps))
    write_report_files(folder, run.result, extra, orders=takes[0].orders)
    write_reference(folder, run.result, takes[0])


def write_comparison(folder, comparison, reference, images=None) -> Path:
    """``compare.json`` and ``compare.html`` of one compared take in ``folder``; the page's path."""
    from .report.compare_page import write_compare_page

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    write_text(folder / COMPARE_JSON, comparison.to_json_text())
    return Path(write_compare_page(folder, comparison, reference, images=images))
