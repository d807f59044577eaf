"""Atomic file writes: a temporary file beside the target, flushed, fsynced, renamed over it.

A reader never sees half a file; a symlink at the target is replaced, never written through; on
failure the temporary file is removed, an existing target is untouched and the ``OSError`` names
the target (``exc.filename``). Standard library only (no numpy, no ``bpy``), so the render child
can load this file by its location too.
"""

from __future__ import annotations

import os
import secrets
from contextlib import contextmanager
from pathlib import Path

__all__ = ["fsync_dir", "replacing", "write_bytes", "write_text"]


def fsync_dir(folder) -> None:
    """Make the renames inside ``folder`` durable (POSIX; elsewhere, and on failure, nothing)."""
    if os.name != "posix":
        return
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextmanager
def replacing(path):
    """``with replacing(path) as f: f.write(data)``: ``f`` is a new binary file beside ``path``
    (mode ``0o666`` less the umask) that replaces ``path`` when the block ends without error."""
    path = Path(os.fspath(path))
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp")
    try:
        with open(tmp, "xb") as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(exc, OSError) and exc.filename in (None, os.fspath(tmp)):
            exc.filename = os.fspath(path)
        raise
    fsync_dir(path.parent)


def write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (see the module docstring); returns ``Path(path)``."""
    with replacing(path) as f:
        f.write(bytes(data))
    return Path(os.fspath(path))


def write_text(path, text: str, encoding: str = "utf-8") -> Path:
    """:func:`write_bytes` of ``text`` encoded (UTF-8 by default; newlines kept as given)."""
    return write_bytes(path, text.encode(encoding))
