"""DBA speed and memory: Average Actions with its compiled (numba) and numpy DTW backends, on 1
thread and on all cores, against tslearn's numba-compiled DBA, in one run.

All run on identical arrays (sign-aligned unit quaternions, every take resampled to the
longest), from the same initial average (the first take), the paper's plain schedule, the same
number of iterations without early stopping. tslearn averages one bone at a time (its
``dtw_barycenter_averaging`` takes one multivariate series set) on one thread, so its time is
the sum over bones; ours aligns every bone of every take in one batched call. Every case runs
in a fresh child process, so that its peak memory (``ru_maxrss`` above the process's baseline
after imports and data) belongs to that case alone.

Seconds per iteration (one alignment with paths and one update of every bone): ours the median
over rounds 2..n from the progress events (the initial alignment and the first round are left
out; the median resists the other work of a shared machine), tslearn its time for n iterations
minus its time for one, over n - 1 (its fixed cost per call left out; with n = 1, the long
cases, its whole time).

Workloads:
  (a) the paper's: 10 takes x 16 bones x 249 frames, per-bone;
  (b) the real takes of ShoriunRiu_1/mae_geri_right (10 takes x 20 bones, 110-134 frames);
  (c) growth: 10 takes x 19 bones x 250 / 1000 frames; with --long also 4000 frames and 50 takes.
  Memory of one alignment (per-bone, with paths, the compiled backend; --long): 50 takes x 19
  bones x 4000 frames, and 10 takes x 20 bones x 20000 frames with a 0.1 band.
  Compile: the kernels' first compile (fresh process, empty cache folder) and a cached load.
  Profile (--profile): where one DBA iteration's time goes on (b) with the compiled backend.

Usage:  python benchmarks/bench_dba.py [--quick] [--long] [--profile] [--skip-tslearn]
            [--only a,b,c] [--impls numba-1,numba-0,numpy-1,numpy-0,tslearn-1] [--skip-compile]
            [--iterations N] [--json OUT.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("AVERAGE_ACTIONS_DATA", REPO.parent / "shared" / "data" / "karate"))
IMPLS = (("numba", 1), ("numba", 0), ("numpy", 1), ("numpy", 0), ("tslearn", 1))


def _sign_align(takes):
    """Sign continuity along time, then every take's bones flipped to agree with the first."""
    import numpy as np

    from addon.core.rotations import make_continuous

    out = [make_continuous(np.asarray(t, dtype=np.float64), axis=0) for t in takes]
    for k in range(1, len(out)):
        n = min(len(out[0]), len(out[k]))
        agree = np.sum(out[k][:n] * out[0][:n], axis=(0, 2))
        out[k] = out[k] * np.where(agree < 0, -1.0, 1.0)[None, :, None]
    return out


def synthetic(n_takes, n_bones, n_frames, seed=0):
    """Smooth random rotations: a shared motion with per-take timing and noise."""
    import numpy as np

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
    return np.stack(_sign_align(takes))


def karate_quats(group: str = "ShoriunRiu_1/mae_geri_right") -> list:
    """Every take of a karate group as ``(T, B, 4)`` quaternions, as read."""
    import warnings

    from addon.core.bvh import read_bvh
    from addon.core.takes import take_from_bvh

    folder = DATA / group
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # every karate file says "Frame Time: 0.0"
        takes = [take_from_bvh(read_bvh(p)).quats for p in sorted(folder.glob("*.bvh"))]
    if not takes:
        raise SystemExit(f"no karate takes in {folder} (set AVERAGE_ACTIONS_DATA)")
    return takes


def real_takes():
    import numpy as np

    from addon.core.resample import resample_nearest

    takes = _sign_align(karate_quats())
    n = max(len(t) for t in takes)
    return np.stack([resample_nearest(t, n) for t in takes])


def make_case(spec):
    if spec["kind"] == "real":
        return real_takes()
    return synthetic(spec["takes"], spec["bones"], spec["frames"])


def _peak_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def run_child(spec) -> dict:
    """In the child: build the arrays, warm up, measure the baseline, run, report."""
    import numpy as np

    takes = make_case(spec)
    impl = spec["impl"]
    out = {"shape": list(takes.shape)}
    if impl == "tslearn":
        import warnings

        warnings.simplefilter("ignore")
        from tslearn.barycenters import dtw_barycenter_averaging

        small = takes[:2, :20, 0]
        dtw_barycenter_averaging(small, max_iter=1, tol=-1.0, init_barycenter=small[0])
    else:
        from addon.core import dtw as D
        from addon.core.dba import align, dba
        from addon.core.engine import Engine

        engine = Engine(backend=impl, threads=int(spec["threads"]))
        out["backend"] = engine.name()
        out["warm_up_s"] = D.warm_up() if impl == "numba" else 0.0
        dba(takes[:2, :20, :1], iterations=1, tolerance=0, init="first", schedule="plain", engine=engine)
    base = _peak_mb()
    iters = spec.get("iterations", 1)
    t0 = time.perf_counter()
    if impl == "tslearn":
        # tslearn's own loop: its time for ``iters`` iterations minus its time for one (its fixed
        # cost per call, checks and conversions, left out like our initial alignment)
        def run(n):
            w0, c0 = time.perf_counter(), time.process_time()
            for b in range(takes.shape[2]):
                x = takes[:, :, b]
                dtw_barycenter_averaging(x, max_iter=n, tol=-1.0, init_barycenter=x[0])
            return time.perf_counter() - w0, time.process_time() - c0

        if iters >= 2:
            w1, c1 = run(1)
            wn, cn = run(iters)
            out["per_iteration"] = (wn - w1) / (iters - 1)
            out["cpu_per_iteration"] = (cn - c1) / (iters - 1)
        else:
            wn, cn = run(1)
            out["per_iteration"], out["cpu_per_iteration"] = wn, cn
        seconds = time.perf_counter() - t0
    elif spec.get("what") == "align":
        al = align(takes[0], takes, mode="per-bone", band=spec.get("band"), engine=engine)
        seconds = time.perf_counter() - t0
        out["per_iteration"] = seconds
        out["steps"] = int(al.i.size)
    else:
        stamps = {}

        def progress(ev):
            if getattr(ev, "stage", "") == "average" and ev.step and ev.step not in stamps:
                stamps[ev.step] = (time.perf_counter(), time.process_time())

        dba(takes, iterations=iters, tolerance=0, init="first", schedule="plain", band=spec.get("band"),
            engine=engine, progress=progress)
        seconds = time.perf_counter() - t0
        steps = sorted(stamps)
        pairs = [(a, b) for a, b in zip(steps, steps[1:]) if b == a + 1]
        rounds = [stamps[b][0] - stamps[a][0] for a, b in pairs]
        cpu = [stamps[b][1] - stamps[a][1] for a, b in pairs]
        out["per_iteration"] = float(np.median(rounds)) if rounds else seconds / max(iters, 1)
        out["cpu_per_iteration"] = float(np.median(cpu)) if cpu else float("nan")
        out["rounds"] = rounds
    peak = _peak_mb()
    out.update(seconds=seconds, peak_mb=max(peak - base, 0.0), rss_mb=peak)
    return out


def run_compile_child(spec) -> dict:
    from addon.core import dtw as D

    messages = []
    seconds = D.warm_up(messages.append)
    return {"seconds": seconds, "compiled": bool(messages), "status": D.backend_status()}


def run_profile_child(spec) -> dict:
    """Where one DBA iteration's time goes on the real takes, compiled backend, all cores."""
    import cProfile
    import pstats

    from addon.core import dtw as D
    from addon.core.dba import dba
    from addon.core.engine import Engine

    takes = make_case(spec)
    engine = Engine(backend=spec["impl"], threads=int(spec["threads"]))
    D.warm_up()
    dba(takes, iterations=2, tolerance=0, init="first", schedule="plain", engine=engine)
    iters = spec["iterations"]
    prof = cProfile.Profile()
    prof.enable()
    dba(takes, iterations=iters, tolerance=0, init="first", schedule="plain", engine=engine)
    prof.disable()
    stats = pstats.Stats(prof)
    rows = []
    total = 0.0
    for (path, line, name), (cc, nc, tt, ct, callers) in stats.stats.items():
        total += tt
        rows.append((tt, ct, nc, f"{Path(path).name}:{name}"))
    rows.sort(reverse=True)
    return {"iterations": iters + 1, "total_s": total,
            "top": [{"self_s": r[0], "cum_s": r[1], "calls": r[2], "where": r[3]} for r in rows[:14]]}


def measure(spec, env_extra=None) -> dict:
    cmd = [sys.executable, __file__, "--child", json.dumps(spec)]
    env = dict(os.environ, PYTHONPATH=str(REPO))
    env.update(env_extra or {})
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if proc.returncode != 0:
        raise RuntimeError(f"benchmark case {spec} failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def machine() -> str:
    model = platform.processor() or "?"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import numpy

    parts = [f"{os.cpu_count()} cores ({model})", f"Python {sys.version.split()[0]}", f"numpy {numpy.__version__}"]
    for mod in ("numba", "tslearn"):
        try:
            parts.append(f"{mod} {__import__(mod).__version__}")
        except Exception:
            parts.append(f"no {mod}")
    return ", ".join(parts)


def _cell(r, key="per_iteration", fmt="{:.4f}"):
    return fmt.format(r[key]) if r else "-"


def dba_table(rows) -> str:
    head = ("| workload | numba 1 thr | numba all | numpy 1 thr | numpy all | tslearn | numba all / tslearn "
            "| numba 1 -> all | numba / numpy (all) | MB numba | MB numpy | MB tslearn |")
    lines = [head, "| --- |" + " ---: |" * 11]
    for r in rows:
        nb1, nba, np1, npa, ts = (r.get(k) for k in ("numba-1", "numba-0", "numpy-1", "numpy-0", "tslearn-1"))

        def ratio(a, b):
            return f"{a['per_iteration'] / b['per_iteration']:.2f}" if a and b else "-"

        speed = f"{nb1['per_iteration'] / nba['per_iteration']:.2f}x" if nb1 and nba else "-"
        lines.append(f"| {r['name']} | {_cell(nb1)} | {_cell(nba)} | {_cell(np1)} | {_cell(npa)} | {_cell(ts)} "
                     f"| {ratio(nba, ts)} | {speed} | {ratio(nba, npa)} | {_cell(nba, 'peak_mb', '{:.0f}')} "
                     f"| {_cell(npa, 'peak_mb', '{:.0f}')} | {_cell(ts, 'peak_mb', '{:.0f}')} |")
    return "\n".join(lines)


def cpu_table(rows) -> str:
    head = "| workload | numba 1 thr | numba all | numpy 1 thr | tslearn | numba 1 thr / tslearn |"
    lines = [head, "| --- |" + " ---: |" * 5]
    for r in rows:
        nb1, nba, np1, ts = (r.get(k) for k in ("numba-1", "numba-0", "numpy-1", "tslearn-1"))
        ratio = f"{nb1['cpu_per_iteration'] / ts['cpu_per_iteration']:.2f}" if nb1 and ts else "-"
        lines.append(f"| {r['name']} | {_cell(nb1, 'cpu_per_iteration')} | {_cell(nba, 'cpu_per_iteration')} "
                     f"| {_cell(np1, 'cpu_per_iteration')} | {_cell(ts, 'cpu_per_iteration')} | {ratio} |")
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--quick", action="store_true", help="5 iterations for (a) and (b) instead of 20")
    ap.add_argument("--iterations", type=int, help="iterations for (a) and (b)")
    ap.add_argument("--long", action="store_true", help="also 4000-frame and 50-take growth and the memory cases")
    ap.add_argument("--profile", action="store_true", help="also profile one DBA iteration on (b)")
    ap.add_argument("--skip-tslearn", action="store_true", help="leave tslearn out")
    ap.add_argument("--only", help="comma-separated workload letters to run, e.g. a,b")
    ap.add_argument("--impls", help="comma-separated implementations to run, of "
                                    "numba-1, numba-0, numpy-1, numpy-0, tslearn-1 (0: every core)")
    ap.add_argument("--skip-compile", action="store_true", help="leave out the compile-time measurement")
    ap.add_argument("--json", help="also write the results to this file")
    args = ap.parse_args()
    if args.child:
        spec = json.loads(args.child)
        fn = {"compile": run_compile_child, "profile": run_profile_child}.get(spec.get("what"), run_child)
        print(json.dumps(fn(spec)))
        return
    load0 = os.getloadavg()
    t_start = time.time()
    iters = args.iterations or (5 if args.quick else 20)
    cases = [
        ("a", "(a) paper: 10 takes x 16 bones x 249 fr", dict(kind="synthetic", takes=10, bones=16, frames=249, iterations=iters)),
        ("b", "(b) real: mae_geri_right, 10 x 20 x 134 fr", dict(kind="real", iterations=iters)),
        ("c", "(c) 10 takes x 19 bones x 250 fr", dict(kind="synthetic", takes=10, bones=19, frames=250, iterations=5)),
        ("c", "(c) 10 takes x 19 bones x 1000 fr", dict(kind="synthetic", takes=10, bones=19, frames=1000, iterations=3)),
    ]
    if args.long:
        cases += [
            ("c", "(c) 10 takes x 19 bones x 4000 fr", dict(kind="synthetic", takes=10, bones=19, frames=4000, iterations=4)),
            ("c", "(c) 50 takes x 19 bones x 1000 fr", dict(kind="synthetic", takes=50, bones=19, frames=1000, iterations=4)),
            ("c", "(c) 50 takes x 19 bones x 4000 fr", dict(kind="synthetic", takes=50, bones=19, frames=4000, iterations=3)),
        ]
    if args.only:
        keep = set(args.only.split(","))
        cases = [c for c in cases if c[0] in keep]
    results = {"machine": machine(), "dba": [], "memory": [], "compile": {}}
    # compile: a fresh process with an empty cache folder, then one that loads that cache
    if args.skip_compile:
        first = second = measure({"what": "compile"})
    else:
        with tempfile.TemporaryDirectory() as cache:
            env = {"NUMBA_CACHE_DIR": cache}
            first = measure({"what": "compile"}, env)
            second = measure({"what": "compile"}, env)
        results["compile"] = {"first": first, "cached": second}
        print(f"  compile: first {first['seconds']:.1f} s (compiled: {first['compiled']}), cached "
              f"{second['seconds']:.2f} s", file=sys.stderr, flush=True)
    numba_ok = first["status"]["available"]
    for _, name, spec in cases:
        row = {"name": name}
        for impl, threads in IMPLS:
            if impl == "tslearn" and args.skip_tslearn:
                continue
            if args.impls and f"{impl}-{threads}" not in args.impls.split(","):
                continue
            if impl == "numba" and not numba_ok:
                continue
            s = dict(spec, impl=impl, threads=threads)
            if impl == "tslearn":
                s["iterations"] = max(1, min(spec["iterations"], 6 if spec.get("frames", 0) < 1000 else 1))
            row[f"{impl}-{threads}"] = r = measure(s)
            print(f"  {name} [{impl}, threads {threads or 'all'}]: {r['per_iteration']:.4f} s/iteration, "
                  f"{r['peak_mb']:.0f} MB", file=sys.stderr, flush=True)
        results["dba"].append(row)
    if args.long and numba_ok:
        for name, spec in (("50 takes x 19 bones x 4000 fr", dict(kind="synthetic", takes=50, bones=19, frames=4000)),
                           ("10 takes x 20 bones x 20000 fr, band 0.1",
                            dict(kind="synthetic", takes=10, bones=20, frames=20000, band=0.1))):
            for threads in (1, 0):
                r = measure(dict(spec, impl="numba", threads=threads, what="align"))
                results["memory"].append(dict(r, name=name, threads=threads))
                print(f"  align {name} [numba, threads {threads or 'all'}]: {r['seconds']:.1f} s, peak RSS "
                      f"{r['rss_mb']:.0f} MB", file=sys.stderr, flush=True)
    if args.profile and numba_ok and (not args.only or "b" in args.only):
        results["profile"] = measure(dict(kind="real", impl="numba", threads=0, what="profile", iterations=10))
    load1 = os.getloadavg()
    print()
    print(f"Machine: {results['machine']}")
    print(f"Load average (1 min) at start {load0[0]:.2f}, at end {load1[0]:.2f}; {time.time() - t_start:.0f} s in all")
    print()
    if results["compile"]:
        print(f"Compile: first call {first['seconds']:.1f} s (a real compile: {first['compiled']}), "
              f"from the cache {second['seconds']:.2f} s")
        print()
    print("DBA seconds per iteration (plain schedule, per-bone; 'all' = every core) and peak MB above the baseline")
    print(dba_table(results["dba"]))
    print()
    print("CPU seconds per iteration (all threads of the process; unlike wall time, other work on the machine "
          "hardly changes it)")
    print(cpu_table(results["dba"]))
    if results["memory"]:
        print()
        print("One per-bone alignment with paths (compiled backend): seconds and peak RSS of the fresh process")
        print("| case | threads | seconds | peak RSS MB | above baseline MB |")
        print("| --- | ---: | ---: | ---: | ---: |")
        for r in results["memory"]:
            print(f"| {r['name']} | {r['threads'] or 'all'} | {r['seconds']:.1f} | {r['rss_mb']:.0f} | {r['peak_mb']:.0f} |")
    if "profile" in results:
        p = results["profile"]
        print()
        print(f"Profile of {p['iterations']} alignments and {p['iterations'] - 1} updates on (b), compiled backend, "
              f"all cores: {p['total_s']:.3f} s")
        print("| self s | cumulative s | calls | function |")
        print("| ---: | ---: | ---: | --- |")
        for r in p["top"]:
            print(f"| {r['self_s']:.4f} | {r['cum_s']:.4f} | {r['calls']} | {r['where']} |")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
