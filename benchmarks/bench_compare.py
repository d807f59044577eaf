"""Comparing takes against a reference on the real karate recordings: how often a normal take
leaves the normal range, and how a take of another technique does.

For every one of the 24 groups (``ShoriunRiu_<n>/<technique>_<side>``, 10 takes each):

* leave one out: the average of 9 takes is the reference, the 10th is compared (by default
  ``sample9``; ``--folds 10`` holds out every take in turn). Printed: the share of bone-frames
  at least 2 spreads from the average (degrees aside), the number of flagged bones and the
  worst ones (with their largest angle beyond the reference mean);
* in sample: a take of the reference itself, compared against it (``sample0``);
* the median bone percentile of the held-out take (the share of reference takes closer).

Then the other technique: every front kick (mae geri) of a performer and side against the
average of the same performer's side kicks (yoko geri), with how often the kicking leg's thigh
is flagged. Last, the mean number of flagged bones at stricter thresholds, for the held-out
takes and for the other technique.

Usage:  python benchmarks/bench_compare.py [--iterations 30] [--folds 1] [--groups a,b]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from addon.core import average_takes  # noqa: E402
from addon.core.bvh import read_bvh  # noqa: E402
from addon.core.compare import compare_take  # noqa: E402
from addon.core.reference import build_reference  # noqa: E402
from addon.core.takes import take_from_bvh  # noqa: E402

DATA = Path(os.environ.get("AVERAGE_ACTIONS_DATA", REPO.parent / "shared" / "data" / "karate"))
THRESHOLDS = ((2.0, 10.0), (3.0, 15.0), (3.0, 20.0))


def load(group: Path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # every file says "Frame Time: 0.0": 100 Hz
        datas = [read_bvh(group / f"sample{k}.bvh", fps=100.0) for k in range(10)]
    return datas, [take_from_bvh(d, f"{group.parent.name}/{group.name}/sample{k}") for k, d in enumerate(datas)]


def reference(datas, takes, iterations):
    t0 = time.perf_counter()
    result = average_takes([t.quats for t in takes], bone_names=takes[0].bones,
                           take_names=[t.name for t in takes], iterations=iterations)
    t1 = time.perf_counter()
    ref = build_reference(result, offsets=np.stack([j.offset for j in datas[0].joints]),
                          parents=takes[0].parents, orders=takes[0].orders, fps=100.0)
    return ref, t1 - t0, time.perf_counter() - t1


def worst(c, n=3):
    return ", ".join(f"{b} {max(iv['max_excess_deg'] for iv in c.intervals[b]):.0f}"
                     for b in c.flagged_bones[:n]) or "-"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, default=30, help="DBA iterations of every average")
    ap.add_argument("--folds", type=int, default=1, help="held-out takes per group (1..10)")
    ap.add_argument("--groups", default="", help="comma-separated substrings of the groups to run")
    args = ap.parse_args(argv)
    if not (DATA / "ShoriunRiu_1").is_dir():
        sys.exit(f"no karate data at {DATA} (set AVERAGE_ACTIONS_DATA)")
    groups = sorted(p for p in DATA.glob("ShoriunRiu_*/*") if p.is_dir())
    if args.groups:
        groups = [g for g in groups if any(s in str(g) for s in args.groups.split(","))]
    folds = max(1, min(10, args.folds))
    print(f"karate data: {DATA}; {args.iterations} DBA iterations; numpy {np.__version__}; "
          f"{os.cpu_count()} cores")
    print()
    print("| group | frames | held out | share >= 2 spreads | flagged bones | worst (degrees beyond the mean) "
          "| median percentile | in sample: share / flagged | average s | reference s | compare s |")
    print("| --- | ---: | --- | ---: | ---: | --- | ---: | ---: | ---: | ---: | ---: |")
    loo_share, loo_flags, in_share, in_flags = [], [], [], []
    strict_loo = {th: [] for th in THRESHOLDS}
    for g in groups:
        datas, takes = load(g)
        for fold in range(folds):
            held = 9 - fold
            keep = [k for k in range(10) if k != held]
            ref, t_avg, t_ref = reference([datas[k] for k in keep], [takes[k] for k in keep], args.iterations)
            t0 = time.perf_counter()
            c = compare_take(ref, takes[held].quats, take_name=takes[held].name, fps=100.0)
            t_cmp = time.perf_counter() - t0
            inside = compare_take(ref, takes[keep[0]].quats, take_name=takes[keep[0]].name, fps=100.0)
            for th in THRESHOLDS:
                strict_loo[th].append(len(compare_take(ref, takes[held].quats, take_name="x", fps=100.0,
                                                       threshold_spreads=th[0], threshold_deg=th[1]).flagged_bones))
            loo_share.append(c.share_beyond_spreads)
            loo_flags.append(len(c.flagged_bones))
            in_share.append(inside.share_beyond_spreads)
            in_flags.append(len(inside.flagged_bones))
            print(f"| {g.parent.name}/{g.name} | {ref.frames} | sample{held} | {c.share_beyond_spreads:.3f} | "
                  f"{len(c.flagged_bones)} | {worst(c)} | {np.median(c.bone_percentile):.0f} | "
                  f"{inside.share_beyond_spreads:.3f} / {len(inside.flagged_bones)} | {t_avg:.1f} | {t_ref:.2f} | "
                  f"{t_cmp:.2f} |", flush=True)
    print()
    print(f"held out ({len(loo_share)} takes): share >= 2 spreads median {np.median(loo_share):.3f}, "
          f"mean {np.mean(loo_share):.3f}, max {np.max(loo_share):.3f}; flagged bones median "
          f"{np.median(loo_flags):.0f}, mean {np.mean(loo_flags):.1f}, none in {sum(f == 0 for f in loo_flags)}")
    print(f"in sample: share median {np.median(in_share):.3f}; flagged bones mean {np.mean(in_flags):.1f}")

    print()
    print("| reference (yoko geri) | compared (mae geri) | takes | share >= 2 spreads, mean | flagged bones, mean "
          "| kicking thigh flagged | kicking leg among the 3 worst | worst bones (take 0) |")
    print("| --- | --- | ---: | ---: | ---: | ---: | ---: | --- |")
    strict_other = {th: [] for th in THRESHOLDS}
    for performer in ("ShoriunRiu_1", "ShoriunRiu_2"):
        for side in ("left", "right"):
            yoko, mae = DATA / performer / f"yoko_geri_{side}", DATA / performer / f"mae_geri_{side}"
            if args.groups and not any(s in str(yoko) or s in str(mae) for s in args.groups.split(",")):
                continue
            datas, takes = load(yoko)
            ref, _, _ = reference(datas[:9], takes[:9], args.iterations)
            _, others = load(mae)
            thigh = f"{side.capitalize()}Thigh"
            leg = tuple(f"{side.capitalize()}{p}" for p in ("Thigh", "Leg", "Foot"))
            cs = [compare_take(ref, t.quats, take_name=t.name, fps=100.0) for t in others]
            for t in others:
                for th in THRESHOLDS:
                    strict_other[th].append(len(compare_take(ref, t.quats, take_name="x", fps=100.0,
                                                             threshold_spreads=th[0],
                                                             threshold_deg=th[1]).flagged_bones))
            print(f"| {performer}/yoko_geri_{side} | mae_geri_{side} | {len(cs)} | "
                  f"{np.mean([c.share_beyond_spreads for c in cs]):.3f} | "
                  f"{np.mean([len(c.flagged_bones) for c in cs]):.1f} | "
                  f"{sum(thigh in c.flagged_bones for c in cs)}/{len(cs)} | "
                  f"{sum(any(b in leg for b in c.flagged_bones[:3]) for c in cs)}/{len(cs)} | {worst(cs[0])} |",
                  flush=True)

    print()
    print("| thresholds (spreads, degrees; 0.05 s) | flagged bones, held-out takes (mean) "
          "| flagged bones, other technique (mean) |")
    print("| --- | ---: | ---: |")
    for th in THRESHOLDS:
        other = f"{np.mean(strict_other[th]):.1f}" if strict_other[th] else "n/a"
        print(f"| {th[0]:g}, {th[1]:g} | {np.mean(strict_loo[th]):.1f} | {other} |")


if __name__ == "__main__":
    main()
