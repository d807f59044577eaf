"""Tests of the committed sample BVH files and their generator (sample_bvh/generate.py)."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from addon.core.bvh import read_bvh

REPO = Path(__file__).resolve().parents[2]
SAMPLES = REPO / "sample_bvh"
GENERATOR = SAMPLES / "generate.py"
GENERATED = ["template.bvh"] + [f"take_{k:02d}.bvh" for k in range(10)] + ["truth.json"]
TAKES = [f"take_{k:02d}.bvh" for k in range(10)]


def rotation(axis: str, degrees: np.ndarray) -> np.ndarray:
    a = np.radians(degrees)
    c, s = np.cos(a), np.sin(a)
    m = np.zeros(a.shape + (3, 3))
    i = "XYZ".index(axis)
    j, k = (i + 1) % 3, (i + 2) % 3
    m[..., i, i] = 1
    m[..., j, j] = c
    m[..., k, k] = c
    m[..., j, k] = -s
    m[..., k, j] = s
    return m


def local_matrices(data) -> np.ndarray:
    """(F, J, 3, 3) local rotations: channels applied in file order (Zrot Yrot Xrot = Rz Ry Rx)."""
    out = np.empty((data.n_frames, len(data.joints), 3, 3))
    for i, joint in enumerate(data.joints):
        m = np.broadcast_to(np.eye(3), (data.n_frames, 3, 3))
        cols = data.channel_columns(i)
        for name, col in zip(joint.channels, range(cols.start, cols.stop)):
            if name.endswith("rotation"):
                m = m @ rotation(name[0], data.motion[:, col])
        out[:, i] = m
    return out


def world_positions(data) -> np.ndarray:
    """Forward kinematics: (F, J, 3) joint positions in the file's world frame."""
    local = local_matrices(data)
    glob = np.empty_like(local)
    pos = np.empty((data.n_frames, len(data.joints), 3))
    for i, joint in enumerate(data.joints):
        if joint.parent < 0:
            glob[:, i] = local[:, i]
            pos[:, i] = joint.offset + data.motion[:, data.position_columns(i)]
        else:
            glob[:, i] = glob[:, joint.parent] @ local[:, i]
            pos[:, i] = pos[:, joint.parent] + glob[:, joint.parent] @ joint.offset
    return pos


@pytest.fixture(scope="module")
def truth():
    return json.loads((SAMPLES / "truth.json").read_text())


@pytest.fixture(scope="module")
def template():
    return read_bvh(SAMPLES / "template.bvh")


@pytest.fixture(scope="module")
def takes():
    return {name: read_bvh(SAMPLES / name) for name in TAKES}


def test_regenerating_reproduces_the_committed_files(tmp_path):
    result = subprocess.run(
        [sys.executable, str(GENERATOR), "--out", str(tmp_path)],
        cwd=REPO, capture_output=True, text=True, timeout=300,
    )
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(GENERATED)
    for name in GENERATED:
        assert (tmp_path / name).read_bytes() == (SAMPLES / name).read_bytes(), name


def test_template(template):
    assert template.n_frames == 240
    assert template.fps == pytest.approx(100.0)
    assert template.warnings == []
    assert len(template.joints) == 20
    assert template.joints[0].name == "Hips"
    assert template.joints[0].channels == [
        "Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation"]
    assert all(j.channels == ["Zrotation", "Yrotation", "Xrotation"] for j in template.joints[1:])
    assert [j.name for j in template.joints if j.end_site is not None] == ["Head"]


def test_hierarchy_matches_the_karate_recordings(template):
    from tests.data_paths import karate_dir
    path = karate_dir() / "ShoriunRiu_1" / "mae_geri_right" / "sample0.bvh"
    assert path.exists(), f"{path} is missing from the karate recordings"
    with pytest.warns(UserWarning):
        real = read_bvh(path)
    assert template.joint_names == real.joint_names
    assert [j.parent for j in template.joints] == [j.parent for j in real.joints]
    assert [j.channels for j in template.joints] == [j.channels for j in real.joints]
    for a, b in zip(template.joints, real.joints):
        np.testing.assert_allclose(a.offset, b.offset, atol=1e-9)
        assert (a.end_site is None) == (b.end_site is None)


def test_takes_read_and_have_distinct_lengths(template, takes, truth):
    lengths = []
    for k, name in enumerate(TAKES):
        data = takes[name]
        assert data.joint_names == template.joint_names
        assert len(data.joints) == 20
        assert data.fps == pytest.approx(100.0)
        assert data.warnings == []
        assert 226 <= data.n_frames <= 249
        assert np.all(np.isfinite(data.motion))
        entry = truth["takes"][k]
        assert entry["file"] == name
        assert entry["frames"] == data.n_frames
        lengths.append(data.n_frames)
    assert len(set(lengths)) == len(lengths)


def test_truth_time_warps(truth):
    assert truth["template"]["frames"] == 240
    assert len(truth["takes"]) == 10
    far_from_linear = 0
    for entry in truth["takes"]:
        warp = np.array(entry["warp"])
        assert warp.shape == (entry["frames"],)
        assert warp[0] == 0.0 and warp[-1] == 239.0
        assert np.all(np.diff(warp) > 0)  # strictly monotone
        assert np.all(np.diff(warp) < 3)  # smooth: no jumps
        linear = np.linspace(0, 239, len(warp))
        if np.abs(warp - linear).max() > 5:
            far_from_linear += 1
    assert far_from_linear >= 5  # the takes really have their own timing


def test_some_take_wraps_euler_angles(takes):
    wrapping = [name for name, data in takes.items()
                if np.abs(np.diff(data.motion[:, 3:], axis=0)).max() > 180]
    assert wrapping, "no take has an Euler jump of more than 180 degrees"
    assert len(wrapping) < len(takes)


def test_takes_are_the_template_motion_at_the_warped_times(template, takes, truth):
    """Every take's local rotations match the template at warp[i] (noise ~1 degree)."""
    ref = local_matrices(template)
    for entry in truth["takes"]:
        data = takes[entry["file"]]
        local = local_matrices(data)
        warp = np.array(entry["warp"])
        near = np.rint(warp).astype(int)
        # The snap of the knee moves up to ~11 degrees per frame: compare where the warp
        # lands close to a template frame.
        close = np.abs(warp - near) < 0.2
        rel = np.swapaxes(ref[near[close]], -1, -2) @ local[close]
        cos = np.clip((np.trace(rel, axis1=-2, axis2=-1) - 1) / 2, -1, 1)
        angle = np.degrees(np.arccos(cos))  # (frames, joints)
        hips_extra = abs(entry["heading_deg"])  # the heading turns the Hips only
        assert np.median(angle[:, 1:]) < 2.5, entry["file"]
        assert angle[:, 1:].max() < 8.0, entry["file"]
        assert angle[:, 0].max() < 8.0 + hips_extra, entry["file"]


def test_template_looks_like_a_right_roundhouse_kick(template):
    pos = world_positions(template)
    names = template.joint_names
    up = 1  # the world is Y up, like the karate recordings
    hips = pos[:, names.index("Hips")]
    right_foot = pos[:, names.index("RightFoot")]
    left_foot = pos[:, names.index("LeftFoot")]
    head = pos[:, names.index("Head")]
    hip_height = hips[0, up]
    assert 80 < hip_height < 105
    assert np.all(head[:, up] > hip_height + 40)  # standing upright all the time
    # The right foot rises to about hip height, the left foot stays on the ground.
    peak = int(np.argmax(right_foot[:, up]))
    assert right_foot[peak, up] >= 0.8 * hip_height
    assert right_foot[peak, up] <= 1.4 * hip_height
    assert 95 <= peak <= 125
    assert left_foot[:, up].max() < 0.2 * hip_height
    assert np.ptp(left_foot[:, up]) < 2.0
    # Both feet on the ground at the start and at the end.
    for frame in (0, 239):
        assert right_foot[frame, up] < 0.2 * hip_height
    # At the peak the foot is in front of the body (+Z), far from the hips: an extended leg.
    assert right_foot[peak, 2] - hips[peak, 2] > 60
    # At the chamber the knee is high and the foot is folded out to the side (-X is right).
    knee = pos[:, names.index("RightLeg")]
    chamber = 92
    assert knee[chamber, up] > 0.9 * hip_height
    assert right_foot[chamber, 0] < knee[chamber, 0] - 20
    # Hands stay in guard: above the hips, in front of the body.
    for hand in ("LeftHand", "RightHand"):
        h = pos[:, names.index(hand)]
        assert np.all(h[:, up] > hip_height + 25)
        assert np.all(h[:, 2] > hips[:, 2])
    # A step forward of 20-30 cm over the take.
    step = hips[-1] - hips[0]
    assert 20 <= step[2] <= 30
    assert abs(step[0]) < 3 and abs(step[up]) < 2


def test_takes_keep_the_feet_right(takes, truth):
    for entry in truth["takes"]:
        data = takes[entry["file"]]
        pos = world_positions(data)
        names = data.joint_names
        hip_height = pos[0, 0, 1]
        right = pos[:, names.index("RightFoot"), 1]
        left = pos[:, names.index("LeftFoot"), 1]
        assert right.max() >= 0.8 * hip_height, entry["file"]
        assert left.max() < 0.2 * hip_height, entry["file"]
        step = np.linalg.norm((pos[-1, 0] - pos[0, 0])[[0, 2]])
        assert 18 <= step <= 32, entry["file"]
