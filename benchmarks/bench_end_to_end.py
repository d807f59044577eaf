"""End to end on long takes: 30 takes x 20 bones x about 1200 frames with the product's defaults.

The takes are the real karate takes of ``ShoriunRiu_1/mae_geri_right`` interpolated (slerp, so
no repeated frames) to ``--variants`` rates from 9 to 11 times theirs (3: 9, 10 and 11; about
1000-1500 frames, like a 10 s kick recorded at 120 Hz; 100 takes: ``--takes 100 --variants 10``),
averaged with
``average_takes`` and the default options (medoid start, plain schedule, tolerance, smoothing,
measures), on the compiled backend and, with ``--numpy``, the numpy one; then the same with
the paper's plain rounds (``levels=1``, no settled bones: the peer in the same run). Prints the
seconds of every stage (compile or cache load, start, averaging rounds, measures), the rounds
(coarse levels' too) and why they stopped, the aligned cells (frame pairs x bones: the work,
whatever the machine), the per-round time and the cost reached.

``--smoothing``: instead, the peak memory (max RSS of a child process) of smoothing 20 bones x
4000 frames with a 240-frame window (2 s at 120 fps) against a child that only holds the data.

Usage:  python benchmarks/bench_end_to_end.py [--takes 30] [--variants 3] [--threads 0]
            [--numpy] [--iterations N] [--variant NAME=key=value,...] [--json OUT.json]
        python benchmarks/bench_end_to_end.py --smoothing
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


def long_takes(n_takes: int, variants: int = 3):
    """The karate takes at ``variants`` rates spread over 9 to 11 times theirs, the first ``n_takes``."""
    import numpy as np

    from addon.core.timebase import resample_to_rate

    base = karate_quats()
    takes = [resample_to_rate(t, None, 100.0, 100.0 * f)[0] for f in np.linspace(9, 11, variants) for t in base]
    return takes[:n_takes]


def run(takes, backend: str, threads: int, iterations, name="defaults", **variant):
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

    settings = dict(backend=backend, threads=threads, **variant)
    if iterations is not None:
        settings["iterations"] = iterations
    t1 = time.perf_counter()
    result = average_takes(takes, fps=100, progress=progress, **settings)
    end = time.perf_counter()
    names = list(stages)
    out = {"variant": name, "backend": backend, "threads": threads, "compile_s": compile_s,
           "total_s": end - t0, "rounds": result.iterations, "stop_reason": result.stop_reason,
           "final_cost": float(min(result.cost_history)) if result.cost_history else None,
           "distance": float(result.bone_mean_raw.mean()), "cells": result.settings["cells"],
           "levels": " ".join(f"1/{f}: {n}" for f, n in result.settings["level_rounds"]) or "-",
           "load": os.getloadavg()[0]}
    starts = [stages[n][0] for n in names] + [end]
    starts[0] = t1
    for k, n in enumerate(names):
        out[f"{n}_s"] = starts[k + 1] - starts[k]
    if len(rounds) > 1:
        gaps = sorted(b - a for a, b in zip(rounds, rounds[1:]))
        out["round_median_s"] = gaps[len(gaps) // 2]
    return out


SMOOTH_CHILD = """
import resource, sys, time
import numpy as np
sys.path.insert(0, {repo!r})
from addon.core.smoothing import smooth_quaternions
rng = np.random.default_rng(0)
q = rng.normal(size=({frames}, {bones}, 4))
q /= np.linalg.norm(q, axis=-1, keepdims=True)
t0 = time.perf_counter()
if {window}:
    smooth_quaternions(q, {window})
print(time.perf_counter() - t0, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)
"""


def smoothing_memory(frames=4000, bones=20, window=240):
    """Peak memory (MB, max RSS of a child process) and seconds of smoothing, and of a child
    that only holds the same data (the peer)."""
    import subprocess

    print(f"Smoothing {bones} bones x {frames} frames, window {window} frames (2 s at 120 fps); "
          "max RSS of a child process\n")
    print("| case | peak MB | seconds |\n| --- | --- | --- |")
    for label, w in (("data only (peer)", 0), (f"smoothing, window {window}", window)):
        code = SMOOTH_CHILD.format(repo=str(REPO), frames=frames, bones=bones, window=w)
        secs, peak = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                    check=True).stdout.split()
        print(f"| {label} | {float(peak):.0f} | {float(secs):.2f} |")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--takes", type=int, default=30)
    ap.add_argument("--variants", type=int, default=3, help="rates per karate take (10 for 100 takes)")
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--numpy", action="store_true", help="also run the numpy backend (slow: about 25 minutes)")
    ap.add_argument("--iterations", type=int)
    ap.add_argument("--variant", action="append", default=[],
                    help="another run with these settings, e.g. levels=3,settle=true=... (repeatable; "
                         "default: the plain rounds, levels=1,settle=false)")
    ap.add_argument("--smoothing", action="store_true", help="measure the smoothing's peak memory instead")
    ap.add_argument("--json")
    args = ap.parse_args()
    import numpy as np

    if args.smoothing:
        smoothing_memory()
        return

    takes = long_takes(args.takes, args.variants)
    lengths = [len(t) for t in takes]
    print(f"Machine: {os.cpu_count()} cores ({platform.processor() or platform.machine()}), Python "
          f"{platform.python_version()}, numpy {np.__version__}")
    print(f"{len(takes)} takes x {takes[0].shape[1]} bones x {min(lengths)}-{max(lengths)} frames "
          "(slerp-interpolated karate takes); the machine is shared, so compare rows of one run\n")
    rows = [run(takes, "auto", args.threads, args.iterations)]
    if args.numpy:
        rows.append(run(takes, "numpy", args.threads, args.iterations))
    for text in args.variant or ["plain=levels=1,settle=false"]:
        name, _, pairs = text.partition("=")
        values = {}
        for pair in filter(None, pairs.split(",")):
            k, _, v = pair.partition("=")
            values[k] = {"true": True, "false": False}.get(v.lower(), v)
            for kind in (int, float):
                try:
                    values[k] = kind(v)
                    break
                except ValueError:
                    pass
        rows.append(run(takes, "auto", args.threads, args.iterations, name=name, **values))
    keys = ["variant", "backend", "total_s", "compile_s", "start_s", "average_s", "measure_s", "rounds",
            "levels", "cells", "round_median_s", "stop_reason", "final_cost", "distance", "load"]
    print("| " + " | ".join(keys) + " |")
    print("|" + " --- |" * len(keys))
    for r in rows:
        cells = []
        for k in keys:
            v = r.get(k, "-")
            cells.append(f"{v:.4g}" if isinstance(v, float) else str(v))
        print("| " + " | ".join(cells) + " |")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
