"""A run killed while it writes its set: SIGTERM/SIGINT leave the folder as it was, SIGKILL at
any step of the commit leaves the previous or the new set (or an incomplete folder that the next
run repairs)."""

import os
import random
import signal
import time

import pytest
from outputs_helpers import contents, hidden_entries, make_tree, read_until, snapshot, start_child

from addon.outputs import MANIFEST, OutputError, OutputSet, is_complete, read_manifest

OLD_SET = {"average.bvh": "old bvh\n" * 50, "average.blend": "old blend", "metrics.json": '{"old": 1}',
           "report.html": "<html>old</html>", "renders/kick/frame_001.png": "PNG old",
           "renders/turntable.png": "PNG turn"}
NEW_SET = {"average.bvh": "new bvh\n" * 60, "metrics.json": '{"new": 2}', "distances.csv": "bone,d\n",
           "report.html": "<html>new</html>"}
UNRELATED = {"notes.txt": "mine", "takes/a.bvh": "take a", ".hidden": "h"}


def visible(snap: dict) -> dict:
    """A snapshot without the hidden run folders."""
    return {k: v for k, v in snap.items() if not k.startswith(".average-actions-run-")}


def make_old(out):
    with OutputSet(out) as o:
        for name, text in OLD_SET.items():
            o.write_text(name, text)
        o.commit()
    make_tree(out, UNRELATED)
    return snapshot(out)


def expected_new(root):
    """The contents (names, sizes, SHA-256) of a folder holding the new set and the unrelated files."""
    ref = root / "reference"
    with OutputSet(ref) as o:
        for name, text in NEW_SET.items():
            o.write_text(name, text)
        o.commit()
    make_tree(ref, UNRELATED)
    return {k: v for k, v in contents(ref).items() if k != MANIFEST}


def is_new_complete(out, want) -> bool:
    got = {k: v for k, v in contents(out).items() if k != MANIFEST}
    return is_complete(out, verify=True) and visible(got) == want \
        and sorted(read_manifest(out)["members"]) == sorted(NEW_SET)


def feed_steps(proc, stop_at=None) -> list:
    """Answer the child's pauses; returns the steps seen. With ``stop_at``, stops (without
    answering) once that many steps were printed."""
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


@pytest.fixture
def commit_steps(fast_tmp, child_script):
    """The steps of a commit of NEW_SET over OLD_SET, as the child reports them."""
    out = fast_tmp / "steps"
    make_old(out)
    proc = start_child(child_script, {"out": str(out), "files": NEW_SET, "pause": True})
    read_until(proc, "staged")
    steps = feed_steps(proc)
    assert proc.wait(10) == 0, proc.stderr.read()
    assert steps[0] == "prepared" and f"aside {MANIFEST}" in steps and "manifest" in steps
    assert [s for s in steps if s.startswith("in ")] == [f"in {n}" for n in sorted(NEW_SET)]
    return steps


def check_after_kill(out, old_snap, want_new, killed_after: str | None, steps: list):
    """The folder right after a kill, then after the next run repaired it."""
    after = snapshot(out)
    has_manifest = os.path.lexists(out / MANIFEST)
    old_state = visible(after) == visible(old_snap)
    new_state = is_new_complete(out, want_new)
    assert old_state or new_state or not has_manifest, f"killed after {killed_after}: {sorted(after)}"
    if killed_after is not None:
        i = steps.index(killed_after)
        if i < steps.index(f"aside {MANIFEST}"):
            assert old_state, killed_after
        elif i >= steps.index("manifest"):
            assert new_state, killed_after
        else:
            assert not has_manifest, killed_after
    # the next run repairs the folder when it opens
    with OutputSet(out) as o:
        lines = o.recovered
    assert len(lines) == (1 if killed_after is not None else len(lines)) and len(lines) <= 1, lines
    assert hidden_entries(out) == [".hidden"], lines
    if snapshot(out) == old_snap:  # the very same files (inodes) are back
        outcome = "old"
    else:
        assert is_new_complete(out, want_new), (killed_after, lines, sorted(snapshot(out)))
        outcome = "new"
    if killed_after is not None:
        last_in = max(i for i, s in enumerate(steps) if s.startswith("in "))
        assert outcome == ("new" if steps.index(killed_after) >= last_in else "old"), (killed_after, lines)
    return outcome


def test_sigkill_at_every_step_of_the_commit(fast_tmp, child_script, commit_steps):
    want_new = expected_new(fast_tmp)
    outcomes = {}
    for k, step in enumerate(commit_steps, start=1):
        out = fast_tmp / f"k{k}"
        old_snap = make_old(out)
        proc = start_child(child_script, {"out": str(out), "files": NEW_SET, "pause": True})
        read_until(proc, "staged")
        seen = feed_steps(proc, stop_at=k)
        assert seen[-1] == step
        proc.kill()
        assert proc.wait(10) == -signal.SIGKILL
        outcomes[step] = check_after_kill(out, old_snap, want_new, step, commit_steps)
        # and a further run writes its set over the repaired folder
        with OutputSet(out) as o:
            o.write_text("average.bvh", "third")
            result = o.commit()
        assert (result["removed"] == ["average.blend", "metrics.json", "report.html", "renders"]
                if outcomes[step] == "old" else
                result["removed"] == ["metrics.json", "distances.csv", "report.html"]), (step, result)
        assert is_complete(out, verify=True) and hidden_entries(out) == [".hidden"]
    last_in = max(i for i, s in enumerate(commit_steps) if s.startswith("in "))
    assert [outcomes[s] for s in commit_steps] == ["old"] * last_in + ["new"] * (len(commit_steps) - last_in)


def test_sigkill_at_random_times(fast_tmp, child_script):
    want_new = expected_new(fast_tmp)
    rng = random.Random(20240607)
    seen = set()
    for k in range(12):
        out = fast_tmp / f"r{k}"
        old_snap = make_old(out)
        proc = start_child(child_script, {"out": str(out), "files": NEW_SET, "sleep": 0.004})
        read_until(proc, "staged")
        time.sleep(rng.uniform(0, 0.08))
        proc.kill()
        proc.wait(10)
        seen.add(check_after_kill(out, old_snap, want_new, None, []))
    assert seen <= {"old", "new"}


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
@pytest.mark.parametrize("existing", [True, False])
def test_sigterm_or_sigint_while_staging_leaves_the_folder_as_it_was(fast_tmp, child_script, sig, existing):
    out = fast_tmp / "out"
    if existing:
        make_old(out)
    before = snapshot(fast_tmp)
    proc = start_child(child_script, {"out": str(out), "files": NEW_SET, "wait_after_staging": True})
    read_until(proc, "staged")
    assert any(n.startswith(".average-actions-run-") for n in os.listdir(out))
    proc.send_signal(sig)
    code = proc.wait(10)
    assert code in ((128 + sig, -sig) if sig == signal.SIGTERM else (-sig, 1, 130)), proc.stderr.read()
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
        assert proc.wait(10) == -sig, proc.stderr.read()  # delivered once the commit is over
        assert len(rest) == len(commit_steps) - k
        assert is_new_complete(out, want_new) and hidden_entries(out) == [".hidden"]


def test_a_live_run_in_another_process_is_refused(fast_tmp, child_script):
    out = fast_tmp / "out"
    make_old(out)
    proc = start_child(child_script, {"out": str(out), "files": NEW_SET, "wait_after_staging": True})
    try:
        read_until(proc, "staged")
        with pytest.raises(OutputError, match=f"another run \\(pid {proc.pid}\\) is writing into this folder"):
            OutputSet(out).check()
        with pytest.raises(OutputError, match="another run"):
            with OutputSet(out):
                pass
        assert len([n for n in os.listdir(out) if n.startswith(".average-actions-run-")]) == 1
    finally:
        proc.stdin.write("go\n")
        proc.stdin.flush()
        proc.wait(10)
    assert proc.returncode == 0 and is_complete(out)


@pytest.mark.parametrize("fail_at", [f"aside {MANIFEST}", "aside metrics.json", "in average.bvh",
                                     "in report.html"])
def test_sigkill_while_a_failed_commit_rolls_back(fast_tmp, child_script, fail_at):
    """A rename fails, the commit puts the previous set back and the staging folder is removed;
    a kill at any step of that leaves the previous set once the next run has repaired the folder."""
    ref = fast_tmp / "ref"
    ref_snap = make_old(ref)
    proc = start_child(child_script, {"out": str(ref), "files": NEW_SET, "pause": True, "fail_at": fail_at})
    read_until(proc, "staged")
    steps = feed_steps(proc)
    assert proc.wait(10) == 0
    assert snapshot(ref) == ref_snap  # the very same previous files
    after = steps[steps.index(fail_at) + 1:]
    assert any(s.startswith("back ") for s in after) and any(s.startswith("discard ") for s in after)
    for k in range(steps.index(fail_at) + 2, len(steps) + 1):
        out = fast_tmp / f"f{k}"
        old_snap = make_old(out)
        proc = start_child(child_script, {"out": str(out), "files": NEW_SET, "pause": True, "fail_at": fail_at})
        read_until(proc, "staged")
        assert feed_steps(proc, stop_at=k)[-1] == steps[k - 1]
        proc.kill()
        proc.wait(10)
        with OutputSet(out) as o:
            assert len(o.recovered) == 1, (steps[k - 1], o.recovered)
        assert snapshot(out) == old_snap, (steps[k - 1], o.recovered)
