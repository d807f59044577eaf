"""Helpers of the output-set tests: tree snapshots, a child process writing a set."""

import hashlib
import json
import os
import stat
import subprocess
import sys
from pathlib import Path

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



CHILD = r'''
import json, os, sys, time
sys.path.insert(0, {repo!r})
from addon import outputs

cfg = json.loads(sys.argv[1])

failed = []

def hook(step):
    print("step " + step, flush=True)
    if cfg.get("pause"):
        sys.stdin.readline()
    elif cfg.get("sleep"):
        time.sleep(cfg["sleep"])
    if step == cfg.get("fail_at") and not failed:  # a rename that fails: the commit rolls back
        failed.append(step)
        raise OSError(5, "Input/output error")

out = outputs.OutputSet(cfg["out"], cfg.get("inputs", ()), kind=cfg.get("kind", "average"))
out.check()
with out:
    for name, text in cfg["files"].items():
        out.write_text(name, text)
    print("staged", flush=True)
    if cfg.get("wait_after_staging"):
        sys.stdin.readline()
    outputs._commit_hook = hook
    try:
        result = out.commit()
    except outputs.OutputError as exc:
        print("failed " + str(exc), flush=True)
        result = None
print("committed " + json.dumps(result), flush=True)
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
