"""Fixtures of the output-set tests: small tmpfs mounts, the child script writing a set."""

import subprocess
from pathlib import Path

import pytest
from outputs_helpers import CHILD, REPO


def _run(*cmd):
    return subprocess.run(cmd, capture_output=True, text=True)


@pytest.fixture
def mount_tmpfs():
    """``mount_tmpfs(path, size="1m", readonly=False, prepare=None)`` mounts a tmpfs (root only);
    ``prepare(path)`` fills it before it is made read-only. Skips when mounting is not allowed."""
    mounted = []

    def mount(path, size="1m", readonly=False, prepare=None):
        path = Path(path)
        path.mkdir(parents=True, exist_ok=True)
        r = _run("mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path))
        if r.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs here (needs root and mount rights): {r.stderr.strip()}")
        mounted.append(path)
        if prepare is not None:
            prepare(path)
        if readonly:
            r = _run("mount", "-o", "remount,ro", str(path))
            if r.returncode != 0:
                pytest.skip(f"cannot remount a tmpfs read-only: {r.stderr.strip()}")
        return path

    yield mount
    for path in reversed(mounted):
        _run("umount", "-l", str(path))


@pytest.fixture
def fast_tmp(tmp_path):
    """A folder on a tmpfs where one can be mounted (fsync costs nothing there, renames behave as on
    a disk), else ``tmp_path``: for the tests that write many sets."""
    path = tmp_path / "tmpfs"
    path.mkdir()
    if _run("mount", "-t", "tmpfs", "-o", "size=64m", "tmpfs", str(path)).returncode != 0:
        yield tmp_path
        return
    yield path
    _run("umount", "-l", str(path))


@pytest.fixture
def child_script(tmp_path_factory):
    p = tmp_path_factory.mktemp("child") / "write_set.py"
    p.write_text(CHILD.format(repo=str(REPO)))
    return p
