"""Kick frames, contact sheet and turntable rendered with Workbench at low resolution."""
import math
from pathlib import Path

import numpy as np
import pytest

from tests.pngs import read_png
from render_helpers import figure_mask, ghost_mask, mean_abs_diff


def test_kick_frames_exist_and_show_the_figure(kick_render):
    out, result = kick_render
    kick = result["kick-frames"]
    folder = out / "renders" / "kick_frames"
    assert len(kick["files"]) >= 3
    for f in kick["files"]:
        assert Path(f).parent == folder and Path(f).name.startswith("frame_")
        img = read_png(f)
        assert img.shape[:2] == (120, 160)
        assert img[..., :3].std() > 12, f"{f} looks blank"
        share = figure_mask(img).mean()
        assert 0.01 < share < 0.35, f"{f}: figure covers {share:.1%} of the picture"
        ys, xs = np.nonzero(figure_mask(img))
        # the whole body is in the picture: it does not touch the borders
        assert xs.min() > 0 and xs.max() < 159 and ys.min() > 0 and ys.max() < 119


def test_auto_frames_are_the_peaks(kick_render, scene_blend):
    _, result = kick_render
    kick = result["kick-frames"]
    _, _, n = scene_blend
    picks = kick["picks"]
    assert picks["chosen_by"] == "peaks"
    assert kick["frames"][0] == 1 and kick["frames"][-1] == n
    assert picks["highest_frame"] in kick["frames"]
    assert picks["max_speed_frame"] in kick["frames"]
    assert 1 < picks["rise_frame"] <= picks["highest_frame"] <= picks["return_frame"] < n
    assert "Foot" in picks["effector"] or "Toe" in picks["effector"]


def test_different_kick_frames_differ(kick_render):
    _, result = kick_render
    imgs = [read_png(f) for f in result["kick-frames"]["files"]]
    start, peak = imgs[0], imgs[len(imgs) // 2]
    assert mean_abs_diff(start, peak) > 1.0
    assert np.abs(figure_mask(start).astype(int) - figure_mask(peak)).sum() > 50


def test_contact_sheet_tiles_every_frame_with_its_number(kick_render):
    out, result = kick_render
    kick = result["kick-frames"]
    sheet_path = Path(kick["contact_sheet"])
    assert sheet_path == out / "renders" / "kick_frames" / "contact_sheet.png"
    sheet = read_png(sheet_path)
    n = len(kick["files"])
    cols = n if n <= 4 else (n + 1) // 2 if n <= 8 else 4
    rows = math.ceil(n / cols)
    assert sheet.shape[1] >= cols * 160 and sheet.shape[0] >= rows * 120
    assert sheet.std() > 12
    # each tile carries a dark label box at its top-left corner
    gap, scale = 6, 2
    for k in range(n):
        r, c = divmod(k, cols)
        y, x = gap + r * (120 + gap), gap + c * (160 + gap)
        label = sheet[y + scale:y + scale + 14, x + scale:x + scale + 30]
        assert (label.mean(axis=2) < 60).mean() > 0.3, f"tile {k} has no frame label"
        assert (label.mean(axis=2) > 200).any(), f"tile {k}: label has no text"


def test_turntable_frames_differ_and_the_orbit_closes(turntable_render):
    out, result, step = turntable_render
    tt = result["turntable"]
    files = tt["files"]
    folder = out / "renders" / "turntable"
    assert [Path(f).name for f in files] == [f"turntable_{i:04d}.png" for i in
                                             range(1, len(files) + 1)]
    assert all(Path(f).parent == folder for f in files)
    imgs = [read_png(f) for f in files]
    assert len(imgs) >= 12
    for a, b in zip(imgs, imgs[1:]):
        assert mean_abs_diff(a, b) > 0.3
    cams = np.array(tt["camera_locations"])
    center = np.array(tt["orbit_center"])
    radius = np.linalg.norm((cams - center)[:, :2], axis=1)
    assert np.allclose(radius, radius[0], rtol=1e-4)
    step_chord = np.linalg.norm(cams[1] - cams[0])
    closing = np.linalg.norm(cams[-1] - cams[0])
    assert closing == pytest.approx(step_chord, rel=1e-3)   # one more step closes the circle
    assert closing < 0.35 * radius[0]
    # the orbit turns a full circle: the azimuths cover 360 degrees in even steps
    az = np.unwrap(np.arctan2(cams[:, 1] - center[1], cams[:, 0] - center[0]))
    total = abs(az[-1] - az[0]) * len(cams) / (len(cams) - 1)
    assert total == pytest.approx(2 * math.pi, rel=1e-3)


def test_turntable_shows_average_and_ghosts(turntable_render):
    _, result, _ = turntable_render
    imgs = [read_png(f) for f in result["turntable"]["files"]]
    assert np.mean([figure_mask(i).mean() for i in imgs]) > 0.005
    assert np.mean([ghost_mask(i).mean() for i in imgs]) > 0.002


def test_turntable_movie(turntable_render):
    import bpy
    _, result, _ = turntable_render
    tt = result["turntable"]
    if not bpy.app.build_options.codec_ffmpeg:
        assert tt["mp4"] is None and "FFmpeg" in tt["mp4_error"]
        return
    assert tt["mp4_error"] is None
    mp4 = Path(tt["mp4"])
    assert mp4.name == "turntable.mp4" and mp4.stat().st_size > 1000
    assert b"ftyp" in mp4.read_bytes()[:64]


def test_rendering_again_overwrites_only_its_own_files(scene_blend, tmp_path):
    from addon.blender.render import runner
    blend, names, n = scene_blend
    (tmp_path / "mine.txt").write_text("keep")
    folder = tmp_path / "renders" / "kick_frames"
    folder.mkdir(parents=True)
    (folder / "notes.txt").write_text("keep")
    r1 = runner.render(tmp_path, kinds="kick-frames", frames=[1, 40], resolution=(64, 48),
                    average_obj=names[0], blend_path=blend)
    assert [Path(f).name for f in r1["kick-frames"]["files"]] == ["frame_0001.png",
                                                                 "frame_0040.png"]
    r2 = runner.render(tmp_path, kinds="kick-frames", frames=[1, 60], resolution=(64, 48),
                    average_obj=names[0], blend_path=blend)
    names2 = sorted(p.name for p in folder.iterdir())
    assert names2 == ["contact_sheet.png", "frame_0001.png", "frame_0060.png", "notes.txt"]
    assert (tmp_path / "mine.txt").read_text() == "keep"
    assert {p.name for p in tmp_path.iterdir()} == {"mine.txt", "renders"}
    assert Path(blend).is_file()  # a given .blend is the caller's: kept
    assert r2["blender"]


def test_row_layout_spreads_the_figures(scene_blend, tmp_path):
    from addon.blender.render import runner
    blend, names, n = scene_blend
    res = runner.render(tmp_path, kinds="turntable", resolution=(128, 72), layout="row",
                     average_obj=names[0], take_objs=names[1:], blend_path=blend,
                     frame_step=n, mp4=False)
    img = read_png(res["turntable"]["files"][0])
    fig, ghosts = figure_mask(img), ghost_mask(img)
    assert fig.mean() > 0.003 and ghosts.mean() > 0.003
    xs_fig, xs_ghost = np.nonzero(fig)[1], np.nonzero(ghosts)[1]
    # opaque takes to both sides of the average
    assert xs_ghost.min() < xs_fig.min() and xs_ghost.max() > xs_fig.max()


def test_cycles_cpu_option(scene_blend, tmp_path):
    from addon.blender.render import runner
    blend, names, n = scene_blend
    res = runner.render(tmp_path, kinds="kick-frames", frames=[n // 2], resolution=(80, 60),
                     engine="CYCLES", samples=4, average_obj=names[0], blend_path=blend)
    kick = res["kick-frames"]
    assert kick["engine"] == "CYCLES"
    img = read_png(kick["files"][0])
    assert img.std() > 8 and figure_mask(img).mean() > 0.005


def test_render_saves_the_open_scene_for_the_child(fresh_scene, tmp_path):
    import bpy
    from addon.blender.render import runner
    blend, names, n = fresh_scene
    bpy.data.objects[names[0]].location.x += 0.0  # the open file, as the user has it
    opened = bpy.data.filepath
    res = runner.render(tmp_path, kinds="kick-frames", frames=[2], resolution=(48, 36),
                     average_obj=bpy.data.objects[names[0]])
    assert Path(res["kick-frames"]["files"][0]).is_file()
    assert bpy.data.filepath == opened                      # still the user's file
    assert not (tmp_path / "renders" / ".work" / "scene.blend").exists()   # temp copy gone


def test_missing_object_is_named(scene_blend, tmp_path):
    from addon.blender.render import runner
    from addon.blender.render.runner import RenderError
    blend, names, n = scene_blend
    with pytest.raises(RenderError, match="no armature object named 'Nobody'"):
        runner.render(tmp_path, kinds="kick-frames", frames=[1], resolution=(32, 24),
                   average_obj="Nobody", blend_path=blend)
