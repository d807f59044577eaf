"""Kick frames and a turntable of a sample, rendered by the real Blender binary (Debian's
blender 4.3.2 in the trixie chroot made by tools/setup_env.sh) with Workbench through Mesa EGL.

Runs from the core venv (no bpy): the scene is built by the chroot's Blender from a BVH, and the
product's render runner launches that Blender as its child.
"""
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


from addon.blender.render import runner  # noqa: E402  (no bpy: the host side of renders)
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


def test_kick_frames_and_turntable_with_real_blender(chroot_dir, chroot_scene):
    blend, name = chroot_scene
    out = chroot_dir / "out"
    job = {"kinds": ["kick-frames", "turntable"], "engine": "WORKBENCH",
           "resolution": [160, 120], "average": name, "takes": [], "frame_step": 30}
    child = runner.ChildRender(blend, out, job, blender=["blender"], chroot=ROOT).start()
    manifest = child.wait()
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
    with pytest.raises(runner.RenderError, match="BLENDER_NOPE") as err:
        runner.ChildRender(blend, chroot_dir / "bad", job, blender=["blender"],
                           chroot=ROOT).start().wait()
    assert err.value.returncode not in (0, None)
