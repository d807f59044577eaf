"""Fixtures for the render tests (PyPI bpy 5.x): one BVH scene saved to a .blend per session,
and the kick frames / turntable rendered from it once, at low resolution with Workbench.

Without ``bpy`` the tests that need it skip (fail with AVERAGE_ACTIONS_REQUIRE_BPY=1).
"""
import os
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

try:
    import bpy  # noqa: F401
except ImportError:
    bpy = None

RES = (160, 120)


@pytest.fixture(scope="session")
def need_bpy():
    if bpy is None:
        if os.environ.get("AVERAGE_ACTIONS_REQUIRE_BPY"):
            pytest.fail("bpy is required here (AVERAGE_ACTIONS_REQUIRE_BPY=1)")
        pytest.skip("needs the bpy module")
    return bpy


@pytest.fixture(scope="session")
def scene_blend(need_bpy, tmp_path_factory):
    """A .blend with three imported takes; ``(path, [armature names], average length)``."""
    import render_scenes as scenes
    tmp = tmp_path_factory.mktemp("render_scene")
    files = scenes.fixed_copies(scenes.sample_files(3), tmp / "bvh")
    objs = scenes.import_takes(files)
    names = [o.name for o in objs]
    f0, f1 = objs[0].animation_data.action.frame_range
    blend = scenes.save(tmp / "scene.blend")
    return blend, names, int(f1 - f0 + 1)


@pytest.fixture
def fresh_scene(scene_blend):
    """The test scene opened in this process (for in-process checks)."""
    bpy.ops.wm.open_mainfile(filepath=str(scene_blend[0]))
    return scene_blend


@pytest.fixture(scope="session")
def kick_render(scene_blend, tmp_path_factory):
    from addon.blender.render import runner
    blend, names, n = scene_blend
    out = tmp_path_factory.mktemp("kick_out")
    result = runner.render(out, kinds=("kick-frames",), resolution=RES, engine="WORKBENCH",
                        average_obj=names[0], take_objs=names[1:], blend_path=blend)
    return out, result


@pytest.fixture(scope="session")
def turntable_render(scene_blend, tmp_path_factory):
    import render_scenes as scenes
    from addon.blender.render import runner
    blend, names, n = scene_blend
    out = tmp_path_factory.mktemp("turntable_out")
    step = max(1, n // 20)
    paths = [scenes.identity_path(n), scenes.uniform_path(n, n)]
    result = runner.render(out, kinds=("turntable",), resolution=(96, 72), engine="WORKBENCH",
                        average_obj=names[0], take_objs=names[1:], paths=paths,
                        blend_path=blend, frame_step=step)
    return out, result, step


WALKS = ("walker_30fps", "skeleton_100_joints_60fps")


@pytest.fixture(scope="session", params=WALKS)
def walk_render(request, need_bpy, tmp_path_factory):
    """Two takes of a walk fixture (the first one as the average), kick frames and a
    turntable of 6 or 7 frames rendered once at 160x120: ``(set name, fps, result)``."""
    import render_scenes as scenes
    from addon.blender.render import runner
    tmp = tmp_path_factory.mktemp(request.param)
    files = scenes.walk_files(request.param, tmp / "bvh", n=2)
    objs = scenes.import_takes(files, scene_fps=True)
    f0, f1 = objs[0].animation_data.action.frame_range
    blend = scenes.save(tmp / "scene.blend")
    fps = bpy.context.scene.render.fps / bpy.context.scene.render.fps_base
    result = runner.render(tmp, kinds=("kick-frames", "turntable"), resolution=RES,
                        average_obj=objs[0].name, take_objs=[objs[1].name], blend_path=blend,
                        frame_step=max(1, int(f1 - f0 + 1) // 6), mp4=False)
    return request.param, fps, result
