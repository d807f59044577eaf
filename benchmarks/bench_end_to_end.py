"""End to end on long takes: 30 takes x 20 bones x about 1200 frames with the product's defaults.

The takes are the real karate takes of ``ShoriunRiu_1/mae_geri_right`` upsampled 9, 10 and 11
times by nearest neighbour (990-1474 frames, like a 10 s kick recorded at 120 Hz), averaged with
``average_takes`` and the default options (medoid start, plain schedule, tolerance, smoothing,
measures), on the compiled backend and, with ``--numpy``, the numpy one. Prints the seconds of
every stage (compile or cache load, start, averaging rounds, measures), the rounds and why they
stopped, and the per-round time.

Usage:  python benchmarks/bench_end_to_end.py [--takes 30] [--factors 9,10,11] [--threads 0]
            [--numpy] [--iterations N] [--json OUT.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))
from bench_dba import karate_quats  # noqa: E402  (one reader of the karate takes for the benchmarks)


def long_takes(n_takes: int, factors):
    from addon.core.resample import resample_nearest

    base = karate_quats()
    takes = [resample_nearest(t, len(t) * f) for f in factors for t in base]
    return takes[:n_takes]


def run(takes, backend: str, threads: int, iterations):
    from addon.core import dtw as D
    from addon.core.pipeline import average_takes

    t0 = time.perf_counter()
    compile_s = D.warm_up() if backend != "numpy" else 0.0
    stages: dict = {}
    rounds = []

    def progress(ev):
        now = time.perf_counter()
        stages.setdefault(ev.stage, [now, now])[1] = now
        if ev.stage == "average" and ev.step:
            rounds.append(now)

    settings = dict(backend=backend, threads=threads)
    if iterations is not None:
        settings["iterations"] = iterations
    t1 = time.perf_counter()
    result = average_takes(takes, fps=100, progress=progress, **settings)
    end = time.perf_counter()
    names = list(stages)
    out = {"backend": backend, "threads": threads, "compile_s": compile_s, "total_s": end - t0,
           "rounds": result.iterations, "stop_reason": result.stop_reason,
           "final_cost": float(result.cost_history[-1]) if result.cost_history else None}
    starts = [stages[n][0] for n in names] + [end]
    starts[0] = t1
    for k, n in enumerate(names):
        out[f"{n}_s"] = starts[k + 1] - starts[k]
    if len(rounds) > 1:
        gaps = sorted(b - a for a, b in zip(rounds, rounds[1:]))
        out["round_median_s"] = gaps[len(gaps) // 2]
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--takes", type=int, default=30)
    ap.add_argument("--factors", default="9,10,11")
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--numpy", action="store_true", help="also run the numpy backend (slow: about 25 minutes)")
    ap.add_argument("--iterations", type=int)
    ap.add_argument("--json")
    args = ap.parse_args()
    import numpy as np

    takes = long_takes(args.takes, [int(f) for f in args.factors.split(",")])
    lengths = [len(t) for t in takes]
    print(f"Machine: {os.cpu_count()} cores ({platform.processor() or platform.machine()}), Python "
          f"{platform.python_version()}, numpy {np.__version__}")
    print(f"{len(takes)} takes x {takes[0].shape[1]} bones x {min(lengths)}-{max(lengths)} frames, defaults\n")
    rows = [run(takes, "auto", args.threads, args.iterations)]
    if args.numpy:
        rows.append(run(takes, "numpy", args.threads, args.iterations))
    keys = ["backend", "total_s", "compile_s", "start_s", "average_s", "measure_s", "rounds", "round_median_s",
            "stop_reason", "final_cost"]
    print("| " + " | ".join(keys) + " |")
    print("|" + " --- |" * len(keys))
    for r in rows:
        cells = []
        for k in keys:
            v = r.get(k, "-")
            cells.append(f"{v:.3f}" if isinstance(v, float) else str(v))
        print("| " + " | ".join(cells) + " |")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
