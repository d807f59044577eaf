"""Refusing an output folder before any computation (:func:`check_folder`, which creates
nothing), and the one line of every output error (:class:`OutputError`)."""

from __future__ import annotations

import errno
import os
import shutil
import stat
import tempfile
from contextlib import suppress
from pathlib import Path

_WORDS = {errno.ENOENT: "no such file or folder", errno.ENOTDIR: "a part of the path is not a folder",
          errno.ELOOP: "symlink loop"}


class OutputError(Exception):
    """An output cannot be written. ``str()`` is one line: ``"<path>: <problem>"``."""

    def __init__(self, path, problem: str):
        self.path, self.problem = str(path), " ".join(str(problem).split())
        super().__init__(f"{self.path}: {self.problem}")


def size_text(n: int) -> str:
    """``2100000`` -> ``"2.1 MB"`` (decimal units)."""
    for unit, scale in (("kB", 1e3), ("MB", 1e6), ("GB", 1e9), ("TB", 1e12)):
        if n < scale * 1000 or unit == "TB":
            return f"{n} bytes" if n < 1000 else f"{n / scale:.1f} {unit}"


def problem(exc: BaseException, needs: int | None = None, where=None) -> str:
    """``exc`` in a few words; on a full disk, with the bytes ``needs`` and those free in the
    folder ``where``: ``"no space left on device (needs about 2.1 MB, 0.3 MB free)"``."""
    if not isinstance(exc, OSError):
        return str(exc) or type(exc).__name__
    text = _WORDS.get(exc.errno) or (exc.strerror or str(exc)).lower()
    if exc.errno in (errno.ENOSPC, errno.EDQUOT) and needs:
        try:
            free = f", {size_text(shutil.disk_usage(where).free)} free"
        except (OSError, TypeError):
            free = ""
        text += f" (needs about {size_text(needs)}{free})"
    return text


def check_folder(given: str, out: Path | None, inputs, names, folder_names=(), estimate_bytes=0) -> None:
    """Refuse (:class:`OutputError`) the output folder ``out`` (as given: ``given``; None for an
    empty name) when it is a file, an input, a broken symlink, cannot be created or written, or
    has less than twice ``estimate_bytes`` free; or when one of the ``names`` the run replaces
    there (``folder_names``: those that are folders) is an input (also through a link), a
    symlink out of the folder or a loop, or a folder holding an input."""
    if out is None:
        raise OutputError(f"output folder {given!r}", "empty name; name a folder (use . for the current folder)")
    stats = []
    for inp in inputs:
        with suppress(OSError, ValueError):  # missing inputs are reported by the reader
            stats.append((inp, os.stat(inp)))
    try:
        st = os.stat(out)
    except (FileNotFoundError, NotADirectoryError):
        st = None
        if os.path.lexists(out):
            raise OutputError(given, "is a broken symlink; remove it or choose another folder")
    except OSError as exc:
        raise OutputError(given, problem(exc)) from exc
    base = out
    if st is None:  # the nearest folder that exists
        base = out.parent
        while not os.path.isdir(base):
            if os.path.lexists(base) or base.parent == base:
                raise OutputError(given, f"cannot be created: {base} is not a folder")
            base = base.parent
    else:
        for inp, ist in stats:
            if os.path.samestat(st, ist):
                raise OutputError(given, f"is the input {inp}; choose another output folder")
        if not stat.S_ISDIR(st.st_mode):
            raise OutputError(given, "exists and is not a folder")
    try:
        fd, probe = tempfile.mkstemp(prefix=".average-actions-probe-", dir=base)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        where = "cannot write into it" if base == out else f"cannot be created in {base}"
        raise OutputError(given, f"{where}: {problem(exc)}") from exc
    for name in names if st is not None else ():
        _check_name(os.path.join(given, name), out, name, stats, name in folder_names)
    free = shutil.disk_usage(base).free if estimate_bytes else 0
    if free < 2 * estimate_bytes:
        raise OutputError(given, f"not enough free space (needs about {size_text(2 * estimate_bytes)}, "
                                 f"{size_text(free)} free)")


def _check_name(shown: str, out: Path, name: str, stats, is_folder: bool) -> None:
    p = out / name
    try:
        is_link = os.path.islink(p)
        st = os.stat(p)
    except FileNotFoundError:
        return  # absent, or a dangling link (the link is replaced)
    except OSError as exc:
        raise OutputError(shown, "is a symlink loop; remove it" if exc.errno == errno.ELOOP else problem(exc)) from exc
    for inp, ist in stats:
        if os.path.samestat(st, ist):
            here = os.path.basename(inp) == name and os.path.samefile(os.path.dirname(os.path.abspath(inp)), out)
            how = "a symlink to the input" if is_link else "the input" if here else "a hardlink of the input"
            raise OutputError(shown, f"is {how} {inp}; the run would replace it; choose another output folder")
    target, real_out = os.path.realpath(p), os.path.realpath(out)
    if is_link and os.path.commonpath([target, real_out]) != real_out:
        raise OutputError(shown, f"is a symlink to {target}, outside the output folder; remove it or "
                                 f"choose another folder")
    for inp, _ in stats if is_folder and stat.S_ISDIR(st.st_mode) else ():
        if os.path.commonpath([os.path.realpath(inp), target]) == target:
            raise OutputError(inp, f"is an input inside {shown}, which the run replaces; choose another "
                                   f"output folder")
