"""A full disk: one line naming the file, the previous set intact, no partial file left.

Uses a 1 MB tmpfs (the tests run as root); skipped with the reason when mounting is not allowed.
"""

import errno
import os

import pytest
from outputs_helpers import hidden_entries, snapshot

from addon.outputs import MANIFEST, OutputError, OutputSet, is_complete

OLD_SET = {"average.bvh": "old bvh\n" * 100, "metrics.json": '{"old": 1}', "report.html": "<html>old</html>",
           "renders/f1.png": "PNG"}


@pytest.fixture
def disk(tmp_path, mount_tmpfs, monkeypatch):
    """A 1 MB file system holding a previous set in ``out``; the current folder is its root."""
    root = mount_tmpfs(tmp_path / "small", size="1m")
    monkeypatch.chdir(root)
    with OutputSet("out") as o:
        for name, text in OLD_SET.items():
            o.write_bytes(name, text.encode())
        o.commit()
    (root / "notes.txt").write_text("mine")
    assert is_complete(root / "out")
    return root


def test_a_member_bigger_than_the_disk(disk):
    before = snapshot(disk)
    with pytest.raises(OutputError) as e:
        with OutputSet("out") as o:
            o.write_bytes("average.bvh", b"new bvh\n")
            o.write_bytes("report.html", b"x" * 2_000_000)
            o.commit()
    text = str(e.value)
    assert text.startswith("out/report.html: no space left on device (needs about 2.0 MB, ")
    assert text.endswith(" free)") and "\n" not in text
    assert snapshot(disk) == before  # previous set intact (same files), no staging, no temp file
    assert is_complete(disk / "out", verify=True)


def test_a_streaming_writer_that_fills_the_disk(disk):
    before = snapshot(disk)
    with pytest.raises(OutputError) as e:
        with OutputSet("out") as o:
            with o.writing("average.bvh", needs=3_000_000) as path:
                with open(path, "w") as f:  # like write_bvh: many small writes
                    for _ in range(30_000):
                        f.write("0.0 " * 25 + "\n")
            o.commit()
    assert str(e.value).startswith("out/average.bvh: no space left on device (needs about 3.0 MB")
    assert snapshot(disk) == before


def test_check_refuses_a_run_that_cannot_fit(disk):
    before = snapshot(disk)
    with pytest.raises(OutputError) as e:
        OutputSet("out", estimate_bytes=600_000).check()
    assert str(e.value).startswith("out: not enough free space (needs about 1.2 MB, ")
    with pytest.raises(OutputError, match="not enough free space"):
        OutputSet("new/out", estimate_bytes=600_000).check()
    assert snapshot(disk) == before
    OutputSet("out", estimate_bytes=100_000).check()


def test_disk_full_when_the_commit_starts(disk):
    """The staged files fit, then the disk fills up: the manifest cannot be prepared, nothing moves."""
    before = snapshot(disk)
    with pytest.raises(OutputError) as e:
        with OutputSet("out") as o:
            o.write_bytes("average.bvh", b"new bvh\n")
            o.write_bytes("distances.csv", b"bone,d\n")
            with open(disk / "filler", "wb", buffering=0) as f:
                try:
                    while True:
                        f.write(b"\0" * 4096)
                except OSError as exc:
                    assert exc.errno == errno.ENOSPC
            o.commit()
    assert str(e.value).startswith(f"out/{MANIFEST}: no space left on device")
    os.unlink(disk / "filler")
    assert snapshot(disk) == before
    assert hidden_entries(disk / "out") == []
