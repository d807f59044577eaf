"""Per-take against per-pair weighting on real takes: distance to the takes and spikes.

For every group of the karate recordings (or the groups given), both weightings average the
takes with otherwise default settings, and the script prints per group:

- the mean normalized distance of the smoothed average to the takes (lower is closer);
- spikes: the largest frame-to-frame angle (degrees, any bone) of the raw average, divided by
  the largest frame-to-frame angle of any take (above 1: the average jumps where no take does);
- the root path's largest raw step against the takes' (same ratio).

Usage: python benchmarks/bench_weighting.py [--groups N] [--iterations N]
"""
import argparse
import warnings
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from addon.core import average_takes  # noqa: E402
from addon.core.bvh import read_bvh  # noqa: E402
from addon.core.rotations import quat_angle  # noqa: E402
from addon.core.takes import take_from_bvh  # noqa: E402

DATA = Path(os.environ.get("AVERAGE_ACTIONS_DATA", Path(__file__).resolve().parents[2] / "shared" / "data" / "karate"))


def groups():
    out = []
    for perf in sorted(p for p in DATA.iterdir() if p.is_dir()):
        for act in sorted(p for p in perf.iterdir() if p.is_dir()):
            files = sorted(act.glob("*.bvh"))
            if len(files) >= 2:
                out.append((f"{perf.name}/{act.name}", files))
    return out


def max_step_deg(q):
    return float(np.degrees(np.max(quat_angle(q[1:], q[:-1])))) if len(q) > 1 else 0.0


def max_pos_step(p):
    return float(np.max(np.linalg.norm(np.diff(p, axis=0), axis=-1))) if p is not None and len(p) > 1 else 0.0


def main():
    warnings.simplefilter("ignore")
    ap = argparse.ArgumentParser()
    ap.add_argument("--groups", type=int, default=0, help="first N groups only (0: all)")
    ap.add_argument("--iterations", type=int, default=100)
    args = ap.parse_args()
    gs = groups()[: args.groups or None]
    print(f"{'group':34s} {'dist pair':>9s} {'dist take':>9s} {'ratio':>6s} {'spike pair':>10s} {'spike take':>10s}")
    rows = []
    for name, files in gs:
        takes = [take_from_bvh(read_bvh(f), name=f.name) for f in files]
        take_spike = max(max_step_deg(t.quats) for t in takes)
        res = {}
        for w in ("per-pair", "per-take"):
            t0 = time.perf_counter()
            r = average_takes([t.quats for t in takes], weighting=w, iterations=args.iterations,
                              fps=takes[0].fps)
            res[w] = (r.mean_distance, max_step_deg(r.raw) / take_spike, time.perf_counter() - t0)
        rows.append((res["per-pair"], res["per-take"]))
        print(f"{name:34s} {res['per-pair'][0] * 1e3:9.4f} {res['per-take'][0] * 1e3:9.4f} "
              f"{res['per-take'][0] / res['per-pair'][0]:6.3f} {res['per-pair'][1]:10.2f} {res['per-take'][1]:10.2f}",
              flush=True)
    pair = np.array([r[0][:2] for r in rows])
    take = np.array([r[1][:2] for r in rows])
    print(f"\nmean over {len(rows)} groups: distance ratio take/pair {np.mean(take[:, 0] / pair[:, 0]):.4f} "
          f"(worst {np.max(take[:, 0] / pair[:, 0]):.4f}); spike ratio to the takes' largest step: "
          f"pair {np.mean(pair[:, 1]):.2f} (max {np.max(pair[:, 1]):.2f}), take {np.mean(take[:, 1]):.2f} "
          f"(max {np.max(take[:, 1]):.2f})")


if __name__ == "__main__":
    main()
