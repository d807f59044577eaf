"""The takes and the average are drawn in the real window (Blender 4.3.2 in the chroot, on Xvfb):
Import Takes... of four centimetre takes (the 100-joint 60 fps set with a T-pose first frame)
scales them, sets the scene's rate and frames them in the view; one take's checkbox leaves it
out; the button's run bakes the average beside them. The screen areas where the takes and the
average project are not the empty viewport's. ``AVERAGE_ACTIONS_WRITE_DOCS=1`` writes the
window after the run to ``docs/panel.png`` (takes and average in view, the trim warning, the
excluded take's row).
"""
import os
import shutil

import numpy as np
import pytest

from tests.fixtures import realdata
from tests.system.test_real_blender_ui import REPO, read_xwd, run_window, window_folder

UI_SCRIPT = r'''
import json, os, sys, time
import bpy
from bpy_extras.view3d_utils import location_3d_to_region_2d
sys.path[:0] = [os.environ["AA_WORK"]]
import ext
ext.register()
from ext.addon.blender import operators, panel

WORK = os.environ["AA_WORK"]
log = {"steps": [], "shots": {}}
state = {"phase": "empty", "tabs": 0}

def done(ok, msg=""):
    log["ok"], log["msg"] = ok, msg
    with open(os.path.join(WORK, "ui_result.json"), "w") as fh:
        json.dump(log, fh)
    bpy.ops.wm.quit_blender()

def ctx():
    win = bpy.context.window_manager.windows[0]
    area = next(a for a in win.screen.areas if a.type == "VIEW_3D")
    region = next(r for r in area.regions if r.type == "WINDOW")
    return win, area, region, dict(window=win, screen=win.screen, area=area, region=region)

def boxes(names):
    """Screen boxes [x0, y0, x1, y1] (from the window's top left) of the armatures' bones."""
    win, area, region, _ = ctx()
    rv3d = area.spaces.active.region_3d
    bpy.context.view_layer.update()
    out = {}
    for n in names:
        obj = bpy.data.objects[n]
        pts = []
        for pb in obj.pose.bones:
            for v in (pb.head, pb.tail):
                p = location_3d_to_region_2d(region, rv3d, obj.matrix_world @ v)
                if p is not None:
                    pts.append((region.x + p.x, win.height - (region.y + p.y)))
        xs, ys = [p[0] for p in pts], [p[1] for p in pts]
        out[n] = [min(xs), min(ys), max(xs), max(ys)] if pts else None
    log["region"] = [region.x, win.height - region.y - region.height, region.width, region.height]
    return out

def shot(name, names=()):
    shutil_copy = __import__("shutil").copyfile
    shutil_copy(os.path.join(WORK, "fb", "Xvfb_screen0"), os.path.join(WORK, name + ".xwd"))
    log["shots"][name] = boxes(names)

def tick():
    try:
        return _tick()
    except Exception:
        import traceback
        done(False, traceback.format_exc())
        return None

def _tick():
    win, area, region, override = ctx()
    ph = state["phase"]
    if ph == "empty":
        for o in list(bpy.data.objects):
            bpy.data.objects.remove(o)
        area.spaces.active.show_region_ui = True
        state["phase"] = "shot_empty"
        return 1.0
    if ph == "shot_empty":
        shot("empty")
        names = sorted(os.listdir(os.path.join(WORK, "samples")))
        with bpy.context.temp_override(**override):
            res = bpy.ops.anim.average_actions_import_takes(
                directory=os.path.join(WORK, "samples"), files=[{"name": n} for n in names])
        takes = sorted(o.name for o in bpy.data.objects if o.type == "ARMATURE")
        sc = bpy.context.scene
        log["steps"].append(["import", sorted(res), takes, sc.render.fps / sc.render.fps_base,
                             [bpy.data.objects[n].scale[0] for n in takes]])
        bpy.data.objects[takes[-1]].average_actions_use = False  # its row's checkbox: left out
        state["takes"] = takes
        state["phase"] = "tab"
        return 1.0
    if ph == "tab":
        ui = next(r for r in area.regions if r.type == "UI")
        if ui.active_panel_category == panel.CATEGORY:
            state["phase"] = "shot_imported"
            return 1.0
        y = ui.y + ui.height - 10 - 12 * state["tabs"]
        if y < ui.y + 20:
            return done(False, "the sidebar never showed the Average tab")
        state["tabs"] += 1
        x = ui.x + ui.width - 9
        win.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)
        win.event_simulate(type="LEFTMOUSE", value="PRESS", x=x, y=y)
        win.event_simulate(type="LEFTMOUSE", value="RELEASE", x=x, y=y)
        return 0.2
    if ph == "shot_imported":
        shot("imported", state["takes"])
        s = bpy.context.scene.average_actions
        s.iterations, s.backend = 3, "numpy"  # no compile step in the chroot
        with bpy.context.temp_override(**override):
            res = bpy.ops.anim.average_actions("INVOKE_DEFAULT")
        log["steps"].append(["invoke", sorted(res)])
        state["phase"], state["t"] = "running", time.time()
        return 0.5
    if ph == "running":
        if operators.current_run is not None:
            return 0.3 if time.time() - state["t"] < 300 else done(False, "the run did not finish")
        s = bpy.context.scene.average_actions
        avg = bpy.data.objects.get(s.last_object)
        if avg is None:
            return done(False, "no average after the run")
        state["avg"] = avg.name
        log["steps"].append(["finished", avg.name, s.last_takes, s.last_warning,
                             [t for t, _i in panel.summary_lines(s)]])
        bpy.context.scene.frame_set(40)  # every take and the average walking
        with bpy.context.temp_override(**override):
            bpy.ops.view3d.view_selected()
        state["phase"] = "shot_after"
        return 4.0  # the sidebar's panels settle (they slide into place)
    if ph == "shot_after":
        shot("after", state["takes"] + [state["avg"]])
        return done(True)
    return None

bpy.app.timers.register(tick, first_interval=1.0)
'''


@pytest.fixture(scope="module")
def work():
    host, inside = window_folder("aa-view", UI_SCRIPT)
    realdata.skeleton_100_joints_60fps(host / "samples", n=4)
    yield host, inside
    shutil.rmtree(host, ignore_errors=True)


def _crop(screen, box, pad=4):
    x0, y0, x1, y1 = (int(round(v)) for v in box)
    h, w = screen.shape[:2]
    return screen[max(0, y0 - pad):min(h, y1 + pad), max(0, x0 - pad):min(w, x1 + pad)]


def test_takes_and_average_are_drawn_in_the_view(work):
    host, inside = work
    result, steps = run_window(host, inside, timeout=900)
    res, takes, fps, scales = steps["import"]
    assert res == ["FINISHED"] and len(takes) == 4
    assert fps == pytest.approx(60.0, rel=1e-3) and scales == pytest.approx([0.01] * 4)
    _name, n_takes, warning, _lines = steps["finished"]
    assert n_takes == 3 and "trimmed" in warning  # the left-out take is not averaged
    rx, ry, rw, rh = result["region"]
    empty = read_xwd(host / "empty.xwd")
    for shot in ("imported", "after"):
        screen = read_xwd(host / f"{shot}.xwd")
        for name, box in result["shots"][shot].items():
            assert box is not None, (shot, name)
            # inside the viewport, at least a few pixels tall, and not the empty viewport there
            assert rx <= box[0] and box[2] <= rx + rw and ry <= box[1] and box[3] <= ry + rh, (shot, name, box)
            assert box[3] - box[1] >= 20, (shot, name, box)
            diff = np.abs(_crop(screen, box).astype(int) - _crop(empty, box)).max(axis=-1)
            assert (diff > 30).mean() > 0.01, (shot, name, float((diff > 30).mean()))
    # the average (its own bone colour, drawn in front) changed the screen where it stands
    avg = steps["finished"][0]
    box = result["shots"]["after"][avg]
    diff = np.abs(_crop(read_xwd(host / "after.xwd"), box).astype(int)
                  - _crop(read_xwd(host / "imported.xwd"), box)).max(axis=-1)
    assert (diff > 30).mean() > 0.01, float((diff > 30).mean())
    if os.environ.get("AVERAGE_ACTIONS_WRITE_DOCS") == "1":
        from addon.blender.render.png import write_png
        write_png(REPO / "docs" / "panel.png", read_xwd(host / "after.xwd"))
