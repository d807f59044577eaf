"""The extension validates with Blender's own validator (and Blender's tag list), builds into a
zip holding only what it needs, installs from that zip and enables."""
import os
import subprocess
import sys
import zipfile
from pathlib import Path

from tests.data_paths import import_or_require  # noqa: E402

bpy = import_or_require("bpy", "BPY")

REPO = Path(__file__).resolve().parents[2]


def _scripts():
    root = Path(bpy.__file__).resolve().parent
    for d in sorted(root.glob("[0-9]*.[0-9]*")):
        if (d / "scripts").is_dir():
            return d / "scripts"
    return Path(bpy.utils.resource_path("LOCAL")) / "scripts"


SCRIPTS = _scripts()
BLENDER_EXT = SCRIPTS / "addons_core" / "bl_pkg" / "cli" / "blender_ext.py"
TAGS = SCRIPTS / "modules" / "_bpy_internal" / "extensions" / "tags.py"


def _ext(*args):
    return subprocess.run([sys.executable, str(BLENDER_EXT), *args, "--valid-tags", str(TAGS)],
                          capture_output=True, text=True, timeout=300)


def build_zip(out_dir):
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    proc = _ext("build", "--source-dir", str(REPO), "--output-dir", str(out_dir))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    zips = sorted(Path(out_dir).glob("*.zip"))
    assert len(zips) == 1, zips
    return zips[0]


def test_validate():
    proc = _ext("validate", str(REPO))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "Success" in proc.stdout


def test_manifest_fields():
    import tomllib
    m = tomllib.loads((REPO / "blender_manifest.toml").read_text())
    assert m["id"] == "average_actions" and m["schema_version"] == "1.0.0"
    assert m["blender_version_min"] == "4.2.0" and m["tags"] == ["Animation"]
    assert len(m["tagline"]) <= 64 and not m["tagline"].endswith(".")
    assert m["license"] == ["SPDX:GPL-3.0-or-later"] and "files" in m["permissions"]


INSTALL_SCRIPT = r"""
import os, sys
import bpy, addon_utils
zip_path = sys.argv[1]
repo = "user_default"
repos = [r.module for r in bpy.context.preferences.extensions.repos]
assert repo in repos, repos
res = bpy.ops.extensions.package_install_files(filepath=zip_path, repo=repo, enable_on_install=True)
assert res == {"FINISHED"}, res
mod = "bl_ext.user_default.average_actions"
assert mod in bpy.context.preferences.addons, list(bpy.context.preferences.addons.keys())
assert addon_utils.check(mod) == (True, True), addon_utils.check(mod)
assert hasattr(bpy.types, "VIEW3D_PT_average_actions")
assert hasattr(bpy.types.Scene, "average_actions")
assert "anim.average_actions" in {f"{m}.{o}" for m in dir(bpy.ops) for o in dir(getattr(bpy.ops, m)) if m == "anim"}
# The plain zip bundles no numba: where this Python has none either, DTW runs on numpy and
# says why; the default backend works either way.
import importlib, importlib.util
import numpy as np
dtw = importlib.import_module(mod + ".addon.core.dtw")
has_numba = importlib.util.find_spec("numba") is not None
assert dtw.resolve_backend("auto") == ("numba" if has_numba else "numpy"), dtw.backend_status()
status = dtw.backend_status()
assert status["available"] is has_numba, status
if not has_numba:
    assert status["reason"] and status["version"] is None and not status["compiled"], status
q = np.random.default_rng(0).normal(size=(2, 3, 12, 4))
q /= np.linalg.norm(q, axis=-1, keepdims=True)
assert dtw.dtw(q[0], q[1]).cost.shape == (3,)
print("BACKEND", dtw.resolve_backend("auto"), status["reason"], flush=True)
addon_utils.disable(mod)
assert not hasattr(bpy.types.Scene, "average_actions")
print("EXT-OK", flush=True)
os._exit(0)
"""


def test_build_install_enable(tmp_path):
    zip_path = build_zip(tmp_path / "dist")
    names = set(zipfile.ZipFile(zip_path).namelist())
    assert {"__init__.py", "blender_manifest.toml", "LICENSE", "addon/__init__.py",
            "addon/cli.py", "addon/core/__init__.py", "addon/core/pipeline.py",
            "addon/blender/registration.py", "addon/blender/batch.py"} <= names
    # nothing but the extension: no tests, benchmarks, sample takes, tools, docs
    assert {n.split("/")[0] for n in names} <= {"__init__.py", "blender_manifest.toml", "LICENSE",
                                                 "addon"}, sorted(names)
    assert not [n for n in names if "__pycache__" in n]
    script = tmp_path / "install.py"
    script.write_text(INSTALL_SCRIPT)
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    proc = subprocess.run([sys.executable, str(script), str(zip_path)], capture_output=True,
                          text=True, timeout=300, env=env)
    assert proc.returncode == 0 and "EXT-OK" in proc.stdout, (proc.stdout + proc.stderr)[-4000:]


def test_build_script_makes_the_missing_output_folder(tmp_path):
    """``tools/build_extension.py --plain-only`` builds the same zip as Blender's builder,
    into an output folder it creates (Blender's builder fails when it is missing)."""
    out = tmp_path / "fresh" / "dist"
    proc = subprocess.run([sys.executable, str(REPO / "tools" / "build_extension.py"), "--plain-only",
                           "--output-dir", str(out)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    zips = sorted(out.glob("*.zip"))
    assert [z.name for z in zips] == ["average_actions-1.0.0.zip"], zips
    reference = build_zip(tmp_path / "reference")
    assert sorted(zipfile.ZipFile(zips[0]).namelist()) == sorted(zipfile.ZipFile(reference).namelist())
