"""Writing a run's output files as one set: atomically, and never losing anything.

A run (the CLI, the Blender batch command, the sidebar's report) writes several files into one
output folder: ``average.bvh``, ``metrics.json``, ``report.html``, ... Users read them together,
so they must come from the same run. :class:`OutputSet` guarantees that:

1. :meth:`OutputSet.check`, called *before* any computation, refuses an output folder the run
   could not write, or whose writing would destroy something (an input, a file a symlink points
   at), with one line naming the path and the problem (:class:`OutputError`). It creates nothing.
2. ``with OutputSet(...) as out:`` creates a hidden run folder ``.average-actions-run-<pid>-<token>``
   inside the output folder (and the output folder itself if needed); every member is written
   into its staging folder ``new/`` (:meth:`OutputSet.path`, :meth:`OutputSet.write_text`,
   :meth:`OutputSet.writing`).
3. :meth:`OutputSet.commit` prepares the manifest (and a journal naming the members moved), moves
   the previous set aside into the trash ``old/`` (its manifest first), renames the staged members
   in, moves the manifest :data:`MANIFEST` in last and deletes the trash. Only renames: a symlink
   or a hardlink at a member name is replaced, never written through; files that are not set
   members are never touched. SIGINT/SIGTERM/SIGHUP/SIGQUIT are held back during the commit (main
   thread only) and delivered after it.
4. Any exception, ``KeyboardInterrupt`` or ``SystemExit`` before the commit aborts: the folder is
   left exactly as it was, without the run folder (and without the output folder itself when
   this run created it). While the set is open, SIGTERM and SIGHUP raise ``SystemExit`` so that
   this happens for them too.

A process killed outright (SIGKILL, power loss) leaves its run folder behind; the previous set is
then complete, or the new one is, or the folder has no manifest (incomplete). The next
:class:`OutputSet` on that folder (or :func:`recover`) repairs it, once the pid is dead:

- killed before the commit, or after the manifest was moved in: the run folder is deleted (the
  staged files, or the trash holding the previous set);
- killed while the members were being moved, after the last new member came in: the new set is
  completed (its prepared manifest is moved in);
- killed earlier during the moves: the previous set is restored (the new members already moved
  in are taken out again, the previous members go back, their manifest last), and the very same
  files (inodes, times) are back.

So the folder always ends up holding either the previous complete set or the new complete set.
A previous file whose name has been taken in the meantime is never deleted: it stays in the
trash, and every later run says so. :func:`is_complete` tells whether a folder holds a complete
set.

This module is pure Python (no ``bpy``, no numpy) and runs on Linux, macOS and Windows (there,
without the signal handling and the run lock, whose absence only makes it more careful).
"""

from __future__ import annotations

import datetime
import errno
import hashlib
import json
import os
import re
import secrets
import shutil
import signal
import stat
import tempfile
import threading
from contextlib import contextmanager
from pathlib import Path

try:  # POSIX: a live run holds an exclusive lock in its run folder
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None

__all__ = [
    "OutputError", "OutputSet", "SET_MEMBERS", "FOLDER_MEMBERS", "MANIFEST", "SCHEMA_VERSION",
    "write_text", "write_bytes", "read_manifest", "is_complete", "recover", "summary",
]

#: Every name a run may write into its output folder (``renders`` is a folder).
SET_MEMBERS = ("average.bvh", "average.blend", "metrics.json", "distances.csv", "report.html",
               "reference.npz", "renders", "compare.json", "compare.html")
#: The members that are folders.
FOLDER_MEMBERS = frozenset({"renders"})
#: The manifest, written last: its presence marks a complete set.
MANIFEST = "average-actions.json"
SCHEMA_VERSION = 1
TOOL = "average-actions"

RUN_PREFIX = ".average-actions-run-"
_RUN_NAME = re.compile(r"^\.average-actions-run-(\d+)-([0-9a-f]+)$")
_NEW, _OLD, _LOCK = "new", "old", "lock"
_JOURNAL, _STAGED_MANIFEST, _CREATED = "commit.json", "manifest.json", "created"

_LIVE_RUNS: set = set()        # (st_dev, st_ino) of the run folders of this process's open sets
_DISPLAY: dict = {}            # staging folder (absolute str) -> output folder as given
_commit_hook = None            # test hook: called with a step name after every step of a commit


def _step(name: str) -> None:
    if _commit_hook is not None:
        _commit_hook(name)


# ----------------------------------------------------------------------------------------------
# errors and plain writes

class OutputError(Exception):
    """An output cannot be written. ``str()`` is one line: ``"<path>: <problem>"``.

    Parameters
    ----------
    path : str
        The path as the user gave it (or the member inside it).
    problem : str
        What is wrong, in a few words.
    """

    def __init__(self, path, problem: str):
        self.path = str(path)
        self.problem = " ".join(str(problem).split())
        super().__init__(f"{self.path}: {self.problem}")


_PROBLEMS = {
    errno.ENOSPC: "no space left on device",
    errno.EDQUOT: "disk quota exceeded",
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted",
    errno.EROFS: "read-only file system",
    errno.ENOENT: "no such file or folder",
    errno.ENOTDIR: "a part of the path is not a folder",
    errno.EISDIR: "is a folder",
    errno.ELOOP: "symlink loop",
    errno.ENAMETOOLONG: "name too long",
    errno.EIO: "input/output error",
    errno.EFBIG: "file too large for the file system",
    errno.EEXIST: "already exists",
    errno.EBUSY: "busy (in use)",
}


def format_size(n: int) -> str:
    """``2100000`` -> ``"2.1 MB"`` (decimal units)."""
    n = int(n)
    if n < 1000:
        return f"{n} bytes"
    for unit, scale in (("kB", 1e3), ("MB", 1e6), ("GB", 1e9)):
        if n < scale * 1000:
            return f"{n / scale:.1f} {unit}"
    return f"{n / 1e12:.1f} TB"


def _free_bytes(path) -> int | None:
    p = os.path.abspath(os.fspath(path))
    while True:
        try:
            return shutil.disk_usage(p).free
        except OSError:
            parent = os.path.dirname(p)
            if parent == p:
                return None
            p = parent


def _problem(exc: BaseException, needs: int | None = None, where=None) -> str:
    if isinstance(exc, OSError):
        text = _PROBLEMS.get(exc.errno) or (exc.strerror or str(exc)).lower()
        if exc.errno in (errno.ENOSPC, errno.EDQUOT) and needs:
            free = _free_bytes(where) if where is not None else None
            extra = f", {format_size(free)} free" if free is not None else ""
            text += f" (needs about {format_size(needs)}{extra})"
        return text
    return str(exc) or type(exc).__name__


def display_path(path) -> str:
    """The path to show a user: a staged file is shown at its place in the output folder."""
    p = os.path.abspath(os.fspath(path))
    for root, given in list(_DISPLAY.items()):
        if p == root or p.startswith(root + os.sep):
            rel = os.path.relpath(p, root)
            return given if rel == "." else os.path.join(given, rel)
    return os.fspath(path)


def output_error(path, exc: BaseException, needs: int | None = None) -> OutputError:
    """An :class:`OutputError` for ``exc`` (an ``OSError`` from writing ``path``)."""
    return OutputError(display_path(path), _problem(exc, needs, where=os.path.dirname(
        os.path.abspath(os.fspath(path)))))


def _fsync_dir(path) -> None:
    if os.name != "posix":
        return
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` durably: temporary file beside it, flush, fsync, rename.

    A symlink at ``path`` is replaced, never written through. On failure nothing is left behind
    (an existing file at ``path`` is untouched) and :class:`OutputError` names the file, e.g.
    ``"out/report.html: no space left on device (needs about 2.1 MB, 0.3 MB free)"``.

    Parameters
    ----------
    path : str or PathLike
    data : bytes

    Returns
    -------
    Path
    """
    path = Path(os.fspath(path))
    data = bytes(data)
    tmp = None
    try:
        name = path.parent / f".{path.name}.{secrets.token_hex(4)}.tmp"
        fd = os.open(name, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666)
        tmp = name
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
        tmp = None
        _fsync_dir(path.parent)
    except OSError as exc:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass
        raise output_error(path, exc, needs=len(data)) from exc
    return path


def write_text(path, text: str, encoding: str = "utf-8") -> Path:
    """:func:`write_bytes` of ``text`` encoded (UTF-8 by default; newlines kept as given)."""
    return write_bytes(path, text.encode(encoding))


# ----------------------------------------------------------------------------------------------
# manifest

def _tool_version() -> str:
    manifest = Path(__file__).resolve().parents[1] / "blender_manifest.toml"
    try:
        for line in manifest.read_text(encoding="utf-8").splitlines():
            m = re.match(r'\s*version\s*=\s*"([^"]+)"', line)
            if m:
                return m.group(1)
    except OSError:
        pass
    return "unknown"


def _valid_relpath(rel) -> bool:
    if not isinstance(rel, str) or not rel or "\\" in rel or "\0" in rel or rel.startswith("/"):
        return False
    parts = rel.split("/")
    if any(p in ("", ".", "..") for p in parts):
        return False
    if parts[0] not in SET_MEMBERS:
        return False
    return len(parts) == 1 or parts[0] in FOLDER_MEMBERS


def _parse_manifest(data) -> dict | None:
    if not isinstance(data, dict) or not isinstance(data.get("schema_version"), int):
        return None
    files, members = data.get("files"), data.get("members")
    if not isinstance(files, dict) or not isinstance(members, list):
        return None
    if not all(isinstance(m, str) and m in SET_MEMBERS for m in members):
        return None
    for rel, info in files.items():
        if not _valid_relpath(rel) or rel.split("/")[0] not in members or not isinstance(info, dict):
            return None
        if "symlink" in info:
            if not isinstance(info["symlink"], str):
                return None
        elif not (isinstance(info.get("size"), int) and isinstance(info.get("sha256"), str)):
            return None
    return data


def _load_json(path) -> dict | None:
    try:
        with open(path, "rb") as f:
            return json.loads(f.read().decode("utf-8"))
    except (OSError, ValueError):
        return None


def read_manifest(out_dir) -> dict | None:
    """The manifest of the set in ``out_dir``, or None (absent, unreadable or malformed).

    Returns
    -------
    dict or None
        ``{"schema_version", "kind", "tool", "tool_version", "created", "members": [names],
        "kinds": {name: kind}, "files": {relative path: {"size", "sha256"}}}``; files inside a
        folder member are listed as ``"renders/<...>"``.
    """
    p = os.path.join(os.fspath(out_dir), MANIFEST)
    if os.path.islink(p):
        return None
    return _parse_manifest(_load_json(p))


def _sha256(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _file_matches(path, info: dict, verify: bool) -> bool:
    try:
        st = os.lstat(path)
    except OSError:
        return False
    if "symlink" in info:
        return stat.S_ISLNK(st.st_mode) and os.readlink(path) == info["symlink"]
    if not stat.S_ISREG(st.st_mode) or st.st_size != info["size"]:
        return False
    return not verify or _sha256(path) == info["sha256"]


def _matches(out_dir, manifest: dict, verify: bool = False) -> bool:
    out = os.fspath(out_dir)
    for name in manifest["members"]:
        if not os.path.lexists(os.path.join(out, name)):
            return False
    return all(_file_matches(os.path.join(out, *rel.split("/")), info, verify)
               for rel, info in manifest["files"].items())


def is_complete(out_dir, verify: bool = False) -> bool:
    """Whether ``out_dir`` holds a complete set: a manifest, and every file it lists with its size
    (and, with ``verify=True``, its SHA-256)."""
    m = read_manifest(out_dir)
    return m is not None and _matches(out_dir, m, verify)


def _describe_tree(root: Path, rel: str, files: dict) -> None:
    """Add every file under ``root`` (known as ``rel``) to ``files`` with size and SHA-256; fsync it."""
    st = os.lstat(root)
    if stat.S_ISLNK(st.st_mode):
        files[rel] = {"symlink": os.readlink(root)}
    elif stat.S_ISDIR(st.st_mode):
        for entry in sorted(os.listdir(root)):
            _describe_tree(root / entry, f"{rel}/{entry}", files)
    elif stat.S_ISREG(st.st_mode):
        h = hashlib.sha256()
        with open(root, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
            try:
                os.fsync(f.fileno())
            except OSError:
                pass
        files[rel] = {"size": st.st_size, "sha256": h.hexdigest()}


# ----------------------------------------------------------------------------------------------
# run folders: liveness, removal, recovery

def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return False
    if os.name == "nt":  # pragma: no cover - os.kill would terminate the process there
        import ctypes

        kernel32 = ctypes.windll.kernel32
        handle = kernel32.OpenProcess(0x1000, False, pid)  # PROCESS_QUERY_LIMITED_INFORMATION
        if not handle:
            return kernel32.GetLastError() == 5  # access denied: it exists
        try:
            code = ctypes.c_ulong()
            kernel32.GetExitCodeProcess(handle, ctypes.byref(code))
            return code.value == 259  # STILL_ACTIVE
        finally:
            kernel32.CloseHandle(handle)
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OSError:
        return False
    return True


def _run_alive(run: Path) -> bool:
    m = _RUN_NAME.match(run.name)
    if not m:
        return True  # not ours: never touched
    pid = int(m.group(1))
    if pid == os.getpid():
        return _key(run) in _LIVE_RUNS
    if not _pid_alive(pid):
        return False
    if fcntl is None:
        return True
    # the pid is alive; it may be another process that got the pid of a dead run
    try:
        fd = os.open(run / _LOCK, os.O_RDONLY)
    except OSError:
        return True  # no lock yet: a run being set up
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return True  # held: alive
    finally:
        os.close(fd)
    return False


def _key(path) -> tuple | None:
    try:
        st = os.lstat(path)
    except OSError:
        return None
    return (st.st_dev, st.st_ino)


def _run_folders(out: Path):
    try:
        entries = list(os.scandir(out))
    except OSError:
        return []
    return sorted(Path(e.path) for e in entries
                  if _RUN_NAME.match(e.name) and e.is_dir(follow_symlinks=False))


def _remove(path) -> None:
    """Remove a file, a symlink (the link, not its target) or a folder tree."""
    path = os.fspath(path)
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return
    if stat.S_ISDIR(st.st_mode):
        shutil.rmtree(path)
    else:
        os.unlink(path)


def _move(src, dst) -> None:
    """Rename ``src`` to ``dst``; refuses to replace anything at ``dst``."""
    if os.path.lexists(dst):
        raise FileExistsError(errno.EEXIST, "already exists", os.fspath(dst))
    os.rename(src, dst)


def _rollback(out: Path, run: Path, take_back_new: bool) -> list:
    """Undo a partial commit in ``run``: take the new members out, put the previous set back.

    ``take_back_new``: the run's journal and prepared manifest are there and its staging folder
    is whole, so the journal's new names that are gone from the staging folder are the new
    members already moved in.

    Returns the names that could not be put back (they stay in the run's ``old`` folder).
    """
    new, old = run / _NEW, run / _OLD
    if take_back_new and os.path.isdir(new):
        journal = _load_json(run / _JOURNAL)
        new_names = []
        if isinstance(journal, dict) and isinstance(journal.get("new"), list):
            new_names = [n for n in journal["new"] if isinstance(n, str) and n in SET_MEMBERS]
        # every previous member was moved aside before the first new one came in, so a new name
        # that is gone from the staging folder and present in the output folder is a new member
        for name in new_names:
            if not os.path.lexists(new / name) and os.path.lexists(out / name):
                _move(out / name, new / name)
                _step(f"out {name}")
    stuck = []
    try:
        entries = sorted(os.listdir(old))
    except FileNotFoundError:
        entries = []
    for name in entries:
        if name == MANIFEST:
            continue
        if os.path.lexists(out / name):
            stuck.append(name)
            continue
        _move(old / name, out / name)
        _step(f"back {name}")
    if os.path.lexists(old / MANIFEST):
        if stuck or os.path.lexists(out / MANIFEST):
            stuck.append(MANIFEST)
        else:
            _move(old / MANIFEST, out / MANIFEST)
            _step(f"back {MANIFEST}")
    _fsync_dir(out)
    return stuck


def _old_is_empty(run: Path) -> bool:
    try:
        return not os.listdir(run / _OLD)
    except FileNotFoundError:
        return True


def _discard_run(run: Path, finished: bool, keep_old: bool = False) -> bool:
    """Delete a run folder in an order that leaves, at every point a kill may stop it, a state
    that recovery reads right. Returns whether the folder is gone.

    The state of a run folder, as recovery reads it:

    - journal, no prepared manifest: the commit finished (its manifest was moved in); whatever is
      left in ``old`` is the previous set, to delete. So the trash goes before the journal.
    - journal and prepared manifest: a commit in progress. So, when discarding a run that did not
      commit, the journal goes first: without it no file in the output folder is taken for a new
      member.
    - neither: staging only, or previous files that could not be put back (``keep_old``), which
      recovery puts back where their names are free.
    """
    def rm(name) -> bool:
        if not os.path.lexists(run / name):
            return True
        try:
            _remove(run / name)
        except OSError:
            return False
        _step(f"discard {name}")
        return True

    if finished:
        keep = set() if rm(_OLD) else {_OLD, _JOURNAL}
        rm(_NEW)
        if _JOURNAL not in keep and not rm(_JOURNAL):
            keep.add(_JOURNAL)
    else:
        if not rm(_JOURNAL):
            return False
        rm(_STAGED_MANIFEST)
        rm(_NEW)
        keep = {_OLD} if keep_old or not rm(_OLD) else set()
    if keep:
        keep.add(_LOCK)  # unlocked once this process lets go: other processes see a dead run
    try:
        for name in os.listdir(run):
            if name not in keep:
                rm(name)
        os.rmdir(run)
    except OSError:
        return False
    return True


def _recover_run(out: Path, run: Path, given: str) -> str:
    pid = _RUN_NAME.match(run.name).group(1)
    had_old = not _old_is_empty(run)
    journal = _load_json(run / _JOURNAL)
    has_journal = isinstance(journal, dict) and isinstance(journal.get("new"), list)
    staged_path = run / _STAGED_MANIFEST
    if has_journal and not os.path.lexists(staged_path):
        # the commit finished, or was stopped before its manifest was prepared (nothing moved)
        _discard_run(run, finished=True)
        return (f"{given}: finished cleaning up after an interrupted run (pid {pid})" if had_old
                else f"{given}: removed the staging folder of an interrupted run (pid {pid})")
    staged = _parse_manifest(_load_json(staged_path))
    if has_journal and staged is not None and not os.path.lexists(out / MANIFEST):
        new_names = journal["new"]
        moved_in = all(not os.path.lexists(run / _NEW / n) for n in new_names)
        if new_names and moved_in and _matches(out, staged):
            os.replace(staged_path, out / MANIFEST)
            _fsync_dir(out)
            _discard_run(run, finished=True)
            return f"{given}: completed the set of an interrupted run (pid {pid})"
    stuck = _rollback(out, run, take_back_new=has_journal and os.path.lexists(staged_path))
    _discard_run(run, finished=False, keep_old=bool(stuck))
    if stuck:
        # never lose a previous file: it stays in the trash, and every run tells
        return (f"{given}: an interrupted run (pid {pid}) left {', '.join(stuck)} in "
                f"{os.path.join(given, run.name, _OLD)}; the names are taken in the folder")
    return (f"{given}: restored the previous set after an interrupted run (pid {pid})" if had_old
            else f"{given}: removed the staging folder of an interrupted run (pid {pid})")


def _lock_dead_run(run: Path):
    """Take the lock of a dead run to repair it (None: another process is repairing it)."""
    if fcntl is None:
        return -1
    try:
        fd = os.open(run / _LOCK, os.O_RDONLY)
    except OSError:
        return -1  # no lock file: the run died before taking it
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return None
    return fd


def recover(out_dir, given: str | None = None) -> list:
    """Repair what dead runs left in ``out_dir`` (see the module docstring).

    Runs of live processes are left alone. :class:`OutputSet` calls this when it opens.

    Parameters
    ----------
    out_dir : str or PathLike
    given : str, optional
        How to name the folder in the returned lines (default: ``out_dir``).

    Returns
    -------
    list of str
        One line per repaired run, e.g. ``"out: restored the previous set after an interrupted
        run (pid 4242)"``.
    """
    given = os.fspath(out_dir) if given is None else given
    out = Path(os.path.abspath(os.fspath(out_dir)))
    lines = []
    for run in _run_folders(out):
        if _run_alive(run):
            continue
        fd = _lock_dead_run(run)
        if fd is None:
            continue
        try:
            lines.append(_recover_run(out, run, given))
        except OSError as exc:
            raise OutputError(os.path.join(given, run.name),
                              f"cannot repair an interrupted run: {_problem(exc)}") from exc
        finally:
            if fd >= 0:
                os.close(fd)
    return lines


# ----------------------------------------------------------------------------------------------
# signals

_HELD_SIGNALS = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP", "SIGQUIT")
                      if hasattr(signal, n))


@contextmanager
def _signals_held():
    """Block SIGINT/SIGTERM/SIGHUP/SIGQUIT (main thread, POSIX); pending ones arrive afterwards."""
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "pthread_sigmask"):
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, _HELD_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _exit_on_signal(signum, frame):
    raise SystemExit(128 + signum)


# ----------------------------------------------------------------------------------------------
# the set

class OutputSet:
    """The output files of one run, written as one set.

    Parameters
    ----------
    out_dir : str or PathLike
        The output folder as the user gave it (pass the string unchanged: an empty string is
        refused, whereas ``Path("")`` would silently mean the current folder).
    inputs : iterable of str or PathLike
        The run's input files: none of them may be replaced by an output.
    kind : str
        What the run is (``"average"``, ``"compare"``); recorded in the manifest.
    estimate_bytes : int
        About how many bytes the run writes; :meth:`check` wants twice that free.
    members : iterable of str
        The names this run owns: every one of them present from an earlier run is replaced or
        removed at commit, whether or not this run writes it again. Keep the default (all of
        :data:`SET_MEMBERS`) so a stale ``average.blend`` never stays beside a new set; a run
        that adds to another run's set (e.g. a comparison beside an average) passes only its
        own names, and the other members and their manifest entries are kept.
    handle_signals : bool
        While the set is open (main thread only), SIGTERM and SIGHUP raise ``SystemExit(128 +
        signal)`` instead of killing the process outright, so the staging folder is removed; only
        done where their handler is the default one. SIGINT raises ``KeyboardInterrupt`` as usual.

    Examples
    --------
    >>> out = OutputSet(args.output, inputs)           # doctest: +SKIP
    >>> out.check()                                     # before computing   # doctest: +SKIP
    >>> result = compute()                              # doctest: +SKIP
    >>> with out:                                       # doctest: +SKIP
    ...     out.write_text("metrics.json", text)
    ...     with out.writing("average.bvh") as path:
    ...         write_bvh(path, data)
    ...     done = out.commit()
    """

    def __init__(self, out_dir, inputs=(), *, kind="average", estimate_bytes=0, members=SET_MEMBERS,
                 handle_signals=True):
        if out_dir is None:
            out_dir = ""
        given = os.fspath(out_dir)
        if isinstance(given, bytes):
            given = os.fsdecode(given)
        self.given = given
        self.out_dir = Path(os.path.abspath(given)) if given.strip() and "\0" not in given else None
        self.inputs = [os.fspath(p) for p in inputs]
        self.kind = str(kind)
        self.estimate_bytes = max(0, int(estimate_bytes))
        members = tuple(members)
        unknown = [m for m in members if m not in SET_MEMBERS]
        if unknown or not members:
            raise ValueError(f"members must be names from SET_MEMBERS, got {unknown or 'none'}")
        self.members = members
        self.handle_signals = handle_signals
        self.recovered: list = []
        self.result: dict | None = None
        self._state = "new"
        self._run: Path | None = None
        self._lock_fd = None
        self._created: list = []
        self._handlers: dict = {}
        self._key = None

    # -- checks ---------------------------------------------------------------------------------

    def _name(self, *parts) -> str:
        return os.path.join(self.given, *parts)

    def check(self) -> None:
        """Refuse, before any computation, an output folder this run cannot or must not write.

        Creates nothing (a probe file is created and removed to test writing).

        Raises
        ------
        OutputError
            The folder is empty (``''``), a file, an input, not writable, too full; a member name
            is an input (symlink or hardlink), a symlink onto a file outside the folder or a
            symlink loop; an input lies inside a folder member; another run is writing there.
        """
        given = self.given
        if self.out_dir is None:
            raise OutputError(f"output folder {given!r}",
                              "empty name; name a folder (use . for the current folder)")
        out = self.out_dir
        input_stats = []
        for inp in self.inputs:
            try:
                input_stats.append((inp, os.stat(inp)))
            except (OSError, ValueError):
                continue  # missing inputs are reported by the reader
        try:
            st = os.stat(out)
        except (FileNotFoundError, NotADirectoryError):
            st = None
            if os.path.lexists(out):
                raise OutputError(given, "is a broken symlink; remove it or choose another folder")
        except OSError as exc:
            raise OutputError(given, _problem(exc)) from exc
        if st is not None:
            for inp, ist in input_stats:
                if os.path.samestat(st, ist):
                    raise OutputError(given, f"is the input {inp}; choose another output folder")
            if not stat.S_ISDIR(st.st_mode):
                raise OutputError(given, "exists and is not a folder")
            base = out
        else:
            base = self._nearest_existing_parent()
        self._probe_writable(base)
        if st is not None:
            self._check_members(out, input_stats)
            live = [r for r in _run_folders(out) if r != self._run and _run_alive(r)]
            if live:
                pid = _RUN_NAME.match(live[0].name).group(1)
                raise OutputError(given, f"another run (pid {pid}) is writing into this folder")
        if self.estimate_bytes:
            need = 2 * self.estimate_bytes
            try:
                free = shutil.disk_usage(base).free
            except OSError:
                free = None
            if free is not None and free < need:
                raise OutputError(given, f"not enough free space (needs about {format_size(need)}, "
                                         f"{format_size(free)} free)")

    def _nearest_existing_parent(self) -> Path:
        p = self.out_dir.parent
        while True:
            try:
                st = os.stat(p)
            except (FileNotFoundError, NotADirectoryError):
                if p.parent == p:
                    raise OutputError(self.given, "cannot be created: no existing parent folder")
                p = p.parent
                continue
            except OSError as exc:
                raise OutputError(self.given, f"cannot be created: {p}: {_problem(exc)}") from exc
            if not stat.S_ISDIR(st.st_mode):
                raise OutputError(self.given, f"cannot be created: {p} is not a folder")
            return p

    def _probe_writable(self, base: Path) -> None:
        try:
            fd, probe = tempfile.mkstemp(prefix=".average-actions-probe-", dir=base)
            os.close(fd)
            os.unlink(probe)
        except OSError as exc:
            where = "cannot write into it" if base == self.out_dir else f"cannot be created in {base}"
            raise OutputError(self.given, f"{where}: {_problem(exc)}") from exc

    def _check_members(self, out: Path, input_stats) -> None:
        real_out = os.path.realpath(out)
        real_inputs = [(inp, os.path.realpath(inp)) for inp, _ in input_stats]
        for name in (*self.members, MANIFEST):
            p = out / name
            shown = self._name(name)
            try:
                lst = os.lstat(p)
            except FileNotFoundError:
                continue
            except OSError as exc:
                raise OutputError(shown, _problem(exc)) from exc
            is_link = stat.S_ISLNK(lst.st_mode)
            tst = lst
            if is_link:
                try:
                    tst = os.stat(p)
                except FileNotFoundError:
                    continue  # a dangling link: the link is replaced by the new member
                except OSError as exc:
                    if exc.errno == errno.ELOOP:
                        raise OutputError(shown, "is a symlink loop; remove it") from exc
                    raise OutputError(shown, _problem(exc)) from exc
            for inp, ist in input_stats:
                if os.path.samestat(tst, ist):
                    if is_link:
                        how = "a symlink to the input"
                    elif os.path.samefile(os.path.dirname(os.path.abspath(inp)), out) \
                            and os.path.basename(inp) == name:
                        how = "the input"
                    else:
                        how = "a hardlink of the input"
                    raise OutputError(shown, f"is {how} {inp}; the run would replace it; "
                                             f"choose another output folder")
            if is_link:
                target = os.path.realpath(p)
                if os.path.commonpath([target, real_out]) != real_out:
                    raise OutputError(shown, f"is a symlink to {target}, outside the output folder; "
                                             f"remove it or choose another folder")
            if name in FOLDER_MEMBERS and stat.S_ISDIR(tst.st_mode):
                real_member = os.path.realpath(p)
                for inp, real in real_inputs:
                    if os.path.commonpath([real, real_member]) == real_member:
                        raise OutputError(inp, f"is an input inside {shown}, which the run replaces; "
                                               f"choose another output folder")

    # -- open / write ---------------------------------------------------------------------------

    def __enter__(self) -> "OutputSet":
        if self._state != "new":
            raise RuntimeError("an OutputSet is opened once")
        self._install_handlers()
        try:
            self._open()
        except BaseException:
            self._cleanup()
            self._restore_handlers()
            self._state = "aborted"
            raise
        self._state = "open"
        return self

    def _open(self) -> None:
        if self.out_dir is None:
            self.check()  # raises
        out = self.out_dir
        inherited_created = False
        if os.path.isdir(out):
            inherited_created = any((r / _CREATED).exists() for r in _run_folders(out)
                                    if not _run_alive(r))
            self.recovered = recover(out, self.given)
            inherited_created = inherited_created and not os.listdir(out)
        self.check()
        missing = []
        p = out
        while not os.path.isdir(p):
            missing.append(p)
            p = p.parent
        for d in reversed(missing):
            try:
                os.mkdir(d)
            except OSError as exc:
                raise OutputError(self.given, f"cannot be created: {_problem(exc)}") from exc
            self._created.append(d)
        if inherited_created and not self._created:
            self._created.append(out)
        run = out / f"{RUN_PREFIX}{os.getpid()}-{secrets.token_hex(6)}"
        try:
            os.mkdir(run)
            self._run = run
            self._key = _key(run)
            _LIVE_RUNS.add(self._key)
            self._take_lock(run)
            os.mkdir(run / _NEW)
            os.mkdir(run / _OLD)
            if self._created:
                with open(run / _CREATED, "wb"):
                    pass
        except OSError as exc:
            raise OutputError(self.given, f"cannot create the staging folder: {_problem(exc)}") from exc
        _DISPLAY[str(run / _NEW)] = self.given
        others = [r for r in _run_folders(out) if r != run and _run_alive(r)]
        if others:
            pid = _RUN_NAME.match(others[0].name).group(1)
            raise OutputError(self.given, f"another run (pid {pid}) is writing into this folder")

    def _take_lock(self, run: Path) -> None:
        if fcntl is None:
            return
        tmp = run / (_LOCK + ".tmp")
        fd = os.open(tmp, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o644)
        self._lock_fd = fd
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        os.rename(tmp, run / _LOCK)  # appears only once locked

    def _require_open(self) -> None:
        if self._state != "open":
            raise RuntimeError(f"the output set is {self._state}, not open")

    @property
    def staging(self) -> Path:
        """The hidden folder the members are written into before the commit."""
        self._require_open()
        return self._run / _NEW

    def path(self, name) -> Path:
        """Where to write member ``name`` (or ``"renders/<file>"``) in the staging folder.

        A folder member (``renders``) and the parents of a file inside it are created.

        Raises
        ------
        ValueError
            ``name`` is not one of this set's members.
        """
        self._require_open()
        rel = os.fspath(name).replace(os.sep, "/")
        if not _valid_relpath(rel) or rel.split("/")[0] not in self.members:
            raise ValueError(f"{name!r} is not a member of this output set ({', '.join(self.members)})")
        parts = rel.split("/")
        p = self._run / _NEW / Path(*parts)
        if parts[0] in FOLDER_MEMBERS:
            folder = p if len(parts) == 1 else p.parent
            try:
                folder.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise output_error(folder, exc) from exc
        return p

    def write_text(self, name, text: str) -> Path:
        """Write member ``name`` (see :func:`write_text`)."""
        return write_text(self.path(name), text)

    def write_bytes(self, name, data: bytes) -> Path:
        """Write member ``name`` (see :func:`write_bytes`)."""
        return write_bytes(self.path(name), data)

    @contextmanager
    def writing(self, name=None, needs: int | None = None):
        """For writers of their own: yields the staged path of member ``name`` (or, without a
        name, the staging folder, for writers that fill a folder with several members) and turns
        an ``OSError`` into :class:`OutputError` naming the file at its place in the output
        folder; a partial member ``name`` is removed (the rest goes with the staging folder).

        ``with out.writing("average.bvh") as p: write_bvh(p, data)``;
        ``with out.writing() as folder: write_report(folder, result)``
        """
        p = self.path(name) if name is not None else self.staging
        try:
            yield p
        except OSError as exc:
            failed = p
            if name is None and isinstance(exc.filename, (str, bytes, os.PathLike)):
                failed = os.fsdecode(exc.filename)
            if name is not None:
                try:
                    _remove(p)
                except OSError:
                    pass
            raise output_error(failed, exc, needs=needs) from exc

    # -- commit / abort -------------------------------------------------------------------------

    def commit(self) -> dict:
        """Replace the previous set by the staged one; the manifest is written last.

        Returns
        -------
        dict
            ``{"replaced": [names written again], "removed": [previous members not written
            again], "written": [new members], "kept": [another run's members left in place],
            "previous_complete": bool, "warnings": [lines]}``.

        Raises
        ------
        OutputError
            A rename or the manifest failed; the previous set is back in place and the staged
            files are removed when the ``with`` block ends.
        """
        self._require_open()
        with _signals_held():
            self.result = self._commit()
        return self.result

    def _commit(self) -> dict:
        out, run = self.out_dir, self._run
        new, old = run / _NEW, run / _OLD
        new_names = sorted(os.listdir(new))
        strays = [n for n in new_names if n not in self.members]
        if strays:
            raise ValueError(f"the staging folder holds names that are not members: {', '.join(strays)}")
        if not new_names:
            raise ValueError("nothing was written into the output set")
        previous = read_manifest(out)
        previous_complete = previous is not None and _matches(out, previous)
        old_names = [n for n in SET_MEMBERS if n in self.members and os.path.lexists(out / n)]
        files: dict = {}
        kinds = {}
        kept = []
        if previous is not None:
            # another run's members listed by the previous manifest stay, with their entries
            for name in previous["members"]:
                if name in self.members or not os.path.lexists(out / name):
                    continue
                entries = {rel: info for rel, info in previous["files"].items()
                           if rel.split("/")[0] == name}
                if all(_file_matches(out / rel, info, False) for rel, info in entries.items()):
                    kept.append(name)
                    files.update(entries)
                    kinds[name] = previous.get("kinds", {}).get(name, previous.get("kind", "unknown"))
        try:
            for name in new_names:
                _describe_tree(new / name, name, files)
                kinds[name] = self.kind
        except OSError as exc:
            raise output_error(new / name, exc) from exc
        members = [n for n in SET_MEMBERS if n in kinds]
        manifest = {
            "schema_version": SCHEMA_VERSION, "kind": self.kind, "tool": TOOL,
            "tool_version": _tool_version(),
            "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "members": members, "kinds": {n: kinds[n] for n in members},
            "files": {rel: files[rel] for rel in sorted(files)},
        }
        journal = {"new": new_names, "old": old_names}
        # prepared before the first rename: a full disk stops the commit here, nothing moved yet
        try:
            write_text(run / _JOURNAL, json.dumps(journal))
            write_text(run / _STAGED_MANIFEST, json.dumps(manifest, indent=1) + "\n")
        except OutputError as exc:
            raise OutputError(self._name(MANIFEST), exc.problem) from exc
        _step("prepared")
        current = None
        try:
            if os.path.lexists(out / MANIFEST):
                current = MANIFEST
                _move(out / MANIFEST, old / MANIFEST)
                _step(f"aside {MANIFEST}")
            for name in old_names:
                current = name
                _move(out / name, old / name)
                _step(f"aside {name}")
            for name in new_names:
                current = name
                _move(new / name, out / name)
                _step(f"in {name}")
            _fsync_dir(out)
            current = MANIFEST
            os.replace(run / _STAGED_MANIFEST, out / MANIFEST)
            _fsync_dir(out)
        except BaseException as exc:
            stuck = _rollback(out, run, take_back_new=True)
            if isinstance(exc, OSError):
                extra = f"; {', '.join(stuck)} kept in {run}" if stuck else "; the previous set is back"
                raise OutputError(self._name(current), f"cannot move into place: {_problem(exc)}{extra}") from exc
            raise
        self._state = "committed"
        _step("manifest")
        warnings = []
        for name in sorted(os.listdir(old)):
            try:
                _remove(old / name)
            except OSError as exc:
                warnings.append(f"{self._name(run.name, _OLD, name)}: not removed: {_problem(exc)}")
            _step(f"deleted {name}")
        self._cleanup()  # the journal stays with a trash that could not be deleted
        self._restore_handlers()
        return {"replaced": [n for n in old_names if n in new_names],
                "removed": [n for n in old_names if n not in new_names],
                "written": new_names, "kept": kept, "previous_complete": previous_complete,
                "warnings": warnings}

    def abort(self) -> None:
        """Remove the staging folder (and the output folder if this run created it and it is
        empty): the folder is exactly as before. Does nothing after a commit."""
        if self._state != "open":
            return
        with _signals_held():
            self._abort()

    def _abort(self) -> None:
        self._state = "aborted"
        keep_old = False
        if self._run is not None and not _old_is_empty(self._run):
            # a failed commit whose previous set could not all be put back: try again
            try:
                keep_old = bool(_rollback(self.out_dir, self._run, take_back_new=True))
            except OSError:
                keep_old = True
        self._cleanup(keep_old=keep_old)
        for d in reversed(self._created):
            try:
                os.rmdir(d)
            except OSError:
                break
        self._created = []

    def _cleanup(self, keep_old: bool = False) -> None:
        run = self._run
        if run is not None:
            _DISPLAY.pop(str(run / _NEW), None)
            # what is left (a trash that could not be deleted, previous files that could not be
            # put back) is taken care of by a later run, once this pid is dead
            _discard_run(run, finished=self._state == "committed", keep_old=keep_old)
            _LIVE_RUNS.discard(self._key)
            self._run = None
        if self._lock_fd is not None:
            os.close(self._lock_fd)  # last: the run is seen as alive until its folder is gone
            self._lock_fd = None

    def __exit__(self, exc_type, exc, tb) -> bool:
        try:
            self.abort()  # an exception, or the block ended without commit(): nothing is committed
        finally:
            self._restore_handlers()
        return False

    # -- signals --------------------------------------------------------------------------------

    def _install_handlers(self) -> None:
        if not self.handle_signals or threading.current_thread() is not threading.main_thread():
            return
        for name in ("SIGTERM", "SIGHUP"):
            sig = getattr(signal, name, None)
            if sig is not None and signal.getsignal(sig) == signal.SIG_DFL:
                signal.signal(sig, _exit_on_signal)
                self._handlers[sig] = signal.SIG_DFL

    def _restore_handlers(self) -> None:
        if threading.current_thread() is not threading.main_thread():
            return
        for sig, handler in self._handlers.items():
            signal.signal(sig, handler)
        self._handlers = {}


def summary(result: dict, given: str = "") -> str:
    """One line telling what :meth:`OutputSet.commit` did, for the run's last message.

    ``"wrote average.bvh, metrics.json into out; replaced the previous run's set (average.bvh,
    metrics.json); removed average.blend"``
    """
    where = f" into {given}" if given else ""
    text = f"wrote {', '.join(result['written'])}{where}"
    if result.get("replaced"):
        text += f"; replaced the previous run's set ({', '.join(result['replaced'])})"
    if result.get("removed"):
        text += f"; removed {', '.join(result['removed'])} of the previous run"
    return text
