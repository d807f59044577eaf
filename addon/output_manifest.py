"""The manifest of an output set, ``average-actions.json``: written last by
:class:`addon.outputs.OutputSet`, it lists every file of the set with its size and SHA-256, so
its presence marks a complete set (:func:`is_complete`)."""

from __future__ import annotations

import datetime
import hashlib
import json
import os
import re
import stat
from pathlib import Path

from .artifacts import FOLDER_MEMBERS, SET_MEMBERS

MANIFEST = "average-actions.json"
SCHEMA_VERSION = 1


def valid_name(rel) -> bool:
    """A member (``"average.bvh"``) or a file inside a folder member (``"renders/kick/f.png"``)."""
    parts = rel.split("/") if isinstance(rel, str) else [""]
    return parts[0] in SET_MEMBERS and (len(parts) == 1 or parts[0] in FOLDER_MEMBERS) and all(
        p not in ("", ".", "..") and "\\" not in p and "\0" not in p for p in parts)


def read_manifest(out_dir) -> dict | None:
    """The manifest of the set in ``out_dir``, or None (absent, unreadable or malformed):
    ``{"schema_version", "kind", "tool", "tool_version", "created", "members": [names],
    "kinds": {name: kind}, "files": {"renders/<...>" or name: {"size", "sha256"}}}``."""
    p = os.path.join(os.fspath(out_dir), MANIFEST)
    try:
        if os.path.islink(p):
            return None
        with open(p, "rb") as f:
            m = json.loads(f.read().decode("utf-8"))
        ok = isinstance(m["schema_version"], int) and all(n in SET_MEMBERS for n in m["members"]) \
            and all(valid_name(rel) and rel.split("/")[0] in m["members"] and isinstance(info["size"], int)
                    and isinstance(info["sha256"], str) for rel, info in m["files"].items())
    except (OSError, ValueError, TypeError, KeyError, AttributeError):
        return None
    return m if ok else None


def _sha256(path, fsync=False) -> str:
    with open(path, "rb") as f:
        digest = hashlib.file_digest(f, "sha256").hexdigest()
        if fsync:  # the bytes are on disk before the manifest says so
            os.fsync(f.fileno())
    return digest


def _file_ok(path, info: dict, verify: bool) -> bool:
    try:
        st = os.lstat(path)
    except OSError:
        return False
    return stat.S_ISREG(st.st_mode) and st.st_size == info["size"] and (
        not verify or _sha256(path) == info["sha256"])


def is_complete(out_dir, verify: bool = False) -> bool:
    """Whether ``out_dir`` holds a complete set: a manifest, every member it names, and every file
    it lists with its size (and, with ``verify=True``, its SHA-256)."""
    m, out = read_manifest(out_dir), os.fspath(out_dir)
    return m is not None and all(os.path.lexists(os.path.join(out, n)) for n in m["members"]) and all(
        _file_ok(os.path.join(out, *rel.split("/")), info, verify) for rel, info in m["files"].items())


def _describe(path: Path, rel: str, files: dict) -> None:
    """Add every file under ``path`` (known as ``rel``) to ``files``, fsynced."""
    if path.is_dir() and not path.is_symlink():
        for entry in sorted(os.listdir(path)):
            _describe(path / entry, f"{rel}/{entry}", files)
    else:
        files[rel] = {"size": os.stat(path).st_size, "sha256": _sha256(path, fsync=True)}


def _tool_version() -> str:
    try:
        text = (Path(__file__).resolve().parents[1] / "blender_manifest.toml").read_text(encoding="utf-8")
    except OSError:
        text = ""
    m = re.search(r'^\s*version\s*=\s*"([^"]+)"', text, re.M)
    return m.group(1) if m else "unknown"


def new_manifest(staged: Path, names, kind: str, out: Path, owned) -> tuple[dict, list]:
    """The manifest of the members ``names`` staged in the folder ``staged``, written by a run of
    ``kind``, for the output folder ``out``: the previous set's members the run does not own
    (``owned``) stay, with their entries, if still whole. Returns ``(manifest, kept names)``.
    ``OSError`` if a staged file cannot be read."""
    files, kinds, kept = {}, {}, []
    previous = read_manifest(out) or {"members": []}
    for name in previous["members"]:
        entries = {rel: info for rel, info in previous["files"].items() if rel.split("/")[0] == name}
        if name not in owned and os.path.lexists(out / name) and all(
                _file_ok(out / rel, info, False) for rel, info in entries.items()):
            kept.append(name)
            files.update(entries)
            kinds[name] = previous.get("kinds", {}).get(name, previous.get("kind", "unknown"))
    for name in names:
        _describe(staged / name, name, files)
        kinds[name] = kind
    members = [n for n in SET_MEMBERS if n in kinds]
    return {"schema_version": SCHEMA_VERSION, "kind": kind, "tool": "average-actions",
            "tool_version": _tool_version(),
            "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "members": members, "kinds": {n: kinds[n] for n in members},
            "files": {rel: files[rel] for rel in sorted(files)}}, kept
