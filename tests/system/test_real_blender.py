"""The extension and the batch command on a real Blender binary: Debian trixie's blender 4.3.2 in
a chroot (``tools/setup_env.sh chroot``), run through ``tools/chroot_blender.sh``.

Runs from the core's environment (no ``bpy`` needed here). Without the chroot the tests
skip, or fail with ``AVERAGE_ACTIONS_REQUIRE_CHROOT=1``.

The compiled DTW backend runs there twice: from the linux-x64 cp313 zip of
``tools/build_extension.py`` (its bundled numba goes before Debian's on ``sys.path``), and from
the plain zip with Debian's own python3-numba 0.61.2. The wheel test skips when the wheels cannot
be downloaded, unless ``AVERAGE_ACTIONS_REQUIRE_WHEELS=1``.
"""
import importlib.util
import json
import os
import shutil
import subprocess
import sys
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
        from tests.data_paths import require
        require("CHROOT", False, msg)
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


def blender(work, *args, cwd=None, timeout=900, user="user"):
    host, inside = work
    env = dict(os.environ, BLENDER_USER_RESOURCES=f"{inside}/{user}")
    env.pop("NUMBA_DISABLE_JIT", None)
    env.pop("NUMBA_CACHE_DIR", None)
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


# --------------------------------------------------------------------------------------------
# The compiled DTW backend in Blender 4.3.2 (Python 3.13)

def _build_extension_module():
    spec = importlib.util.spec_from_file_location("build_extension", REPO / "tools" / "build_extension.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("build_extension", mod)
    spec.loader.exec_module(mod)
    return mod


BLENDER_EXT = CHROOT / "usr" / "share" / "blender" / "scripts" / "addons_core" / "bl_pkg" / "cli" / "blender_ext.py"
MOD = "bl_ext.user_default.average_actions"
INSTALL = (
    "import bpy, addon_utils, sys\n"
    "res = bpy.ops.extensions.package_install_files(filepath=sys.argv[-1], repo='user_default', "
    "enable_on_install=True)\n"
    "assert res == {'FINISHED'}, res\n"
    f"assert addon_utils.check('{MOD}') == (True, True), addon_utils.check('{MOD}')\n"
    "print('INSTALL-OK')\n"
)
# A fresh Blender on the same user folder (as after a restart): the extension's DTW module
# picks its backend, compiles (or loads numba's cache); the compiled result must equal numpy's.
RUN = f"""
import importlib, json, sys
import addon_utils
import numpy as np
addon_utils.enable('{MOD}', default_set=True)
assert addon_utils.check('{MOD}')[1], addon_utils.check('{MOD}')
dtw = importlib.import_module('{MOD}.addon.core.dtw')
import numba
out = dict(python=list(sys.version_info[:2]), numba=numba.__version__, numba_file=numba.__file__,
           numpy=np.__version__, dtw_file=dtw.__file__, auto=dtw.resolve_backend('auto'))
messages = []
out['warm_up_s'] = dtw.warm_up(progress=messages.append)
out['compile_messages'] = messages
out['status'] = {{k: (v if isinstance(v, (bool, int, float, str, type(None))) else str(v))
                 for k, v in dtw.backend_status().items()}}
rng = np.random.default_rng(3)
q = rng.normal(size=(2, 3, 30, 4))
q /= np.linalg.norm(q, axis=-1, keepdims=True)
x, y = q[0], q[1][:, :24]
fast = dtw.dtw(x, y, backend='numba')
ref = dtw.dtw(x, y, backend='numpy')
out['cost_numba'] = [float(c) for c in fast.cost]
out['cost_numpy'] = [float(c) for c in ref.cost]
out['paths_equal'] = bool(np.array_equal(fast.path_i, ref.path_i) and
                          np.array_equal(fast.path_j, ref.path_j) and
                          np.array_equal(fast.path_valid, ref.path_valid))
print('RUN ' + json.dumps(out))
"""


def _install_and_run(work, zip_inside, user):
    """Install ``zip_inside`` into a fresh user folder, then run ``RUN`` in a new Blender."""
    host, inside = work
    (host / user).mkdir()
    proc, out = blender(work, "-b", "--factory-startup", "--python-exit-code", "1",
                        "--python-expr", INSTALL, "--", zip_inside, user=user)
    assert proc.returncode == 0 and "INSTALL-OK" in out, out[-4000:]
    proc, out = blender(work, "-b", "--factory-startup", "--python-exit-code", "1",
                        "--python-expr", RUN, user=user)
    lines = [ln for ln in out.splitlines() if ln.startswith("RUN ")]
    assert proc.returncode == 0 and lines, out[-4000:]
    return json.loads(lines[-1][4:])


def _check_compiled(run):
    print("run", run)
    assert run["python"] == [3, 13], run
    assert run["auto"] == "numba", run
    assert run["status"]["available"] is True and run["status"]["compiled"] is True, run
    assert run["status"]["version"] == run["numba"] and run["status"]["reason"] == "", run
    assert run["compile_messages"], run  # a fresh user folder: compiled, not from a cache
    assert run["paths_equal"], run
    assert run["cost_numba"] == pytest.approx(run["cost_numpy"], rel=1e-12, abs=1e-12), run


def test_wheel_zip_runs_the_bundled_numba(work):
    """The linux-x64 cp313 zip, built by Blender 4.3.2's own builder and validated by the real
    Blender: its numba, not Debian's, compiles the DTW."""
    host, inside = work
    be = _build_extension_module()
    lock = be.read_lock()
    try:
        be.fetch_wheels(lock, ["3.13"], ["linux-x64"], log=lambda m: None)
    except be.WheelDownloadError as ex:
        if os.environ.get("AVERAGE_ACTIONS_REQUIRE_WHEELS") == "1":
            pytest.fail(f"wheels needed (AVERAGE_ACTIONS_REQUIRE_WHEELS=1): {ex}")
        pytest.skip(f"wheels not available: {ex}")
    built = be.build(platforms=["linux-x64"], pythons=["3.13"], plain=False,
                     out_dir=host / "dist-wheels", builder=be.Builder.from_script(BLENDER_EXT),
                     log=lambda m: None)
    assert [b.path.name for b in built] == ["average_actions-1.0.0-linux_x64-cp313.zip"]
    zip_inside = f"{inside}/dist-wheels/{built[0].path.name}"
    proc, out = blender(work, "-b", "--factory-startup", "--command", "extension", "validate",
                        zip_inside)
    assert proc.returncode == 0 and "Success" in out, out

    run = _install_and_run(work, zip_inside, "user-wheels")
    site = f"{inside}/user-wheels/extensions/.local/lib/python3.13/site-packages/"
    assert run["numba"] == lock.pins["numba"] and run["numba_file"].startswith(site), run
    assert run["dtw_file"].startswith(f"{inside}/user-wheels/extensions/"), run
    _check_compiled(run)


def test_plain_zip_runs_debians_numba(work):
    """Without bundled wheels the extension uses the numba of Blender's Python: Debian's
    python3-numba (tools/setup_env.sh installs it in the chroot)."""
    host, inside = work
    if not list((CHROOT / "usr" / "lib" / "python3" / "dist-packages").glob("numba/__init__.py")):
        pytest.fail(f"no python3-numba in {CHROOT} (run tools/setup_env.sh chroot)")
    (host / "dist-plain").mkdir()
    proc, out = blender(work, "-b", "--factory-startup", "--command", "extension", "build",
                        "--source-dir", f"{inside}/ext", "--output-dir", f"{inside}/dist-plain")
    assert proc.returncode == 0, out
    zips = list((host / "dist-plain").glob("*.zip"))
    assert len(zips) == 1 and not [n for n in zipfile.ZipFile(zips[0]).namelist() if n.endswith(".whl")]
    run = _install_and_run(work, f"{inside}/dist-plain/{zips[0].name}", "user-plain")
    assert run["numba_file"].startswith("/usr/lib/python3/dist-packages/numba/"), run
    _check_compiled(run)


def test_build_script_with_the_real_blender_binary(work):
    """``tools/build_extension.py --blender blender`` inside the chroot (Debian's Python 3.13,
    Blender 4.3.2's ``--command extension build --split-platforms`` and ``validate``), wheels
    from a cache copied in (``--offline``)."""
    host, inside = work
    be = _build_extension_module()
    lock = be.read_lock()
    try:
        files = be.fetch_wheels(lock, ["3.13"], ["linux-x64"], log=lambda m: None)
    except be.WheelDownloadError as ex:
        if os.environ.get("AVERAGE_ACTIONS_REQUIRE_WHEELS") == "1":
            pytest.fail(f"wheels needed (AVERAGE_ACTIONS_REQUIRE_WHEELS=1): {ex}")
        pytest.skip(f"wheels not available: {ex}")
    proc, out = blender(work, "-b", "--factory-startup", "--version")  # mounts /proc, /sys, /dev
    assert proc.returncode == 0, out
    tree = host / "tree"
    shutil.copytree(host / "ext", tree, ignore=shutil.ignore_patterns("sample_bvh"))
    (tree / "tools").mkdir()
    for name in ("build_extension.py", "wheels.lock"):
        shutil.copy2(REPO / "tools" / name, tree / "tools" / name)
    (host / "cache").mkdir()
    for path in files[("3.13", "linux-x64")]:
        shutil.copy2(path, host / "cache" / path.name)
    proc = subprocess.run(
        ["chroot", str(CHROOT), "/bin/sh", "-c",
         f"cd {inside}/tree && HOME={inside} python3 tools/build_extension.py --blender blender "
         f"--platform linux-x64 --python 3.13 --offline --cache {inside}/cache"],
        capture_output=True, text=True, timeout=900)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out
    assert "validated by /usr/bin/blender --command extension" in out, out
    zips = sorted(p.name for p in (tree / "dist").glob("*.zip"))
    assert zips == ["average_actions-1.0.0-linux_x64-cp313.zip", "average_actions-1.0.0.zip"], zips
    names = zipfile.ZipFile(tree / "dist" / zips[0]).namelist()
    assert sorted(n for n in names if n.endswith(".whl")) == \
        sorted(f"wheels/{w.filename}" for w in lock.select("3.13", "linux-x64"))
