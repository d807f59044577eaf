"""Writing a run's output files as one set: nothing lost, nothing mixed (docs/OUTPUTS.md).

Members are staged in a hidden folder of the locked output folder, then only renamed into place,
the previous set aside first and the manifest :data:`MANIFEST` last; the next :class:`OutputSet`
on a folder repairs what a killed run left. :func:`is_complete` tells whether a folder holds a
complete set.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import signal
import threading
from contextlib import contextmanager, suppress
from pathlib import Path

from .artifacts import FOLDER_MEMBERS, SET_MEMBERS
from .core.atomic import fsync_dir, write_bytes, write_text
from .output_checks import OutputError, check_folder, problem
from .output_manifest import MANIFEST, is_complete, new_manifest, read_manifest, valid_name

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None
    import msvcrt

__all__ = ["OutputError", "OutputSet", "MANIFEST", "SET_MEMBERS", "is_complete", "read_manifest", "write_text"]

STAGING, LOCK = ".average-actions-staging", ".average-actions.lock"  #: inside the output folder
_NEW, _OLD, _PREPARED, _NAMES = "new", "old", "manifest.json", "new.json"
_HELD = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP", "SIGQUIT") if hasattr(signal, n))


def _move(src, dst) -> None:
    """Rename ``src`` to ``dst``; never replaces anything at ``dst``."""
    if os.path.lexists(dst):
        raise FileExistsError(errno.EEXIST, "already exists", os.fspath(dst))
    os.rename(src, dst)


def _new_names(stage: Path) -> list:
    """The new members of the commit prepared in ``stage``."""
    try:
        return [n for n in json.loads((stage / _NAMES).read_text(encoding="utf-8")) if n in SET_MEMBERS]
    except (OSError, ValueError, TypeError):
        return []


def _discard(stage: Path) -> None:
    """Delete the staging folder, the prepared manifest first: from then on no later run takes a
    staged file for a new member already moved in."""
    for name in (_PREPARED, _NAMES):
        if os.path.lexists(stage / name):
            os.unlink(stage / name)
    shutil.rmtree(stage)


def _try_lock(fd) -> bool:
    """Lock ``fd`` without waiting: False when another holds it (``fd`` is then closed)."""
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB) if fcntl else msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)
        return True
    except OSError as exc:
        os.close(fd)
        if exc.errno in (errno.EAGAIN, errno.EWOULDBLOCK, errno.EACCES, errno.EDEADLK):
            return False
        raise  # a file system without locks


def _lock(path: Path):
    """Lock the file ``path`` (created if missing) without waiting: its descriptor, or None when
    another process (or another open set of this one) holds it."""
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            if not _try_lock(fd):
                return None
        except OSError:  # a file system without locks: no run holds one there
            with suppress(OSError):
                os.unlink(path)
            raise
        with suppress(OSError):
            if os.path.samestat(os.fstat(fd), os.stat(path)):
                return fd
        os.close(fd)  # its holder removed it meanwhile: lock the one there now


def _locked(path: Path) -> bool:
    """Whether another run holds the lock ``path`` (creates nothing; False when it cannot tell)."""
    try:
        held = not _try_lock(fd := os.open(path, os.O_RDWR))
    except OSError:
        return False
    if not held:
        os.close(fd)
    return held


@contextmanager
def signals_held():
    """Hold SIGINT/SIGTERM/SIGHUP/SIGQUIT (main thread): one that comes is raised afterwards, with
    the handler it had. (Python runs handlers in the main thread, whichever thread the signal
    reached, e.g. one of numpy's; a signal mask would hold it in the main thread only.)"""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught = []
    previous = {sig: signal.signal(sig, lambda signum, frame: caught.append(signum)) for sig in _HELD}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, signal.SIG_DFL if handler is None else handler)
        for sig in dict.fromkeys(caught):
            signal.raise_signal(sig)


class OutputSet:
    """The output files of one run, written as one set.

    Parameters
    ----------
    out_dir : str or PathLike
        The output folder as the user gave it (``""`` is refused).
    inputs : iterable of str or PathLike
        The run's input files: none of them may be replaced by an output.
    kind : str
        What the run is (``"average"``, ``"compare"``); recorded in the manifest.
    estimate_bytes : int
        About how many bytes the run writes; :meth:`check` wants twice that free.
    members : iterable of str
        The names this run owns, replaced or removed at the commit (default: all of
        :data:`SET_MEMBERS`); another run's members and their manifest entries stay.

    ``out.check()`` before computing, then ``with out:``, ``with out.writing("average.bvh") as
    path: write_bvh(path, data)`` and ``out.commit()``.
    """

    def __init__(self, out_dir, inputs=(), *, kind="average", estimate_bytes=0, members=SET_MEMBERS):
        self.given = given = os.fsdecode(os.fspath("" if out_dir is None else out_dir))
        self.out_dir = Path(os.path.abspath(given)) if given.strip() and "\0" not in given else None
        self.inputs = [os.fspath(p) for p in inputs]
        self.kind, self.estimate_bytes, self.members = str(kind), max(0, int(estimate_bytes)), tuple(members)
        unknown = [m for m in self.members if m not in SET_MEMBERS]
        if unknown or not self.members:
            raise ValueError(f"members must be names from SET_MEMBERS, got {unknown or 'none'}")
        self.recovered: list = []  # a line, when opening repaired what a killed run left
        self._state, self._lock_fd, self._created = "new", None, []
        self._staged = False  # this run's staging folder is there, to be deleted at the end

    def _name(self, *parts) -> str:
        return os.path.join(self.given, *parts)

    def check(self) -> None:
        """Refuse (:class:`OutputError`, creating nothing) a folder this run cannot or must not write
        (:func:`addon.output_checks.check_folder`), or that another run is writing into."""
        check_folder(self.given, self.out_dir, self.inputs, (*self.members, MANIFEST), FOLDER_MEMBERS,
                     self.estimate_bytes)
        if self._lock_fd is None and _locked(self.out_dir / LOCK):
            raise OutputError(self.given, "another run is writing into this folder")

    def __enter__(self) -> "OutputSet":
        if self._state != "new":
            raise RuntimeError("an OutputSet is opened once")
        self._state = "open"
        try:
            self._open()
        except BaseException:
            self._state = "aborted"
            self._close()
            raise
        return self

    def _open(self) -> None:
        self.check()
        out = self.out_dir
        for d in reversed([p for p in (out, *out.parents) if not os.path.isdir(p)]):  # outermost first
            try:
                os.mkdir(d)
            except OSError as exc:
                raise OutputError(self.given, f"cannot be created: {problem(exc)}") from exc
            self._created.append(d)
        try:
            self._lock_fd = _lock(out / LOCK)
        except OSError as exc:
            raise OutputError(self._name(LOCK), f"cannot lock it: {problem(exc)}") from exc
        if self._lock_fd is None:
            raise OutputError(self.given, "another run is writing into this folder")
        stage = out / STAGING
        if os.path.lexists(stage):
            with signals_held():
                self.recovered = [self._recover(stage)]
            self.check()  # the folder as repaired
        try:
            os.mkdir(stage)
            self._staged = True
            os.mkdir(stage / _NEW)
            os.mkdir(stage / _OLD)
        except OSError as exc:
            raise OutputError(self._name(STAGING), f"cannot be created: {problem(exc)}") from exc

    def _recover(self, stage: Path) -> str:
        """Repair what a killed run left in ``stage``; one line telling what was done."""
        out = self.out_dir
        try:
            if not os.path.lexists(stage / _PREPARED):  # no renames were under way
                done = "removed the staging folder of"
            elif (new := _new_names(stage)) and not os.path.lexists(out / MANIFEST) \
                    and not any(os.path.lexists(stage / _NEW / n) for n in new):
                os.rename(stage / _PREPARED, out / MANIFEST)
                fsync_dir(out)
                done = "completed the set of"
            else:
                done = "restored the previous set after" if self._restore() else "removed the staging folder of"
            _discard(stage)
        except OSError as exc:
            raise OutputError(self._name(STAGING), f"cannot repair what an interrupted run left: {problem(exc)}") from exc
        return f"{self.given}: {done} an interrupted run"

    def _restore(self) -> bool:
        """Put the previous set back: the new members already moved in go back to ``new``, the
        previous ones out of ``old``, their manifest last. Returns whether anything moved."""
        out, stage = self.out_dir, self.out_dir / STAGING
        moves = [(out / n, stage / _NEW / n) for n in _new_names(stage)
                 if not os.path.lexists(stage / _NEW / n) and os.path.lexists(out / n)]
        old = sorted(os.listdir(stage / _OLD), key=lambda n: n == MANIFEST) if os.path.isdir(stage / _OLD) else []
        moves += [(stage / _OLD / n, out / n) for n in old]
        for src, dst in moves:
            try:
                _move(src, dst)
            except OSError as exc:
                self._staged = False  # it holds previous files: it stays
                raise OutputError(self._name(dst.name) if dst.parent == out else self._name(STAGING),
                                  f"cannot put the previous set back: {problem(exc)}; its files are "
                                  f"in {self._name(STAGING, _OLD)}") from exc
        fsync_dir(out)
        return bool(moves)

    @property
    def staging(self) -> Path:
        """The hidden folder the members are written into before the commit."""
        if self._state != "open":
            raise RuntimeError(f"the output set is {self._state}, not open")
        return self.out_dir / STAGING / _NEW

    def _shown(self, path) -> str:
        """A staged path as the user sees it: at its place in the output folder."""
        rel = os.path.relpath(os.path.abspath(os.fsdecode(path)), self.staging)
        if rel.split(os.sep)[0] == os.pardir:
            return os.fsdecode(path)
        return self.given if rel == os.curdir else self._name(rel)

    def path(self, name) -> Path:
        """Where to stage member ``name`` (or ``"renders/<file>"``), its folders created;
        ``ValueError`` for a name that is not one of this set's members."""
        rel = os.fspath(name).replace(os.sep, "/")
        if not valid_name(rel) or rel.split("/")[0] not in self.members:
            raise ValueError(f"{name!r} is not a member of this output set ({', '.join(self.members)})")
        p = self.staging.joinpath(*rel.split("/"))
        if rel.split("/")[0] in FOLDER_MEMBERS:
            try:
                (p if "/" not in rel else p.parent).mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise OutputError(self._name(rel), problem(exc)) from exc
        return p

    @contextmanager
    def writing(self, name=None, needs: int | None = None):
        """Yields the staged path of member ``name`` (without a name, the staging folder) and turns
        an ``OSError`` into :class:`OutputError` naming the file at its place in the output folder
        (a partial member ``name`` is removed; ``needs``: bytes the writer needs, told on a full disk)."""
        p = self.path(name) if name is not None else self.staging
        try:
            yield p
        except OSError as exc:
            failed = exc.filename if name is None and isinstance(exc.filename, (str, bytes, os.PathLike)) else p
            if name is not None:
                with suppress(OSError):
                    shutil.rmtree(p) if os.path.isdir(p) and not os.path.islink(p) else os.unlink(p)
            raise OutputError(self._shown(failed), problem(exc, needs, where=self.staging)) from exc

    def write_bytes(self, name, data: bytes) -> Path:
        """Write member ``name`` atomically (:func:`addon.core.atomic.write_bytes`)."""
        with self.writing(name, needs=len(data)) as p:
            return write_bytes(p, data)

    def commit(self, extra=None) -> dict:
        """Replace the previous set by the staged one, the manifest (with the keys of ``extra``
        added) last: ``{"replaced", "removed", "written", "kept" (another run's members left in
        place): [names]}``. Raises :class:`OutputError` when the manifest or a rename failed (the
        previous set is back), ``ValueError`` when nothing, or a name that is no member, was staged."""
        out, new_dir, old_dir = self.out_dir, self.staging, self.out_dir / STAGING / _OLD
        with signals_held():
            new = sorted(os.listdir(new_dir))
            strays = [n for n in new if n not in self.members]
            if strays or not new:
                raise ValueError(f"the staging folder holds names that are not members: {', '.join(strays)}"
                                 if strays else "nothing was written into the output set")
            old = [n for n in SET_MEMBERS if n in self.members and os.path.lexists(out / n)]
            try:
                manifest, kept = new_manifest(new_dir, new, self.kind, out, self.members)
            except OSError as exc:
                raise OutputError(self._shown(exc.filename or new_dir), problem(exc)) from exc
            manifest.update(extra or {})
            stage = new_dir.parent
            try:  # before the first rename: a full disk stops the commit here, nothing moved
                write_text(stage / _NAMES, json.dumps(new))
                write_text(stage / _PREPARED, json.dumps(manifest, indent=1) + "\n")
            except OSError as exc:
                raise OutputError(self._name(MANIFEST), problem(exc)) from exc
            moves = [(MANIFEST, out / MANIFEST, old_dir / MANIFEST)] if os.path.lexists(out / MANIFEST) else []
            moves += [(n, out / n, old_dir / n) for n in old] + [(n, new_dir / n, out / n) for n in new]
            moves.append((MANIFEST, stage / _PREPARED, out / MANIFEST))
            try:
                for name, src, dst in moves:
                    if src.parent == stage:
                        fsync_dir(out)  # the members are in before the manifest says so
                    _move(src, dst)
                fsync_dir(out)
            except OSError as exc:
                self._restore()
                raise OutputError(self._name(name), f"cannot move into place: {problem(exc)}; "
                                                    f"the previous set is back") from exc
            self._state = "committed"
            self._close()
        return {"replaced": [n for n in old if n in new], "removed": [n for n in old if n not in new],
                "written": new, "kept": kept}

    def abort(self) -> None:
        """Leave the folder as before (the staging folder and the folders this run created go);
        nothing after a commit."""
        if self._state == "open":
            with signals_held():
                self._state = "aborted"
                self._close()

    def _close(self) -> None:
        """Delete the staging folder (unless it keeps previous files), let go of the lock; after an
        abort, remove the folders this run created."""
        out = self.out_dir
        if self._staged:
            with suppress(OSError):  # else the next run removes what is left
                _discard(out / STAGING)
        self._staged = False
        if self._lock_fd is not None:  # removed, then let go: a run that opened it meanwhile sees it gone
            if os.name == "nt":  # pragma: no cover - an open file cannot be removed there
                os.close(self._lock_fd)
            with suppress(OSError):
                os.unlink(out / LOCK)
            if os.name != "nt":
                os.close(self._lock_fd)
            self._lock_fd = None
        for d in reversed(self._created if self._state != "committed" else []):
            try:
                os.rmdir(d)
            except OSError:
                break
        self._created = []

    def __exit__(self, exc_type, exc, tb) -> bool:
        self.abort()  # an exception, or the block ended without commit(): nothing is committed
        return False
