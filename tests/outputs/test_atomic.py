"""The one atomic write (addon/core/atomic.py) of the output set, the report, the reference and
the PNG writer: all or nothing, links replaced, errors naming the target."""

import errno
import os
import subprocess
import sys

import pytest
from outputs_helpers import snapshot

from addon.core import atomic


def test_write_replaces_a_symlink_not_its_target(tmp_path):
    target = tmp_path / "target"
    target.write_text("keep")
    (tmp_path / "link").symlink_to(target)
    atomic.write_text(tmp_path / "link", "new")
    assert target.read_text() == "keep" and (tmp_path / "link").read_text() == "new"
    assert not (tmp_path / "link").is_symlink()


def test_an_error_names_the_target_and_leaves_nothing(tmp_path):
    with pytest.raises(OSError) as e:
        atomic.write_text(tmp_path / "missing" / "report.html", "x")
    assert e.value.errno == errno.ENOENT and e.value.filename == str(tmp_path / "missing" / "report.html")
    (tmp_path / "a.txt").write_text("before")
    before = snapshot(tmp_path)
    with pytest.raises(RuntimeError):
        with atomic.replacing(tmp_path / "a.txt") as f:
            f.write(b"half")
            raise RuntimeError("the writer failed")
    assert snapshot(tmp_path) == before  # the previous file, no temporary file


def test_written_files_are_readable_by_others(tmp_path):
    old_mask = os.umask(0o022)
    try:
        p = atomic.write_bytes(tmp_path / "a.bin", b"x")
    finally:
        os.umask(old_mask)
    assert p.stat().st_mode & 0o777 == 0o644 and p.read_bytes() == b"x"


def test_the_module_loads_by_file_location_without_numpy(tmp_path):
    """As the render child may load it: the standard library only."""
    code = ("import importlib.util, sys; spec = importlib.util.spec_from_file_location('atomic', sys.argv[1]); "
            "m = importlib.util.module_from_spec(spec); spec.loader.exec_module(m); "
            "m.write_text(sys.argv[2], 'x'); assert 'numpy' not in sys.modules")
    proc = subprocess.run([sys.executable, "-c", code, atomic.__file__, str(tmp_path / "a.txt")],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "a.txt").read_text() == "x"
