"""Undo removes the result and leaves the inputs; cancelling leaves nothing behind."""
import numpy as np
import pytest

from tests.data_paths import import_or_require  # noqa: E402

bpy = import_or_require("bpy", "BPY")

import blender_helpers as H  # noqa: E402
from addon import core  # noqa: E402
from addon.blender import operators, run  # noqa: E402
from addon.core.options import AverageOptions  # noqa: E402
from addon.core.progress import ProgressEvent  # noqa: E402


def _takes(mode="XYZ"):
    a = H.make_armature("TakeA", rotation_mode=mode)
    H.key_take(a, H.smooth_motion(30, len(H.BONES), seed=1), name="ActA")
    b = H.make_armature("TakeB", rotation_mode=mode)
    H.key_take(b, H.smooth_motion(34, len(H.BONES), seed=2), name="ActB")
    H.select([a, b])
    return a, b


def test_operator_flags():
    assert {"REGISTER", "UNDO"} <= set(operators.ANIM_OT_average_actions.bl_options)


UNDO_SCRIPT = r"""
import sys
sys.path[:0] = [sys.argv[1], sys.argv[2]]
import bpy
import blender_helpers as H
from addon.blender import registration
registration.register()
bpy.ops.wm.read_homefile(use_empty=True)
win = bpy.context.window_manager.windows[0]
a = H.make_armature("TakeA", rotation_mode="XYZ")
H.key_take(a, H.smooth_motion(30, len(H.BONES), seed=1), name="ActA")
b = H.make_armature("TakeB", rotation_mode="XYZ")
H.key_take(b, H.smooth_motion(34, len(H.BONES), seed=2), name="ActB")
H.select([a, b])
before_state, before_hash = H.scene_state(), H.fcurves_hash([a, b])
with bpy.context.temp_override(window=win, screen=win.screen):
    bpy.ops.ed.undo_push(message="Takes")
    assert bpy.ops.anim.average_actions("EXEC_DEFAULT", True) == {"FINISHED"}
    after = H.scene_state()
    assert after != before_state and "TakeA_average" in after[0], after
    assert bpy.ops.ed.undo() == {"FINISHED"}
    assert H.scene_state() == before_state, H.scene_state()
    a, b = bpy.data.objects["TakeA"], bpy.data.objects["TakeB"]
    assert H.fcurves_hash([a, b]) == before_hash
    # the whole result was one undo step: redo brings all of it back
    assert bpy.ops.ed.redo() == {"FINISHED"}
    assert H.scene_state() == after, H.scene_state()
print("UNDO-OK", flush=True)
import os
os._exit(0)  # the bpy module may hang in its exit handlers after undo
"""


def test_undo_removes_the_result(tmp_path):
    """Undo in a fresh process (``ed.undo`` needs the window, and Blender's undo system must not
    see the state the other tests leave behind)."""
    import subprocess
    import sys
    from pathlib import Path
    script = tmp_path / "undo_check.py"
    script.write_text(UNDO_SCRIPT)
    here = Path(__file__).parent
    repo = here.parents[1]
    proc = subprocess.run([sys.executable, str(script), str(repo), str(here)], capture_output=True,
                          text=True, timeout=120)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0 and "UNDO-OK" in proc.stdout, out[-4000:]


def test_cancel_leaves_nothing(clean):
    a, b = _takes()
    before_state = H.scene_state()
    before_hash = H.fcurves_hash([a, b])
    calls = []

    def stop():
        calls.append(1)
        return len(calls) > 1  # let the run start, then cancel it

    with pytest.raises(core.Cancelled):
        run.run_average(bpy.context, [a, b], AverageOptions(iterations=50, tolerance=0.0),
                              should_stop=stop)
    assert calls
    assert H.scene_state() == before_state
    assert H.fcurves_hash([a, b]) == before_hash
    assert not bpy.context.scene.average_actions.has_result
    assert operators.current_run is None


def test_failure_while_baking_leaves_nothing(clean, monkeypatch):
    """An error half way through baking removes what was made."""
    a, b = _takes()
    before_state = H.scene_state()
    from addon.blender import bake
    real = bake.write_fcurve
    count = []

    def failing(*args, **kw):
        count.append(1)
        if len(count) > 5:
            raise RuntimeError("disk full")
        return real(*args, **kw)

    monkeypatch.setattr(bake, "write_fcurve", failing)
    with pytest.raises(RuntimeError, match="disk full"):
        run.run_average(bpy.context, [a, b], AverageOptions(iterations=2))
    assert H.scene_state() == before_state


def test_modal_run_state():
    """The progress state the modal operator and the panel share."""
    state = operators.Job()
    state.tracker.update(ProgressEvent("average", 0.3, "round 3 of 10", 3, 10))
    assert 0.0 < state.factor < 1.0 and "round 3 of 10" in state.text()
    assert not state.stop
    state.stop = True
    assert state.text() == "Cancelling..."
    assert np.isfinite(state.factor)
    state.done = True
    assert state.factor == 1.0  # a run that ends early fills the bar


def test_modal_worker_cancels_and_finishes(clean):
    """The worker thread the modal operator runs: Esc (``run.stop``) ends it with Cancelled and
    nothing made; left alone it delivers a result that ``finish`` bakes."""
    import time
    from addon.blender import read_actions
    a, b = _takes()
    before_state = H.scene_state()
    opts = AverageOptions(iterations=200, tolerance=0.0)
    _arms, inputs = run.read(bpy.context, [a, b])
    state, thread = operators.start_worker(inputs, opts)
    state.stop = True
    thread.join(60)
    assert state.done and isinstance(state.error, core.Cancelled)
    assert H.scene_state() == before_state

    opts = AverageOptions(iterations=3)
    state, thread = operators.start_worker(inputs, opts)
    deadline = time.time() + 60
    while not state.done and time.time() < deadline:
        time.sleep(0.05)
    thread.join(1)
    assert state.done and state.error is None and state.tracker.last is not None
    outcome = run.finish(bpy.context, [a, b], inputs, state.result)
    assert outcome.object.name == "TakeA_average"
