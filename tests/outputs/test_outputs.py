"""The output set: checks before computing, replacement as one set, abort, manifest, repair."""

import errno
import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from outputs_helpers import REPO, contents, hidden_entries, killed_mid_commit, make_tree, snapshot

from addon.artifacts import FOLDER_MEMBERS, SET_MEMBERS
from addon.outputs import LOCK, MANIFEST, STAGING, OutputError, OutputSet, is_complete, read_manifest

OLD_SET = {"average.bvh": "old bvh\n", "average.blend": "old blend", "metrics.json": "{}",
           "report.html": "<html>old</html>", "renders/kick/frame_001.png": b"\x89PNG old",
           "renders/turntable.png": b"\x89PNG turn"}
UNRELATED = {"notes.txt": "mine", "takes/a.bvh": "take a", ".hidden": "h"}


def commit_set(out, files, inputs=(), **kw):
    """Write ``files`` (name -> text/bytes) as one set into ``out``; return commit()'s result."""
    with OutputSet(out, inputs, **kw) as o:
        for name, data in files.items():
            o.write_bytes(name, data.encode() if isinstance(data, str) else data)
        return o.commit()


def error_of(out, inputs=(), **kw) -> str:
    with pytest.raises(OutputError) as e:
        OutputSet(out, inputs, **kw).check()
    text = str(e.value)
    assert "\n" not in text
    return text


@pytest.fixture
def old(tmp_path):
    """An output folder holding a complete previous set and unrelated files."""
    out = tmp_path / "out"
    commit_set(out, OLD_SET)
    make_tree(out, UNRELATED)
    assert is_complete(out)
    return out


@pytest.fixture
def take(tmp_path):
    p = tmp_path / "takes" / "take_1.bvh"
    p.parent.mkdir()
    p.write_text("HIERARCHY\n")
    return p


# ---------------------------------------------------------------------------------------------
# check()

def test_members_cover_every_output_name():
    assert {"average.bvh", "average.blend", "metrics.json", "distances.csv", "report.html",
            "reference.npz", "renders", "compare.json", "compare.html"} == set(SET_MEMBERS)
    assert FOLDER_MEMBERS == {"renders"} and MANIFEST not in SET_MEMBERS


@pytest.mark.parametrize("given", ["", "   ", None])
def test_empty_output_folder_is_refused(given, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    text = error_of(given)
    assert "''" in text or "'   '" in text
    assert "empty" in text
    with pytest.raises(OutputError):
        with OutputSet(given) as o:
            o.write_bytes("average.bvh", b"x")
    assert list(tmp_path.iterdir()) == []


def test_a_file_as_output_folder(tmp_path):
    f = tmp_path / "result.txt"
    f.write_text("x")
    assert error_of(str(f)) == f"{f}: exists and is not a folder"


def test_output_folder_that_is_an_input(take):
    text = error_of(str(take), [take])
    assert text.startswith(f"{take}: is the input")


def test_output_folder_below_a_file(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    text = error_of(str(f / "sub" / "out"))
    assert "cannot be created" in text and str(f) in text and "not a folder" in text


def test_check_creates_nothing(tmp_path):
    before = snapshot(tmp_path)
    OutputSet(str(tmp_path / "a" / "b" / "out")).check()
    assert snapshot(tmp_path) == before


def test_read_only_folder(tmp_path, mount_tmpfs):
    ro = mount_tmpfs(tmp_path / "ro", readonly=True, prepare=lambda p: (p / "out").mkdir())
    text = error_of(str(ro / "out"))
    assert text == f"{ro / 'out'}: cannot write into it: read-only file system"
    text = error_of(str(ro / "new" / "out"))
    assert text == f"{ro / 'new' / 'out'}: cannot be created in {ro}: read-only file system"


def test_immutable_folder(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    if subprocess.run(["chattr", "+i", str(out)], capture_output=True).returncode != 0:
        pytest.skip("chattr +i is not supported on this file system")
    try:
        assert error_of(str(out)) == f"{out}: cannot write into it: operation not permitted"
    finally:
        subprocess.run(["chattr", "-i", str(out)])


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0,
                    reason="root writes into a folder without write bits; the read-only mount test covers it")
def test_folder_without_write_permission(tmp_path):
    out = tmp_path / "out"
    out.mkdir(mode=0o500)
    assert "permission denied" in error_of(str(out))


def test_symlink_at_member_name_to_an_input(tmp_path, take):
    out = tmp_path / "out"
    out.mkdir()
    (out / "average.bvh").symlink_to(take)
    text = error_of(str(out), [take])
    assert text.startswith(f"{out / 'average.bvh'}: is a symlink to the input {take}")


def test_hardlink_at_member_name_of_an_input(tmp_path, take):
    out = tmp_path / "out"
    out.mkdir()
    os.link(take, out / "average.bvh")
    text = error_of(str(out), [take])
    assert text.startswith(f"{out / 'average.bvh'}: is a hardlink of the input {take}")


def test_hardlink_at_the_manifest_name_of_an_input(tmp_path, take):
    out = tmp_path / "out"
    out.mkdir()
    os.link(take, out / MANIFEST)
    assert "hardlink of the input" in error_of(str(out), [take])


def test_input_inside_the_folder_at_a_member_name(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    prev = out / "average.bvh"
    prev.write_text("HIERARCHY\n")
    text = error_of(str(out), [prev])
    assert text.startswith(f"{prev}: is the input {prev}; the run would replace it")


def test_input_inside_the_renders_folder(tmp_path):
    out = tmp_path / "out"
    inp = out / "renders" / "take.bvh"
    make_tree(out, {"renders/take.bvh": "HIERARCHY\n"})
    text = error_of(str(out), [inp])
    assert text.startswith(f"{inp}: is an input inside {out / 'renders'}, which the run replaces")


def test_inputs_elsewhere_inside_the_folder_are_fine(tmp_path):
    out = tmp_path / "out"
    make_tree(out, {"takes/a.bvh": "HIERARCHY\n"})
    OutputSet(str(out), [out / "takes" / "a.bvh"]).check()


def test_symlink_to_a_file_outside(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    elsewhere = tmp_path / "elsewhere.html"
    elsewhere.write_text("precious")
    (out / "report.html").symlink_to(elsewhere)
    text = error_of(str(out))
    assert text == (f"{out / 'report.html'}: is a symlink to {elsewhere}, outside the output folder; "
                    f"remove it or choose another folder")


def test_renders_symlink_to_a_folder_outside(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (tmp_path / "frames").mkdir()
    (out / "renders").symlink_to(tmp_path / "frames")
    assert "outside the output folder" in error_of(str(out))


def test_symlink_loop_at_a_member_name(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "average.bvh").symlink_to(out / "metrics.json")
    (out / "metrics.json").symlink_to(out / "average.bvh")
    text = error_of(str(out))
    assert "symlink loop" in text and text.startswith(str(out))


def test_output_folder_that_is_a_symlink_loop(tmp_path):
    out = tmp_path / "out"
    out.symlink_to(tmp_path / "out2")
    (tmp_path / "out2").symlink_to(out)
    assert error_of(str(out)) == f"{out}: symlink loop"
    assert error_of(str(out / "sub")).endswith("symlink loop")


def test_broken_symlink_as_output_folder(tmp_path):
    out = tmp_path / "out"
    out.symlink_to(tmp_path / "missing")
    assert "broken symlink" in error_of(str(out))


def test_not_enough_free_space(tmp_path):
    free = __import__("shutil").disk_usage(tmp_path).free
    text = error_of(str(tmp_path / "out"), estimate_bytes=free)
    assert "not enough free space (needs about" in text
    OutputSet(str(tmp_path / "out"), estimate_bytes=1000).check()


def test_unknown_member_names_are_refused():
    with pytest.raises(ValueError):
        OutputSet("out", members=("average.bvh", "notes.txt"))


# ---------------------------------------------------------------------------------------------
# links at output names are replaced, never written through

def test_symlink_inside_the_folder_is_replaced_not_followed(tmp_path):
    out = tmp_path / "out"
    make_tree(out, {"notes.txt": "keep me"})
    (out / "average.bvh").symlink_to("notes.txt")
    (out / "report.html").symlink_to(tmp_path / "missing.html")  # dangling: allowed
    commit_set(out, {"average.bvh": "new", "report.html": "<html/>"})
    assert (out / "notes.txt").read_text() == "keep me"
    assert not (out / "average.bvh").is_symlink() and (out / "average.bvh").read_text() == "new"
    assert not (out / "report.html").is_symlink()
    assert not (tmp_path / "missing.html").exists()


def test_hardlink_to_another_file_is_replaced_not_written_through(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    other = tmp_path / "other.bvh"
    other.write_text("other")
    os.link(other, out / "average.bvh")
    commit_set(out, {"average.bvh": "new"})
    assert other.read_text() == "other" and (out / "average.bvh").read_text() == "new"


# ---------------------------------------------------------------------------------------------
# replacement as one set

def test_previous_set_is_replaced_as_a_set(old):
    unrelated = {k: v for k, v in snapshot(old).items() if k.split("/")[0] in ("notes.txt", "takes", ".hidden")}
    result = commit_set(old, {"average.bvh": "new bvh\n", "metrics.json": '{"n": 1}',
                              "distances.csv": "bone,d\n"})
    assert result["replaced"] == ["average.bvh", "metrics.json"]
    assert result["removed"] == ["average.blend", "report.html", "renders"]
    assert result["written"] == ["average.bvh", "distances.csv", "metrics.json"] and result["kept"] == []
    after = snapshot(old)
    assert {k: v for k, v in after.items() if k in unrelated} == unrelated  # same files, same inodes
    assert sorted(k for k in after if k not in unrelated) == sorted(
        ["average.bvh", "metrics.json", "distances.csv", MANIFEST])
    assert (old / "average.bvh").read_text() == "new bvh\n"
    assert hidden_entries(old) == [".hidden"]
    assert is_complete(old, verify=True)


def test_stale_members_without_a_manifest_are_replaced_too(tmp_path):
    out = tmp_path / "out"
    make_tree(out, {"average.blend": "from an older version", "report.html": "old", "notes.txt": "n"})
    result = commit_set(out, {"average.bvh": "new"})
    assert result["removed"] == ["average.blend", "report.html"] and result["replaced"] == []
    assert sorted(os.listdir(out)) == [MANIFEST, "average.bvh", "notes.txt"]


def test_manifest_describes_the_set(tmp_path):
    out = tmp_path / "out"
    files = {"average.bvh": "bvh", "renders/kick/f1.png": b"\x89PNG1", "renders/f2.png": b"\x89PNG22"}
    commit_set(out, files, kind="average")
    m = json.loads((out / MANIFEST).read_text())
    assert m == read_manifest(out)
    assert m["schema_version"] == 1 and m["kind"] == "average" and m["tool"] == "average-actions"
    assert m["tool_version"] and m["created"].endswith("+00:00")
    assert m["members"] == ["average.bvh", "renders"]
    import hashlib

    for rel, data in files.items():
        data = data.encode() if isinstance(data, str) else data
        assert m["files"][rel] == {"size": len(data), "sha256": hashlib.sha256(data).hexdigest()}
    assert set(m["files"]) == set(files)


def test_is_complete_sees_a_changed_or_missing_file(tmp_path):
    out = tmp_path / "out"
    commit_set(out, {"average.bvh": "abc", "metrics.json": "{}", "renders/a.png": b"png"})
    assert is_complete(out) and is_complete(out, verify=True)
    (out / "average.bvh").write_text("abd")  # same size, other bytes
    assert is_complete(out) and not is_complete(out, verify=True)
    (out / "average.bvh").write_text("longer")
    assert not is_complete(out)
    (out / "average.bvh").write_text("abc")
    (out / "renders" / "a.png").unlink()
    assert not is_complete(out)


@pytest.mark.parametrize("text", ["", "not json", "[]", '{"schema_version": 1}',
                                  '{"schema_version": 1, "members": ["../x"], "files": {}}',
                                  '{"schema_version": 1, "members": ["average.bvh"], '
                                  '"files": {"../../etc/passwd": {"size": 1, "sha256": "x"}}}',
                                  '{"schema_version": 1, "members": ["average.bvh"], '
                                  '"files": {"average.bvh": {"size": "1", "sha256": "x"}}}'])
def test_malformed_manifest_is_no_manifest(tmp_path, text):
    (tmp_path / MANIFEST).write_text(text)
    assert read_manifest(tmp_path) is None and not is_complete(tmp_path)


def test_missing_folder_has_no_set(tmp_path):
    assert read_manifest(tmp_path / "none") is None and not is_complete(tmp_path / "none")


def test_a_comparison_beside_an_average_keeps_the_average(old):
    before = snapshot(old)
    result = commit_set(old, {"compare.json": "{}", "compare.html": "<html/>"}, kind="compare",
                        members=("compare.json", "compare.html"))
    assert result["kept"] == ["average.bvh", "average.blend", "metrics.json", "report.html", "renders"]
    assert result["removed"] == [] and result["replaced"] == []
    after = snapshot(old)
    assert {k: v for k, v in after.items() if k in before and k != MANIFEST} == \
        {k: v for k, v in before.items() if k != MANIFEST}
    m = read_manifest(old)
    assert m["kinds"]["compare.json"] == "compare" and m["kinds"]["average.bvh"] == "average"
    assert is_complete(old, verify=True)
    # a new average replaces everything, comparison included
    result = commit_set(old, {"average.bvh": "x"})
    assert "compare.json" in result["removed"] and not (old / "compare.json").exists()


def test_writing_a_folder_member(tmp_path):
    out = tmp_path / "out"
    with OutputSet(out) as o:
        renders = o.path("renders")
        assert renders.is_dir() and renders.parent == o.staging
        deep = o.path("renders/kick/frame_0001.png")
        assert deep.parent.is_dir()
        deep.write_bytes(b"png")
        o.commit()
    assert (out / "renders" / "kick" / "frame_0001.png").read_bytes() == b"png"


@pytest.mark.parametrize("name", ["notes.txt", MANIFEST, "../average.bvh", "average.bvh/x", "/abs",
                                  "renders/../../x", ""])
def test_path_refuses_non_members(tmp_path, name):
    with OutputSet(tmp_path / "out") as o:
        with pytest.raises(ValueError):
            o.path(name)


def test_path_refuses_members_of_other_sets(tmp_path):
    with OutputSet(tmp_path / "out", members=("compare.json",)) as o:
        with pytest.raises(ValueError):
            o.path("average.bvh")


def test_commit_without_files_is_refused(old):
    before = snapshot(old)
    with pytest.raises(ValueError):
        with OutputSet(old) as o:
            o.commit()
    assert snapshot(old) == before


def test_files_of_other_writers_in_the_staging_folder_are_refused(old):
    before = snapshot(old)
    with pytest.raises(ValueError, match="scene.blend"):
        with OutputSet(old) as o:
            o.write_bytes("average.bvh", b"x")
            (o.staging / "scene.blend").write_text("x")
            o.commit()
    assert snapshot(old) == before


# ---------------------------------------------------------------------------------------------
# abort

@pytest.mark.parametrize("exc", [RuntimeError("boom"), KeyboardInterrupt(), SystemExit(3)])
def test_an_exception_aborts_and_leaves_the_folder_as_before(old, exc):
    before = snapshot(old)
    with pytest.raises(type(exc)):
        with OutputSet(old) as o:
            o.write_bytes("average.bvh", b"half")
            o.write_bytes("renders/a.png", b"x")
            raise exc
    assert snapshot(old) == before


def test_abort_removes_the_folders_the_run_created(tmp_path):
    before = snapshot(tmp_path)
    with pytest.raises(RuntimeError):
        with OutputSet(str(tmp_path / "a" / "b" / "out")) as o:
            assert (tmp_path / "a" / "b" / "out").is_dir()
            o.write_bytes("average.bvh", b"x")
            raise RuntimeError
    assert snapshot(tmp_path) == before


def test_abort_keeps_an_existing_empty_folder(tmp_path):
    (tmp_path / "out").mkdir()
    with OutputSet(tmp_path / "out") as o:
        o.write_bytes("average.bvh", b"x")
    assert (tmp_path / "out").is_dir() and list((tmp_path / "out").iterdir()) == []


def test_leaving_the_block_without_commit_commits_nothing(old):
    before = snapshot(old)
    with OutputSet(old) as o:
        o.write_bytes("average.bvh", b"x")
    assert snapshot(old) == before


def test_abort_after_commit_does_nothing(tmp_path):
    out = tmp_path / "out"
    with OutputSet(out) as o:
        o.write_bytes("average.bvh", b"x")
        o.commit()
        o.abort()
    assert is_complete(out) and sorted(os.listdir(out)) == [MANIFEST, "average.bvh"]


def test_an_output_set_opens_once(tmp_path):
    o = OutputSet(tmp_path / "out")
    with o:
        with pytest.raises(RuntimeError):
            o.__enter__()
    with pytest.raises(RuntimeError):
        o.path("average.bvh")


# ---------------------------------------------------------------------------------------------
# failures during the commit: the previous set is put back

def test_a_failing_rename_puts_the_previous_set_back(old, monkeypatch):
    # the renames of a commit over OLD_SET: manifest and 5 old members aside, 3 new members in,
    # the manifest in; each one failing in turn
    real = os.rename
    for failing in range(1 + 5 + 3 + 1):
        calls = []

        def flaky(src, dst):
            calls.append(src)
            if len(calls) == failing + 1:
                raise OSError(errno.EACCES, "Permission denied", str(src))
            real(src, dst)

        before = snapshot(old)
        monkeypatch.setattr(os, "rename", flaky)
        with pytest.raises(OutputError) as e:
            commit_set(old, {"average.bvh": "n", "metrics.json": "{}", "distances.csv": "d"})
        monkeypatch.setattr(os, "rename", real)
        assert str(e.value).startswith(str(old) + os.sep)
        assert str(e.value).endswith(": cannot move into place: permission denied; the previous set is back")
        assert snapshot(old) == before, failing
        assert len(calls) == 2 * failing + 1  # what was moved, moved back


def test_errors_name_the_member_not_the_staging_folder(tmp_path):
    out = str(tmp_path / "out")
    with OutputSet(out) as o:
        with pytest.raises(OutputError) as e:
            with o.writing("average.bvh", needs=10) as p:
                p.write_text("partial")
                raise OSError(errno.ENOSPC, "No space left on device")
        assert str(e.value).startswith(os.path.join(out, "average.bvh") + ": no space left on device (needs about 10 bytes")
        assert not p.exists()
        with pytest.raises(OutputError) as e:
            with o.writing("report.html"):
                raise OSError(errno.EROFS, "Read-only file system")
        assert str(e.value) == os.path.join(out, "report.html") + ": read-only file system"


def test_writing_into_the_staging_folder_names_the_failing_file(tmp_path):
    out = str(tmp_path / "out")
    with OutputSet(out) as o:
        with pytest.raises(OutputError) as e:
            with o.writing() as folder:
                assert folder == o.staging
                (folder / "distances.csv").write_text("bone,d\n")
                raise OSError(errno.ENOSPC, "No space left on device", str(folder / "report.html"))
        assert str(e.value).startswith(os.path.join(out, "report.html") + ": no space left on device")


def test_the_signal_handlers_are_the_same_after_a_commit(tmp_path):
    before = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    commit_set(tmp_path / "out", {"average.bvh": "x"})
    assert {sig: signal.getsignal(sig) for sig in before} == before


# ---------------------------------------------------------------------------------------------
# other runs, and what a killed one left

def test_the_staging_folder_of_a_killed_run_is_removed(old):
    before = snapshot(old)
    make_tree(old / STAGING, {"new/average.bvh": "half", "new/renders/a.png": "x"})
    (old / STAGING / "old").mkdir()
    (old / LOCK).write_text("")  # left by the killed run, locked by no one
    with OutputSet(old) as o:
        assert o.recovered == [f"{old}: removed the staging folder of an interrupted run"]
    assert snapshot(old) == before


def test_a_run_holding_the_lock_is_refused_until_its_process_ends(old):
    code = ("import fcntl, os, sys; fd = os.open(sys.argv[1], os.O_RDWR | os.O_CREAT); "
            "fcntl.flock(fd, fcntl.LOCK_EX); print('locked', flush=True); sys.stdin.read()")
    child = subprocess.Popen([sys.executable, "-c", code, str(old / LOCK)], stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline() == "locked\n"
        make_tree(old / STAGING, {"new/average.bvh": "x"})
        staged = snapshot(old / STAGING)
        assert error_of(old) == f"{old}: another run is writing into this folder"
        with pytest.raises(OutputError, match="another run is writing into this folder"):
            with OutputSet(old):
                pass
        assert snapshot(old / STAGING) == staged  # a live run's staging folder is never touched
    finally:
        child.kill()  # the operating system lets go of its lock
        child.wait()
    with OutputSet(old) as o:
        assert len(o.recovered) == 1
    assert hidden_entries(old) == [".hidden"] and is_complete(old)


def test_a_file_system_without_locks_is_refused_and_left_as_it_was(old, monkeypatch):
    import fcntl

    def unsupported(fd, how):
        raise OSError(errno.EOPNOTSUPP, "Operation not supported")

    before = snapshot(old)
    monkeypatch.setattr(fcntl, "flock", unsupported)
    with pytest.raises(OutputError) as e:
        commit_set(old, {"average.bvh": "new"})
    assert str(e.value) == f"{old / LOCK}: cannot lock it: operation not supported"
    assert snapshot(old) == before


def test_a_second_set_on_the_same_folder_is_refused(tmp_path):
    out = tmp_path / "out"
    with OutputSet(out) as first:
        with pytest.raises(OutputError, match="another run is writing into this folder"):
            with OutputSet(str(out) + "/"):
                pass
        first.write_bytes("average.bvh", b"x")
        first.commit()
    assert is_complete(out) and hidden_entries(out) == []


def test_hidden_folders_of_others_are_never_touched(old):
    make_tree(old, {".average-actions-run-x/keep": "k", ".average-actions-run-12-ab/new/average.bvh": "k"})
    before = snapshot(old)
    commit_set(old, {"average.bvh": "new"})
    after = snapshot(old)
    assert {k: v for k, v in after.items() if k.startswith(".average-actions-run")} == \
        {k: v for k, v in before.items() if k.startswith(".average-actions-run")}


def test_contents_helper_ignores_inodes(tmp_path):
    make_tree(tmp_path / "a", {"x": "1"})
    make_tree(tmp_path / "b", {"x": "1"})
    assert contents(tmp_path / "a") == contents(tmp_path / "b")
    assert snapshot(tmp_path / "a") != snapshot(tmp_path / "b")


def test_a_killed_commit_is_rolled_back_with_the_very_same_files(old):
    before = snapshot(old)
    killed_mid_commit(old)
    with OutputSet(old) as o:
        assert o.recovered == [f"{old}: restored the previous set after an interrupted run"]
    assert snapshot(old) == before


def test_the_previous_set_is_never_deleted_when_its_name_is_taken(old):
    """The user wrote average.bvh after a kill: the previous one stays in the staging folder, and
    every run says where, until the name is free again."""
    previous = (old / "average.bvh").read_text()
    killed_mid_commit(old)
    (old / "average.bvh").write_text("written by hand")
    for _ in range(2):
        with pytest.raises(OutputError) as e:
            with OutputSet(old):
                pass
        assert str(e.value) == (f"{old / 'average.bvh'}: cannot put the previous set back: already exists; "
                                f"its files are in {old / STAGING / 'old'}")
        assert (old / STAGING / "old" / "average.bvh").read_text() == previous
    (old / "average.bvh").unlink()
    with OutputSet(old) as o:
        assert "restored the previous set" in o.recovered[0]
    assert (old / "average.bvh").read_text() == previous and is_complete(old, verify=True)
    assert hidden_entries(old) == [".hidden"]


def test_a_trash_that_cannot_be_deleted_is_deleted_by_the_next_run(old, monkeypatch):
    real = shutil.rmtree

    def busy(path, *a, **k):
        raise OSError(errno.EBUSY, "Device or resource busy", str(path))

    monkeypatch.setattr(shutil, "rmtree", busy)
    commit_set(old, {"average.bvh": "new"})
    monkeypatch.setattr(shutil, "rmtree", real)
    assert is_complete(old, verify=True) and sorted(os.listdir(old / STAGING)) == ["new", "old"]
    # another process does not take it for a live run
    code = "import sys; sys.path.insert(0, sys.argv[1]); from addon.outputs import OutputSet; OutputSet(sys.argv[2]).check()"
    proc = subprocess.run([sys.executable, "-c", code, str(Path(__file__).parents[2]), str(old)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    new_snap = snapshot(old)
    with OutputSet(old) as o:
        assert len(o.recovered) == 1
    # the previous members stay deleted: average.blend and renders do not come back
    assert snapshot(old) == {k: v for k, v in new_snap.items() if not k.startswith(STAGING)}
    assert not (old / "average.blend").exists() and not (old / "renders").exists()


def test_the_command_line_says_what_it_repaired(tmp_path):
    takes = sorted((REPO / "sample_bvh").glob("take_*.bvh"))[:2]
    out = tmp_path / "out"

    def run():
        return subprocess.run([sys.executable, "-m", "addon.cli", *map(str, takes), "-o", str(out), "--iterations", "1"],
                              cwd=REPO, capture_output=True, text=True, timeout=300)

    assert run().returncode == 0
    killed_mid_commit(out)
    proc = run()
    assert proc.returncode == 0, proc.stderr
    assert f"{out}: restored the previous set after an interrupted run\n" in proc.stderr
    assert is_complete(out, verify=True) and hidden_entries(out) == []
