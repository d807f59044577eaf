"""The "Render Kick Frames" / "Render Turntable" operators, run synchronously (background)."""
from pathlib import Path

import pytest


@pytest.fixture(scope="module")
def registered(need_bpy):
    import bpy
    from addon.blender import registration
    was = hasattr(bpy.types.Scene, "average_actions_render")
    registration.register()   # registers the render operators through the optional hook
    yield
    if not was:  # a bpy 4.5 process with operators still registered hangs at exit
        registration.unregister()


def test_operators_are_registered_and_hooked_into_the_panel(registered):
    import bpy
    from addon.blender import panel
    from addon.blender.render import operators
    assert hasattr(bpy.types.Scene, "average_actions_render")
    assert hasattr(bpy.ops.render, "average_actions_kick_frames")
    assert hasattr(bpy.ops.render, "average_actions_turntable")
    assert panel.VIEW3D_PT_average_actions_render.bl_parent_id == panel.PANEL_ID


def test_kick_frames_operator_in_background(registered, fresh_scene, tmp_path):
    import bpy
    from addon.core.options import parse_frames
    from addon.blender import reference_store
    from addon.blender.render import operators
    _, names, n = fresh_scene
    avg = bpy.data.objects[names[0]]
    reference_store.remember_result(avg, [names[1]], paths=None)
    for o in bpy.context.view_layer.objects:
        o.select_set(False)
    bpy.context.view_layer.objects.active = avg
    s = bpy.context.scene.average_actions_render
    s.output_dir = str(tmp_path)
    s.width, s.height = 64, 48
    s.frames = "1, 30-31"
    assert parse_frames(s.frames) == [1, 30, 31]
    assert bpy.ops.render.average_actions_kick_frames() == {"FINISHED"}
    folder = tmp_path / "renders" / "kick_frames"
    assert sorted(p.name for p in folder.glob("*.png")) == [
        "contact_sheet.png", "frame_0001.png", "frame_0030.png", "frame_0031.png"]
    assert Path(s.last_output) == folder
    opts = operators.options_for(s, "kick-frames", bpy.context)
    assert opts["average_obj"] == avg and [t.name for t in opts["take_objs"]] == [names[1]]


def test_operator_reports_a_failure(registered, fresh_scene, tmp_path):
    import bpy
    from addon.blender import reference_store
    _, names, n = fresh_scene
    reference_store.remember_result(bpy.data.objects[names[0]], [names[1]])  # the buttons need an average
    bpy.context.view_layer.objects.active = bpy.data.objects[names[0]]
    s = bpy.context.scene.average_actions_render
    s.output_dir = str(tmp_path)
    s.width, s.height = 32, 24
    s.frames = str(n + 100)
    with pytest.raises(RuntimeError, match="outside"):
        bpy.ops.render.average_actions_kick_frames()
