"""Plain, coarse-to-fine, best-of-both, best-of-both from several starts (``--starts``, 3 by
default: the first take, then the takes closest to the others along the diagonal) and the
automatic starts (``starts="auto"`` with ``--budget``, the product's by default: further starts and
both schedules within that many times the first run's aligned cells) against
tslearn's DBA, bone by bone, on every karate group (or the first N): tslearn and the first run
of every variant start from the first take; the same sign-aligned and
resampled quaternions, 100 rounds without early stopping, no smoothing; every average is
measured the same way (normalized DTW distance, cost 1 - |q.p|, mean over the takes).

Prints per group the mean and the worst bone's ratio to tslearn for each schedule, then a
summary with the seconds of every variant (the machine: see the first line).
Usage: python benchmarks/bench_starts.py [--groups N] [--iterations N] [--starts N] [--budget X] [--step S]
(``--step 1``: the paper's update; the default is the product's)
"""
import argparse
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from addon.core import average_takes  # noqa: E402
from addon.core.bvh import read_bvh  # noqa: E402
from addon.core.dtw import dtw, normalized_distance  # noqa: E402
from addon.core.takes import take_from_bvh  # noqa: E402

DATA = Path(os.environ.get("AVERAGE_ACTIONS_DATA", Path(__file__).resolve().parents[2] / "shared" / "data" / "karate"))
SCHEDULES = ("plain", "coarse-to-fine", "best", "starts", "auto")


def tslearn_per_bone(resampled, iterations):
    from tslearn.barycenters import dtw_barycenter_averaging

    n_k, n_l, n_b = resampled.shape[:3]
    out = np.empty(n_b)
    for b in range(n_b):
        series = np.ascontiguousarray(resampled[:, :, b])
        bary = dtw_barycenter_averaging(series, init_barycenter=series[0].copy(), max_iter=iterations, tol=-1)
        bary = bary / np.linalg.norm(bary, axis=-1, keepdims=True)
        cost = dtw(np.broadcast_to(bary, (n_k, n_l, 4)), series, cost="abs", return_paths=False).cost
        out[b] = normalized_distance(cost, n_l, n_l).mean()
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="Needs the karate takes (AVERAGE_ACTIONS_DATA, default ../shared/data/karate) "
                                        "and tslearn.")
    ap.add_argument("--groups", type=int, default=0, help="only the first N groups (default: all)")
    ap.add_argument("--iterations", type=int, default=100, help="rounds of every run (default: 100)")
    ap.add_argument("--starts", type=int, default=3, help="starts of the several-starts variant (default: 3)")
    ap.add_argument("--budget", type=float, default=None, help="work budget of the automatic starts (default: the product's)")
    ap.add_argument("--step", type=float, default=None, help="the rounds' largest update step (default: the product's)")
    ap.add_argument("--only", default=",".join(SCHEDULES), help=f"these variants (default: {','.join(SCHEDULES)})")
    args = ap.parse_args()
    chosen = [s for s in SCHEDULES if s in args.only.split(",")]
    if not DATA.is_dir():
        raise SystemExit(f"no karate takes in {DATA} (set AVERAGE_ACTIONS_DATA)")
    warnings.simplefilter("ignore")
    groups = [(f"{p.name}/{a.name}", sorted(a.glob("*.bvh")))
              for p in sorted(DATA.iterdir()) if p.is_dir() for a in sorted(p.iterdir()) if a.is_dir()]
    groups = groups[: args.groups or None]
    print(f"Machine: {os.cpu_count()} cores, numpy {np.__version__}; ratios to tslearn in the same run")
    print(f"{'group':32s} " + " ".join(f"{s[:6]:>6s} mean/max" for s in chosen) + "  seconds")
    worst = {s: [] for s in SCHEDULES}
    means = {s: [] for s in SCHEDULES}
    seconds = {s: 0.0 for s in SCHEDULES}
    variants = {s: dict(schedule=s) for s in SCHEDULES[:3]}
    variants["starts"] = dict(schedule="best", starts=args.starts)
    variants["auto"] = dict(schedule="plain", starts="auto", **({} if args.budget is None else {"budget": args.budget}))
    for name, files in groups:
        takes = [take_from_bvh(read_bvh(f), name=f.name) for f in files]
        q = [t.quats for t in takes]
        res, secs = {}, {}
        for s in chosen:
            t0 = time.perf_counter()
            res[s] = average_takes(q, iterations=args.iterations, tolerance=0, window=0, init="first",
                                   levels=1, settle=False, **({} if args.step is None else {"step": args.step}),
                                   **variants[s])
            secs[s] = time.perf_counter() - t0
            seconds[s] += secs[s]
        theirs = tslearn_per_bone(res[chosen[0]].resampled, args.iterations)
        cells = []
        for s in chosen:
            ratio = res[s].bone_mean / theirs
            worst[s].append(ratio.max())
            means[s].append(ratio.mean())
            cells.append(f"{ratio.mean():6.3f}/{ratio.max():5.3f}")
        print(f"{name:32s} " + "   ".join(cells) + "  " + " ".join(f"{secs[s]:.1f}" for s in chosen),
              flush=True)
    print()
    for s in chosen:
        w = np.array(worst[s])
        print(f"{s:15s} mean ratio {np.mean(means[s]):.4f}; worst bone over all groups {w.max():.4f}; "
              f"groups with a bone > 0.5 % worse than tslearn: {int((w > 1.005).sum())} of {len(w)}; "
              f"{seconds[s]:.0f} s")


if __name__ == "__main__":
    main()
