"""``dataset``: every group of takes of a dataset averaged in one resumable run (docs/DATASET.md).

Workers (processes or a ``dask.distributed`` cluster) return a group's set as bytes; this process
alone writes ``OUT``, each group through an :class:`~addon.outputs.OutputSet` whose manifest also
holds the inputs, the settings and the index row, and rewrites the index after every group."""

from __future__ import annotations

import argparse
import csv
import hashlib
import io
import json
import os
import re
import shutil
import signal
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from .core.options import settings_of
from .frontend import PROG, Interrupted, Parser, UsageError, estimate_bytes, log
from .outputs import OutputSet, is_complete, read_manifest, signals_held, write_text
from .report.index_page import index_html

COLUMNS = ("group", "status", "folder", "takes", "frames", "fps", "mean_distance", "mean_degrees",
           "worst_bone", "outlier_takes", "stop_reason", "seconds", "error")
IGNORED_SETTINGS = ("threads",)  # change no result: not part of "the same settings"


def build_parser() -> argparse.ArgumentParser:
    """The dataset command's own arguments (the averaging settings are added by the caller)."""
    p = Parser(prog=f"{PROG} dataset", description="Average every group of takes of a dataset "
               "(exit status 4: some groups failed; see OUT/index.json).")
    p.add_argument("roots", nargs="+", metavar="ROOT", help="folders holding the groups' folders")
    p.add_argument("-o", "--output", metavar="OUT", help="folder for the results (needed but with --list)")
    p.add_argument("--group-pattern", type=_pattern, metavar="REGEX",
                   help="group the files of a folder by the named group (?P<group>...) of their "
                        r"names, e.g. '(?P<group>.+)_\d+\.bvh$' (default: one group per folder)")
    p.add_argument("--list", action="store_true", help="print the groups found and exit")
    p.add_argument("--force", action="store_true", help="average every group, also up-to-date ones")
    p.add_argument("--workers", type=_positive, default=None, metavar="N",
                   help="processes averaging groups at once (default: the cores / --threads)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="send the groups to this dask.distributed scheduler ('local': start a "
                        "LocalCluster of --workers processes); needs dask[distributed]")
    p.add_argument("--send-files", action="store_true",
                   help="with --scheduler: ship the files' bytes (workers without the files)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    return p


def _pattern(text):
    try:
        rx = re.compile(text)
    except re.error as exc:
        raise argparse.ArgumentTypeError(f"not a regular expression: {exc}")
    if "group" not in rx.groupindex:
        raise argparse.ArgumentTypeError("needs a named group (?P<group>...)")
    return rx


def _positive(text):
    if not text.isdigit() or int(text) < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text[:40]!r}")
    return int(text)


@dataclass
class Group:
    """A group: its name (and folder under OUT) and its BVH paths, sorted by name."""

    name: str
    files: list


def find_groups(roots, out, pattern=None) -> tuple:
    """``(groups sorted by name, BVH paths in no group)``; nothing under ``out`` is scanned."""
    out = None if out is None else os.path.realpath(out)
    groups, ungrouped, seen, visited = [], [], {}, set()
    for root in roots:
        base = Path(root)
        if not base.is_dir():
            raise UsageError(f"{root}: no such folder")
        for folder, dirs, names in os.walk(base, followlinks=True):
            here = Path(folder)
            st = os.stat(here)
            if (st.st_dev, st.st_ino) in visited:  # a folder reached twice (links): once only
                dirs[:] = []
                continue
            visited.add((st.st_dev, st.st_ino))
            dirs[:] = sorted(d for d in dirs if os.path.realpath(here / d) != out)
            files = sorted(here / n for n in names if n.lower().endswith(".bvh") and (here / n).is_file())
            rel = here.relative_to(base).parts  # () for the ROOT itself
            split = {"": files} if pattern is None else {}  # "": the folder; None: unmatched
            for f in files if pattern is not None else ():
                split.setdefault((m := pattern.search(f.name)) and m.group("group") or None, []).append(f)
            for key, members in split.items():
                name = "/".join(x for x in (*rel, key) if x) or Path(os.path.abspath(base)).name
                if key is None or len(members) < 2:
                    ungrouped.extend(members)
                    continue
                if name in seen:
                    raise UsageError(f"group {name} is in two roots: {seen[name]} and {root}")
                seen[name] = root
                groups.append(Group(name, members))
    return sorted(groups, key=lambda g: g.name), ungrouped


_busy = _in_worker = False


def _worker_init() -> None:
    """Ctrl-C is the main process's; its SIGTERM unwinds a running group and ends the worker."""
    global _in_worker
    _in_worker = True
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _worker_sigterm)


def _worker_sigterm(_signum, _frame):
    if _busy:
        raise Interrupted()
    os._exit(130)


def average_group(task: dict) -> dict:
    """``{"row", "files": {name: bytes}, "average", "outputs"}`` (the two steps' seconds), or
    ``{"row"}`` with a failed group's error. ``task``: ``files``, ``options``, ``data`` (bytes)."""
    global _busy
    from . import artifacts
    from .file_run import average_read, read_checked
    from .report.data import deviations

    _busy = True
    start = time.perf_counter()
    tmp = Path(tempfile.mkdtemp(prefix="average-actions-group-"))
    files = [str(f) for f in task["files"]]
    inside, parent = str(tmp / "in"), str(Path(files[0]).parent)  # shipped files' folder, shown as
    try:
        paths = files if task.get("data") is None else [str(tmp / "in" / Path(f).name) for f in files]
        for p, data in zip(paths, task.get("data") or ()):  # shipped bytes: the same names in ours
            Path(p).parent.mkdir(exist_ok=True)
            Path(p).write_bytes(data)
        datas, caught = read_checked(paths, task["options"].fps)
        run = average_read(paths, datas, caught, task["options"])
        run.warnings = [w.replace(inside, parent) for w in run.warnings]
        averaged = time.perf_counter()
        (tmp / "out").mkdir()
        artifacts.write_numpy_run(tmp / "out", files, run)
        out = {n.name: n.read_bytes() for n in sorted((tmp / "out").iterdir())}
        m = json.loads(out["metrics.json"])  # the numbers as stored
        row = {"takes": len(m["takes"]), "frames": m["frames"], "fps": float(m["fps"]),
               "mean_distance": m["mean_distance"], "mean_degrees": deviations(run.result.spread_deg)[1],
               "worst_bone": m["worst_bone"], "outlier_takes": m["outlier_takes"],
               "stop_reason": m["stop_reason"], "error": None}
        end = time.perf_counter()
        row["seconds"] = round(end - start, 3)
        return {"row": row, "files": out, "average": averaged - start, "outputs": end - averaged}
    except Exception as exc:  # a bad group is recorded; the others go on
        text = " ".join(str(exc).replace(inside, parent).split())
        return {"row": {"error": text or type(exc).__name__,
                        "seconds": round(time.perf_counter() - start, 3)}}
    except Interrupted:
        if _in_worker:  # os._exit skips the finally below: remove the scratch folder first
            shutil.rmtree(tmp, ignore_errors=True)
            os._exit(130)
        raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        _busy = False


def _count(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


def run(args, options) -> int:
    """The dataset run of parsed arguments and their averaging ``options``; an exit status."""
    if args.output is None and not args.list:
        raise UsageError("-o/--output is needed: the folder for the results")
    groups, ungrouped = find_groups(args.roots, args.output, args.group_pattern)
    if args.list:
        for g in groups:
            print(f"{g.name}\t{len(g.files)} takes\t{Path(g.files[0]).parent}")
        for f in ungrouped:
            print(f"not grouped\t{f}")
        return 0
    if not groups:
        raise UsageError(f"{', '.join(args.roots)}: no group of two or more BVH files found")
    if args.send_files and not args.scheduler:
        raise UsageError("--send-files needs --scheduler")
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    workers = args.workers or max(1, cores // options.threads if options.threads else cores)
    if workers > 1 and not options.threads and args.scheduler in (None, "local"):
        options = options.replace(threads=max(1, cores // workers))

    out = Path(args.output)
    values = {n: getattr(options, n) for n in settings_of(options) if n not in IGNORED_SETTINGS}
    settings = json.loads(json.dumps(values, default=str))
    index = Index(out, [g.name for g in groups])
    tasks = []
    for g in groups:
        inputs = [{"name": Path(f).name, "size": os.path.getsize(f),
                   "sha256": hashlib.sha256(Path(f).read_bytes()).hexdigest()} for f in g.files]
        m = None if args.force or not is_complete(out / g.name) else read_manifest(out / g.name)
        if m and m.get("inputs") == inputs and m.get("settings") == settings and isinstance(m.get("row"), dict):
            index.add(g.name, dict(m["row"], status="up to date"))
            continue
        target = OutputSet(str(out / g.name), g.files, estimate_bytes=estimate_bytes(g.files))
        try:
            target.check()
        except Exception as exc:
            index.add(g.name, {"status": "failed", "error": " ".join(str(exc).split())})
            continue
        data = [Path(f).read_bytes() for f in g.files] if args.send_files else None
        tasks.append(({"name": g.name, "files": [str(f) for f in g.files], "options": options,
                       "data": data}, target, inputs))
    client = _client(args.scheduler, workers) if args.scheduler and tasks else None  # before writing
    index.write()
    if not args.quiet:
        if ungrouped:
            log(f"not grouped: {_count(len(ungrouped), 'file')} (see --list)")
        where = f"dask {args.scheduler}" if client else _count(workers, "worker")
        log(f"{_count(len(groups), 'group')}: {len(index.rows)} up to date or refused, "
            f"{len(tasks)} to average on {where}")

    def finished(task, target, inputs, result):
        row = result["row"]
        with signals_held():  # a group is written and indexed whole, or not at all
            if row.get("error") is None:
                try:
                    with target:
                        for name, data in result["files"].items():
                            target.write_bytes(name, data)
                        target.commit({"inputs": inputs, "settings": settings, "row": row})
                except Exception as exc:  # this group's folder (left as it was): the others go on
                    row = {"error": " ".join(str(exc).split()), "seconds": row["seconds"]}
            row = dict(row, status="failed" if row.get("error") else "done")
            index.add(task["name"], row)
            index.write()
        if not args.quiet or row["error"]:  # a failed group is said even with --quiet
            what = row["error"] or f"mean distance {row['mean_distance'] * 1e3:.3f}e-3"
            log(f"[{len(index.rows)}/{len(groups)}] {task['name']}: {row['status']} ({what})")

    try:
        if client is not None:
            _run_dask(client, tasks, finished)
        elif workers == 1 or len(tasks) <= 1:
            for task, target, inputs in tasks:
                finished(task, target, inputs, average_group(task))
        else:
            _run_pool(tasks, finished, workers)
    except (KeyboardInterrupt, Interrupted):
        index.write()
        rows = index.ordered()
        done = [r["group"] for r in rows if r["status"] == "done"]
        count = {s: sum(r["status"] == s for r in rows) for s in ("up to date", "failed")}
        names = ", ".join(done[:10]) + (f" and {len(done) - 10} more" if len(done) > 10 else "")
        parts = [f"{_count(len(done), 'group')} averaged and written" + (f" ({names})" if done else "")]
        parts += [f"{n} {s}" for s, n in count.items() if n]
        log(f"interrupted: {', '.join(parts)}; not averaged and left as they were: "
            f"{_count(len(index.order) - len(index.rows), 'group')}; {out / 'index.json'} lists the "
            "finished ones; the same command goes on from there")
        raise
    failed = [n for n, r in index.rows.items() if r["status"] == "failed"]
    if not args.quiet or failed:
        log(f"wrote {out}: {_count(len(index.rows) - len(failed), 'group')} averaged or up to "
            f"date, {len(failed)} failed; {out / 'index.html'}")
    return 4 if failed else 0


def _run_pool(tasks, finished, workers) -> None:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    # fresh processes (not a fork of this one, whose compiled kernels may run OpenMP threads)
    method = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"
    pool = ProcessPoolExecutor(max_workers=min(workers, len(tasks)), initializer=_worker_init,
                               mp_context=multiprocessing.get_context(method))
    futures = {pool.submit(average_group, t[0]): t for t in tasks}
    try:
        for f in as_completed(futures):
            finished(*futures[f], _result(f))
    except BaseException:
        for f in futures:
            f.cancel()
        for p in list((getattr(pool, "_processes", None) or {}).values()):
            p.terminate()  # a running group unwinds; nothing of it reaches OUT
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _result(future) -> dict:
    """A finished group's result; a worker that died fails its group."""
    try:
        return future.result()
    except Exception as exc:
        return {"row": {"error": f"the worker averaging it ended: {' '.join(str(exc).split())}"}}


# A LocalCluster without a dashboard's monitors (profiler 10 ms, ticks 20 ms, memory 100 ms): on 2
# cores they cost 30-75 % more CPU than the local pool; the workers keep glibc's adaptive malloc.
LOCAL_CLUSTER_CONFIG = {
    "distributed.worker.profile.enabled": False, "distributed.worker.memory.monitor-interval": "1s",
    "distributed.admin.tick.interval": "1s", "distributed.admin.tick.cycle": "5s",
    "distributed.admin.system-monitor.interval": "5s", "distributed.admin.system-monitor.disk": False,
    "distributed.admin.system-monitor.gil.enabled": False,
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}


def _client(address, workers):
    try:
        import dask
        from dask.distributed import Client, LocalCluster
    except ImportError as exc:
        raise UsageError(f"--scheduler needs the package {'dask' if exc.name == 'dask' else 'distributed'}"
                         ' (pip install "dask[distributed]")')
    if address == "local":
        with dask.config.set(LOCAL_CLUSTER_CONFIG):  # read as the cluster and its workers start
            return Client(LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                       dashboard_address=None))
    try:
        return Client(address, timeout="20s")
    except (OSError, TimeoutError) as exc:
        raise UsageError(f"--scheduler {address}: cannot connect ({exc})")


def _run_dask(client, tasks, finished) -> None:
    from dask.distributed import as_completed

    futures = {}
    try:
        futures.update((client.submit(average_group, t[0], pure=False), t) for t in tasks)
        for f in as_completed(list(futures)):
            finished(*futures[f], _result(f))
    finally:
        client.cancel(list(futures))
        cluster = client.cluster  # None for a running scheduler's
        client.close()
        if cluster is not None:
            cluster.close()


class Index:
    """``OUT/index.json``, ``.csv`` and ``.html``: a row per finished group, in group order."""

    def __init__(self, out: Path, names):
        self.out, self.order, self.rows = out, list(names), {}

    def add(self, name, row) -> None:
        full = dict.fromkeys(COLUMNS)  # a failed group's row has its error and seconds only
        full.update((k, v) for k, v in row.items() if k in full)
        self.rows[name] = dict(full, group=name, folder=name, outlier_takes=full["outlier_takes"] or [])

    def ordered(self) -> list:
        return [self.rows[n] for n in self.order if n in self.rows]

    def write(self) -> None:
        rows = self.ordered()
        self.out.mkdir(parents=True, exist_ok=True)
        buf = io.StringIO()
        w = csv.DictWriter(buf, COLUMNS, lineterminator="\n")  # None written as ""
        w.writeheader()
        w.writerows(dict(r, outlier_takes=";".join(r["outlier_takes"])) for r in rows)
        write_text(self.out / "index.csv", buf.getvalue())
        write_text(self.out / "index.html", index_html(rows))
        # the JSON last: a reader polling it finds the other two as new as it
        write_text(self.out / "index.json", json.dumps({"schema_version": 1, "groups": rows}, indent=1) + "\n")
