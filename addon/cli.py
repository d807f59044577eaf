"""Batch entry point: average BVH takes from the command line (docs/CLI.md).

    python -m addon.cli TAKE.bvh ... -o OUT_DIR [options]            numpy only
    python addon/cli.py TAKE.bvh ... -o OUT_DIR [options]             bpy module if installed
    blender -b --factory-startup --python-exit-code 1 --python addon/cli.py -- TAKE.bvh ... -o OUT_DIR

The options come from :mod:`addon.core.options`; exit status: :data:`frontend.EXIT_CODES`.
"""

from __future__ import annotations

import argparse
import sys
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

from .frontend import (  # noqa: E402
    PROG, UsageError, add_options, command_parser, estimate_bytes, guarded, log, option_type, write_set,
)
from .core.options import (  # noqa: E402
    AverageOptions, RenderOptions, parse_frames, parse_render_kinds, parse_resolution, settings_of,
)
from .core.progress import Tracker, format_seconds  # noqa: E402
from .inputs import collect_inputs, exclude  # noqa: E402
from .outputs import OutputSet  # noqa: E402

def build_parser() -> argparse.ArgumentParser:
    p = command_parser(PROG, "Average several motion-capture takes (BVH) of one action into one averaged "
                             f"take. '{PROG} compare --help' compares new takes against an average.")
    p.add_argument("inputs", nargs="+", metavar="INPUT", help="BVH files, or folders of BVH files")
    p.add_argument("-o", "--output", required=True, metavar="OUT_DIR", help="folder for the results")
    add_averaging(p)
    r = p.add_argument_group("rendering (Blender only)")
    r.add_argument("--render", type=option_type(parse_render_kinds), default=None, metavar="KINDS",
                   help="render kick-frames and/or turntable, e.g. kick-frames,turntable")
    r.add_argument("--frames", type=option_type(parse_frames), default=None,
                   help="kick frames to render, e.g. 1,40-60,80 (default: where the motion peaks)")
    default_res = "x".join(map(str, RenderOptions().resolution))
    r.add_argument("--resolution", type=option_type(parse_resolution), default=None,
                   help=f"render size WIDTHxHEIGHT (default: {default_res})")
    add_options(r, RenderOptions)
    p.add_argument("--exclude", action="append", default=[], metavar="TAKE",
                   help="leave this take out (its file name, name without .bvh, or path); repeatable")
    p.add_argument("--runner", choices=("auto", "numpy", "blender"), default="auto",
                   help="auto: Blender when bpy is available, else numpy (default: auto)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    return p


def add_averaging(p) -> None:
    """The averaging settings (and ``--paper``), as every averaging command takes them."""
    g = p.add_argument_group("averaging")
    g.add_argument("--paper", action="store_true",
                   help="the paper's exact method: cost 1-q.p, every frame pair counts, 10 frames of "
                        "smoothing, pose frames kept, the aligned frames' translations, the plain "
                        "rounds (--levels 1 --no-settle --step 1 --tolerance 1e-5), feet off; the "
                        "other options given still apply")
    add_options(g, AverageOptions, given_only=True)


def average_options(args) -> AverageOptions:
    """The averaging settings of parsed arguments: those given, the others the defaults (with
    ``--paper`` the paper's)."""
    given = {n: getattr(args, n) for n in settings_of(AverageOptions) if hasattr(args, n)}
    base = AverageOptions.paper() if getattr(args, "paper", False) else AverageOptions()
    return base.replace(**given).validated()


def options_from_args(args):
    """``(AverageOptions, RenderOptions, render kinds or None, kick frames or None)``."""
    values = {n: getattr(args, n) for n, (s, _d, _k) in settings_of(RenderOptions).items() if s.cli != ""}
    if args.resolution:
        values["width"], values["height"] = args.resolution
    return average_options(args), RenderOptions.from_mapping(values), args.render, args.frames


def progress_printer(quiet: bool):
    """A progress callback printing one line per event (and per averaging round) to stderr."""
    tracker = Tracker()

    def report(event):
        tracker.update(event)
        if quiet:
            return
        left = format_seconds(tracker.seconds_left())
        extra = f", total DTW cost {event.cost:.6f}" if event.cost is not None else ""
        when = f" ({tracker.elapsed():.1f} s{', about ' + left + ' left' if left else ''})"
        print(f"[{PROG}] {event.text()}{extra}{when}", file=sys.stderr, flush=True)

    return report


def run_numpy(inputs, out: OutputSet, options: AverageOptions, quiet=False) -> int:
    """Average with the numpy core alone: BVH in, BVH + metrics + report out (one set)."""
    from . import artifacts
    from .file_run import average_read, read_checked

    datas, caught = read_checked(inputs, options.fps)
    averaged = average_read(inputs, datas, caught, options, progress=progress_printer(quiet), log=log)
    result, takes = averaged.result, averaged.prep.takes
    done = write_set(out, lambda staging: artifacts.write_numpy_run(staging, inputs, averaged))
    if done.get("replaced") and not quiet:
        log(f"replaced the previous run's files in {out.given}: {', '.join(done['replaced'])}")
    if not quiet:
        log(f"averaged {len(takes)} takes into {result.frames} frames in {result.iterations} "
            f"rounds ({'converged' if result.converged else 'not converged'}); mean normalized "
            f"distance {result.mean_distance * 1e3:.3f}e-3, worst bone {result.worst_bone}; "
            f"wrote {out.given}")
    return 0


def main(argv=None) -> int:
    if argv is None:
        argv = sys.argv[1:]
        if "--" in sys.argv:  # inside Blender: our arguments follow "--"
            argv = sys.argv[sys.argv.index("--") + 1:]
    if argv and argv[0] == "compare":
        from . import compare_cli

        args = compare_cli.build_parser().parse_args(argv[1:])
        return guarded(lambda: compare_cli.run(args))
    if argv and argv[0] == "dataset":
        from .dataset import build_parser as dataset_parser, run as run_dataset

        parser = dataset_parser()
        add_averaging(parser)
        args = parser.parse_args(argv[1:])
        return guarded(lambda: run_dataset(args, average_options(args)))
    args = build_parser().parse_args(argv)
    return guarded(lambda: run(args))


def run(args) -> int:
    """One averaging run from parsed arguments; an exit status (errors raise, see guarded)."""
    import importlib.util

    options, render_options, kinds, frames = options_from_args(args)
    inputs = exclude(collect_inputs(args.inputs), args.exclude)
    out = OutputSet(args.output, inputs, estimate_bytes=estimate_bytes(inputs))
    out.check()
    blender = "bpy" in sys.modules or importlib.util.find_spec("bpy") is not None
    if args.runner == "blender" and not blender:
        raise UsageError("--runner blender needs Blender or the bpy module")
    if blender and args.runner != "numpy":
        from .blender.batch import run_batch

        return int(run_batch(inputs, out, options, render=kinds, frames=frames,
                             render_options=render_options, progress=progress_printer(args.quiet),
                             quiet=args.quiet))
    if kinds:  # refused before any work
        raise UsageError("--render needs Blender: run the command with blender -b --python addon/cli.py -- ...")
    return run_numpy(inputs, out, options, quiet=args.quiet)

if __name__ == "__main__":
    sys.exit(main())
