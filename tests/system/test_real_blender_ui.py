"""The sidebar in Blender's UI (real Blender 4.3.2 with a window on Xvfb, in the chroot): Import
Takes... reads sample takes, the run is modal with progress, Esc cancels it leaving nothing
behind, and a run left alone bakes the average. Screenshots of the window before, during and
after the run must not be blank and the sidebar must change between them. The screen is read
from Xvfb's framebuffer file (``-fbdir``; Blender's own ``screen.screenshot`` reads back black
under software GL). ``AVERAGE_ACTIONS_WRITE_DOCS=1`` writes the last one's sidebar to
``docs/panel.png``; ``AVERAGE_ACTIONS_KEEP_SHOTS=DIR`` keeps the three screens as PNG files.
Events are fed with ``--enable-event-simulate``.

Needs ``xvfb-run`` inside the chroot (Debian packages ``xvfb xauth``); without the chroot the test
skips, or fails with ``AVERAGE_ACTIONS_REQUIRE_CHROOT=1``.
"""
import json
import os
import shutil
import struct
import subprocess
import uuid
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
CACHE = Path(os.environ.get("AVERAGE_ACTIONS_CACHE", Path.home() / ".cache" / "average-actions"))
CHROOT = Path(os.environ.get("AVERAGE_ACTIONS_CHROOT", CACHE / "trixie"))
WRAPPER = REPO / "tools" / "chroot_blender.sh"
TAKES = 3
SCREEN = (1280, 800)
# the sidebar screenshot of the README (written from the real window with AVERAGE_ACTIONS_WRITE_DOCS=1)
DOC_SHOT = REPO / "docs" / "panel.png"

UI_SCRIPT = r'''
import json, os, sys, time
import numpy as np
import bpy
sys.path[:0] = [os.environ["AA_WORK"]]
import ext                      # the extension sources, as Blender would load them
import blender_helpers as H
ext.register()
from ext.addon.blender import operators, panel

WORK = os.environ["AA_WORK"]
OUT = os.path.join(WORK, "ui_result.json")
log = {"steps": [], "shots": {}}

def done(ok, msg=""):
    log["ok"], log["msg"] = ok, msg
    with open(OUT, "w") as fh:
        json.dump(log, fh)
    bpy.ops.wm.quit_blender()

def ctx():
    win = bpy.context.window_manager.windows[0]
    area = next(a for a in win.screen.areas if a.type == "VIEW_3D")
    region = next(r for r in area.regions if r.type == "WINDOW")
    return win, area, dict(window=win, screen=win.screen, area=area, region=region)

def sidebar(area):
    return next(r for r in area.regions if r.type == "UI")

def shot(name):
    # a copy of the X screen as Xvfb keeps it (-fbdir: an XWD file), and where the sidebar is
    import shutil
    win, area, override = ctx()
    shutil.copyfile(os.path.join(WORK, "fb", "Xvfb_screen0"), os.path.join(WORK, name + ".xwd"))
    ui = sidebar(area)
    log["shots"][name] = {"window": [win.width, win.height],
                          "sidebar": [ui.x, ui.y, ui.width, ui.height]}

state = {"phase": "setup", "t": 0.0}

def tick():
    try:
        return _tick()
    except Exception as exc:
        import traceback
        done(False, traceback.format_exc())
        return None

def _tick():
    win, area, override = ctx()
    s = bpy.context.scene.average_actions
    ph = state["phase"]
    if ph == "setup":
        for o in list(bpy.data.objects):
            bpy.data.objects.remove(o)
        names = sorted(n for n in os.listdir(os.path.join(WORK, "samples")))
        with bpy.context.temp_override(**override):
            res = bpy.ops.anim.average_actions_import_takes(
                directory=os.path.join(WORK, "samples"), files=[{"name": n} for n in names])
        log["steps"].append(["import", sorted(res), len([o for o in bpy.data.objects
                                                         if o.type == "ARMATURE"])])
        state["before"] = H.scene_state()
        area.spaces.active.show_region_ui = True
        # a run long enough to be cancelled: the compiled update settles the sample takes in
        # a fraction of a second, so this run uses the numpy backend
        s.iterations, s.tolerance, s.backend = 2000, 0.0, "numpy"
        state["phase"], state["tabs"] = "tab", 0
        return 0.5
    if ph == "tab":
        # click down the tab strip at the sidebar's outer edge until our tab is shown
        ui = sidebar(area)
        if ui.active_panel_category == panel.CATEGORY:
            state["phase"] = "shot_before"
            return 0.5
        k = state["tabs"]
        y = ui.y + ui.height - 10 - 12 * k
        if y < ui.y + 20:
            return done(False, f"the sidebar never showed the {panel.CATEGORY} tab: {log.get('tabs')}")
        state["tabs"] += 1
        log.setdefault("tabs", []).append(ui.active_panel_category)
        x = ui.x + ui.width - 9
        win.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)
        win.event_simulate(type="LEFTMOUSE", value="PRESS", x=x, y=y)
        win.event_simulate(type="LEFTMOUSE", value="RELEASE", x=x, y=y)
        return 0.2
    if ph == "shot_before":
        log["steps"].append(["sidebar_width", sidebar(area).width,
                             bpy.context.preferences.view.ui_scale])
        shot("before")
        with bpy.context.temp_override(**override):
            res = bpy.ops.anim.average_actions("INVOKE_DEFAULT")
        log["steps"].append(["invoke", sorted(res)])
        if res != {"RUNNING_MODAL"}:
            return done(False, f"invoke gave {res}")
        state["phase"], state["t"] = "running", time.time()
        return 0.3
    if ph == "running":
        run = operators.current_run
        if run is None:
            return done(False, "run ended before Esc")
        ev = run.tracker.last
        if (ev is None or ev.stage != "average" or (ev.step or 0) < 2) and time.time() - state["t"] < 120:
            return 0.2
        log["steps"].append(["progress", ev.step if ev else None, ev.steps if ev else None,
                             run.text(), operators.status_text(run), run.factor])
        shot("during")
        win.event_simulate(type="ESC", value="PRESS")
        win.event_simulate(type="ESC", value="RELEASE")
        state["phase"], state["t"] = "cancelling", time.time()
        return 0.2
    if ph == "cancelling":
        if operators.current_run is not None:
            if time.time() - state["t"] > 120:
                return done(False, "Esc did not cancel")
            return 0.2
        after = H.scene_state()
        log["steps"].append(["cancelled", after == state["before"]])
        if after != state["before"] or s.has_result:
            return done(False, f"cancel left {after}")
        s.iterations, s.tolerance, s.backend = 3, 1e-5, "auto"
        with bpy.context.temp_override(**override):
            res = bpy.ops.anim.average_actions("INVOKE_DEFAULT")
        log["steps"].append(["invoke2", sorted(res)])
        state["phase"], state["t"] = "second", time.time()
        return 0.2
    if ph == "second":
        if operators.current_run is not None:
            if time.time() - state["t"] > 300:
                return done(False, "second run did not finish")
            return 0.2
        new = bpy.context.view_layer.objects.active
        log["steps"].append(["finished", new.name if new else None, s.has_result,
                             s.last_iterations, [t for t, _i in panel.summary_lines(s)]])
        state["phase"] = "shot_after"
        return 1.0
    if ph == "shot_after":
        shot("after")
        new = bpy.context.view_layer.objects.active
        lead = state["before"][0][0]
        ok = new is not None and new.name == lead + "_average" and s.has_result
        return done(ok, "" if ok else "no result after the second run")
    return None

bpy.app.timers.register(tick, first_interval=1.0)
'''


def window_folder(prefix: str, script: str):
    """``(host, inside)``: a fresh folder in the chroot (``inside`` its path there) holding the
    extension sources (``ext/``), ``ui_check.py`` = ``script``, Blender's ``user/`` folder and
    Xvfb's ``fb/``; skips (or fails, AVERAGE_ACTIONS_REQUIRE_CHROOT=1) without the chroot."""
    if not (CHROOT / "usr" / "bin" / "blender").exists():
        from tests.data_paths import require
        require("CHROOT", False, f"no Blender chroot at {CHROOT} (run tools/setup_env.sh chroot)")
    if not (CHROOT / "usr" / "bin" / "xvfb-run").exists():
        pytest.fail(f"xvfb-run missing in {CHROOT} (Debian packages xvfb xauth)")
    inside = f"/tmp/{prefix}-{uuid.uuid4().hex[:10]}"
    host = CHROOT / inside.lstrip("/")
    ext = host / "ext"
    ext.mkdir(parents=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for name in ("__init__.py", "blender_manifest.toml", "addon"):
        p = REPO / name
        (shutil.copytree(p, ext / name, ignore=ignore) if p.is_dir() else shutil.copy2(p, ext / name))
    (host / "ui_check.py").write_text(script)
    (host / "user").mkdir()
    (host / "fb").mkdir()
    return host, inside


def run_window(host, inside, timeout: int):
    """Run ``ui_check.py`` in the chroot's Blender with a window on Xvfb; ``(result, steps)``
    from its ``ui_result.json`` (the test fails with the output when it is missing or not ok)."""
    # mount /proc, /sys, /dev through the wrapper, then run Blender with a window on Xvfb
    subprocess.run(["bash", str(WRAPPER), "-b", "--factory-startup", "--version"],
                   capture_output=True, timeout=120, check=True)
    env = dict(os.environ, AA_WORK=inside, BLENDER_USER_RESOURCES=f"{inside}/user")
    cmd = ["chroot", str(CHROOT), "/usr/bin/xvfb-run", "-a", "-s",
           f"-screen 0 {SCREEN[0]}x{SCREEN[1]}x24 -fbdir {inside}/fb",
           "/usr/bin/blender", "--factory-startup", "--enable-event-simulate",
           "--python-exit-code", "1", "--python", f"{inside}/ui_check.py"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)
    out = proc.stdout + proc.stderr
    assert (host / "ui_result.json").exists(), out[-6000:]
    result = json.loads((host / "ui_result.json").read_text())
    if not result["ok"]:
        pytest.fail(f"{result['msg']}\nsteps: {result['steps']}\n{out[-3000:]}")
    return result, {s[0]: s[1:] for s in result["steps"]}


@pytest.fixture(scope="module")
def work():
    host, inside = window_folder("aa-ui", UI_SCRIPT)
    shutil.copy2(REPO / "tests" / "blender" / "blender_helpers.py", host / "blender_helpers.py")
    (host / "samples").mkdir()
    for f in sorted((REPO / "sample_bvh").glob("take_*.bvh"))[:TAKES]:
        shutil.copy2(f, host / "samples" / f.name)
    yield host, inside
    shutil.rmtree(host, ignore_errors=True)


def test_modal_progress_escape_and_finish(work):
    host, inside = work
    result, steps = run_window(host, inside, timeout=600)
    assert steps["import"] == [["FINISHED"], TAKES]
    assert steps["invoke"] == [["RUNNING_MODAL"]]
    step, steps_total, bar_text, status, factor = steps["progress"]
    assert step >= 2 and bar_text == f"Averaging: round {step} of {steps_total}"
    assert "Esc to cancel" in status and 0.0 < factor < 1.0
    assert steps["cancelled"] == [True]
    name, has_result, rounds, lines = steps["finished"]
    assert has_result and any("\u00b0 (" in t and "e-3)" in t for t in lines), lines
    # the real sidebar at its default width (UI scale 1): what tests/blender measures against
    width, scale = steps["sidebar_width"]
    assert scale == 1.0 and 250 <= width <= 300, width
    # the screenshots are not blank and the sidebar changes between before, during and after
    shots = result["shots"]
    crops = {}
    for k in ("before", "during", "after"):
        screen = read_xwd(host / f"{k}.xwd")
        assert screen.shape[:2] == (SCREEN[1], SCREEN[0])
        win_w, win_h = shots[k]["window"]
        x, y, w, h = shots[k]["sidebar"]
        # Blender's region y counts from the window's bottom; the window fills the screen
        top = win_h - (y + h)
        crops[k] = screen[top:top + h, x:x + w]
        assert screen.std() > 10 and crops[k].std() > 10, (k, screen.std(), crops[k].std())
    keep = os.environ.get("AVERAGE_ACTIONS_KEEP_SHOTS")
    if keep:
        from addon.blender.render.png import write_png
        Path(keep).mkdir(parents=True, exist_ok=True)
        for k in crops:
            write_png(Path(keep) / f"{k}.png", read_xwd(host / f"{k}.xwd"))
    assert crops["before"].shape == crops["after"].shape
    assert np.abs(crops["during"].astype(int) - crops["before"]).mean() > 0.5
    assert np.abs(crops["after"].astype(int) - crops["before"]).mean() > 0.5
    if os.environ.get("AVERAGE_ACTIONS_WRITE_DOCS") == "1":
        from addon.blender.render.png import write_png
        DOC_SHOT.parent.mkdir(exist_ok=True)
        write_png(DOC_SHOT, crops["after"])


def read_xwd(path):
    """``(H, W, 3)`` uint8 RGB of an XWD file of a 24/32-bit TrueColor screen (what Xvfb's
    ``-fbdir`` keeps)."""
    data = Path(path).read_bytes()
    head = struct.unpack(">25I", data[:100])
    header_size, version = head[0], head[1]
    assert version == 7, f"{path}: XWD version {version}"
    width, height, byte_order = head[4], head[5], head[7]
    bits_per_pixel, bytes_per_line, ncolors = head[11], head[12], head[19]
    assert bits_per_pixel == 32, f"{path}: {bits_per_pixel} bits per pixel"
    start = header_size + 12 * ncolors
    px = np.frombuffer(data, dtype=np.uint8, count=height * bytes_per_line, offset=start)
    px = px.reshape(height, bytes_per_line)[:, :width * 4].reshape(height, width, 4)
    # LSB first: B, G, R, X in memory
    return px[..., [2, 1, 0]] if byte_order == 0 else px[..., [1, 2, 3]]
