"""``average-actions dataset``: every group of takes of a dataset averaged in one resumable run.

    python -m addon.cli dataset ROOT [ROOT ...] -o OUT [--group-pattern REGEX] [--workers N]
                                [--scheduler ADDRESS|local [--send-files]] [--force] [--list]

Groups are averaged in worker processes (or on a ``dask.distributed`` cluster) that return the
set's bytes; this process alone writes ``OUT``, one group at a time, each through an
:class:`~addon.outputs.OutputSet` whose manifest also holds the inputs, the settings and the
index row, and rewrites the index (atomically) after every group. See docs/DATASET.md.
"""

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
from .outputs import OutputSet, _signals_held, is_complete, read_manifest, write_text

INDEX_SCHEMA_VERSION = 1
INDEX_JSON, INDEX_CSV, INDEX_HTML = "index.json", "index.csv", "index.html"
COLUMNS = ("group", "status", "folder", "takes", "frames", "fps", "mean_distance", "mean_degrees",
           "worst_bone", "outlier_takes", "stop_reason", "seconds", "error")
NUMBERS = COLUMNS[3:12]  # null for a failed group
IGNORED_SETTINGS = ("threads",)  # change no result: not part of "the same settings"


def build_parser() -> argparse.ArgumentParser:
    """The dataset command's own arguments (the averaging settings are added by the caller)."""
    p = Parser(prog=f"{PROG} dataset", description="Average every group of takes of a dataset "
               "(exit status 4: some groups failed; see OUT/index.json).")
    p.add_argument("roots", nargs="+", metavar="ROOT", help="folders holding the groups' folders")
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="folder for the results")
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


# ---------------------------------------------------------------------------------- grouping

@dataclass
class Group:
    """``name``: the group's name (and folder under OUT); ``root``: the ROOT it came from as
    given; ``files``: its BVH paths, sorted by name."""

    name: str
    root: str
    files: list


def find_groups(roots, out, pattern=None) -> tuple:
    """``(groups, ungrouped)``: the :class:`Group` list (sorted by name) and the BVH paths that
    belong to no group. Nothing under ``out`` is scanned. Raises :class:`UsageError` for a
    missing ROOT or two groups of one name."""
    out = os.path.realpath(out)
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
            rel = here.relative_to(base).as_posix()
            prefix = "" if rel == "." else rel
            for key, members in _split(files, pattern).items():
                name = "/".join(x for x in (prefix, key) if x) or Path(os.path.abspath(base)).name
                if key is None or len(members) < 2:
                    ungrouped.extend(members)
                    continue
                if name in seen:
                    raise UsageError(f"group {name} is in two roots: {seen[name]} and {root}")
                seen[name] = root
                groups.append(Group(name, str(root), members))
    return sorted(groups, key=lambda g: g.name), ungrouped


def _split(files, pattern) -> dict:
    """``{group key: files}``; key ``""`` for the folder itself, None for unmatched files."""
    if pattern is None:
        return {"": files} if files else {}
    out = {}
    for f in files:
        m = pattern.search(f.name)
        key = m.group("group") if m and m.group("group") else None
        out.setdefault(key, []).append(f)
    return out


# ---------------------------------------------------------------------------------- records

def file_record(files) -> list:
    """``[{"name", "size", "sha256"}]`` of a group's files (names as in the group's folder)."""
    out = []
    for f in files:
        with open(f, "rb") as fh:
            digest = hashlib.file_digest(fh, "sha256").hexdigest()
        out.append({"name": Path(f).name, "size": os.path.getsize(f), "sha256": digest})
    return out


def settings_record(options) -> dict:
    """The settings that decide a group's result, as JSON values."""
    values = {n: getattr(options, n) for n in settings_of(options) if n not in IGNORED_SETTINGS}
    return json.loads(json.dumps(values, default=str))


def stored_row(folder, inputs, settings) -> dict | None:
    """The stored row of a group whose complete set in ``folder`` was made from the same
    ``inputs`` (:func:`file_record`) and ``settings``; else None."""
    m = read_manifest(folder) if is_complete(folder) else None
    if not m or m.get("inputs") != inputs or m.get("settings") != settings or not isinstance(m.get("row"), dict):
        return None
    return m["row"]


# ---------------------------------------------------------------------------------- one group

_busy = _in_worker = False


def _worker_init() -> None:
    """In a worker process: Ctrl-C is the main process's to handle; SIGTERM (sent by it)
    unwinds a running group and ends the worker."""
    global _in_worker
    _in_worker = True
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _worker_sigterm)


def _worker_sigterm(_signum, _frame):
    if _busy:
        raise Interrupted()
    os._exit(130)


def average_group(task: dict) -> dict:
    """Average one group into a temporary folder: ``{"row", "files": {name: bytes}, "average",
    "outputs"}`` (seconds of the reading and averaging, and of writing the set), or
    ``{"row"}`` with the error of a failed group. ``task``: ``name``, ``files`` (paths),
    ``options``, and ``data`` (the files' bytes, or None to read the paths)."""
    global _busy
    from . import artifacts
    from .file_run import average_read, read_checked
    from .report.data import deviations

    _busy = True
    start = time.perf_counter()
    tmp = Path(tempfile.mkdtemp(prefix="average-actions-group-"))
    files = [str(f) for f in task["files"]]
    try:
        paths = files
        if task.get("data") is not None:  # shipped bytes: the same names in a folder of ours
            (tmp / "in").mkdir()
            paths = [str(tmp / "in" / Path(f).name) for f in files]
            for p, data in zip(paths, task["data"]):
                Path(p).write_bytes(data)
        datas, caught = read_checked(paths, task["options"].fps)
        run = average_read(paths, datas, caught, task["options"])
        if paths is not files:
            inside = str(tmp / "in")
            run.warnings = [w.replace(inside, str(Path(files[0]).parent)) for w in run.warnings]
        averaged = time.perf_counter()
        (tmp / "out").mkdir()
        artifacts.write_numpy_run(tmp / "out", files, run)
        out = {n.name: n.read_bytes() for n in sorted((tmp / "out").iterdir())}
        m = json.loads(out["metrics.json"])  # the numbers as stored
        row = {"takes": len(m["takes"]), "frames": m["frames"], "fps": float(m["fps"]),
               "mean_distance": m["mean_distance"],
               "mean_degrees": _number(deviations(run.result.spread_deg)[1]),
               "worst_bone": m["worst_bone"], "outlier_takes": m["outlier_takes"],
               "stop_reason": m["stop_reason"], "error": None}
        end = time.perf_counter()
        row["seconds"] = round(end - start, 3)
        return {"row": row, "files": out, "average": averaged - start, "outputs": end - averaged}
    except Exception as exc:  # a bad group is recorded; the others go on
        text = str(exc).replace(str(tmp / "in"), str(Path(files[0]).parent)) if files else str(exc)
        return {"row": {"error": " ".join(text.split()) or type(exc).__name__,
                        "seconds": round(time.perf_counter() - start, 3)}}
    except Interrupted:
        if _in_worker:
            os._exit(130)
        raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        _busy = False


def _number(v):
    return None if v is None or v != v else float(v)


# ---------------------------------------------------------------------------------- the run

def _count(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


def run(args, options) -> int:
    """The dataset run of parsed arguments and their averaging ``options``; an exit status."""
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
    settings = settings_record(options)
    index = Index(out, [g.name for g in groups])
    tasks = []
    for g in groups:
        inputs = file_record(g.files)
        row = None if args.force else stored_row(out / g.name, inputs, settings)
        if row is not None:
            index.add(g.name, dict(row, status="up to date"))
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
        with _signals_held():  # a group is written and indexed whole, or not at all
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
        if not args.quiet:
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
        log(_interrupted(index, out))
        raise
    failed = [n for n, r in index.rows.items() if r["status"] == "failed"]
    if not args.quiet:
        log(f"wrote {out}: {_count(len(index.rows) - len(failed), 'group')} averaged or up to "
            f"date, {len(failed)} failed; {out / INDEX_HTML}")
    return 4 if failed else 0


def _interrupted(index, out) -> str:
    """The line of a stopped run: the groups finished, and those left as they were."""
    by = {}
    for r in index.ordered():
        by.setdefault(r["status"], []).append(r["group"])
    done = by.get("done", [])
    names = ", ".join(done[:10]) + (f" and {len(done) - 10} more" if len(done) > 10 else "")
    parts = [f"{_count(len(done), 'group')} averaged and written" + (f" ({names})" if done else "")]
    parts += [f"{len(by[s])} {s}" for s in ("up to date", "failed") if s in by]
    rest = len(index.order) - len(index.rows)
    return (f"interrupted: {', '.join(parts)}; not averaged and left as they were: "
            f"{_count(rest, 'group')}; {out / INDEX_JSON} lists the finished ones; "
            "the same command goes on from there")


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


# A LocalCluster without the monitors a dashboard reads (the profiler every 10 ms, event-loop
# ticks every 20 ms, system monitor, memory checks every 100 ms): on 2 cores they made a run
# cost 30-75 % more CPU than the local pool's; the workers keep glibc's adaptive malloc.
LOCAL_CLUSTER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s", "distributed.admin.tick.cycle": "5s",
    "distributed.admin.system-monitor.interval": "5s", "distributed.admin.system-monitor.disk": False,
    "distributed.admin.system-monitor.gil.enabled": False,
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}


def _client(address, workers):
    try:
        import dask
        from dask.distributed import Client, LocalCluster
    except ImportError as exc:
        missing = "dask" if exc.name == "dask" else "distributed"
        raise UsageError(f"--scheduler needs the package {missing} "
                         "(pip install \"dask[distributed]\")")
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
        for t in tasks:
            futures[client.submit(average_group, t[0], pure=False)] = t
        for f in as_completed(list(futures)):
            finished(*futures[f], _result(f))
    finally:
        client.cancel(list(futures))
        cluster = client.cluster  # None for a running scheduler's
        client.close()
        if cluster is not None:
            cluster.close()


# ---------------------------------------------------------------------------------- the index

class Index:
    """``OUT/index.json``, ``index.csv`` and ``index.html``: one row per group (in group order)
    that is done, up to date or failed."""

    def __init__(self, out: Path, names):
        self.out, self.order, self.rows = out, list(names), {}

    def add(self, name, row) -> None:
        full = {c: None for c in COLUMNS}
        full.update({k: v for k, v in row.items() if k in full})
        full.update(group=name, folder=name, outlier_takes=full["outlier_takes"] or [])
        if full["status"] == "failed":
            full.update({c: None for c in NUMBERS}, outlier_takes=[], seconds=row.get("seconds"))
        self.rows[name] = full

    def ordered(self) -> list:
        return [self.rows[n] for n in self.order if n in self.rows]

    def write(self) -> None:
        from .report.index_page import index_html

        rows = self.ordered()
        self.out.mkdir(parents=True, exist_ok=True)
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(COLUMNS)
        for r in rows:
            w.writerow([";".join(r[c]) if c == "outlier_takes" else ("" if r[c] is None else r[c])
                        for c in COLUMNS])
        write_text(self.out / INDEX_CSV, buf.getvalue())
        write_text(self.out / INDEX_HTML, index_html(rows))
        # the JSON last: a reader polling it finds the other two as new as it
        write_text(self.out / INDEX_JSON, json.dumps(
            {"schema_version": INDEX_SCHEMA_VERSION, "groups": rows}, indent=1) + "\n")
