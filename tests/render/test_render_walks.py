"""Renders of walks: the figure in frame (follow framing), only the body, frames worth seeing;
and the rules behind them (framing, which bones are the body, which frames) on arrays."""
import numpy as np
import pytest

from addon.blender.render import body, frame_rules, framing, png
from render_helpers import component_sizes, figure_mask, height_share, pixels


# --- rendered (Workbench, in the child Blender) ----------------------------------------------

def test_walk_figure_stands_half_the_picture_in_every_still_and_turntable_frame(walk_render):
    name, _, result = walk_render
    for kind in ("kick-frames", "turntable"):
        assert result[kind]["framing"] == "follow", (name, kind)
        shares = [height_share(figure_mask(pixels(f))) for f in result[kind]["files"]]
        assert min(shares) >= 0.5, (name, kind, [round(s, 2) for s in shares])


def test_walk_stills_show_one_body_and_nothing_else(walk_render):
    """No pole of a static root, no second object: the figure is one piece (specks of a
    pixel or two where a thin limb's edge is anti-aliased do not count)."""
    name, _, result = walk_render
    for f in result["kick-frames"]["files"]:
        sizes = component_sizes(figure_mask(pixels(f)))
        assert sizes and all(s < 0.02 * sizes[0] for s in sizes[1:]), (name, f, sizes[:4])


def test_walk_frames_are_chosen_from_the_steps_a_quarter_second_apart(walk_render):
    name, fps, result = walk_render
    kick = result["kick-frames"]
    assert kick["picks"]["chosen_by"] in ("contacts", "extremes")
    frames = kick["frames"]
    assert len(frames) >= 4
    assert np.diff(frames).min() >= 0.25 * fps, (name, frames)
    words = ("down", "up") if kick["picks"]["chosen_by"] == "contacts" else ("ahead", "behind")
    inner = kick["labels"][1:-1]
    assert inner and all(label.split()[-1] in words for label in inner), kick["labels"]


def test_walk_turntable_orbits_the_moving_figure(walk_render):
    _, _, result = walk_render
    tt = result["turntable"]
    centers = np.array(tt["orbit_centers"])
    cams = np.array(tt["camera_locations"])
    lo, hi = (np.array(b) for b in tt["bounds"])
    travel = np.linalg.norm(centers[-1, :2] - centers[0, :2])
    radius = np.linalg.norm((cams - centers)[:, :2], axis=1)
    assert travel > 0.5 * (hi - lo)[:2].max()  # the orbit's centre walks along
    assert np.allclose(radius, radius[0], rtol=1e-4)
    assert np.ptp(centers[:, 2]) < 1e-6       # and does not bob with the steps


def test_sample_kick_frames_keep_the_figure_large(kick_render):
    _, result = kick_render
    kick = result["kick-frames"]
    assert kick["framing"] == "fixed" and kick["picks"]["chosen_by"] == "peaks"
    shares = [height_share(figure_mask(pixels(f))) for f in kick["files"]]
    assert min(shares) >= 0.6, [round(s, 2) for s in shares]
    assert kick["labels"][0] == "start" and "highest" in kick["labels"]


def test_baked_armature_display_hides_the_static_root(need_bpy, tmp_path):
    import render_scenes as scenes
    files = scenes.walk_files("walker_30fps", tmp_path, n=1)
    arm = scenes.import_takes(files)[0]
    assert body.hide_helpers(arm) == {"Root"}
    assert arm.data.bones["Root"].hide and not arm.data.bones["Hips"].hide
    assert "Root" in arm.pose.bones       # display only: the bone and its keys stay


# --- the rules on arrays --------------------------------------------------------------------

def _rig(n_frames=20):
    """A static root at the origin, hips travelling 3 m, a leg, a still finger on the hips."""
    parents = [-1, 0, 1, 1]
    rest_h = np.array([[0, 0, 0], [0, 0, 0], [0.1, 0, 0], [0, 0.1, 0.5]], float)
    rest_t = np.array([[0, 0, 0.1], [0, 0, 0.3], [0.1, 0, -0.9], [0, 0.15, 0.5]], float)
    move = np.linspace(0, 3, n_frames)[:, None, None] * np.array([1.0, 0, 0])
    heads = np.repeat(rest_h[None], n_frames, 0) + move * (np.arange(4) > 0)[None, :, None]
    tails = np.repeat(rest_t[None], n_frames, 0) + move * (np.arange(4) > 0)[None, :, None]
    return parents, rest_h, rest_t, heads, tails


def test_helper_rule_drops_static_roots_and_zero_length_bones_only():
    parents, rh, rt, h, t = _rig()
    assert body.helper_mask(parents, rh, rt, h, t).tolist() == [True, False, False, False]
    rt2 = rt.copy()
    rt2[2] = rh[2] + [0, 0, 1e-5]          # a leg bone without length
    assert body.helper_mask(parents, rh, rt2, h, t).tolist() == [True, False, True, False]
    # nothing moves at all (a held pose): only the bones without length go
    still = np.repeat(h[:1], len(h), 0), np.repeat(t[:1], len(t), 0)
    assert body.helper_mask(parents, rh, rt, *still).tolist() == [True, False, False, False]
    assert body.helper_mask(parents, rh, rt2, *still).tolist() == [True, False, True, False]


def test_framing_from_the_motion():
    walk = np.stack([np.linspace(0, 5.5, 50), np.zeros(50)], 1)
    kick = np.stack([np.linspace(0, 0.3, 50), np.zeros(50)], 1)
    assert framing.choose("auto", walk, 1.7) == "follow"
    assert framing.choose("auto", kick, 1.7) == "fixed"
    assert framing.choose("path", kick, 1.7) == "path"
    # two thirds of the height: h / (2 d tan(fov_y / 2)) == 2/3
    d = framing.follow_distance(0.8, 4 / 3, 1.8)
    assert 1.8 / (2 * d * np.tan(0.4) * 3 / 4) == pytest.approx(2 / 3)


def test_follow_track_keeps_the_line_and_drops_the_shake():
    fps = 30.0
    t = np.arange(151) / fps
    sway = 0.04 * np.sin(2 * np.pi * 0.95 * t + 1.0)             # the hips' sway per step
    root = np.stack([1.3 * t, sway, 0.95 + 0.02 * np.sin(4 * np.pi * t)], 1)
    lo = np.stack([root[:, 0] - 0.3, root[:, 1] - 0.3, np.zeros_like(t)], 1)
    hi = np.stack([root[:, 0] + 0.3, root[:, 1] + 0.3, 1.75 + 0.02 * np.sin(4 * np.pi * t)], 1)
    track = framing.follow_track(root, lo, hi, fps)
    assert np.abs(track[:, 0] - root[:, 0]).max() < 1e-9        # a straight walk stays exact
    inner = slice(int(fps), -int(fps))
    assert np.abs(track[inner, 1]).max() < 0.1 * np.abs(sway).max()
    assert np.ptp(track[:, 2]) == 0.0                           # no bobbing
    assert np.abs(np.diff(track[:, :2], 2, axis=0)).max() < 1e-3  # no shake from frame to frame


def test_extremes_of_the_swinging_joint_a_quarter_second_apart():
    fps = 60.0
    t = np.arange(240) / fps
    rel = np.zeros((240, 3, 3))
    rel[:, 0, 0] = 0.4 * np.sin(2 * np.pi * 0.9 * t)            # the foot swings most
    rel[:, 1, 0] = 0.1 * np.sin(2 * np.pi * 0.9 * t + 2)
    rel[:, 2, 0] = 0.01 * np.sin(2 * np.pi * 12 * t)            # a fast jitter, tiny
    idx, labels, joint = frame_rules.extremes(rel, ["LeftFoot", "RightHand", "Head"], fps,
                                              forward_xy=(1.0, 0.0))
    assert joint == "LeftFoot"
    assert np.diff(idx).min() >= 0.25 * fps
    turns = [i for i, lab in zip(idx, labels) if lab not in ("start", "end")]
    want = (0.25 + np.arange(8) / 2) / 0.9 * fps                 # every peak and trough
    want = want[want < 239]
    assert len(turns) == len(want) and np.abs(np.array(turns) - want).max() <= 3
    assert labels[1] == "left foot ahead" and labels[2] == "left foot behind"


def test_kick_or_not_and_the_labels():
    assert frame_rules.is_kick([0, 0.1, 0.9, 0.2], 1.7)
    assert not frame_rules.is_kick([0, 0.12, 0.05], 1.7)
    info = {"start": 1, "rise_frame": 40, "max_speed_frame": 60, "highest_frame": 70,
            "return_frame": 90, "end": 120}
    assert frame_rules.kick_labels([1, 40, 60, 70, 90, 120], info) == [
        "start", "rise", "fastest", "highest", "return", "end"]
    assert frame_rules.joint_label("mixamorig:RightToeBase") == "right toe"
    assert frame_rules.spaced([10, 12, 30, 31, 50], [1, 5, 2, 1, 1], gap=8) == [12, 30, 50]
    tile = np.full((120, 160, 3), 255, np.uint8)
    sheet = png.contact_sheet([tile], ["F 36 - left foot down"]).mean(axis=2)
    assert sheet[10, 130] < 60 and sheet[10, 150] > 200          # the words fit the tile
