"""The operator in Blender's UI (real Blender 4.3.2 with a window on Xvfb, in the chroot): it runs
modal with progress, Esc cancels it leaving nothing behind, and a run left alone bakes the
average. Events are fed with ``--enable-event-simulate``.

Needs ``xvfb-run`` inside the chroot (Debian packages ``xvfb xauth``); without the chroot the test
fails unless ``AVERAGE_ACTIONS_ALLOW_NO_CHROOT=1``.
"""
import json
import os
import shutil
import subprocess
import uuid
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
CACHE = Path(os.environ.get("AVERAGE_ACTIONS_CACHE", Path.home() / ".cache" / "average-actions"))
CHROOT = Path(os.environ.get("AVERAGE_ACTIONS_CHROOT", CACHE / "trixie"))
WRAPPER = REPO / "tools" / "chroot_blender.sh"

UI_SCRIPT = r'''
import json, os, sys, time
import bpy
sys.path[:0] = [os.environ["AA_WORK"]]
import ext                      # the extension sources, as Blender would load them
import blender_helpers as H
ext.register()
from ext.addon.blender import operators

OUT = os.path.join(os.environ["AA_WORK"], "ui_result.json")
log = {"steps": []}

def done(ok, msg=""):
    log["ok"], log["msg"] = ok, msg
    with open(OUT, "w") as fh:
        json.dump(log, fh)
    bpy.ops.wm.quit_blender()

def ctx():
    win = bpy.context.window_manager.windows[0]
    area = next(a for a in win.screen.areas if a.type == "VIEW_3D")
    region = next(r for r in area.regions if r.type == "WINDOW")
    return win, dict(window=win, screen=win.screen, area=area, region=region)

state = {"phase": "setup", "t": 0.0}

def tick():
    try:
        return _tick()
    except Exception as exc:
        import traceback
        done(False, traceback.format_exc())
        return None

def _tick():
    win, override = ctx()
    s = bpy.context.scene.average_actions
    ph = state["phase"]
    if ph == "setup":
        for o in list(bpy.data.objects):
            bpy.data.objects.remove(o)
        a = H.make_armature("TakeA", rotation_mode="XYZ")
        H.key_take(a, H.smooth_motion(400, len(H.BONES), seed=1), name="ActA")
        b = H.make_armature("TakeB", rotation_mode="XYZ")
        H.key_take(b, H.smooth_motion(420, len(H.BONES), seed=2), name="ActB")
        H.select([a, b])
        state["before"] = H.scene_state()
        s.iterations, s.tolerance = 500, 0.0
        with bpy.context.temp_override(**override):
            res = bpy.ops.anim.average_actions("INVOKE_DEFAULT")
        log["steps"].append(["invoke", sorted(res)])
        if res != {"RUNNING_MODAL"}:
            return done(False, f"invoke gave {res}")
        state["phase"], state["t"] = "running", time.time()
        return 0.3
    if ph == "running":
        run = operators.current_run()
        if run is None:
            return done(False, "run ended before Esc")
        if run.iteration < 1 and time.time() - state["t"] < 60:
            return 0.2
        log["steps"].append(["progress", run.iteration, run.total, run.text()])
        win.event_simulate(type="ESC", value="PRESS")
        win.event_simulate(type="ESC", value="RELEASE")
        state["phase"], state["t"] = "cancelling", time.time()
        return 0.2
    if ph == "cancelling":
        if operators.current_run() is not None:
            if time.time() - state["t"] > 120:
                return done(False, "Esc did not cancel")
            return 0.2
        after = H.scene_state()
        log["steps"].append(["cancelled", after == state["before"]])
        if after != state["before"] or s.has_result:
            return done(False, f"cancel left {after}")
        s.iterations, s.tolerance = 3, 1e-5
        with bpy.context.temp_override(**override):
            res = bpy.ops.anim.average_actions("INVOKE_DEFAULT")
        log["steps"].append(["invoke2", sorted(res)])
        state["phase"], state["t"] = "second", time.time()
        return 0.2
    if ph == "second":
        if operators.current_run() is not None:
            if time.time() - state["t"] > 300:
                return done(False, "second run did not finish")
            return 0.2
        new = bpy.context.view_layer.objects.active
        log["steps"].append(["finished", new.name if new else None, s.has_result, s.last_iterations])
        ok = new is not None and new.name == "TakeA_average" and s.has_result
        ok = ok and "TakeA_average" in H.scene_state()[0]
        return done(ok, "" if ok else "no result after the second run")
    return None

bpy.app.timers.register(tick, first_interval=1.0)
'''


@pytest.fixture(scope="module")
def work():
    if not (CHROOT / "usr" / "bin" / "blender").exists():
        msg = f"no Blender chroot at {CHROOT} (run tools/setup_env.sh chroot)"
        if os.environ.get("AVERAGE_ACTIONS_ALLOW_NO_CHROOT") == "1":
            pytest.skip(msg)
        pytest.fail(msg)
    if not (CHROOT / "usr" / "bin" / "xvfb-run").exists():
        pytest.fail(f"xvfb-run missing in {CHROOT} (Debian packages xvfb xauth)")
    inside = f"/tmp/aa-ui-{uuid.uuid4().hex[:10]}"
    host = CHROOT / inside.lstrip("/")
    ext = host / "ext"
    ext.mkdir(parents=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for name in ("__init__.py", "blender_manifest.toml", "addon"):
        p = REPO / name
        (shutil.copytree(p, ext / name, ignore=ignore) if p.is_dir() else shutil.copy2(p, ext / name))
    shutil.copy2(REPO / "tests" / "blender" / "blender_helpers.py", host / "blender_helpers.py")
    (host / "ui_check.py").write_text(UI_SCRIPT)
    (host / "user").mkdir()
    yield host, inside
    shutil.rmtree(host, ignore_errors=True)


def test_modal_progress_escape_and_finish(work):
    host, inside = work
    # mount /proc, /sys, /dev through the wrapper, then run Blender with a window on Xvfb
    subprocess.run(["bash", str(WRAPPER), "-b", "--factory-startup", "--version"],
                   capture_output=True, timeout=120, check=True)
    env = dict(os.environ, AA_WORK=inside, BLENDER_USER_RESOURCES=f"{inside}/user")
    cmd = ["chroot", str(CHROOT), "/usr/bin/xvfb-run", "-a", "-s", "-screen 0 1280x800x24",
           "/usr/bin/blender", "--factory-startup", "--enable-event-simulate",
           "--python-exit-code", "1", "--python", f"{inside}/ui_check.py"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env)
    out = proc.stdout + proc.stderr
    result_file = host / "ui_result.json"
    assert result_file.exists(), out[-6000:]
    result = json.loads(result_file.read_text())
    assert result["ok"], (result, out[-4000:])
    steps = {s[0]: s[1:] for s in result["steps"]}
    assert steps["invoke"] == [["RUNNING_MODAL"]]
    assert steps["progress"][0] >= 1 and "Esc to cancel" in steps["progress"][2]
    assert steps["cancelled"] == [True]
