"""A run killed while it writes its set: SIGTERM/SIGINT leave the folder as it was, SIGKILL after
any file operation of the commit (or of a failed commit's rollback, or of the repair) leaves the
previous or the new set, or a folder without manifest that the next run repairs.

The child process (outputs_helpers.CHILD) is the test's own: after staging it wraps os.rename,
os.replace, os.unlink and os.rmdir so that it tells each operation done and waits, or fails one.
"""

import os
import random
import signal
import time

import pytest
from outputs_helpers import contents, hidden_entries, make_tree, read_until, snapshot, start_child

from addon.outputs import MANIFEST, STAGING, OutputError, OutputSet, is_complete, read_manifest

OLD_SET = {"average.bvh": "old bvh\n" * 50, "average.blend": "old blend", "metrics.json": '{"old": 1}',
           "report.html": "<html>old</html>", "renders/kick/frame_001.png": "PNG old",
           "renders/turntable.png": "PNG turn"}
NEW_SET = {"average.bvh": "new bvh\n" * 60, "metrics.json": '{"new": 2}', "distances.csv": "bone,d\n",
           "report.html": "<html>new</html>"}
UNRELATED = {"notes.txt": "mine", "takes/a.bvh": "take a", ".hidden": "h"}
ASIDE = f"rename {MANIFEST} -> {STAGING}/old/{MANIFEST}"     # the first rename of a commit
MANIFEST_IN = f"rename {STAGING}/manifest.json -> {MANIFEST}"  # its last


def moved_in(name):
    return f"rename {STAGING}/new/{name} -> {name}"


def write_set(out, files):
    with OutputSet(out) as o:
        for name, text in files.items():
            o.write_bytes(name, text.encode())
        o.commit()


def visible(snap: dict) -> dict:
    """A snapshot without the staging folder and the lock."""
    return {k: v for k, v in snap.items() if not k.startswith(".average-actions")}


def make_old(out):
    write_set(out, OLD_SET)
    make_tree(out, UNRELATED)
    return snapshot(out)


def expected_new(root):
    """The contents (names, sizes, SHA-256) of a folder holding the new set and the unrelated files."""
    ref = root / "reference"
    write_set(ref, NEW_SET)
    make_tree(ref, UNRELATED)
    return {k: v for k, v in contents(ref).items() if k != MANIFEST}


def is_new_complete(out, want) -> bool:
    got = {k: v for k, v in contents(out).items() if k != MANIFEST}
    return is_complete(out, verify=True) and visible(got) == want \
        and sorted(read_manifest(out)["members"]) == sorted(NEW_SET)


def feed_steps(proc, stop_at=None) -> list:
    """Answer the child's pauses; returns the steps seen. With ``stop_at``, stops (without
    answering) once that many steps were told."""
    steps = []
    while True:
        line = proc.stdout.readline()
        if not line:
            return steps
        line = line.rstrip("\n")
        if line.startswith("step "):
            steps.append(line[5:])
            if stop_at is not None and len(steps) == stop_at:
                return steps
            proc.stdin.write("go\n")
            proc.stdin.flush()


def kill_after(child_script, out, cfg, k) -> list:
    """Start the child on ``out``, kill it once it told its ``k``-th step; the steps told."""
    proc = start_child(child_script, dict(cfg, out=str(out), pause=True))
    if not cfg.get("repair_only"):
        read_until(proc, "staged")
    seen = feed_steps(proc, stop_at=k)
    proc.kill()
    assert proc.wait(10) == -signal.SIGKILL
    return seen


def all_steps(child_script, out, cfg) -> list:
    proc = start_child(child_script, dict(cfg, out=str(out), pause=True))
    if not cfg.get("repair_only"):
        read_until(proc, "staged")
    steps = feed_steps(proc)
    assert proc.wait(10) == 0, proc.stderr.read()
    return steps


@pytest.fixture
def commit_steps(fast_tmp, child_script):
    """The file operations of a commit of NEW_SET over OLD_SET, as the child tells them."""
    out = fast_tmp / "steps"
    make_old(out)
    steps = all_steps(child_script, out, {"files": NEW_SET})
    assert steps.index(ASIDE) < min(steps.index(moved_in(n)) for n in NEW_SET)
    assert max(steps.index(moved_in(n)) for n in NEW_SET) < steps.index(MANIFEST_IN)
    assert steps[-1] == "unlink .average-actions.lock" and is_new_complete(out, expected_new(fast_tmp))
    return steps


def check_after_kill(out, old_snap, want_new, killed_after, steps) -> str:
    """The folder right after a kill, then after the next run repaired it: "old" or "new"."""
    has_manifest = os.path.lexists(out / MANIFEST)
    old_state = visible(snapshot(out)) == visible(old_snap)
    new_state = is_new_complete(out, want_new)
    assert old_state or new_state or not has_manifest, killed_after
    if killed_after is not None:
        i = steps.index(killed_after)
        if i < steps.index(ASIDE):
            assert old_state, killed_after
        elif i >= steps.index(MANIFEST_IN):
            assert new_state, killed_after
        else:
            assert not has_manifest, killed_after
    with OutputSet(out) as o:  # the next run repairs the folder when it opens
        lines = o.recovered
    assert len(lines) <= 1 and all(line.startswith(f"{out}: ") and "interrupted run" in line for line in lines)
    assert hidden_entries(out) == [".hidden"], lines
    if snapshot(out) == old_snap:  # the very same files (inodes, times) are back
        outcome = "old"
    else:
        assert is_new_complete(out, want_new), (killed_after, lines, sorted(snapshot(out)))
        outcome = "new"
    if killed_after is not None:
        last_in = max(steps.index(moved_in(n)) for n in NEW_SET)
        assert outcome == ("new" if steps.index(killed_after) >= last_in else "old"), (killed_after, lines)
    return outcome


def test_sigkill_after_every_step_of_the_commit(fast_tmp, child_script, commit_steps):
    want_new = expected_new(fast_tmp)
    outcomes = []
    for k, step in enumerate(commit_steps, start=1):
        out = fast_tmp / f"k{k}"
        old_snap = make_old(out)
        assert kill_after(child_script, out, {"files": NEW_SET}, k)[-1] == step
        outcomes.append(check_after_kill(out, old_snap, want_new, step, commit_steps))
        # and a further run writes its set over the repaired folder
        with OutputSet(out) as o:
            o.write_bytes("average.bvh", b"third")
            result = o.commit()
        assert result["removed"] == (["average.blend", "metrics.json", "report.html", "renders"]
                                     if outcomes[-1] == "old" else ["metrics.json", "distances.csv", "report.html"])
        assert is_complete(out, verify=True) and hidden_entries(out) == [".hidden"]
    last_in = max(commit_steps.index(moved_in(n)) for n in NEW_SET)
    assert outcomes == ["old"] * last_in + ["new"] * (len(commit_steps) - last_in)


def test_sigkill_at_random_times(fast_tmp, child_script):
    want_new = expected_new(fast_tmp)
    rng = random.Random(20240607)
    seen = set()
    for k in range(12):
        out = fast_tmp / f"r{k}"
        old_snap = make_old(out)
        proc = start_child(child_script, {"out": str(out), "files": NEW_SET, "sleep": 0.004})
        read_until(proc, "staged")
        time.sleep(rng.uniform(0, 0.12))
        proc.kill()
        proc.wait(10)
        seen.add(check_after_kill(out, old_snap, want_new, None, []))
    assert seen <= {"old", "new"}


@pytest.mark.parametrize("fail_at", [ASIDE, f"rename metrics.json -> {STAGING}/old/metrics.json",
                                     moved_in("average.bvh"), MANIFEST_IN])
def test_sigkill_while_a_failed_commit_rolls_back(fast_tmp, child_script, commit_steps, fail_at):
    """A rename fails: the commit puts the previous set back and the staging folder is removed;
    a kill after any operation of that leaves the previous set once the next run repaired it."""
    ref = fast_tmp / "ref"
    ref_snap = make_old(ref)
    steps = all_steps(child_script, ref, {"files": NEW_SET, "fail_at": fail_at})
    assert snapshot(ref) == ref_snap  # the very same previous files
    failed = commit_steps.index(fail_at)  # the operations before it are the commit's
    assert steps[:failed] == commit_steps[:failed] and fail_at not in steps
    for k in range(failed + 1, len(steps) + 1):
        out = fast_tmp / f"f{k}"
        old_snap = make_old(out)
        assert kill_after(child_script, out, {"files": NEW_SET, "fail_at": fail_at}, k)[-1] == steps[k - 1]
        with OutputSet(out) as o:
            assert len(o.recovered) <= 1, (steps[k - 1], o.recovered)
        assert snapshot(out) == old_snap, (steps[k - 1], o.recovered)


def test_sigkill_while_the_next_run_repairs(fast_tmp, child_script, commit_steps):
    """Killed in the middle of moving the new members in, then the repairing run killed after
    each of its operations: the run after it still restores the very same previous set."""
    middle = commit_steps.index(moved_in(sorted(NEW_SET)[1]))
    ref = fast_tmp / "ref"
    make_old(ref)
    kill_after(child_script, ref, {"files": NEW_SET}, middle + 1)
    repair = all_steps(child_script, ref, {"repair_only": True})
    assert any(s.startswith(f"rename {STAGING}/old/") for s in repair)
    for k in range(1, len(repair) + 1):
        out = fast_tmp / f"p{k}"
        old_snap = make_old(out)
        kill_after(child_script, out, {"files": NEW_SET}, middle + 1)
        assert kill_after(child_script, out, {"repair_only": True}, k)[-1] == repair[k - 1]
        with OutputSet(out):
            pass
        assert snapshot(out) == old_snap, repair[k - 1]


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
@pytest.mark.parametrize("existing", [True, False])
def test_sigterm_or_sigint_while_staging_leaves_the_folder_as_it_was(fast_tmp, child_script, sig, existing):
    out = fast_tmp / "out"
    if existing:
        make_old(out)
    before = snapshot(fast_tmp)
    proc = start_child(child_script, {"out": str(out), "files": NEW_SET, "wait_after_staging": True})
    read_until(proc, "staged")
    assert os.path.isdir(out / STAGING)
    proc.send_signal(sig)
    assert proc.wait(10) == 130, proc.stderr.read()
    assert snapshot(fast_tmp) == before  # byte-identical, same inodes; a created folder is gone


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_sigterm_or_sigint_during_the_commit_waits_for_the_commit(fast_tmp, child_script, commit_steps, sig):
    want_new = expected_new(fast_tmp)
    for k in (2, len(commit_steps) // 2, len(commit_steps) - 1):
        out = fast_tmp / f"s{k}"
        make_old(out)
        proc = start_child(child_script, {"out": str(out), "files": NEW_SET, "pause": True})
        read_until(proc, "staged")
        feed_steps(proc, stop_at=k)
        proc.send_signal(sig)
        proc.stdin.write("go\n")
        proc.stdin.flush()
        rest = feed_steps(proc)
        assert proc.wait(10) == 130, proc.stderr.read()  # delivered once the commit is over
        assert len(rest) == len(commit_steps) - k
        assert is_new_complete(out, want_new) and hidden_entries(out) == [".hidden"]


def test_a_live_run_in_another_process_is_refused(fast_tmp, child_script):
    out = fast_tmp / "out"
    make_old(out)
    proc = start_child(child_script, {"out": str(out), "files": NEW_SET, "wait_after_staging": True})
    try:
        read_until(proc, "staged")
        with pytest.raises(OutputError, match="^" + str(out) + ": another run is writing into this folder$"):
            OutputSet(out).check()
        staged = snapshot(out / STAGING)
        with pytest.raises(OutputError, match="another run"):
            with OutputSet(out):
                pass
        assert snapshot(out / STAGING) == staged  # the live run's staging folder is untouched
    finally:
        proc.stdin.write("go\n")
        proc.stdin.flush()
        proc.wait(10)
    assert proc.returncode == 0 and is_complete(out) and hidden_entries(out) == [".hidden"]
