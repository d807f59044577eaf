"""Batch entry point: average BVH takes from the command line.

Three ways to run it, one code path each side of Blender:

    python -m addon.cli TAKE.bvh ... -o OUT_DIR [options]            numpy only
    python addon/cli.py TAKE.bvh ... -o OUT_DIR [options]             bpy module if installed
    blender -b --factory-startup --python-exit-code 1 --python addon/cli.py -- TAKE.bvh ... -o OUT_DIR

Inputs are BVH files or folders of them (``*.bvh``, sorted by name). With Blender (the ``bpy``
module or a Blender binary) the takes are imported with Blender's BVH importer and averaged by
the same code as the sidebar button, and ``average.blend`` is written too. Without it, the numpy
core reads and writes the BVH files itself. Either way ``OUT_DIR`` receives ``average.bvh``,
``metrics.json``, ``distances.csv`` and ``report.html``; the inputs are only read.

Exit status: 0 on success, 2 on bad input (one clear line on stderr), 3 when rendering failed.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

if __package__ in (None, ""):
    # Run as a script (``python addon/cli.py`` or ``blender --python addon/cli.py``): load this
    # folder as the ``addon`` package so that the relative imports below work.
    import importlib.util

    _here = Path(__file__).resolve().parent
    if "addon" not in sys.modules:
        _spec = importlib.util.spec_from_file_location(
            "addon", _here / "__init__.py", submodule_search_locations=[str(_here)]
        )
        _module = importlib.util.module_from_spec(_spec)
        sys.modules["addon"] = _module
        _spec.loader.exec_module(_module)
    __package__ = "addon"

from .core.bvh import BvhError, read_bvh, write_bvh  # noqa: E402
from .core.dba import INITS, MODES, SCHEDULES  # noqa: E402
from .core.dtw import COSTS  # noqa: E402

PROG = "average-actions"
RENDER_KINDS = ("kick-frames", "turntable")


class UsageError(Exception):
    """Bad input or settings: reported as one line, exit status 2."""


def _positive_int(text):
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}")
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {v}")
    return v


def _fraction(text):
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}")
    if not (v == v) or v < 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text}")
    return v


def _positive_float(text):
    v = _fraction(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text}")
    return v


def _resolution(text):
    try:
        w, h = (int(p) for p in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT such as 640x480, got {text!r}")
    if w < 16 or h < 16 or w > 8192 or h > 8192:
        raise argparse.ArgumentTypeError(f"resolution {w}x{h} is out of range (16..8192)")
    return (w, h)


def _frames(text):
    try:
        frames = sorted({int(p) for p in text.split(",") if p.strip()})
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected frame numbers such as 1,60,120, got {text!r}")
    if not frames:
        raise argparse.ArgumentTypeError("no frame numbers given")
    return frames


def _render_kinds(text):
    kinds = [k.strip() for k in text.split(",") if k.strip()]
    bad = [k for k in kinds if k not in RENDER_KINDS]
    if bad or not kinds:
        raise argparse.ArgumentTypeError(
            f"unknown render kind {', '.join(bad) or text!r}; expected {', '.join(RENDER_KINDS)}"
        )
    return kinds


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=PROG,
        description="Average several motion-capture takes (BVH) of one action into one averaged take.",
    )
    p.add_argument("inputs", nargs="+", metavar="INPUT", help="BVH files, or folders of BVH files")
    p.add_argument("-o", "--output", required=True, metavar="OUT_DIR", help="folder for the results")
    p.add_argument("--mode", choices=MODES, default="per-bone",
                   help="per-bone: every bone aligned on its own (the paper); whole-body: one timing per take")
    p.add_argument("--iterations", type=_positive_int, default=100, help="most DBA iterations (default 100)")
    p.add_argument("--tolerance", type=_fraction, default=1e-5,
                   help="stop when the total DTW cost falls by less than this fraction (0: never stop early)")
    p.add_argument("--window", type=_positive_int, default=10, help="Gaussian smoothing window in frames (0: off)")
    p.add_argument("--init", choices=INITS, default="medoid", help="initial average (default medoid)")
    p.add_argument("--seed", type=int, default=0, help="seed for --init random")
    p.add_argument("--schedule", choices=SCHEDULES, default="plain",
                   help="plain: the paper's DBA (default); coarse-to-fine: first align to "
                        "smoothed takes (can reach lower costs; not on every motion)")
    p.add_argument("--band", type=_positive_float, default=None,
                   help="Sakoe-Chiba band as a fraction of the length, e.g. 0.1 (default: none)")
    p.add_argument("--cost", choices=COSTS, default="abs",
                   help="abs: 1-|q.p| (sign-invariant, default); dot: the paper's literal 1-q.p")
    p.add_argument("--fps", type=_positive_float, default=None,
                   help="frame rate for files whose Frame Time is missing or 0 (default 100)")
    p.add_argument("--no-root-translation", action="store_true", help="do not average the root's position")
    p.add_argument("--backend", choices=("auto", "numpy", "blender"), default="auto",
                   help="auto: Blender when bpy is available, else numpy")
    p.add_argument("--render", type=_render_kinds, default=None, metavar="KINDS",
                   help="render kick-frames and/or turntable (Blender only), e.g. kick-frames,turntable")
    p.add_argument("--frames", type=_frames, default=None, help="frames to render as kick frames, e.g. 1,80,150")
    p.add_argument("--resolution", type=_resolution, default=(640, 480), help="render size WIDTHxHEIGHT")
    p.add_argument("--engine", choices=("WORKBENCH", "CYCLES", "EEVEE"), default="WORKBENCH",
                   help="render engine (default WORKBENCH)")
    p.add_argument("--samples", type=_positive_int, default=None,
                   help="render samples (default: the engine's own; Workbench anti-aliasing passes)")
    p.add_argument("--layout", choices=("overlay", "row"), default="overlay",
                   help="turntable: takes as ghosts over the average, or side by side")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    return p


def collect_inputs(items) -> list:
    """BVH paths from files and folders, in the given order (folders sorted by name)."""
    paths = []
    for item in items:
        path = Path(item)
        if path.is_dir():
            found = sorted(q for q in path.iterdir() if q.suffix.lower() == ".bvh" and q.is_file())
            if not found:
                raise UsageError(f"{path}: folder holds no .bvh files")
            paths.extend(found)
        elif path.is_file():
            paths.append(path)
        else:
            raise UsageError(f"{path}: no such file or folder")
    seen = set()
    unique = []
    for p in paths:
        key = p.resolve()
        if key not in seen:
            seen.add(key)
            unique.append(p)
    return unique


OUTPUT_FILES = ("average.bvh", "average.blend", "metrics.json", "distances.csv", "report.html")


def check_output(out_dir: Path, inputs) -> None:
    out_dir = out_dir.resolve()
    if out_dir.exists() and not out_dir.is_dir():
        raise UsageError(f"{out_dir}: exists and is not a folder")
    outputs = {out_dir / name for name in OUTPUT_FILES}
    for p in inputs:
        if p.resolve() in outputs:
            raise UsageError(f"{p}: is an input and would be overwritten by the results; choose another -o")


def options_from_args(args) -> dict:
    """The settings every backend understands, as a plain dict."""
    return {
        "mode": args.mode, "iterations": args.iterations, "tolerance": args.tolerance,
        "window": args.window, "init": args.init, "seed": args.seed, "band": args.band,
        "cost": args.cost, "schedule": args.schedule, "fps": args.fps,
        "root_translation": not args.no_root_translation,
        "render": args.render, "frames": args.frames, "resolution": args.resolution,
        "engine": args.engine, "samples": args.samples, "layout": args.layout, "quiet": args.quiet,
    }


def progress_printer(quiet: bool):
    start = time.perf_counter()

    def report(iteration, iterations, total_cost):
        if not quiet:
            print(f"[{PROG}] iteration {iteration}/{iterations}: total DTW cost {total_cost:.6f} "
                  f"({time.perf_counter() - start:.1f} s)", file=sys.stderr, flush=True)

    return report


def write_outputs(out_dir: Path, result, metrics_extra: dict, images=None, orders=None) -> dict:
    """metrics.json, distances.csv and report.html for a result (shared by every backend).

    ``orders``: every bone's Euler order, for the report's Euler plots.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    metrics = result.to_metrics()
    metrics.update(metrics_extra)
    (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=1))
    from .report.html import write_report

    return {"metrics": out_dir / "metrics.json",
            "report": write_report(out_dir, result, images=images, orders=orders),
            "distances": out_dir / "distances.csv"}


def run_numpy(inputs, out_dir: Path, options: dict) -> int:
    """Average with the numpy core alone: BVH in, BVH + metrics + report out."""
    from .core import average_takes
    from .core.takes import bvh_from_average, take_from_bvh

    caught = []
    datas = []
    for path in inputs:
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter("always")
            datas.append(read_bvh(path, fps=options.get("fps")))
        caught.extend(str(x.message) for x in w)
    first = datas[0]
    names = first.joint_names
    for path, d in zip(inputs[1:], datas[1:]):
        if d.joint_names != names:
            missing = [n for n in names if n not in d.joint_names]
            extra = [n for n in d.joint_names if n not in names]
            detail = []
            if missing:
                detail.append(f"lacks {', '.join(missing)}")
            if extra:
                detail.append(f"has extra joints {', '.join(extra)}")
            if not detail:
                detail.append("has the same joints in another order")
            raise UsageError(f"{path}: skeleton differs from {inputs[0]}: {'; '.join(detail)}")
    takes = [take_from_bvh(d, name=Path(p).name) for d, p in zip(datas, inputs)]
    fps = {t.fps for t in takes}
    if len(fps) > 1:
        caught.append(f"takes have different frame rates ({', '.join(f'{f:g}' for f in sorted(fps))} fps); "
                      f"frames are matched one to one")
    for msg in caught:
        print(f"[{PROG}] warning: {msg}", file=sys.stderr)
    use_root = options.get("root_translation", True) and takes[0].root_positions is not None
    result = average_takes(
        [t.quats for t in takes],
        root_positions=[t.root_positions for t in takes] if use_root else None,
        mode=options["mode"], iterations=options["iterations"], tolerance=options["tolerance"],
        window=options["window"], init=options["init"], seed=options["seed"], band=options["band"],
        cost=options["cost"], schedule=options.get("schedule", "plain"),
        bone_names=names, take_names=[t.name for t in takes],
        progress=progress_printer(options.get("quiet", False)),
    )
    out_dir.mkdir(parents=True, exist_ok=True)
    root = result.root_smoothed if use_root else None
    write_bvh(out_dir / "average.bvh", bvh_from_average(first, result.smoothed, root))
    extra = {"backend": "numpy", "inputs": [str(p) for p in inputs], "fps": takes[0].fps,
             "warnings": caught}
    write_outputs(out_dir, result, extra, orders=takes[0].orders)
    if options.get("render"):
        print(f"[{PROG}] warning: --render needs Blender; run the command in Blender to render",
              file=sys.stderr)
    if not options.get("quiet"):
        print(f"[{PROG}] averaged {len(takes)} takes into {result.frames} frames in {result.iterations} "
              f"iterations ({'converged' if result.converged else 'not converged'}); mean normalized "
              f"distance {result.mean_distance * 1e3:.3f}e-3, worst bone {result.worst_bone}; "
              f"wrote {out_dir}", file=sys.stderr)
    return 0


def _blender_available() -> bool:
    if "bpy" in sys.modules:
        return True
    import importlib.util

    return importlib.util.find_spec("bpy") is not None


def main(argv=None) -> int:
    if argv is None:
        argv = sys.argv[1:]
        if "--" in sys.argv:  # inside Blender: our arguments follow "--"
            argv = sys.argv[sys.argv.index("--") + 1:]
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        inputs = collect_inputs(args.inputs)
        out_dir = Path(args.output)
        check_output(out_dir, inputs)
        options = options_from_args(args)
        backend = args.backend
        if backend == "auto":
            backend = "blender" if _blender_available() else "numpy"
        if backend == "blender":
            if not _blender_available():
                raise UsageError("--backend blender needs Blender or the bpy module")
            from .blender.batch import run_batch

            return int(run_batch(inputs, out_dir, options))
        return run_numpy(inputs, out_dir, options)
    except (UsageError, BvhError, ValueError, OSError) as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
