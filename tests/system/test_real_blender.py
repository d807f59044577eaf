"""The extension and the batch command on a real Blender binary: Debian trixie's blender 4.3.2 in
a chroot (``tools/setup_env.sh chroot``), run through ``tools/chroot_blender.sh``.

Runs from the core's environment (no ``bpy`` needed here). Without the chroot the tests fail,
unless ``AVERAGE_ACTIONS_ALLOW_NO_CHROOT=1`` (then they skip).
"""
import json
import os
import shutil
import subprocess
import uuid
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
CACHE = Path(os.environ.get("AVERAGE_ACTIONS_CACHE", Path.home() / ".cache" / "average-actions"))
CHROOT = Path(os.environ.get("AVERAGE_ACTIONS_CHROOT", CACHE / "trixie"))
WRAPPER = REPO / "tools" / "chroot_blender.sh"
EXTENSION_FILES = ("__init__.py", "blender_manifest.toml", "LICENSE", "addon")


@pytest.fixture(scope="module")
def work():
    """A fresh folder inside the chroot with the extension sources and the sample takes:
    ``(path on the host, path inside the chroot)``."""
    if not (CHROOT / "usr" / "bin" / "blender").exists():
        msg = f"no Blender chroot at {CHROOT} (run tools/setup_env.sh chroot)"
        if os.environ.get("AVERAGE_ACTIONS_ALLOW_NO_CHROOT") == "1":
            pytest.skip(msg)
        pytest.fail(msg)
    if os.geteuid() != 0:
        pytest.fail("chroot needs root")
    inside = f"/tmp/aa-{uuid.uuid4().hex[:10]}"
    host = CHROOT / inside.lstrip("/")
    src = host / "ext"
    src.mkdir(parents=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for name in EXTENSION_FILES:
        p = REPO / name
        if p.is_dir():
            shutil.copytree(p, src / name, ignore=ignore)
        else:
            shutil.copy2(p, src / name)
    shutil.copytree(REPO / "sample_bvh", src / "sample_bvh", ignore=ignore)
    (host / "user").mkdir()
    (host / "dist").mkdir()
    yield host, inside
    shutil.rmtree(host, ignore_errors=True)


def blender(work, *args, cwd=None, timeout=900):
    host, inside = work
    env = dict(os.environ, BLENDER_USER_RESOURCES=f"{inside}/user")
    proc = subprocess.run(["bash", str(WRAPPER), "-C", cwd or inside, *args], capture_output=True,
                          text=True, timeout=timeout, env=env)
    return proc, proc.stdout + proc.stderr


def test_version(work):
    proc, out = blender(work, "-b", "--factory-startup", "--version")
    assert proc.returncode == 0 and "Blender 4.3.2" in out, out


def test_validate_build_install_enable(work):
    host, inside = work
    proc, out = blender(work, "-b", "--factory-startup", "--command", "extension", "validate",
                        f"{inside}/ext")
    assert proc.returncode == 0 and "Success" in out, out
    proc, out = blender(work, "-b", "--factory-startup", "--command", "extension", "build",
                        "--source-dir", f"{inside}/ext", "--output-dir", f"{inside}/dist")
    assert proc.returncode == 0, out
    zips = list((host / "dist").glob("*.zip"))
    assert len(zips) == 1, out
    names = zipfile.ZipFile(zips[0]).namelist()
    assert {n.split("/")[0] for n in names} <= {"__init__.py", "blender_manifest.toml", "LICENSE",
                                                 "addon"}, names
    script = (
        "import bpy, addon_utils, sys\n"
        f"res = bpy.ops.extensions.package_install_files(filepath='{inside}/dist/{zips[0].name}', "
        "repo='user_default', enable_on_install=True)\n"
        "assert res == {'FINISHED'}, res\n"
        "mod = 'bl_ext.user_default.average_actions'\n"
        "assert mod in bpy.context.preferences.addons, list(bpy.context.preferences.addons.keys())\n"
        "assert addon_utils.check(mod) == (True, True), addon_utils.check(mod)\n"
        "assert hasattr(bpy.types, 'VIEW3D_PT_average_actions')\n"
        "assert hasattr(bpy.types.Scene, 'average_actions')\n"
        "print('EXT-OK')\n"
    )
    proc, out = blender(work, "-b", "--factory-startup", "--python-exit-code", "1",
                        "--python-expr", script)
    assert proc.returncode == 0 and "EXT-OK" in out, out


def test_batch_averages_the_samples_and_the_bvh_imports_back(work):
    host, inside = work
    takes = sorted((host / "ext" / "sample_bvh").glob("take_*.bvh"))
    assert len(takes) >= 2
    rel = [f"sample_bvh/{p.name}" for p in takes]
    proc, out = blender(work, "-b", "--factory-startup", "--python-exit-code", "1",
                        "--python", "addon/cli.py", "--", *rel, "-o", f"{inside}/out",
                        cwd=f"{inside}/ext")
    assert proc.returncode == 0, out[-6000:]
    res = host / "out"
    for name in ("average.blend", "average.bvh", "metrics.json"):
        assert (res / name).is_file(), (name, out[-3000:])
    metrics = json.loads((res / "metrics.json").read_text())
    assert metrics["take_frames"] and len(metrics["take_frames"]) == len(takes)
    frames = metrics["frames"]
    assert frames == max(metrics["take_frames"])

    # the average imports back into Blender with the takes' bones and the average's frame count
    script = (
        "import bpy, json, addon_utils\n"
        "addon_utils.enable('io_anim_bvh', default_set=True)\n"
        "bpy.ops.wm.read_homefile(use_empty=True)\n"
        f"bpy.ops.import_anim.bvh(filepath='{inside}/out/average.bvh', axis_forward='Y', axis_up='Z')\n"
        "obj = [o for o in bpy.data.objects if o.type == 'ARMATURE'][0]\n"
        "a = obj.animation_data.action\n"
        "print('RESULT ' + json.dumps({'bones': [b.name for b in obj.data.bones], "
        "'range': list(a.frame_range)}))\n"
    )
    proc, out = blender(work, "-b", "--factory-startup", "--python-exit-code", "1",
                        "--python-expr", script)
    assert proc.returncode == 0, out
    line = [ln for ln in out.splitlines() if ln.startswith("RESULT ")][-1]
    back = json.loads(line[len("RESULT "):])
    joints = [ln.split()[1] for ln in takes[0].read_text().splitlines()
              if ln.strip().split()[:1] in (["ROOT"], ["JOINT"])]
    assert set(joints) <= set(back["bones"]), (joints, back["bones"])
    start, end = back["range"]
    assert int(round(end - start)) + 1 == frames


def test_wrapper_mounts_idempotently(work):
    for _ in range(2):
        proc, out = blender(work, "-b", "--factory-startup", "--version")
        assert proc.returncode == 0, out
    mounts = Path("/proc/mounts").read_text()
    for m in ("proc", "sys", "dev"):
        assert mounts.count(f" {CHROOT / m} ") == 1, m
