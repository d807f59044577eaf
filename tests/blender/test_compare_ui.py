"""Compare Take in the sidebar: new takes held against an averaged armature.

``sample_bvh`` takes 0-8 are averaged once per module (the batch-free path: every file built
with ``build_armature.armature_from_bvh``, then the Average Actions button) and the file is
saved; every test opens that file again, so each one also checks that the reference survives
saving and reloading. Take 9 is compared as it is (no bone leaves the normal range) and with one
bone turned by 22 degrees over 40-60 % of its motion (that bone is flagged first, and its
deviation curve on the compared copy is above the threshold there).
"""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.data_paths import import_or_require  # noqa: E402

bpy = import_or_require("bpy", "BPY")

import blender_helpers as H  # noqa: E402
from addon.blender import (action_compat, compare_ui, panel, reference_store,  # noqa: E402
                           report_ui, run)
from addon.core.bvh import read_bvh  # noqa: E402
from addon.core.options import CompareOptions, settings_of  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
SAMPLES = REPO / "sample_bvh"
BONE = "LeftForearm"  # the arms stay in guard: a quiet bone, its takes agree closely
TURN_DEG = 22.0
START, END = 0.40, 0.60  # of the take's frames


def _sample(k):
    path = SAMPLES / f"take_{k:02d}.bvh"
    if not path.is_file():
        pytest.fail(f"{path} is missing (run sample_bvh/generate.py)")
    return path


def _build(data, name):
    from addon.blender.build_armature import armature_from_bvh
    return armature_from_bvh(data, name)


def injected(data, bone=BONE, degrees=TURN_DEG):
    """``data`` with ``bone`` turned by ``degrees`` about its first rotation channel over
    START-END of the frames (short cosine ramps inside the stretch), and the stretch."""
    out = read_bvh(data.path)
    n = out.n_frames
    f0, f1 = int(round(START * n)), int(round(END * n))
    ramp = 4
    w = np.zeros(n)
    w[f0:f1 + 1] = 1.0
    up = 0.5 - 0.5 * np.cos(np.linspace(0, np.pi, ramp + 2)[1:-1])
    w[f0:f0 + ramp] = up
    w[f1 - ramp + 1:f1 + 1] = up[::-1]
    cols = out.channel_columns(bone)
    chans = out.joints[out.joint_index(bone)].channels
    col = cols.start + next(i for i, c in enumerate(chans) if c.lower().endswith("rotation"))
    out.motion[:, col] += degrees * w
    return out, (f0 + ramp, f1 - ramp)


@pytest.fixture(scope="module")
def averaged(registered, tmp_path_factory):
    """The file with takes 0-8 and their average, saved; ``(blend path, average name, input
    hash, report folder)``."""
    folder = tmp_path_factory.mktemp("compare")
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = 100, 1.0
    objs = [_build(read_bvh(_sample(k)), f"take_{k:02d}") for k in range(9)]
    H.select(objs, active=objs[0])
    scene.average_actions.report_dir = str(folder / "reports")
    assert bpy.ops.anim.average_actions() == {"FINISHED"}
    avg = bpy.context.view_layer.objects.active
    assert run.is_result(avg)
    ref = reference_store.load(avg)
    blend = folder / "averaged.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    snapshot = {k: np.array(getattr(ref, k)) for k in (
        "average", "spread_mean_deg", "spread_std_deg", "spread_mean_bone_deg", "take_time_s",
        "joint_positions", "parents", "offsets")}
    return dict(blend=blend, average=avg.name, hash=H.fcurves_hash(objs + [avg]),
                takes=[o.name for o in objs], reports=folder / "reports", snapshot=snapshot,
                size=len(avg[reference_store.PROP]), bones=list(ref.bone_names))


def _reopen(averaged):
    bpy.ops.wm.open_mainfile(filepath=str(averaged["blend"]))
    return bpy.data.objects[averaged["average"]]


def _compare(avg, takes):
    H.select(list(takes) + [avg], active=avg)
    return bpy.ops.anim.average_actions_compare()


def _poll_message(op):
    with pytest.raises(RuntimeError) as err:
        op()
    return str(err.value)


def _inputs_hash(averaged):
    return H.fcurves_hash([bpy.data.objects[n] for n in averaged["takes"] + [averaged["average"]]])


# ---------------------------------------------------------------------------------------------

def test_the_reference_survives_saving_and_reloading(averaged):
    avg = _reopen(averaged)
    ref = reference_store.load(avg)
    assert ref.bone_names == averaged["bones"] and ref.n_takes == 9
    for key, value in averaged["snapshot"].items():
        np.testing.assert_array_equal(np.array(getattr(ref, key)), value, err_msg=key)
    assert ref.fps == pytest.approx(100.0)
    # a skeleton for the kick phases: the BVH hierarchy, root first
    assert ref.parents[0] == -1 and ref.joint_positions.shape == ref.average.shape[:2] + (3,)
    # a megabyte or so (base64 of the compressed reference.npz), hidden from Custom Properties
    assert 100_000 < averaged["size"] < 4_000_000, averaged["size"]
    assert "average_actions_reference" in bpy.types.Object.bl_rna.properties.keys()


def test_an_injected_error_is_flagged_first_and_its_curve_is_above_the_threshold(averaged):
    avg = _reopen(averaged)
    data, (f0, f1) = injected(read_bvh(_sample(9)))
    take = _build(data, "take_09")
    before = H.fcurves_hash([take])
    s = bpy.context.scene.average_actions_compare
    assert _compare(avg, [take]) == {"FINISHED"}
    copy = bpy.data.objects["take_09_compare"]
    info = json.loads(copy[compare_ui.COMPARE_TAG])
    assert info["flagged"] and info["flagged"][0] == BONE, info["flagged"]
    assert s.last_flagged.split(", ")[0] == BONE and s.last_take == "take_09"
    page = Path(s.last_comparison)
    assert page.is_file() and page.name == "compare.html"
    assert page.parent.name == f"take_09_vs_{avg.name}" and (page.parent / "compare.json").is_file()
    doc = json.loads((page.parent / "compare.json").read_text())
    assert doc["flagged_bones"][0] == BONE

    # the copy plays in step with the average: its keys are on the average's frames
    avg_range = action_compat.active_action(avg).frame_range[:]
    copy_action = action_compat.active_action(copy)
    assert copy_action is not action_compat.active_action(take)
    assert tuple(copy_action.frame_range) == pytest.approx(avg_range)
    curves = action_compat.fcurve_map(copy)
    dev = curves[(f'["dev_{BONE}"]', 0)]
    deg = curves[(f'["deg_{BONE}"]', 0)]
    assert len(dev.keyframe_points) == int(avg_range[1] - avg_range[0]) + 1
    # the average frames the injected stretch is aligned to (compare.json: the take's time at
    # every average frame; the BVH's frame k is the take's k-th frame)
    frames = np.arange(avg_range[0], avg_range[1] + 1)
    shown = np.array(doc["per_frame"]["take_time_s"]) * 100.0
    assert len(shown) == len(frames)
    inside = frames[(shown >= f0 + 3) & (shown <= f1 - 3)]
    assert len(inside) > 10, (f0, f1, shown[:5])
    spreads = np.array([dev.evaluate(float(f)) for f in inside])
    degrees = np.array([deg.evaluate(float(f)) for f in inside])
    assert np.all(spreads > s.threshold_spreads), spreads
    assert np.all(degrees > s.threshold_deg), degrees
    outside = frames[(shown < f0 - 10) | (shown > f1 + 10)]
    assert np.median([dev.evaluate(float(f)) for f in outside]) < s.threshold_spreads
    assert copy[compare_ui.THRESHOLD_PROP] == pytest.approx(s.threshold_spreads)
    line = curves[(f'["{compare_ui.THRESHOLD_PROP}"]', 0)]
    assert line.evaluate(float(inside[0])) == pytest.approx(s.threshold_spreads)
    # every bone has both curves
    assert {k for k, _i in curves if k.startswith('["dev_') or k.startswith('["deg_')} == (
        {f'["dev_{b}"]' for b in averaged["bones"]} | {f'["deg_{b}"]' for b in averaged["bones"]}
        | {f'["{compare_ui.THRESHOLD_PROP}"]'})
    # the flagged bone has its own colour, apart from the average's
    assert copy.pose.bones[BONE].color.palette == compare_ui.FLAGGED_PALETTE
    assert compare_ui.FLAGGED_PALETTE != avg.data.bones[BONE].color.palette
    assert copy.data is not take.data
    # the inputs did not change; the copy stands at the average
    assert H.fcurves_hash([take]) == before
    assert _inputs_hash(averaged) == averaged["hash"]
    assert np.allclose(np.array(copy.matrix_world), np.array(avg.matrix_world))


def test_the_unmodified_take_gives_no_flags(averaged):
    avg = _reopen(averaged)
    take = _build(read_bvh(_sample(9)), "take_09")
    assert _compare(avg, [take]) == {"FINISHED"}
    s = bpy.context.scene.average_actions_compare
    assert s.last_take == "take_09" and s.last_flagged == ""
    copy = bpy.data.objects["take_09_compare"]
    assert json.loads(copy[compare_ui.COMPARE_TAG])["flagged"] == []
    assert all(pb.color.palette == "DEFAULT" for pb in copy.pose.bones)
    lines = [t for t, _i in panel.result_lines(s)]
    assert lines == ["take_09", "No bone out of range"]
    assert _inputs_hash(averaged) == averaged["hash"]


def test_several_takes_each_get_a_copy_and_a_page(averaged):
    avg = _reopen(averaged)
    a = _build(read_bvh(_sample(9)), "take_09")
    b = _build(injected(read_bvh(_sample(9)))[0], "take_09_turned")
    assert _compare(avg, [a, b]) == {"FINISHED"}
    for name in ("take_09", "take_09_turned"):
        assert (averaged["reports"] / f"{name}_vs_{avg.name}" / "compare.html").is_file()
        assert f"{name}_compare" in bpy.data.objects
    # the copies and the average stay selected (the Graph Editor shows them), the average active
    assert bpy.context.view_layer.objects.active == avg
    assert {o.name for o in bpy.context.selected_objects} == {avg.name, "take_09_compare",
                                                              "take_09_turned_compare"}
    # the copies are never taken as takes again, neither by Compare Take nor by Average Actions
    assert "Select one or more takes" in _poll_message(bpy.ops.anim.average_actions_compare)
    from addon.blender import run
    assert run.selected_armatures(bpy.context) == []


def test_polls_say_why(averaged):
    avg = _reopen(averaged)
    take = _build(read_bvh(_sample(9)), "take_09")
    H.select([take], active=take)
    assert "Select the average" in _poll_message(bpy.ops.anim.average_actions_compare)
    assert compare_ui.problem(bpy.context)[0] == compare_ui.HINT_AVERAGE
    H.select([avg], active=avg)
    assert "Select one or more takes" in _poll_message(bpy.ops.anim.average_actions_compare)
    assert compare_ui.problem(bpy.context)[0] == compare_ui.HINT_TAKE
    H.select([take, avg], active=avg)
    bpy.ops.object.mode_set(mode="POSE")
    assert "Object Mode" in _poll_message(bpy.ops.anim.average_actions_compare)
    bpy.ops.object.mode_set(mode="OBJECT")
    other = avg.copy()
    bpy.context.scene.collection.objects.link(other)
    del other[reference_store.PROP]
    H.select([take, avg, other], active=take)
    assert "Several averages" in _poll_message(bpy.ops.anim.average_actions_compare)
    H.select([take, other], active=other)
    msg = _poll_message(bpy.ops.anim.average_actions_compare)
    assert f"{other.name} has no reference: make it with Average Actions" in msg
    with pytest.raises(reference_store.ReferenceMissing, match=f"^{other.name} has no reference"):
        reference_store.load(other)
    assert "No comparison yet" in _poll_message(bpy.ops.anim.average_actions_open_comparison)
    assert _inputs_hash(averaged) == averaged["hash"]


def test_bad_input_is_one_line_and_changes_nothing(averaged):
    avg = _reopen(averaged)
    take = _build(read_bvh(_sample(9)), "take_09")
    bpy.context.view_layer.objects.active = take
    bpy.ops.object.mode_set(mode="EDIT")
    eb = take.data.edit_bones
    eb.remove(eb["RightHand"])
    bpy.ops.object.mode_set(mode="OBJECT")
    before = H.scene_state()
    with pytest.raises(RuntimeError) as err:
        _compare(avg, [take])
    lines = [ln for ln in str(err.value).splitlines() if ln.strip()]
    assert len(lines) == 1 and "'take_09' lacks 'RightHand'" in lines[0], lines
    assert H.scene_state() == before
    # a damaged reference: one line, nothing made
    take2 = _build(read_bvh(_sample(9)), "take_09b")
    avg[reference_store.PROP] = "not a reference"
    before = H.scene_state()
    with pytest.raises(RuntimeError, match="its reference is damaged"):
        _compare(avg, [take2])
    assert H.scene_state() == before
    assert _inputs_hash(averaged) == averaged["hash"]


def test_open_comparison_says_what_really_happened(averaged, monkeypatch):
    avg = _reopen(averaged)
    take = _build(read_bvh(_sample(9)), "take_09")
    assert _compare(avg, [take]) == {"FINISHED"}
    page = Path(bpy.context.scene.average_actions_compare.last_comparison)
    monkeypatch.setattr(report_ui, "browser_available", lambda: False)
    with pytest.raises(RuntimeError, match="No web browser"):
        bpy.ops.anim.average_actions_open_comparison()
    called = []
    monkeypatch.setattr(report_ui, "open_url", lambda url: called.append(url) or True)
    assert bpy.ops.anim.average_actions_open_comparison() == {"FINISHED"}
    assert called == [page.resolve().as_uri()]


def test_the_compare_panel_menu_and_settings(averaged):
    from test_panel_ui import FakeLayout, Widget, draw_all, lay_out, overflows, CONTENT
    avg = _reopen(averaged)
    assert panel.VIEW3D_PT_average_actions_compare.bl_parent_id == panel.PANEL_ID
    assert hasattr(bpy.types, panel.VIEW3D_PT_average_actions_compare.bl_idname)
    bad = []
    drawn = draw_all(bpy.context)[panel.VIEW3D_PT_average_actions_compare.bl_idname]
    assert any(w.idname == compare_ui.ANIM_OT_average_actions_compare.bl_idname for w in drawn)
    bad += overflows(drawn)
    take = _build(injected(read_bvh(_sample(9)))[0], "mawashi_geri_take_09")
    H.select([take], active=take)
    texts = [w.text for w in draw_all(bpy.context)[panel.VIEW3D_PT_average_actions_compare.bl_idname]]
    assert compare_ui.HINT_AVERAGE in texts
    assert _compare(avg, [take]) == {"FINISHED"}
    s = bpy.context.scene.average_actions_compare
    s.last_flagged = "RightForearm, LeftShoulder, RightShoulder, LeftForearm, SpineMid, Chest"
    drawn = draw_all(bpy.context)[panel.VIEW3D_PT_average_actions_compare.bl_idname]
    assert any(w.idname == compare_ui.ANIM_OT_average_actions_open_comparison.bl_idname for w in drawn)
    bad += overflows(drawn)
    for text in (compare_ui.HINT_MODE, compare_ui.HINT_AVERAGE, compare_ui.HINT_ONE_AVERAGE,
                 compare_ui.HINT_TAKE, compare_ui.HINT_NO_REFERENCE):
        w = Widget("label", text, "INFO")
        w.width = CONTENT
        bad += overflows([w])
    for name, (st, _d, _k) in settings_of(CompareOptions).items():
        w = Widget("prop", st.label, "NONE", split=True, values=tuple(c[1] for c in st.choices))
        w.width = CONTENT
        bad += overflows([w])
    assert not bad, f"wider than the sidebar (text, px, room): {bad}"
    # the settings are the core's
    assert s.to_options() == CompareOptions().validated()
    rna = type(s).bl_rna.properties
    for name, (st, default, _k) in settings_of(CompareOptions).items():
        assert rna[name].name == st.label
        if st.choices:
            assert rna[name].default == default
        else:
            assert rna[name].default == pytest.approx(default)
    # Object > Animation lists Compare Take (so F3 finds it)

    class Fake:
        layout = FakeLayout()
    panel.draw_object_animation(Fake, bpy.context)
    ids = {w.idname for w in lay_out(Fake.layout, 300)}
    assert compare_ui.ANIM_OT_average_actions_compare.bl_idname in ids


UNDO_SCRIPT = r"""
import sys
sys.path[:0] = [sys.argv[1], sys.argv[2]]
import bpy
import blender_helpers as H
from addon.blender import registration
registration.register()
bpy.ops.wm.read_homefile(use_empty=True)
win = bpy.context.window_manager.windows[0]
objs = []
for k, n in enumerate(("TakeA", "TakeB", "TakeC", "TakeD")):
    o = H.make_armature(n, rotation_mode="XYZ")
    H.key_take(o, H.smooth_motion(30 + 2 * k, len(H.BONES), seed=1, amplitude=0.6 + 0.01 * k), name="Act" + n)
    objs.append(o)
H.select(objs[:3])
bpy.context.scene.average_actions.report_dir = sys.argv[3]
with bpy.context.temp_override(window=win, screen=win.screen):
    assert bpy.ops.anim.average_actions("EXEC_DEFAULT", True) == {"FINISHED"}
    avg = bpy.context.view_layer.objects.active
    avg_name = avg.name
    H.select([objs[3], avg], active=avg)
    bpy.ops.ed.undo_push(message="Averaged")
    before_state, before_hash = H.scene_state(), H.fcurves_hash(objs + [avg])
    assert bpy.ops.anim.average_actions_compare("EXEC_DEFAULT", True) == {"FINISHED"}
    after = H.scene_state()
    assert "TakeD_compare" in after[0] and after != before_state, after
    assert bpy.ops.ed.undo() == {"FINISHED"}
    assert H.scene_state() == before_state, H.scene_state()
    objs = [bpy.data.objects[o] for o in ("TakeA", "TakeB", "TakeC", "TakeD")]
    avg = bpy.data.objects[avg_name]
    assert H.fcurves_hash(objs + [avg]) == before_hash
    assert bpy.ops.ed.redo() == {"FINISHED"}
    assert H.scene_state() == after, H.scene_state()
print("UNDO-OK", flush=True)
import os
os._exit(0)
"""


def test_undo_removes_what_compare_made(tmp_path):
    """In a fresh process (``ed.undo`` needs the window and a clean undo history)."""
    script = tmp_path / "undo_compare.py"
    script.write_text(UNDO_SCRIPT)
    here = Path(__file__).parent
    proc = subprocess.run([sys.executable, str(script), str(here.parents[1]), str(here),
                           str(tmp_path / "reports")], capture_output=True, text=True, timeout=300)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0 and "UNDO-OK" in proc.stdout, out[-4000:]
