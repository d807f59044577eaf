"""``average-actions compare``: hold new takes against an average (numpy only; docs/COMPARE.md).

    python -m addon.cli compare REFERENCE NEW.bvh [NEW.bvh | FOLDER ...] -o OUT_DIR [options]

``OUT_DIR`` receives ``compare.json`` and ``compare.html`` (one sub-folder per take when there are
several), as one output set.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from . import artifacts
from .core.options import CompareOptions, settings_of
from .frontend import PROG, UsageError, add_options, command_parser, log, write_set
from .inputs import collect_files, label_stem, take_labels
from .outputs import OutputSet

COMPARE_MEMBERS = (artifacts.COMPARE_JSON, artifacts.COMPARE_HTML)  # one take's set


def build_parser() -> argparse.ArgumentParser:
    p = command_parser(f"{PROG} compare", "Compare new takes against an average: where, when and by how "
                                          "much each leaves the range the reference takes span.")
    p.add_argument("reference", metavar="REFERENCE",
                   help="an averaging run's output folder, or its reference.npz")
    p.add_argument("inputs", nargs="+", metavar="NEW", help="BVH files, or folders of BVH files")
    p.add_argument("-o", "--output", required=True, metavar="OUT_DIR", help="folder for the results")
    add_options(p, CompareOptions)
    p.add_argument("--fps", type=float, default=None,
                   help="frame rate of files whose Frame Time is missing or 0 (default 100)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    return p


def run(args) -> int:
    """One comparison run from parsed arguments; an exit status (errors raise)."""
    from .core.compare import compare_take
    from .core.reference import load_reference
    from .core.takes import take_from_bvh
    from .file_run import read_noting

    opts = CompareOptions.from_mapping({n: getattr(args, n) for n in settings_of(CompareOptions)})
    paths = collect_files(args.inputs)
    given = Path(args.reference)
    ref_file = given / artifacts.REFERENCE if given.is_dir() else given
    if not ref_file.is_file():
        raise UsageError(f"{args.reference}: no reference.npz there (run an average first; every run writes one)")
    several = len(paths) > 1
    labels = take_labels(paths)
    folders = ([str(Path(args.output) / label_stem(lab).replace("/", "_")) for lab in labels] if several
               else [args.output])  # one folder (and one set) per take
    outs = [OutputSet(f, paths + [ref_file], kind="compare", members=COMPARE_MEMBERS) for f in folders]
    for out in outs:
        out.check()
    reference = load_reference(ref_file)  # a ReferenceFileError is one line naming the file (exit 2)
    results = []  # every take is compared before any set is written
    for path, label in zip(paths, labels):
        data, notes = read_noting(path, args.fps)
        for note in notes:
            log(f"warning: {note}")
        take = take_from_bvh(data, name=label)
        missing = [b for b in reference.bone_names if b not in take.bones]
        if missing:
            raise UsageError(f"{path}: lacks the reference's bones {', '.join(missing[:8])}")
        results.append(compare_take(
            reference, take.quats, take_name=label, fps=take.fps, bone_names=take.bones,
            mode=opts.compare_mode, threshold_spreads=opts.threshold_spreads,
            threshold_deg=opts.threshold_deg, min_seconds=opts.min_seconds,
            spread_floor_deg=opts.spread_floor_deg))
        if not args.quiet:
            log(f"{label}: flagged bones {', '.join(results[-1].flagged_bones[:5]) or 'none'}")
    for out, comparison in zip(outs, results):
        write_set(out, lambda staging: artifacts.write_comparison(staging, comparison, reference))
    if not args.quiet:
        log(f"compared {len(results)} take{'s' if several else ''} with {ref_file}; wrote {args.output}")
    return 0
