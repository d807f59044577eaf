"""Helpers of the output-set tests: tree snapshots, a child process writing a set."""

import hashlib
import json
import os
import stat
import subprocess
import sys
from pathlib import Path

from addon.outputs import MANIFEST, SET_MEMBERS, STAGING

REPO = Path(__file__).resolve().parents[2]


def snapshot(root) -> dict:
    """Every entry under ``root`` (hidden ones too): relative path -> what it is.

    Files: ``("file", size, sha256, inode, mtime_ns)`` -- the inode and mtime tell that a file is
    the very same one, not a copy; symlinks: ``("link", target)``; folders: ``("dir",)``.
    """
    root = Path(root)
    out = {}
    if not os.path.lexists(root):
        return out
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            rel = p.relative_to(root).as_posix()
            st = os.lstat(p)
            if stat.S_ISLNK(st.st_mode):
                out[rel] = ("link", os.readlink(p))
            elif stat.S_ISDIR(st.st_mode):
                out[rel] = ("dir",)
            else:
                out[rel] = ("file", st.st_size, hashlib.sha256(p.read_bytes()).hexdigest(),
                            st.st_ino, st.st_mtime_ns)
    return out


def contents(root) -> dict:
    """Like :func:`snapshot` without inodes and mtimes: names, sizes, SHA-256, link targets."""
    return {k: (v[:3] if v[0] == "file" else v) for k, v in snapshot(root).items()}


def hidden_entries(root) -> list:
    return sorted(n for n in os.listdir(root) if n.startswith(".")) if os.path.isdir(root) else []


def make_tree(root, files: dict) -> None:
    """``files``: relative path -> text (a str) or bytes."""
    for rel, data in files.items():
        p = Path(root) / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(data, str):
            data = data.encode()
        p.write_bytes(data)


def killed_mid_commit(out):
    """The staging folder of a run killed after moving the previous set aside and one new member
    in (``distances.csv``), where ``out`` held a complete set."""
    stage = out / STAGING
    (stage / "old").mkdir(parents=True)
    (stage / "manifest.json").write_text((out / MANIFEST).read_text())
    (stage / "new.json").write_text(json.dumps(["average.bvh", "distances.csv"]))
    for name in [MANIFEST] + [n for n in SET_MEMBERS if (out / n).exists()]:
        os.rename(out / name, stage / "old" / name)
    make_tree(stage / "new", {"average.bvh": "new"})
    (out / "distances.csv").write_text("bone,d\n")


CHILD = r'''
import errno, json, os, re, sys, time
sys.path.insert(0, {repo!r})
from addon.frontend import guarded
from addon.outputs import OutputError, OutputSet

cfg = json.loads(sys.argv[1])
out_dir = os.path.abspath(cfg["out"])
failed = []


def shown(arg):
    if not isinstance(arg, (str, os.PathLike)):
        return str(arg)
    text = os.fspath(arg)
    if os.path.isabs(text) and text.startswith(out_dir):
        text = os.path.relpath(text, out_dir)
    text = re.sub(r"\.average-actions-probe-.*$", ".average-actions-probe", text)
    return re.sub(r"\.[0-9a-f]{{8}}\.tmp$", ".tmp", text)  # temporary files' random parts


def stepping(op):
    # the test's wrapper of a file operation: do it (or fail it once), then tell and wait
    real = getattr(os, op)

    def step(*args, **kw):
        text = op + " " + " -> ".join(shown(a) for a in args)
        if text == cfg.get("fail_at") and not failed:
            failed.append(text)
            raise OSError(errno.EIO, "Input/output error")
        result = real(*args, **kw)
        print("step " + text, flush=True)
        if cfg.get("pause"):
            sys.stdin.readline()
        elif cfg.get("sleep"):
            time.sleep(cfg["sleep"])
        return result
    return step


def steps_from_here():
    for op in ("rename", "replace", "unlink", "rmdir"):
        setattr(os, op, stepping(op))


def body():
    out = OutputSet(cfg["out"], cfg.get("inputs", ()), kind=cfg.get("kind", "average"))
    out.check()
    if cfg.get("repair_only"):
        steps_from_here()
        with out:
            print("repaired " + json.dumps(out.recovered), flush=True)
        return 0
    with out:
        for name, text in cfg["files"].items():
            out.write_bytes(name, text.encode())
        print("staged", flush=True)
        if cfg.get("wait_after_staging"):
            sys.stdin.readline()
        steps_from_here()
        try:
            result = out.commit()
        except OutputError as exc:
            print("failed " + str(exc), flush=True)
            result = None
    print("committed " + json.dumps(result), flush=True)
    return 0


sys.exit(guarded(body))
'''


def start_child(script, cfg) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, str(script), json.dumps(cfg)], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, bufsize=1)


def read_until(proc, prefix: str) -> list:
    """Lines the child prints up to and including the first starting with ``prefix``."""
    lines = []
    while True:
        line = proc.stdout.readline()
        if not line:
            raise AssertionError(f"child ended before {prefix!r}: {lines} {proc.stderr.read()}")
        lines.append(line.rstrip("\n"))
        if line.startswith(prefix):
            return lines
