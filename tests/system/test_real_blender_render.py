"""Kick frames and a turntable of a sample, rendered by the real Blender binary (Debian's
blender 4.3.2 in the trixie chroot made by tools/setup_env.sh) with Workbench through Mesa EGL.

Runs from the core venv (no bpy): the scene is built by the chroot's Blender from a BVH, and the
product's render runner, run by the chroot's Python from a copy of ``addon/``, launches that
Blender as its child.
"""
import json
import os
import re
import shutil
import subprocess
import uuid
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
RENDER = REPO / "addon" / "blender" / "render"
CACHE = Path(os.environ.get("AVERAGE_ACTIONS_CACHE", Path.home() / ".cache" / "average-actions"))
ROOT = CACHE / "trixie"


from tests.pngs import read_png  # noqa: E402

BUILD_SCENE = """
import sys, addon_utils, bpy
bvh, blend = sys.argv[sys.argv.index("--") + 1:]
bpy.ops.wm.read_factory_settings(use_empty=True)
addon_utils.enable("io_anim_bvh", default_set=True)
bpy.ops.import_anim.bvh(filepath=bvh, frame_start=1, use_fps_scale=False,
                        update_scene_duration=True)
bpy.ops.wm.save_as_mainfile(filepath=blend)
print("ARMATURE", bpy.context.active_object.name)
"""

# the render runner (the host side of renders, no bpy) inside the chroot: its manifest or its error
RUN_RENDER = """
import json, sys
sys.path.insert(0, sys.argv[1])
from addon.blender.render import runner
try:
    child = runner.ChildRender(sys.argv[2], sys.argv[3], json.loads(sys.argv[4]), blender=["blender"])
    manifest = child.start().wait()
    print("RESULT " + json.dumps({"manifest": manifest}, default=str))
except runner.RenderError as exc:
    print("RESULT " + json.dumps({"error": str(exc), "returncode": exc.returncode}))
"""


def _sample_bvh():
    files = sorted((REPO / "sample_bvh").glob("take_*.bvh"))
    if not files:
        files = sorted((REPO.parent / "shared" / "data" / "karate" / "ShoriunRiu_1" /
                        "mae_geri_right").glob("sample*.bvh"))
    if not files:
        pytest.skip("no sample BVH")
    return files[0]


@pytest.fixture(scope="module")
def chroot_dir():
    problem = None
    if not (ROOT / "usr" / "bin" / "blender").exists():
        problem = f"no blender in {ROOT} (run tools/setup_env.sh chroot)"
    elif os.geteuid() != 0:
        problem = "chroot needs root"
    if problem:
        from tests.data_paths import require
        require("CHROOT", False, problem)
    for m in ("proc", "sys", "dev"):
        target = ROOT / m
        if subprocess.run(["mountpoint", "-q", str(target)]).returncode != 0:
            subprocess.run(["mount", "--bind", f"/{m}", str(target)], check=True)
    work = ROOT / "tmp" / f"average_actions_render_{uuid.uuid4().hex[:8]}"
    work.mkdir(parents=True)
    shutil.copytree(REPO / "addon", work / "src" / "addon", ignore=shutil.ignore_patterns("__pycache__"))
    (work / "render.py").write_text(RUN_RENDER)
    yield work
    shutil.rmtree(work, ignore_errors=True)


@pytest.fixture(scope="module")
def chroot_scene(chroot_dir):
    bvh = chroot_dir / "take.bvh"
    text = _sample_bvh().read_text()
    if re.search(r"Frame Time:\s*0(\.0*)?\s*$", text, re.M):
        text = re.sub(r"Frame Time:\s*\S+", "Frame Time: 0.01", text)
    bvh.write_text(text)
    (chroot_dir / "build.py").write_text(BUILD_SCENE)
    inside = "/" + str(chroot_dir.relative_to(ROOT))
    proc = subprocess.run(
        ["chroot", str(ROOT), "blender", "-b", "--factory-startup", "--python-exit-code", "1",
         "--python", f"{inside}/build.py", "--", f"{inside}/take.bvh", f"{inside}/scene.blend"],
        capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    name = re.search(r"^ARMATURE (.+)$", proc.stdout, re.M).group(1)
    return chroot_dir / "scene.blend", name


def inside(path) -> str:
    return "/" + str(Path(path).relative_to(ROOT))


def render_in_chroot(chroot_dir, blend, out, job) -> dict:
    """The runner's result in the chroot: ``{"manifest"}`` (paths on the host) or
    ``{"error", "returncode"}``."""
    proc = subprocess.run(["chroot", str(ROOT), "python3", inside(chroot_dir / "render.py"),
                           inside(chroot_dir / "src"), inside(blend), inside(out), json.dumps(job)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    result = json.loads(proc.stdout.split("RESULT ")[-1])
    for m in result.get("manifest", {}).get("kinds", {}).values():
        m["files"] = [ROOT / f.lstrip("/") for f in m["files"]]
        for key in ("contact_sheet", "mp4"):
            m[key] = m.get(key) and ROOT / m[key].lstrip("/")
    return result


def test_kick_frames_and_turntable_with_real_blender(chroot_dir, chroot_scene):
    blend, name = chroot_scene
    out = chroot_dir / "out"
    job = {"kinds": ["kick-frames", "turntable"], "engine": "WORKBENCH",
           "resolution": [160, 120], "average": name, "takes": [], "frame_step": 30}
    manifest = render_in_chroot(chroot_dir, blend, out, job)["manifest"]
    assert manifest["blender"].startswith("4.3")
    kick = manifest["kinds"]["kick-frames"]
    assert kick["engine"] == "BLENDER_WORKBENCH" and len(kick["files"]) >= 3
    imgs = [read_png(f) for f in kick["files"]]
    for f, img in zip(kick["files"], imgs):
        assert Path(f).parent == out / "renders" / "kick_frames"
        assert img.shape[:2] == (120, 160) and img[..., :3].std() > 12
        px = img[..., :3].astype(int)
        body = (px[..., 0] > px[..., 1] + 35) & (px[..., 0] > px[..., 2] + 70)
        assert 0.01 < body.mean() < 0.35
    assert np.abs(imgs[0].astype(int) - imgs[len(imgs) // 2]).mean() > 1.0
    sheet = read_png(kick["contact_sheet"])
    n = len(imgs)
    cols = n if n <= 4 else (n + 1) // 2 if n <= 8 else 4
    assert sheet.shape[1] >= cols * 160 and sheet.shape[0] >= -(-n // cols) * 120
    tt = manifest["kinds"]["turntable"]
    assert len(tt["files"]) >= 5
    frames = [read_png(f) for f in tt["files"]]
    assert all(np.abs(a.astype(int) - b).mean() > 0.3 for a, b in zip(frames, frames[1:]))
    if tt["mp4"]:
        assert Path(tt["mp4"]).stat().st_size > 1000


def test_engine_failure_in_real_blender(chroot_dir, chroot_scene):
    blend, name = chroot_scene
    job = {"kinds": ["kick-frames"], "engine": "BLENDER_NOPE", "resolution": [32, 24],
           "average": name, "frames": [1]}
    result = render_in_chroot(chroot_dir, blend, chroot_dir / "bad", job)
    assert "BLENDER_NOPE" in result["error"]
    assert result["returncode"] not in (0, None)
