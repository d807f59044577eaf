"""A render that cannot happen is a clear RenderError, never a silent empty folder."""
import os
import signal
import time

import pytest

from addon.blender.render import runner
from addon.blender.render.runner import RenderError


def test_unknown_engine_name_is_refused(scene_blend, tmp_path):
    blend, names, _ = scene_blend
    with pytest.raises(RenderError, match="unknown render engine 'FOO'"):
        runner.render(tmp_path, kinds="kick-frames", engine="FOO", average_obj=names[0],
                   blend_path=blend)


def test_engine_that_cannot_start_fails_with_its_name_and_stderr(scene_blend, tmp_path):
    blend, names, _ = scene_blend
    with pytest.raises(RenderError) as err:
        runner.render(tmp_path, kinds="kick-frames", engine="BLENDER_NOPE", frames=[1],
                   resolution=(32, 24), average_obj=names[0], blend_path=blend)
    msg = str(err.value)
    assert "engine BLENDER_NOPE" in msg and "exited with code" in msg
    assert "BLENDER_NOPE" in err.value.stderr_tail
    assert err.value.returncode not in (0, None)
    assert not list((tmp_path / "renders" / "kick_frames").glob("*.png"))


def test_killed_child_is_reported(scene_blend, tmp_path):
    blend, names, _ = scene_blend
    child = runner.start_render(tmp_path, kinds="turntable", engine="WORKBENCH",
                             resolution=(32, 24), average_obj=names[0], blend_path=blend)
    time.sleep(1.0)
    os.kill(child.proc.pid, signal.SIGKILL)
    with pytest.raises(RenderError, match="killed by SIGKILL") as err:
        child.wait()
    assert "engine WORKBENCH" in str(err.value)


def test_cancel_stops_the_child(scene_blend, tmp_path):
    blend, names, _ = scene_blend
    child = runner.start_render(tmp_path, kinds="turntable", resolution=(32, 24),
                             average_obj=names[0], blend_path=blend)
    child.cancel()
    assert child.proc.poll() is not None
    with pytest.raises(runner.RenderCancelled):
        child.result()


def test_missing_blend_file(tmp_path):
    with pytest.raises(RenderError, match="no such .blend"):
        runner.ChildRender(tmp_path / "nope.blend", tmp_path, {"kinds": ["kick-frames"]}).start()


def test_bad_options(scene_blend, tmp_path):
    blend, names, _ = scene_blend
    with pytest.raises(RenderError, match="kind"):
        runner.render(tmp_path, kinds="poster", average_obj=names[0], blend_path=blend)
    with pytest.raises(RenderError, match="layout"):
        runner.render(tmp_path, layout="grid", average_obj=names[0], blend_path=blend)
    with pytest.raises(RenderError, match="framing must be one of auto, follow, path, fixed"):
        runner.render(tmp_path, framing="orbit", average_obj=names[0], blend_path=blend)
    with pytest.raises(RenderError, match="average"):
        runner.render(tmp_path, blend_path=blend)


def test_frames_outside_the_motion(scene_blend, tmp_path):
    blend, names, n = scene_blend
    with pytest.raises(RenderError, match="outside"):
        runner.render(tmp_path, kinds="kick-frames", frames=[n + 50], resolution=(32, 24),
                   average_obj=names[0], blend_path=blend)
