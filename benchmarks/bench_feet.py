"""The average's root path and feet against its takes': time-map translations and foot locking.

Per group (the two walk fixtures of tests/fixtures/realdata.py, then every karate group) the
takes are averaged as the command line does (core.prepare.average_recordings) three ways: the
aligned-frames translations (the --paper behaviour), the time map, and the time map with
--feet lock (the hips carrying the planted feet, then the legs turned within the distance
budget); the walk fixtures plant each foot through its stance as recorded walks do; the
script prints

- skate: the skating ratio (core.feet.skating: frame pairs where a foot within 5 cm of its floor
  moves faster than 0.5 m/s, lengths scaled to hips 0.95 m above the feet) of the takes (median)
  and of the average without and with locking;
- slide: centimetres a foot moves per contact frame pair, the same three;
- root step: the hips' largest frame-to-frame step in the raw and the smoothed average over the
  takes' largest, aligned frames / time map (/ time map and locked, smoothed; - where the hips
  never move in the takes: the karate takes);
- dist: how much --feet lock changes the mean normalized distance to the takes (per cent);
- knee step: the largest frame-to-frame change of a knee angle (degrees): the takes' largest,
  the average's without and with locking.

Usage: python benchmarks/bench_feet.py [--groups N] [--iterations N] [--walks]
"""
import argparse
import os
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from addon.core import feet as F  # noqa: E402
from addon.core.bvh import read_bvh  # noqa: E402
from addon.core.kinematics import forward_kinematics  # noqa: E402
from addon.core.options import AverageOptions  # noqa: E402
from addon.core.prepare import average_recordings  # noqa: E402
from addon.core.takes import take_from_bvh  # noqa: E402
from tests.fixtures import realdata  # noqa: E402
from bench_weighting import DATA, groups  # noqa: E402  (the karate groups, listed once)


def karate_groups():
    if not DATA.is_dir():
        print(f"(no karate takes at {DATA}: walk fixtures only)")
        return []
    return groups()


def world(parents, offsets, quats, joints, positions):
    local = np.repeat(np.asarray(offsets, dtype=np.float64)[None], len(quats), axis=0)
    if positions is not None:
        local[:, joints] = positions
    return forward_kinematics(parents, quats, local)[0]


def largest_step(w, joint):
    return float(np.max(np.linalg.norm(np.diff(w[:, joint], axis=0), axis=-1))) if len(w) > 1 else 0.0


def knee_step(w, legs):
    a = F.knee_angles(w, legs)
    return float(np.degrees(np.max(np.abs(np.diff(a, axis=0))))) if a.size and len(a) > 1 else 0.0


def measure_group(takes, iterations):
    """One row of numbers for a group of takes."""
    runs = {}
    for key, kw in (("aligned", dict(translation_timing="aligned-frames")), ("time", {}),
                    ("lock", dict(feet="lock"))):
        opts = AverageOptions(iterations=iterations, **kw).validated()
        runs[key] = average_recordings(takes, opts)
    prep, res = runs["time"]
    t0 = prep.takes[0]
    parents, offsets = list(t0.parents), t0.offsets
    feet = F.foot_joints(t0.bones)
    hips = F.hips_joint(t0.bones, parents, feet)
    legs = F.legs(parents, feet)
    take_worlds = [world(parents, offsets, t.quats, prep.position_joints,
                         t.positions[:, prep.position_joints] if prep.position_joints else None)
                   for t in prep.takes]
    take_step = max(largest_step(w, hips) for w in take_worlds)
    fps = prep.fps
    row = {"takes": len(takes), "frames": res.frames}
    for key in ("aligned", "time", "lock"):
        r = runs[key][1]
        for stage, q, p in (("raw", r.raw, r.positions_raw), ("smoothed", r.smoothed, r.positions_smoothed)):
            step = largest_step(world(parents, offsets, q, r.position_joints, p), hips)
            row[f"step_{stage}_{key}"] = step / take_step if take_step > 1e-9 else None
    measured = [F.skating(w, F.Ground(w, feet, hips, res.feet["up"]), fps) for w in take_worlds]
    row["skate_takes"] = float(np.median([m["ratio"] for m in measured]))
    row["slide_takes"] = float(np.median([m["slide"] for m in measured]))
    row["knee_takes"] = max(knee_step(w, legs) for w in take_worlds)
    for key in ("time", "lock"):
        r = runs[key][1]
        w = world(parents, offsets, r.smoothed, r.position_joints, r.positions_smoothed)
        m = F.skating(w, F.Ground(w, feet, hips, r.feet["up"]), fps)
        row[f"skate_{key}"], row[f"slide_{key}"] = m["ratio"], m["slide"]
        row[f"knee_{key}"] = knee_step(w, legs)
    row["dist_change"] = runs["lock"][1].mean_distance / res.mean_distance - 1.0
    return row


def fmt(v, spec="5.2f"):
    return "    -" if v is None else format(v, spec)


def main():
    warnings.simplefilter("ignore")
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--groups", type=int, default=0, help="first N karate groups only (0: all)")
    ap.add_argument("--iterations", type=int, default=100)
    ap.add_argument("--walks", action="store_true", help="the walk fixtures only")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp())
    groups = [("walker_30fps", realdata.walker_30fps(tmp / "w")),
              ("walk100_60fps (T-pose trimmed)", realdata.skeleton_100_joints_60fps(tmp / "h"))]
    groups += [] if args.walks else karate_groups()[: args.groups or None]
    print(f"machine: {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f} at the start "
          "(shared with other work while this ran)")
    print("| group | skate takes / off / lock | slide cm takes / off / lock | root step raw aligned / "
          "time map | root step smoothed aligned / time map / lock | dist lock | knee step deg takes / off / lock |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    rows = []
    for name, files in groups:
        takes = [take_from_bvh(read_bvh(f, fps=100.0 if "karate" in str(f) else None), name=Path(f).stem)
                 for f in files]
        r = measure_group(takes, args.iterations)
        rows.append((name, r))
        print(f"| {name} | {r['skate_takes']:.3f} / {r['skate_time']:.3f} / {r['skate_lock']:.3f} | "
              f"{100 * r['slide_takes']:.2f} / {100 * r['slide_time']:.2f} / {100 * r['slide_lock']:.2f} | "
              f"{fmt(r['step_raw_aligned'])} / {fmt(r['step_raw_time'])} | "
              f"{fmt(r['step_smoothed_aligned'])} / {fmt(r['step_smoothed_time'])} / {fmt(r['step_smoothed_lock'])} | "
              f"{100 * r['dist_change']:+.2f} % | "
              f"{r['knee_takes']:.1f} / {r['knee_time']:.1f} / {r['knee_lock']:.1f} |", flush=True)
    karate = [r for n, r in rows if "/" in n and "walk" not in n]
    if karate:
        d = [r["dist_change"] for r in karate]
        print(f"karate: --feet lock changes the distance by {100 * min(d):+.2f} to {100 * max(d):+.2f} % "
              f"(median {100 * float(np.median(d)):+.2f} %); skating ratio off {np.median([r['skate_time'] for r in karate]):.3f}"
              f", lock {np.median([r['skate_lock'] for r in karate]):.3f}, takes {np.median([r['skate_takes'] for r in karate]):.3f} (medians)")


if __name__ == "__main__":
    main()
