"""Tests of the pure-Python BVH reader and writer (addon/core/bvh.py)."""

import os
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from addon.core.bvh import BvhData, BvhError, BvhJoint, BvhWarning, read_bvh, write_bvh
from tests.data_paths import karate_dir

KARATE_NAMES = [f"sample{i}.bvh" for i in range(10)]  # ShoriunRiu_1/mae_geri_right


def karate_file(name: str) -> Path:
    return karate_dir() / "ShoriunRiu_1" / "mae_geri_right" / name

# A small valid file: root with 6 channels, a chain with an End Site, a leaf without one.
SMALL = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT Spine
  {
    OFFSET 0 0 10
    CHANNELS 3 Zrotation Yrotation Xrotation
    JOINT Head
    {
      OFFSET 0 0 20
      CHANNELS 3 Zrotation Yrotation Xrotation
      End Site
      {
        OFFSET 0 0 5
      }
    }
  }
  JOINT Leg
  {
    OFFSET 5 0 -3
    CHANNELS 3 Xrotation Yrotation Zrotation
  }
}
MOTION
Frames: 2
Frame Time: 0.04
1 2 3 4 5 6 7 8 9 10 11 12 13 14 15
16 17 18 19 20 21 22 23 24 25 26 27 28 29 30
"""
SMALL_LINES = SMALL.splitlines()


def line_of(text: str, needle: str, occurrence: int = 1) -> int:
    """1-based line number of the n-th line containing ``needle``."""
    seen = 0
    for number, line in enumerate(text.splitlines(), start=1):
        if needle in line:
            seen += 1
            if seen == occurrence:
                return number
    raise AssertionError(f"{needle!r} not in text")


def write(tmp_path, text: str, name: str = "bad.bvh", newline: str = "\n") -> Path:
    path = tmp_path / name
    path.write_bytes(text.replace("\n", newline).encode("utf-8"))
    return path


def expect_error(path: Path, line: int, *words: str) -> BvhError:
    with pytest.raises(BvhError) as info:
        read_bvh(path)
    message = str(info.value)
    # The path as given (here absolute), the line when one applies; one line of text.
    assert message.startswith(f"{path}, line {line}: " if line else f"{path}: "), message
    assert "\n" not in message and "\r" not in message
    assert info.value.line == line
    assert info.value.path == str(path)
    for word in words:
        assert word.lower() in message.lower(), message
    return info.value


# --------------------------------------------------------------------------------------------
# Valid files
# --------------------------------------------------------------------------------------------


def test_small_file_structure(tmp_path):
    data = read_bvh(write(tmp_path, SMALL, "small.bvh"))
    assert isinstance(data, BvhData)
    assert data.joint_names == ["Hips", "Spine", "Head", "Leg"]
    assert [j.parent for j in data.joints] == [-1, 0, 1, 0]
    assert data.joints[0].children == [1, 3]
    assert data.joints[1].children == [2]
    assert data.joints[3].children == []
    np.testing.assert_array_equal(data.joints[3].offset, [5.0, 0.0, -3.0])
    np.testing.assert_array_equal(data.joints[2].end_site, [0.0, 0.0, 5.0])
    assert data.joints[0].end_site is None and data.joints[3].end_site is None
    assert data.n_frames == 2
    assert data.motion.shape == (2, 15) and data.motion.dtype == np.float64
    np.testing.assert_array_equal(data.motion[1], np.arange(16, 31, dtype=float))
    assert data.frame_time == pytest.approx(0.04)
    assert data.fps == pytest.approx(25.0)
    assert data.warnings == []
    assert data.joint_index("Head") == 2
    with pytest.raises(KeyError):
        data.joint_index("Tail")
    assert data.channel_columns(0) == slice(0, 6)
    assert data.channel_columns(3) == slice(12, 15)
    np.testing.assert_array_equal(data.motion[0, data.channel_columns(2)], [10, 11, 12])
    assert data.rotation_channels(0) == ["Zrotation", "Yrotation", "Xrotation"]
    assert data.position_channels(0) == ["Xposition", "Yposition", "Zposition"]
    assert data.rotation_channels(3) == ["Xrotation", "Yrotation", "Zrotation"]
    assert data.position_channels(3) == []
    np.testing.assert_array_equal(data.rotation_columns(0), [3, 4, 5])
    np.testing.assert_array_equal(data.position_columns(0), [0, 1, 2])
    # rotations_deg reorders file columns to X, Y, Z.
    np.testing.assert_array_equal(data.rotations_deg(0)[0], [6, 5, 4])
    np.testing.assert_array_equal(data.rotations_deg(3)[1], [28, 29, 30])


def test_crlf_tabs_blank_lines_and_extra_whitespace(tmp_path):
    reference = read_bvh(write(tmp_path, SMALL, "ref.bvh"))
    messy = "\n\n".join(
        "\t " + line.replace(" ", " \t  ") + "  \t" for line in SMALL_LINES
    ) + "\n\n\n"
    data = read_bvh(write(tmp_path, messy, "messy.bvh", newline="\r\n"))
    assert data.joint_names == reference.joint_names
    assert [j.parent for j in data.joints] == [j.parent for j in reference.joints]
    np.testing.assert_array_equal(data.motion, reference.motion)
    np.testing.assert_array_equal(data.joints[2].end_site, reference.joints[2].end_site)
    assert data.frame_time == reference.frame_time


def test_braces_on_the_name_line_are_accepted(tmp_path):
    text = SMALL.replace("ROOT Hips\n{", "ROOT Hips {").replace("JOINT Leg\n  {", "JOINT Leg{")
    data = read_bvh(write(tmp_path, text, "braces.bvh"))
    assert data.joint_names == ["Hips", "Spine", "Head", "Leg"]
    assert data.joints[3].parent == 0


def test_frame_values_spread_over_lines(tmp_path):
    head, values = SMALL.split("Frame Time: 0.04\n")
    spread = "1 2 3 4 5 6\n7 8 9\n10 11 12 13 14 15\n16 17 18 19 20 21 22 23 24 25 26 27\n28 29 30\n"
    path = write(tmp_path, head + "Frame Time: 0.04\n" + spread, "spread.bvh")
    with pytest.warns(BvhWarning, match="one frame per line"):
        data = read_bvh(path)
    np.testing.assert_array_equal(data.motion.ravel(), np.arange(1, 31, dtype=float))
    first = line_of(head + "Frame Time: 0.04\n" + spread, "1 2 3 4 5 6")
    assert data.warnings == [f"{path}, line {first}: frame 1 continues over 3 lines; this reader "
                             f"joins them, Blender's BVH importer reads one frame per line"]


@pytest.mark.parametrize(
    "root_channels, joint_channels",
    [
        ("Xposition Yposition Zposition Zrotation Yrotation Xrotation", "Zrotation Yrotation Xrotation"),
        ("Zrotation Xrotation Yrotation Xposition Yposition Zposition", "Yrotation Xrotation Zrotation"),
        ("Yposition Xrotation Zposition Yrotation Xposition Zrotation", "Xrotation Zrotation Yrotation"),
        ("Xrotation Yrotation Zrotation Xposition Yposition Zposition", "Zrotation Xrotation Yrotation"),
    ],
)
def test_channel_orders(tmp_path, root_channels, joint_channels):
    text = (
        "HIERARCHY\nROOT R\n{\n OFFSET 0 0 0\n CHANNELS 6 " + root_channels + "\n"
        " JOINT J\n {\n  OFFSET 1 2 3\n  CHANNELS 3 " + joint_channels + "\n"
        "  End Site\n  {\n   OFFSET 0 1 0\n  }\n }\n}\n"
        "MOTION\nFrames: 1\nFrame Time: 0.01\n" + " ".join(str(v) for v in range(9)) + "\n"
    )
    data = read_bvh(write(tmp_path, text, "orders.bvh"))
    assert data.joints[0].channels == root_channels.split()
    assert data.joints[1].channels == joint_channels.split()
    assert data.rotation_channels(0) == [c for c in root_channels.split() if "rotation" in c]
    assert data.position_channels(0) == [c for c in root_channels.split() if "position" in c]
    assert data.rotation_channels(1) == joint_channels.split()
    # Each column holds the value of its own channel.
    cols = data.rotation_columns(0)
    assert [root_channels.split()[c] for c in cols] == data.rotation_channels(0)
    # Writing and reading back keeps the orders and the values.
    out = tmp_path / "orders_out.bvh"
    write_bvh(out, data)
    back = read_bvh(out)
    assert [j.channels for j in back.joints] == [j.channels for j in data.joints]
    np.testing.assert_array_equal(back.motion, data.motion)


def test_rotation_only_root_and_no_end_sites(tmp_path):
    text = (
        "HIERARCHY\nROOT A\n{\nOFFSET 1 2 3\nCHANNELS 3 Zrotation Xrotation Yrotation\n"
        "JOINT B\n{\nOFFSET 0 0 1\nCHANNELS 3 Zrotation Xrotation Yrotation\n}\n}\n"
        "MOTION\nFrames: 3\nFrame Time: 0.0333333\n1 2 3 4 5 6\n1 2 3 4 5 6\n1 2 3 4 5 6\n"
    )
    data = read_bvh(write(tmp_path, text, "noend.bvh"))
    assert all(j.end_site is None for j in data.joints)
    assert data.position_channels(0) == []
    assert data.n_frames == 3
    out = tmp_path / "noend_out.bvh"
    write_bvh(out, data)
    assert "End Site" not in out.read_text()
    assert all(j.end_site is None for j in read_bvh(out).joints)


def test_end_site_presence_is_kept(tmp_path):
    data = read_bvh(write(tmp_path, SMALL, "small.bvh"))
    out = tmp_path / "small_out.bvh"
    write_bvh(out, data)
    back = read_bvh(out)
    assert [j.end_site is not None for j in back.joints] == [False, False, True, False]
    assert out.read_text().count("End Site") == 1


# --------------------------------------------------------------------------------------------
# Frame Time 0.0
# --------------------------------------------------------------------------------------------


def zero_time_text():
    return SMALL.replace("Frame Time: 0.04", "Frame Time: 0.0")


def test_frame_time_zero_warns_and_falls_back_to_100hz(tmp_path):
    path = write(tmp_path, zero_time_text(), "zero.bvh")
    with pytest.warns(BvhWarning) as record:
        data = read_bvh(path)
    assert data.frame_time == pytest.approx(0.01)
    assert data.fps == pytest.approx(100.0)
    assert data.file_frame_time == 0.0
    assert len(data.warnings) == 1
    line = line_of(zero_time_text(), "Frame Time")
    assert f"zero.bvh, line {line}" in data.warnings[0]
    assert "Frame Time" in str(record[0].message)


@pytest.mark.parametrize("value", ["0.0", "0", "-0.01"])
def test_frame_time_invalid_uses_given_fps(tmp_path, value):
    path = write(tmp_path, SMALL.replace("Frame Time: 0.04", f"Frame Time: {value}"), "neg.bvh")
    with pytest.warns(BvhWarning):
        data = read_bvh(path, fps=30)
    assert data.fps == pytest.approx(30.0)
    assert data.warnings and "30" in data.warnings[0]


def test_given_fps_does_not_override_a_valid_frame_time(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        data = read_bvh(write(tmp_path, SMALL, "ok.bvh"), fps=30)
    assert data.fps == pytest.approx(25.0)
    assert data.warnings == []


def test_writing_a_file_read_with_frame_time_zero_writes_a_valid_frame_time(tmp_path):
    with pytest.warns(BvhWarning):
        data = read_bvh(write(tmp_path, zero_time_text(), "zero.bvh"))
    out = tmp_path / "zero_out.bvh"
    write_bvh(out, data)
    assert "Frame Time: 0.01\n" in out.read_text()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning: the written file is valid
        back = read_bvh(out)
    assert back.fps == pytest.approx(100.0)


# --------------------------------------------------------------------------------------------
# Round trips
# --------------------------------------------------------------------------------------------


def assert_same(a: BvhData, b: BvhData, tol: float = 1e-6):
    assert a.joint_names == b.joint_names
    assert [j.parent for j in a.joints] == [j.parent for j in b.joints]
    assert [j.children for j in a.joints] == [j.children for j in b.joints]
    assert [j.channels for j in a.joints] == [j.channels for j in b.joints]
    for ja, jb in zip(a.joints, b.joints):
        np.testing.assert_allclose(ja.offset, jb.offset, atol=tol, rtol=0)
        assert (ja.end_site is None) == (jb.end_site is None)
        if ja.end_site is not None:
            np.testing.assert_allclose(ja.end_site, jb.end_site, atol=tol, rtol=0)
    assert a.motion.shape == b.motion.shape
    np.testing.assert_allclose(a.motion, b.motion, atol=tol, rtol=0)
    assert a.frame_time == pytest.approx(b.frame_time, abs=1e-12)


@pytest.mark.parametrize("name", KARATE_NAMES)
def test_round_trip_karate(tmp_path, name):
    path = karate_file(name)
    with pytest.warns(BvhWarning):  # every karate file says Frame Time: 0.0
        data = read_bvh(path)
    assert len(data.joints) == 20
    assert data.motion.shape[1] == 63
    assert 100 <= data.n_frames <= 200
    assert data.joints[0].name == "Hips"
    assert [j.name for j in data.joints if j.end_site is not None] == ["Head"]
    out = tmp_path / path.name
    write_bvh(out, data)
    back = read_bvh(out)
    assert_same(data, back)
    # Values come back exactly (round-trip formatting), not only to 1e-6.
    np.testing.assert_array_equal(back.motion, data.motion)
    # The first frame equals the file's first frame line.
    lines = path.read_text().splitlines()
    first = lines[line_of(path.read_text(), "Frame Time")].split()
    if not first:
        first = lines[line_of(path.read_text(), "Frame Time") + 1].split()
    np.testing.assert_array_equal(data.motion[0], [float(v) for v in first])


def test_round_trip_precision(tmp_path):
    rng = np.random.default_rng(7)
    data = read_bvh(write(tmp_path, SMALL, "small.bvh"))
    data.motion = rng.normal(scale=200.0, size=(50, 15)) * 10.0 ** rng.integers(-9, 4, size=(50, 15))
    data.motion[0, 0] = 1e-12
    data.motion[0, 1] = -0.0
    data.frame_time = 1.0 / 120.0
    out = tmp_path / "precise.bvh"
    write_bvh(out, data)
    text = out.read_text()
    assert "e-" not in text and "e+" not in text  # positional notation only
    back = read_bvh(out)
    np.testing.assert_array_equal(back.motion, data.motion)
    assert back.frame_time == data.frame_time


def test_written_layout(tmp_path):
    data = read_bvh(write(tmp_path, SMALL, "small.bvh"))
    out = tmp_path / "layout.bvh"
    write_bvh(out, data)
    lines = out.read_text().split("\n")
    assert lines[0] == "HIERARCHY"
    assert lines[1] == "ROOT Hips"
    assert lines[2] == "{"
    assert lines[3] == "\tOFFSET 0.0 0.0 0.0"
    assert lines[4] == "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation"
    assert lines[5] == "\tJOINT Spine"
    assert "\t\t\tEnd Site" in lines
    motion = lines.index("MOTION")
    assert lines[motion + 1] == "Frames: 2"
    assert lines[motion + 2] == "Frame Time: 0.04"
    assert lines[motion + 3].split() == [f"{float(v)!r}" for v in range(1, 16)]
    assert "\r" not in out.read_text()


def test_write_reorders_joints_depth_first(tmp_path):
    joints = [
        BvhJoint("Root", -1, [0, 0, 0], ["Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation"], children=[1, 2]),
        BvhJoint("A", 0, [1, 0, 0], ["Zrotation", "Yrotation", "Xrotation"], children=[]),
        BvhJoint("B", 0, [0, 1, 0], ["Zrotation", "Yrotation", "Xrotation"], children=[3]),
        BvhJoint("B2", 2, [0, 2, 0], ["Zrotation", "Yrotation", "Xrotation"], end_site=[0, 1, 0]),
    ]
    motion = np.arange(15, dtype=float).reshape(1, 15)
    out = tmp_path / "made.bvh"
    write_bvh(out, BvhData(None, joints, motion, 1 / 60))
    back = read_bvh(out)
    assert back.joint_names == ["Root", "A", "B", "B2"]
    np.testing.assert_array_equal(back.motion, motion)
    assert back.fps == pytest.approx(60.0)


def test_write_rejects_bad_data(tmp_path):
    data = read_bvh(write(tmp_path, SMALL, "small.bvh"))
    bad = data.copy()
    bad.motion = bad.motion[:, :-1]
    with pytest.raises(BvhError, match="shape"):
        write_bvh(tmp_path / "x.bvh", bad)
    bad = data.copy()
    bad.motion[0, 0] = np.nan
    with pytest.raises(BvhError, match="NaN"):
        write_bvh(tmp_path / "x.bvh", bad)


# --------------------------------------------------------------------------------------------
# Malformed files: the message names the file and the right line
# --------------------------------------------------------------------------------------------


def test_missing_file(tmp_path):
    path = tmp_path / "nowhere.bvh"
    expect_error(path, 0, "does not exist")


def test_empty_file(tmp_path):
    expect_error(write(tmp_path, "", "empty.bvh"), 1, "empty")
    expect_error(write(tmp_path, "\n  \n\t\n", "blank.bvh"), 1, "empty")


def test_missing_hierarchy(tmp_path):
    text = SMALL.replace("HIERARCHY\n", "\n")
    expect_error(write(tmp_path, text), 2, "HIERARCHY")


def test_missing_root(tmp_path):
    text = SMALL.replace("ROOT Hips", "Hips")
    expect_error(write(tmp_path, text), 2, "ROOT")


def test_two_root_hierarchies_name_the_second_root(tmp_path):
    # a second skeleton (distinct names, its values on every frame): one line naming the file
    # and the second ROOT's line, not an error later from the skeleton's parents
    second = "ROOT Prop\n{\n  OFFSET 0 0 0\n  CHANNELS 3 Zrotation Yrotation Xrotation\n}\n"
    hierarchy, motion = SMALL.split("MOTION\n")
    frames = motion.splitlines()
    text = hierarchy + second + "MOTION\n" + "\n".join(frames[:2] + [ln + " 0 0 0" for ln in frames[2:]]) + "\n"
    err = expect_error(write(tmp_path, text), line_of(text, "ROOT Prop"), "second ROOT", "one skeleton")
    assert err.reason.endswith("(ROOT 'Hips' on line 2)"), err.reason


def test_missing_motion(tmp_path):
    text = SMALL.split("MOTION")[0]
    expect_error(write(tmp_path, text), len(text.splitlines()), "MOTION")


def test_missing_closing_brace(tmp_path):
    # Drop the brace closing "Leg": the root is still open when MOTION comes.
    lines = SMALL_LINES.copy()
    leg_close = line_of(SMALL, "CHANNELS 3 Xrotation Yrotation Zrotation")  # next line is "  }"
    assert lines[leg_close].strip() == "}"
    del lines[leg_close]
    text = "\n".join(lines) + "\n"
    error = expect_error(write(tmp_path, text), line_of(text, "MOTION"), "unbalanced braces")
    assert "line 3" in error.reason  # where the unclosed "{" of Hips is


def test_extra_closing_brace(tmp_path):
    text = SMALL.replace("}\nMOTION", "}\n}\nMOTION")
    expect_error(write(tmp_path, text), line_of(text, "MOTION") - 1, "unbalanced braces")


def test_missing_offset(tmp_path):
    text = SMALL.replace("    OFFSET 0 0 10\n", "")
    expect_error(write(tmp_path, text), line_of(text, "JOINT Spine") + 2, "OFFSET", "Spine")


def test_missing_channels(tmp_path):
    text = SMALL.replace("    CHANNELS 3 Zrotation Yrotation Xrotation\n", "", 1)
    expect_error(write(tmp_path, text), line_of(text, "JOINT Spine") + 3, "CHANNELS", "Spine")


def test_unknown_channel_name(tmp_path):
    text = SMALL.replace("CHANNELS 3 Xrotation Yrotation Zrotation", "CHANNELS 3 Xrotation Wrotation Zrotation")
    expect_error(write(tmp_path, text), line_of(text, "Wrotation"), "Wrotation", "Leg")


def test_duplicate_joint_name(tmp_path):
    text = SMALL.replace("JOINT Leg", "JOINT Spine")
    error = expect_error(write(tmp_path, text), line_of(text, "JOINT Spine", 2), "duplicate", "Spine")
    assert f"line {line_of(text, 'JOINT Spine')}" in error.reason


def test_channel_count_larger_than_the_list(tmp_path):
    text = SMALL.replace("CHANNELS 3 Xrotation Yrotation Zrotation", "CHANNELS 6 Xrotation Yrotation Zrotation")
    expect_error(write(tmp_path, text), line_of(text, "CHANNELS 6 Xrotation"), "declares 6 channels but lists 3")


def test_channel_count_smaller_than_the_list(tmp_path):
    text = SMALL.replace("CHANNELS 3 Xrotation Yrotation Zrotation", "CHANNELS 2 Xrotation Yrotation Zrotation")
    expect_error(write(tmp_path, text), line_of(text, "CHANNELS 2"), "declares 2 channels but lists 3")


def test_more_than_six_channels(tmp_path):
    text = SMALL.replace("CHANNELS 3 Xrotation Yrotation Zrotation", "CHANNELS 7 Xrotation Yrotation Zrotation")
    expect_error(write(tmp_path, text), line_of(text, "CHANNELS 7"), "at most 6")


def test_duplicate_channel(tmp_path):
    text = SMALL.replace("CHANNELS 3 Xrotation Yrotation Zrotation", "CHANNELS 3 Xrotation Yrotation Xrotation")
    expect_error(write(tmp_path, text), line_of(text, "Xrotation Yrotation Xrotation"), "twice")


@pytest.mark.parametrize("values, count", [("5 0", 2), ("5 0 -3 1", 4)])
def test_offset_with_wrong_number_of_values(tmp_path, values, count):
    text = SMALL.replace("OFFSET 5 0 -3", f"OFFSET {values}")
    expect_error(write(tmp_path, text), line_of(text, f"OFFSET {values}"), f"has {count} values, expected 3")


def test_end_site_without_offset(tmp_path):
    text = SMALL.replace("        OFFSET 0 0 5\n", "")
    expect_error(write(tmp_path, text), line_of(text, "End Site") + 2, "OFFSET", "End Site")


def test_non_numeric_offset(tmp_path):
    text = SMALL.replace("OFFSET 5 0 -3", "OFFSET 5 zero -3")
    expect_error(write(tmp_path, text), line_of(text, "OFFSET 5 zero"), "zero", "not a number")


def test_frame_with_too_few_values(tmp_path):
    text = SMALL.replace("\n16 17 18 19 20", "\n16 17 18 20")
    path = write(tmp_path, text, "walk.bvh")
    error = expect_error(path, line_of(text, "16 17 18 20"), "frame 2 of 2 has 14 values, expected 15")
    assert str(error) == (f"{path}, line {line_of(text, '16 17 18 20')}: frame 2 of 2 has 14 values, "
                          f"expected 15; the file ends there (is it truncated?)")


def test_frame_with_too_many_values(tmp_path):
    text = SMALL.replace("13 14 15\n", "13 14 15 99\n")
    expect_error(write(tmp_path, text), line_of(text, "13 14 15 99"), "frame 1 of 2 has 16 values, expected 15")


def test_short_frame_followed_by_a_full_frame(tmp_path):
    # A short line can not be joined with the next full line: the error names the short one.
    text = SMALL.replace("Frames: 2", "Frames: 3").replace("13 14 15\n", "13\n") + "1 2 3 4 5 6 7 8 9 10 11 12 13 14 15\n"
    expect_error(write(tmp_path, text), line_of(text, "Frame Time") + 1, "frame 1", "expected 15")


def test_non_numeric_value(tmp_path):
    text = SMALL.replace("16 17 18", "16 abc 18")
    expect_error(write(tmp_path, text), line_of(text, "16 abc 18"), "'abc'", "not a number")


@pytest.mark.parametrize("token", ["nan", "NaN", "inf", "-inf", "Infinity", "1e999"])
def test_nan_or_inf_value(tmp_path, token):
    text = SMALL.replace("16 17 18", f"16 {token} 18")
    expect_error(write(tmp_path, text), line_of(text, f"16 {token} 18"), "finite")


def test_nan_offset(tmp_path):
    text = SMALL.replace("OFFSET 0 0 20", "OFFSET 0 nan 20")
    expect_error(write(tmp_path, text), line_of(text, "OFFSET 0 nan 20"), "finite")


@pytest.mark.parametrize("declared", [1, 3, 10])
def test_frames_count_disagrees(tmp_path, declared):
    text = SMALL.replace("Frames: 2", f"Frames: {declared}")
    expect_error(write(tmp_path, text), line_of(text, "Frames:"), f"Frames: says {declared}", "2 frames")


def test_zero_frames(tmp_path):
    text = SMALL.split("Frames:")[0] + "Frames: 0\nFrame Time: 0.04\n"
    expect_error(write(tmp_path, text), line_of(text, "Frames:"), "no frames")
    text = SMALL.split("Frame Time:")[0] + "Frame Time: 0.04\n"  # Frames: 2 but no values
    expect_error(write(tmp_path, text), line_of(text, "Frames:"), "no frames")


def test_missing_frames_line(tmp_path):
    text = SMALL.replace("Frames: 2\n", "")
    expect_error(write(tmp_path, text), line_of(text, "Frame Time"), "Frames:")


def test_missing_frame_time_line(tmp_path):
    text = SMALL.replace("Frame Time: 0.04\n", "")
    expect_error(write(tmp_path, text), line_of(text, "Frames:") + 1, "Frame Time")


def test_non_numeric_frames_count(tmp_path):
    text = SMALL.replace("Frames: 2", "Frames: two")
    expect_error(write(tmp_path, text), line_of(text, "Frames:"), "two")


def test_errors_are_value_errors(tmp_path):
    assert issubclass(BvhError, ValueError)
    with pytest.raises(ValueError):
        read_bvh(write(tmp_path, "HIERARCHY\n"))


def test_error_line_with_crlf(tmp_path):
    text = SMALL.replace("16 17 18", "16 x 18")
    path = write(tmp_path, text, "crlf.bvh", newline="\r\n")
    expect_error(path, line_of(text, "16 x 18"), "'x'")


# --------------------------------------------------------------------------------------------
# Messages: the path as given, one line, short quotes, joint and channel named
# --------------------------------------------------------------------------------------------

from tests.fixtures import malformed_bvh  # noqa: E402

MALFORMED = malformed_bvh.malformed_cases()
EXPECTED = malformed_bvh.expected_reasons()
TOLERATED = malformed_bvh.tolerated_cases()


def test_relative_path_stays_relative(tmp_path, monkeypatch):
    (tmp_path / "takes").mkdir()
    (tmp_path / "takes" / "bad.bvh").write_text(SMALL.replace("16 17 18", "16 x 18"))
    monkeypatch.chdir(tmp_path)
    for given in ("takes/bad.bvh", Path("takes/bad.bvh"), "./takes/../takes/bad.bvh"):
        with pytest.raises(BvhError) as info:
            read_bvh(given)
        assert str(info.value).startswith(f"{given}, line {line_of(SMALL, '16 17 18')}: "), str(info.value)
        assert info.value.path == str(given)
    with pytest.raises(BvhError, match=r"^takes/nowhere\.bvh: file does not exist$"):
        read_bvh("takes/nowhere.bvh")


def test_most_cases_have_an_expected_reason():
    assert len(MALFORMED) > 100 and len(EXPECTED) > 0.8 * len(MALFORMED)
    assert set(EXPECTED) <= {name for name, _ in MALFORMED}


@pytest.mark.parametrize("name, data", MALFORMED, ids=[name for name, _ in MALFORMED])
def test_every_malformed_case_is_one_clear_line(tmp_path, name, data):
    path = tmp_path / f"{name}.bvh"
    path.write_bytes(data)
    with pytest.raises(BvhError) as info:
        read_bvh(path)
    message = str(info.value)
    assert message.startswith(f"{path}, line {info.value.line}: "), message
    assert info.value.line >= 1
    assert len(message.splitlines()) == 1 and "\r" not in message
    assert len(info.value.reason) <= 220, message
    if name in EXPECTED:
        assert EXPECTED[name] in info.value.reason.lower(), message


@pytest.mark.parametrize("name, data", TOLERATED, ids=[name for name, _ in TOLERATED])
def test_tolerated_cases_are_read(tmp_path, name, data):
    reference = read_bvh(write(tmp_path, malformed_bvh.SMALL.decode(), "reference.bvh"))
    path = tmp_path / f"{name}.bvh"
    path.write_bytes(data)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BvhWarning)
        got = read_bvh(path)
    assert got.motion.shape == (got.n_frames, got.n_channels) and got.n_frames >= 1
    assert np.all(np.isfinite(got.motion))
    if name.startswith("same_"):
        assert got.joint_names == reference.joint_names
        assert [j.parent for j in got.joints] == [j.parent for j in reference.joints]
        assert [j.channels for j in got.joints] == [j.channels for j in reference.joints]
        np.testing.assert_array_equal(got.motion, reference.motion)
        np.testing.assert_array_equal(got.joints[2].end_site, reference.joints[2].end_site)
        assert got.frame_time == reference.frame_time


def test_latin1_and_utf8_joint_names_are_kept(tmp_path):
    cases = dict(TOLERATED)
    for case, expected in (("latin1_joint_name", "\u00c9paule"), ("utf8_joint_name", "\u00c9paule \u80a9")):
        path = tmp_path / f"{case}.bvh"
        path.write_bytes(cases[case])
        data = read_bvh(path)
        assert data.joint_names[1] == expected
        out = tmp_path / f"{case}_out.bvh"
        write_bvh(out, data)  # written as UTF-8, read back the same
        assert read_bvh(out).joint_names == data.joint_names


def test_bom_is_skipped(tmp_path):
    path = tmp_path / "bom.bvh"
    path.write_bytes(b"\xef\xbb\xbf" + SMALL.encode())
    assert read_bvh(path).joint_names == ["Hips", "Spine", "Head", "Leg"]
    path.write_bytes(b"\xef\xbb\xbf" + SMALL.replace("16 17 18", "16 ? 18").encode())
    expect_error(path, line_of(SMALL, "16 17 18"), "'?'")  # line numbers are not shifted


def test_frame_with_one_value_missing_names_frame_line_and_counts(tmp_path):
    # 24 channels, 50 frames; frame 37 has 23 values and is the last line but one.
    joints = "".join(
        f"JOINT J{i}\n{{\nOFFSET 0 0 1\nCHANNELS 3 Zrotation Yrotation Xrotation\n" for i in range(6)
    ) + "}\n" * 6
    head = ("HIERARCHY\nROOT R\n{\nOFFSET 0 0 0\nCHANNELS 6 Xposition Yposition Zposition "
            "Zrotation Yrotation Xrotation\n" + joints + "}\nMOTION\nFrames: 50\nFrame Time: 0.01\n")
    rows = [" ".join(["1"] * 24)] * 50
    rows[36] = " ".join(["1"] * 23)
    text = head + "\n".join(rows[:37]) + "\n"
    path = write(tmp_path, text, "take.bvh")
    line = len(head.splitlines()) + 37
    error = expect_error(path, line, "frame 37 of 50 has 23 values, expected 24", "truncated")
    assert str(error) == (f"{path}, line {line}: frame 37 of 50 has 23 values, expected 24; the "
                          f"file ends there (is it truncated?)")
    # Followed by a full frame line: the same frame, found and expected, and the next line.
    text = head + "\n".join(rows) + "\n"
    error = expect_error(write(tmp_path, text, "take2.bvh"), line, "frame 37 of 50 has 23 values",
                         "expected 24", f"line {line + 1} holds 24 more")


@pytest.mark.parametrize("channels, rotations", [("Zrotation", "1 rotation channel (Zrotation)"),
                                                  ("Xrotation Yrotation", "2 rotation channels"),
                                                  ("Xposition Zrotation", "1 rotation channel")])
def test_one_or_two_rotation_channels_are_rejected(tmp_path, channels, rotations):
    count = len(channels.split())
    text = SMALL.replace("CHANNELS 3 Xrotation Yrotation Zrotation", f"CHANNELS {count} {channels}")
    error = expect_error(write(tmp_path, text), line_of(text, f"CHANNELS {count} {channels}"),
                         rotations, "'Leg'", "Xrotation, Yrotation and Zrotation")
    assert error.line == line_of(text, "JOINT Leg") + 3


def test_joint_without_rotation_channels_is_accepted(tmp_path):
    text = SMALL.replace("CHANNELS 3 Xrotation Yrotation Zrotation", "CHANNELS 0")
    text = "\n".join(" ".join(ln.split()[:12]) if ln[:1].isdigit() else ln for ln in text.splitlines())
    data = read_bvh(write(tmp_path, text + "\n"))
    assert data.joints[3].channels == [] and data.rotation_channels(3) == []
    assert data.motion.shape == (2, 12)


@pytest.mark.parametrize("count", ["\u00b2", "\u0665\u0660", "\uff15", "5\u00b2"])
def test_unicode_digits_are_not_counts(tmp_path, count):
    text = SMALL.replace("Frames: 2", f"Frames: {count}")
    expect_error(write(tmp_path, text), line_of(text, "Frames:"), "not a whole number", count)
    text = SMALL.replace("CHANNELS 3 Xrotation", f"CHANNELS {count} Xrotation")
    expect_error(write(tmp_path, text), line_of(text, "Xrotation Yrotation Zrotation"), "'Leg'",
                 "not a whole number")


@pytest.mark.parametrize("token", ["\u0661", "\u00b2", "\uff11", "1\u0660", "\u0663.5"])
def test_unicode_digits_are_not_numbers(tmp_path, token):
    text = SMALL.replace("16 17 18", f"16 {token} 18")
    expect_error(write(tmp_path, text), line_of(text, "16"), "frame 2 of 2", "value 2",
                 "'Hips' Yposition", "ASCII digits")
    text = SMALL.replace("OFFSET 5 0 -3", f"OFFSET 5 {token} -3")
    expect_error(write(tmp_path, text), line_of(text, "OFFSET 5"), "'Leg'", "ASCII digits")


def test_values_beyond_the_bound_name_file_line_joint_and_channel(tmp_path):
    text = SMALL.replace("\n1 2 3 4", "\n1e308 2 3 4")  # the root's Xposition in frame 1
    expect_error(write(tmp_path, text), line_of(text, "1e308"), "frame 1 of 2", "'Hips' Xposition",
                 "larger than 1e6")
    text = SMALL.replace("OFFSET 0 0 20", "OFFSET 0 1e308 20")
    expect_error(write(tmp_path, text), line_of(text, "1e308"), "'Head'", "larger than 1e6")
    text = SMALL.replace("        OFFSET 0 0 5", "        OFFSET 0 0 -1e7")
    expect_error(write(tmp_path, text), line_of(text, "-1e7"), "End Site", "'Head'", "larger than 1e6")
    # the bound itself is accepted
    text = SMALL.replace("\n1 2 3 4", "\n1e6 -1000000 3 4")
    assert read_bvh(write(tmp_path, text)).motion[0, 0] == 1e6


@pytest.mark.parametrize("value, words", [("1e-300", "1e+300 frames per second"),
                                          ("1e-6", "frames per second"), ("11", "frames per second"),
                                          ("1e999", "not a finite number"), ("nan", "not a finite number"),
                                          ("0,01", "decimal point")])
def test_absurd_frame_times_are_rejected(tmp_path, value, words):
    text = SMALL.replace("Frame Time: 0.04", f"Frame Time: {value}")
    expect_error(write(tmp_path, text), line_of(text, "Frame Time"), "Frame Time", words)


@pytest.mark.parametrize("value, fps", [("1e-5", 1e5), ("10", 0.1)])
def test_frame_time_at_the_bounds_is_accepted(tmp_path, value, fps):
    data = read_bvh(write(tmp_path, SMALL.replace("Frame Time: 0.04", f"Frame Time: {value}")))
    assert data.fps == pytest.approx(fps)


@pytest.mark.parametrize("fps", [0, -30, float("nan"), float("inf"), 1e6, "fast"])
def test_invalid_fps_argument(tmp_path, fps):
    with pytest.raises(ValueError, match="fps"):
        read_bvh(write(tmp_path, SMALL), fps=fps)


def test_huge_tokens_are_quoted_short(tmp_path):
    for name, data in [("nul.bvh", b"\x00" * (8 << 20)), ("token.bvh", b"Z" * (8 << 20)),
                       ("name.bvh", b"HIERARCHY\nROOT " + b"\xff" * (8 << 20) + b"\n")]:
        path = tmp_path / name
        path.write_bytes(data)
        with pytest.raises(BvhError) as info:
            read_bvh(path)
        assert len(info.value.reason) < 200, info.value.reason
        assert f"({8 << 20} bytes)" in info.value.reason


def test_duplicate_names_in_a_wide_hierarchy_name_both_lines(tmp_path):
    path = tmp_path / "wide.bvh"
    path.write_bytes(malformed_bvh.wide_hierarchy(10000, duplicate=True))
    text = path.read_text()
    first, second = line_of(text, "JOINT C0"), line_of(text, "JOINT C0", 2)
    expect_error(path, second, "duplicate joint name 'C0'", f"first defined on line {first}")


def test_wide_hierarchy(tmp_path):
    path = tmp_path / "wide.bvh"
    path.write_bytes(malformed_bvh.wide_hierarchy(10000, frames=3))
    data = read_bvh(path)
    assert len(data.joints) == 10001 and data.joints[0].children == list(range(1, 10001))
    assert data.motion.shape == (3, 6 + 3 * 10000)
    assert all(j.end_site is not None for j in data.joints[1:])


@pytest.mark.parametrize("depth", [1000, 100000])
def test_deep_hierarchy_reads_without_recursion(tmp_path, depth):
    path = tmp_path / "deep.bvh"
    path.write_bytes(malformed_bvh.deep_hierarchy(depth, frames=2))
    data = read_bvh(path)
    assert len(data.joints) == depth
    assert [j.parent for j in data.joints[:4]] == [-1, 0, 1, 2] and data.joints[-1].parent == depth - 2
    assert data.joints[-1].end_site is not None and data.motion.shape == (2, 3 * depth)


def test_deep_hierarchy_with_a_missing_brace(tmp_path):
    path = tmp_path / "deep.bvh"
    path.write_bytes(malformed_bvh.deep_hierarchy(5000, close=False))
    expect_error(path, line_of_last(path, "MOTION"), "unbalanced braces", "'J0' (line 3)")


def line_of_last(path: Path, needle: str) -> int:
    lines = path.read_text().splitlines()
    return max(i for i, ln in enumerate(lines, start=1) if needle in ln)


def test_deep_hierarchy_round_trip_writes_iteratively(tmp_path):
    depth = 5 * sys.getrecursionlimit()
    src = tmp_path / "deep.bvh"
    src.write_bytes(malformed_bvh.deep_hierarchy(depth, frames=2))
    data = read_bvh(src)
    data.motion = np.arange(data.motion.size, dtype=float).reshape(data.motion.shape) % 360
    out = tmp_path / "deep_out.bvh"
    write_bvh(out, data)
    back = read_bvh(out)
    assert back.joint_names == data.joint_names and back.parents == data.parents
    np.testing.assert_array_equal(back.motion, data.motion)
    lines = out.read_text().splitlines()
    # Indentation stops growing (the file stays linear in the depth).
    assert max(len(ln) - len(ln.lstrip("\t")) for ln in lines) == 32 + 2
    assert len(lines) == 1 + 4 * depth + 4 + depth + 3 + 2


def test_every_prefix_of_a_small_file_is_an_error_or_valid(tmp_path):
    data = malformed_bvh.SMALL
    path = tmp_path / "prefix.bvh"
    outcomes = {"valid": 0, "error": 0}
    for cut in range(len(data) + 1):
        path.write_bytes(data[:cut])
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", BvhWarning)  # "Frame Time: 0" cut from 0.04
                read_bvh(path)
            outcomes["valid"] += 1
        except BvhError as exc:
            assert len(str(exc).splitlines()) == 1 and str(exc).startswith(f"{path}")
            outcomes["error"] += 1
    # Only the cuts inside or after the last frame line's final value give a valid file.
    last = data.rstrip().rsplit(b"\n", 1)[1]
    assert outcomes["valid"] == len(data) - len(data.rstrip()) + len(last.split()[-1])
    assert outcomes["error"] == len(data) + 1 - outcomes["valid"]
