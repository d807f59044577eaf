"""DBA speed and memory: Average Actions' numpy core against tslearn's numba-compiled DBA.

Both run on identical arrays (sign-aligned unit quaternions, every take resampled to the
longest), start from the same initial average (the first take) and run the same number of
iterations without early stopping. tslearn averages one bone at a time (its
``dtw_barycenter_averaging`` takes one multivariate series set), so its time is the sum over
bones; ours aligns every bone of every take in one batched call. Every case runs in a fresh
child process, so that peak memory (``ru_maxrss`` above the process's baseline after imports)
belongs to that case alone.

Workloads:
  (a) the paper's: 10 takes x 16 bones x 249 frames, 100 iterations, per-bone;
  (b) the real takes of ShoriunRiu_1/mae_geri_right (10 takes x 20 bones, 110-134 frames);
  (c) growth: 250 / 1000 / 4000 frames x 10 / 50 takes (19 bones), a few iterations.

Ours runs twice: with the paper's plain schedule (one alignment per iteration, like tslearn)
and with the default coarse-to-fine schedule (whose smoothed-stage iterations also measure the
cost on the takes themselves, one more alignment without paths).

Usage:  python benchmarks/bench_dba.py [--quick] [--skip-growth] [--json OUT.json]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("AVERAGE_ACTIONS_DATA", REPO.parent / "shared" / "data" / "karate"))


def synthetic(n_takes, n_bones, n_frames, seed=0):
    """Smooth random rotations: a shared motion with per-take timing and noise."""
    import numpy as np

    from addon.core.pipeline import prepare_takes
    from addon.core.rotations import euler_to_quat

    rng = np.random.default_rng(seed)
    t = np.linspace(0, 1, n_frames)
    freqs = rng.uniform(0.5, 3.0, size=(n_bones, 3))
    phases = rng.uniform(0, 2 * np.pi, size=(n_bones, 3))
    amps = rng.uniform(0.2, 1.2, size=(n_bones, 3))
    takes = []
    for _ in range(n_takes):
        warp = t + 0.05 * np.sin(2 * np.pi * (t * rng.uniform(0.5, 1.5) + rng.uniform()))
        warp = np.clip(warp, 0, 1)
        ang = amps[None] * np.sin(2 * np.pi * freqs[None] * warp[:, None, None] + phases[None])
        ang = ang + rng.normal(scale=0.01, size=ang.shape)
        takes.append(euler_to_quat(ang, "XYZ"))
    return np.stack(prepare_takes(takes))


def real_takes():
    import warnings

    import numpy as np

    from addon.core.bvh import read_bvh
    from addon.core.pipeline import prepare_takes
    from addon.core.resample import resample_nearest
    from addon.core.takes import take_from_bvh

    folder = DATA / "ShoriunRiu_1" / "mae_geri_right"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        takes = [take_from_bvh(read_bvh(p)).quats for p in sorted(folder.glob("*.bvh"))]
    takes = prepare_takes(takes)
    n = max(len(t) for t in takes)
    return np.stack([resample_nearest(t, n) for t in takes])


def make_case(spec):
    if spec["kind"] == "real":
        return real_takes()
    return synthetic(spec["takes"], spec["bones"], spec["frames"])


def run_child(spec) -> dict:
    """In the child: build the arrays, measure the baseline, run, report."""
    import numpy as np

    takes = make_case(spec)
    # warm up (numba compilation for tslearn, page faults for both) outside the measurement
    impl = spec["impl"]
    if impl == "tslearn":
        import warnings

        warnings.simplefilter("ignore")
        from tslearn.barycenters import dtw_barycenter_averaging

        small = takes[:2, :20, 0]
        dtw_barycenter_averaging(small, max_iter=1, tol=-1.0, init_barycenter=small[0])
    else:
        from addon.core.dba import dba

        dba(takes[:2, :20, :1], iterations=1, tolerance=0, init="first")
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    iters = spec["iterations"]
    t0 = time.perf_counter()
    if impl == "tslearn":
        for b in range(takes.shape[2]):
            x = takes[:, :, b]
            dtw_barycenter_averaging(x, max_iter=iters, tol=-1.0, init_barycenter=x[0])
    else:
        dba(takes, mode=spec.get("mode", "per-bone"), iterations=iters, tolerance=0, init="first",
            schedule=spec.get("schedule", "coarse-to-fine"))
    seconds = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {"seconds": seconds, "per_iteration": seconds / max(iters, 1),
            "peak_mb": max(peak - base, 0) / 1024.0, "shape": list(takes.shape)}


def measure(spec) -> dict:
    cmd = [sys.executable, __file__, "--child", json.dumps(spec)]
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if proc.returncode != 0:
        raise RuntimeError(f"benchmark case {spec} failed:\n{proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


IMPLS = ("plain", "ours", "tslearn")  # ours = the default coarse-to-fine schedule


def table(rows, title):
    head = (f"{'workload':40s} {'plain s/it':>10s} {'c2f s/it':>9s} {'tslearn s/it':>12s} "
            f"{'plain/ts':>8s} {'c2f/ts':>7s} {'ours MB':>8s} {'tslearn MB':>10s}")
    lines = [title, head, "-" * len(head)]
    for r in rows:
        ts = r["tslearn"]["per_iteration"]
        c2f = r.get("ours")
        c2f_s = f"{c2f['per_iteration']:9.4f}" if c2f else f"{'-':>9s}"
        c2f_r = f"{c2f['per_iteration'] / ts:7.2f}" if c2f else f"{'-':>7s}"
        ours_mb = max(r["plain"]["peak_mb"], c2f["peak_mb"] if c2f else 0)
        lines.append(f"{r['name']:40s} {r['plain']['per_iteration']:10.4f} {c2f_s} "
                     f"{ts:12.4f} {r['plain']['per_iteration'] / ts:8.2f} {c2f_r} "
                     f"{ours_mb:8.0f} {r['tslearn']['peak_mb']:10.0f}")
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--quick", action="store_true", help="fewer iterations (10 instead of 100)")
    ap.add_argument("--skip-growth", action="store_true", help="only workloads (a) and (b)")
    ap.add_argument("--growth-only", action="store_true", help="only workload (c)")
    ap.add_argument("--json", help="also write the results to this file")
    args = ap.parse_args()
    if args.child:
        print(json.dumps(run_child(json.loads(args.child))))
        return
    iters = 10 if args.quick else 100
    cases = [
        ("(a) paper: 10 takes x 16 bones x 249 fr", dict(kind="synthetic", takes=10, bones=16, frames=249, iterations=iters)),
        ("(b) real: mae_geri_right, 10 takes", dict(kind="real", iterations=iters)),
    ]
    growth = []
    if not args.skip_growth:
        for n_takes in (10, 50):
            for frames in (250, 1000, 4000):
                it = 5 if frames <= 250 else (2 if frames <= 1000 else 1)
                growth.append((f"(c) {n_takes} takes x 19 bones x {frames} fr ({it} it)",
                               dict(kind="synthetic", takes=n_takes, bones=19, frames=frames, iterations=it)))
    results = {}
    if args.growth_only:
        cases = []
    for group, items in (("main", cases), ("growth", growth)):
        rows = []
        for name, spec in items:
            row = {"name": name}
            for impl in (IMPLS if group == "main" else ("plain", "tslearn")):
                if impl == "plain":
                    row[impl] = measure(dict(spec, impl="ours", schedule="plain"))
                else:
                    row[impl] = measure(dict(spec, impl=impl))
                print(f"  {name} [{impl}]: {row[impl]['per_iteration']:.4f} s/iteration, "
                      f"{row[impl]['peak_mb']:.0f} MB", file=sys.stderr, flush=True)
            rows.append(row)
        results[group] = rows
    print()
    if results["main"]:
        print(table(results["main"], "DBA seconds per iteration: ours (numpy, batched; the paper's plain schedule and the "
                                     "default coarse-to-fine) vs tslearn (numba), same arrays"))
    if results["growth"]:
        print()
        print(table(results["growth"], "Growth with frames and takes (peak memory above the baseline)"))
    import numpy
    print(f"\nnumpy {numpy.__version__}, Python {sys.version.split()[0]}, {os.cpu_count()} cores")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
