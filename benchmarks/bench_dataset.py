"""A whole dataset in one command against one process per group, on the numpy command line.

For the 24 karate groups (``ShoriunRiu_<n>/<technique>_<side>``, 10 takes each) and a synthetic
dataset of many small groups (sample takes cut to ``--frames`` frames at different starts,
``--takes`` a group), the wall time of

(a) one ``python -m addon.cli GROUP -o OUT`` process per group, one after the other;
(b) ``python -m addon.cli dataset ROOT -o OUT --workers 1``;
(c) the same with the default workers (the cores);
(d) the same on a two-worker dask ``LocalCluster`` (``--scheduler local --workers 2``);

every variant with the same settings and the same code, into a fresh OUT; (b) to (d) run
``--repeat`` times, interleaved (the fastest of each is shown, and the median of the paired
(d) / (c) ratios: on a shared machine the load moves between runs). Then, per group
(``dataset.average_group`` in this process, kernels loaded once), the seconds of the reading and
averaging and of writing its output set, and their ratio.

Usage:  python benchmarks/bench_dataset.py [--karate DIR] [--groups 200] [--takes 3]
            [--frames 60] [--sequential-groups N] [--repeat 1] [--only karate|synthetic]
            [--json OUT.json]
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def synthetic(root: Path, groups: int, takes: int, frames: int) -> Path:
    """``groups`` folders of ``takes`` sample takes cut to ``frames`` frames (a few frames apart)."""
    samples = sorted((REPO / "sample_bvh").glob("take_*.bvh"))
    texts = [s.read_text().splitlines() for s in samples]
    for g in range(groups):
        for k in range(takes):
            lines = texts[(g + k) % len(texts)]
            m = lines.index("MOTION")
            start = (g * 7 + k * 3) % max(1, len(lines) - m - 3 - frames)
            body = lines[m + 3 + start:m + 3 + start + frames]
            out = root / f"g{g:03d}" / f"take{k}.bvh"
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_text("\n".join(lines[:m + 1] + [f"Frames: {len(body)}", lines[m + 2]] + body) + "\n")
    return root


def cli(*args) -> float:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    t = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "addon.cli", *map(str, args), "--quiet"], cwd=REPO,
                          env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"failed ({proc.returncode}): {' '.join(map(str, args[:4]))} ...\n{proc.stderr[-2000:]}")
    return time.perf_counter() - t


def variants(root: Path, work: Path, sequential: int, repeat: int) -> dict:
    """The wall times; (a) over the first ``sequential`` groups only (0: none), scaled to all."""
    from addon.dataset import find_groups

    groups, _ = find_groups([root], work)
    cli(*groups[0].files, "-o", work / "warm-up")  # the compiled kernels cached, not timed
    wall, measured = {}, min(sequential, len(groups))
    if measured:
        t = time.perf_counter()
        for g in groups[:measured]:
            cli(*g.files, "-o", work / "a" / g.name)
        wall["a"] = (time.perf_counter() - t) * len(groups) / measured
        print(f"  (a) {wall['a']:.1f} s ({measured} groups measured)", flush=True)
    runs = {"b": ["--workers", "1"], "c": [], "d": ["--scheduler", "local", "--workers", "2"]}
    if importlib.util.find_spec("distributed") is None:
        print("  (d) skipped: dask[distributed] is not installed")
        del runs["d"]
    times = {v: [] for v in runs}
    for k in range(repeat):
        for v, extra in runs.items():
            shutil.rmtree(work / v, ignore_errors=True)
            times[v].append(cli("dataset", root, "-o", work / v, *extra))
            print(f"  ({v}) {times[v][-1]:.1f} s (run {k + 1}, load average {os.getloadavg()[0]:.1f})", flush=True)
    wall.update({v: min(t) for v, t in times.items()})
    d_over_c = statistics.median(d / c for c, d in zip(times["c"], times["d"])) if "d" in times else None
    same = all(_metrics(work / v, g.name) == _metrics(work / "b", g.name)
               for v in wall for g in (groups[:measured] if v == "a" else groups))
    return {"groups": len(groups), "sequential_groups": measured, "wall": wall, "same_metrics": same,
            "repeat": repeat, "d_over_c": d_over_c, **per_group(groups)}


def _metrics(out: Path, name: str) -> dict:
    m = json.loads((out / name / "metrics.json").read_text())
    m.pop("seconds")
    m["settings"].pop("threads", None)
    return m


def per_group(groups) -> dict:
    from addon.core.options import AverageOptions
    from addon.dataset import average_group

    opts = AverageOptions()
    average_group({"files": groups[0].files, "options": opts})  # kernels loaded
    avg, outs = [], []
    for g in groups:
        r = average_group({"files": g.files, "options": opts})
        if r["row"]["error"]:
            raise SystemExit(f"{g.name}: {r['row']['error']}")
        avg.append(r["average"])
        outs.append(r["outputs"])
    ratios = [o / a for a, o in zip(avg, outs)]
    return {"average_s": statistics.mean(avg), "outputs_s": statistics.mean(outs),
            "outputs_over_average_max": max(ratios), "outputs_over_average_mean": statistics.mean(ratios)}


def table(name: str, r: dict) -> str:
    w = r["wall"]
    a = w.get("a")

    def cell(v):
        if v not in w:
            return "-"
        if v == "a" and r["sequential_groups"] < r["groups"]:
            return f"{w[v]:.1f} s (the first {r['sequential_groups']} groups x {r['groups'] / r['sequential_groups']:g})"
        return f"{w[v]:.1f} s" + (f" ({w[v] / a:.2f} x a)" if a and v != "a" else "")
    ratio_dc = f"{r['d_over_c']:.2f}" if r["d_over_c"] else "-"
    return (f"| {name} | {r['groups']} | {cell('a')} | {cell('b')} | {cell('c')} | {cell('d')} | "
            f"{ratio_dc} | {r['average_s']:.3f} | {r['outputs_s']:.3f} | "
            f"{r['outputs_over_average_mean']:.2f} (max {r['outputs_over_average_max']:.2f}) | "
            f"{'yes' if r['same_metrics'] else 'NO'} |")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--karate", default=os.environ.get("AVERAGE_ACTIONS_DATA", str(REPO.parent / "shared" / "data" / "karate")),
                   help="the karate folder (default: $AVERAGE_ACTIONS_DATA or ../shared/data/karate)")
    p.add_argument("--groups", type=int, default=200, help="synthetic groups (default 200)")
    p.add_argument("--takes", type=int, default=3, help="takes of a synthetic group (default 3)")
    p.add_argument("--frames", type=int, default=60, help="frames of a synthetic take (default 60)")
    p.add_argument("--sequential-groups", type=int, default=None, metavar="N",
                   help="(a) over the first N groups only, scaled to all (0: leave (a) out; default all)")
    p.add_argument("--repeat", type=int, default=1, help="runs of (b) to (d), interleaved (default 1)")
    p.add_argument("--only", choices=("karate", "synthetic"), help="one of the two datasets")
    p.add_argument("--json", help="write the results here too")
    args = p.parse_args(argv)

    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}")
    results = {}
    seq = 1 << 30 if args.sequential_groups is None else args.sequential_groups
    with tempfile.TemporaryDirectory(prefix="bench-dataset-") as tmp:
        tmp = Path(tmp)
        karate = Path(args.karate)
        if args.only == "synthetic":
            pass
        elif karate.is_dir():
            print(f"karate: {karate} ...", flush=True)
            results["karate (24 x 10 takes)"] = variants(karate, tmp / "karate", seq, args.repeat)
            print(table("karate (24 x 10 takes)", results["karate (24 x 10 takes)"]), flush=True)
        else:
            print(f"karate takes not found at {karate}: that row is left out")
        name = f"synthetic ({args.groups} x {args.takes} takes x {args.frames} frames)"
        if args.only != "karate":
            print(f"{name} ...", flush=True)
            root = synthetic(tmp / "synthetic-data", args.groups, args.takes, args.frames)
            results[name] = variants(root, tmp / "synthetic", seq, args.repeat)
    print("\n| dataset | groups | (a) one process per group | (b) dataset, 1 worker | "
          "(c) dataset, default workers | (d) LocalCluster, 2 workers | d / c (median) | averaging s/group | "
          "outputs s/group | outputs / averaging | same metrics.json |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |")
    for name, r in results.items():
        print(table(name, r))
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
