"""The batch command renders with --render, and a render failure is a non-zero exit."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.data_paths import import_or_require

REPO = Path(__file__).resolve().parents[2]
TAKES = sorted((REPO / "sample_bvh").glob("take_*.bvh"))[:3]


def run_batch(*args, env=None):
    env = dict(os.environ, **(env or {}))
    env.pop("PYTHONPATH", None)
    return subprocess.run([sys.executable, str(REPO / "addon" / "cli.py"), *map(str, TAKES), *map(str, args)],
                          cwd=REPO, env=env, capture_output=True, text=True, timeout=900)


@pytest.fixture
def bpy_here():
    """The batch renders through the bpy module of this Python."""
    import_or_require("bpy", "BPY")


def test_batch_renders_kick_frames_into_the_output_folder(bpy_here, tmp_path):
    out = tmp_path / "out"
    proc = run_batch("-o", out, "--iterations", "2", "--render", "kick-frames", "--frames", "1,110",
                     "--resolution", "160x120", "--quiet")
    assert proc.returncode == 0, proc.stderr[-3000:]
    frames = sorted((out / "renders" / "kick_frames").glob("frame_*.png"))
    assert [f.name for f in frames] == ["frame_0001.png", "frame_0110.png"]
    assert (out / "renders" / "kick_frames" / "contact_sheet.png").is_file()
    for name in ("average.blend", "average.bvh", "metrics.json", "report.html", "distances.csv"):
        assert (out / name).is_file(), name
    assert json.loads((out / "metrics.json").read_text())["backend"] == "blender"
    # the report shows the contact sheet
    assert "Key frames" in (out / "report.html").read_text()
    # nothing was written outside the output folder's renders/ and the result files
    assert not list(tmp_path.glob("*.png"))


def test_bad_render_kind_is_refused_before_any_work(tmp_path):
    proc = run_batch("-o", tmp_path / "out", "--iterations", "1", "--render", "poster")
    assert proc.returncode == 2 and "unknown kind" in proc.stderr
    assert not (tmp_path / "out").exists()


def test_batch_render_failure_exits_3_with_a_clear_message(bpy_here, tmp_path):
    # without a usable EGL driver the Workbench child cannot get a GPU context and dies
    env = {"__EGL_VENDOR_LIBRARY_FILENAMES": str(tmp_path / "no-such-vendor.json"),
           "__EGL_VENDOR_LIBRARY_DIRS": str(tmp_path), "LIBGL_DRIVERS_PATH": str(tmp_path)}
    out = tmp_path / "out"
    proc = run_batch("-o", out, "--iterations", "1", "--render", "kick-frames", "--frames", "1",
                     "--resolution", "32x32", "--quiet", env=env)
    assert proc.returncode == 3, (proc.returncode, proc.stderr[-2000:])
    assert "rendering failed" in proc.stderr and "WORKBENCH" in proc.stderr
    # the averaging itself was still written; no render files were left pretending success
    assert (out / "average.blend").is_file() and (out / "metrics.json").is_file()
    kick = out / "renders" / "kick_frames"
    assert not kick.exists() or not list(kick.glob("*.png"))
