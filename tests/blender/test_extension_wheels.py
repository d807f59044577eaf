"""The platform zips of ``tools/build_extension.py``: the linux-x64 cp311 zip (numba and llvmlite
wheels bundled) builds, holds exactly the pinned wheels, validates with this Blender's
validator, installs into a fresh user folder, and in a fresh Blender process the extension's DTW
runs compiled with the bundled numba (not one from this environment).

The wheels are downloaded once into ``~/.cache/average-actions/wheels``. Without network to the
package index (and nothing cached) the tests that need them skip, unless
``AVERAGE_ACTIONS_REQUIRE_WHEELS=1`` (then they fail). All six platform zips are built and
validated only with ``AVERAGE_ACTIONS_ALL_PLATFORMS=1`` (four more wheel sets to download once,
about 180 MB); Windows and macOS zips cannot be run here.
"""
import importlib.util
import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from tests.data_paths import import_or_require  # noqa: E402

bpy = import_or_require("bpy", "BPY")

REPO = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("build_extension", REPO / "tools" / "build_extension.py")
be = importlib.util.module_from_spec(_spec)
sys.modules.setdefault("build_extension", be)
_spec.loader.exec_module(be)

PYTHON = f"{sys.version_info.major}.{sys.version_info.minor}"
MOD = "bl_ext.user_default.average_actions"


def _builder():
    scripts = be._scripts_of_bpy()
    assert scripts is not None, "the bpy module's scripts folder was not found"
    return be.Builder.from_script(scripts / "addons_core" / "bl_pkg" / "cli" / "blender_ext.py")


def _fetch(lock, pythons, platforms):
    try:
        return be.fetch_wheels(lock, pythons, platforms, log=lambda m: None)
    except be.WheelDownloadError as ex:
        if os.environ.get("AVERAGE_ACTIONS_REQUIRE_WHEELS") == "1":
            pytest.fail(f"wheels needed (AVERAGE_ACTIONS_REQUIRE_WHEELS=1): {ex}")
        pytest.skip(f"wheels not available: {ex}")


@pytest.fixture(scope="module")
def lock():
    return be.read_lock()


@pytest.fixture(scope="module")
def linux_zip(lock, tmp_path_factory):
    """The linux-x64 zip for this Python (3.11 in every bpy module), built and validated."""
    _fetch(lock, [PYTHON], ["linux-x64"])
    out = tmp_path_factory.mktemp("dist")
    built = be.build(platforms=["linux-x64"], pythons=[PYTHON], plain=False, out_dir=out,
                     builder=_builder(), log=lambda m: None)
    assert [b.path.name for b in built] == [f"average_actions-1.0.0-linux_x64-cp{PYTHON.replace('.', '')}.zip"]
    return built[0].path


def test_lock_pins_one_numba_llvmlite_pair_for_every_platform_and_python(lock):
    assert set(lock.pins) == {"numba", "llvmlite"}
    assert {"3.11", "3.13"} <= set(lock.pythons)
    for py in lock.pythons:
        for platform in be.PLATFORMS:
            got = sorted((w.name, w.version) for w in lock.select(py, platform))
            assert got == [("llvmlite", lock.pins["llvmlite"]), ("numba", lock.pins["numba"])], \
                (py, platform, got)


def test_repository_manifest_lists_no_wheels():
    """The plain build (README, tests/blender/test_extension.py) needs none on disk."""
    import tomllib
    m = tomllib.loads((REPO / "blender_manifest.toml").read_text())
    assert "wheels" not in m and "platforms" not in m


def test_bad_lock_lines_name_the_file_and_line(tmp_path):
    lock = tmp_path / "wheels.lock"
    lock.write_text("numba==0.68.1\nllvmlite==0.50.0\nnumba-0.68.1-cp311-cp311-win_amd64.whl xyz\n")
    with pytest.raises(be.BuildError, match=r"wheels\.lock:3: .*sha256"):
        be.read_lock(lock)
    lock.write_text("numba==0.68.1\nnumpy==2.0.0\n")
    with pytest.raises(be.BuildError, match="numpy must not be bundled"):
        be.read_lock(lock)
    lock.write_text("numba==0.68.1\nnumba-0.61.2-cp311-cp311-win_amd64.whl " + "0" * 64 + "\n")
    with pytest.raises(be.BuildError, match="does not match the pin numba==0.68.1"):
        be.read_lock(lock)


def test_a_download_with_another_hash_is_refused(tmp_path, monkeypatch, lock):
    """What pip hands over must have the lock's sha256; nothing else enters the cache."""
    def fake_pip(pins, python, platform, dest):
        for w in lock.select(python, platform):
            (dest / w.filename).write_bytes(b"not the wheel")
    monkeypatch.setattr(be, "_pip_download", fake_pip)
    with pytest.raises(be.BuildError, match="has sha256 .* the lock says") as ex:
        be.fetch_wheels(lock, ["3.11"], ["windows-x64"], cache=tmp_path, log=lambda m: None)
    assert not isinstance(ex.value, be.WheelDownloadError)
    assert not list(tmp_path.glob("*.whl"))


def test_linux_zip_holds_the_pinned_wheels_and_validates(linux_zip, lock):
    import tomllib
    zf = zipfile.ZipFile(linux_zip)
    names = zf.namelist()
    assert {n.split("/")[0] for n in names} == {"__init__.py", "blender_manifest.toml", "LICENSE",
                                               "addon", "wheels"}, sorted(names)
    expected = lock.select(PYTHON, "linux-x64")
    assert sorted(n for n in names if n.startswith("wheels/")) == sorted(f"wheels/{w.filename}" for w in expected)
    assert not [n for n in names if "numpy" in n.lower() or "__pycache__" in n]
    m = tomllib.loads(zf.read("blender_manifest.toml").decode())
    assert m["build"]["generated"]["platforms"] == ["linux-x64"]
    assert sorted(m["build"]["generated"]["wheels"]) == sorted(f"./wheels/{w.filename}" for w in expected)
    if PYTHON == "3.11":
        assert m["blender_version_max"] == "5.1.0"
    out = _builder().validate(linux_zip)
    assert "Success" in out


def test_all_platform_zips_build_and_validate(lock, tmp_path):
    if os.environ.get("AVERAGE_ACTIONS_ALL_PLATFORMS") != "1":
        pytest.skip("set AVERAGE_ACTIONS_ALL_PLATFORMS=1 to build the Windows and macOS zips too")
    _fetch(lock, lock.pythons, list(be.PLATFORMS))
    built = be.build(plain=True, out_dir=tmp_path, builder=_builder(), log=lambda m: None)
    assert len(built) == 1 + len(lock.pythons) * len(be.PLATFORMS)
    for b in built[1:]:
        names = zipfile.ZipFile(b.path).namelist()
        assert sorted(n for n in names if n.endswith(".whl")) == \
            sorted(f"wheels/{w.filename}" for w in lock.select(b.python, b.platform))


INSTALL = r"""
import os, sys
import bpy, addon_utils
res = bpy.ops.extensions.package_install_files(filepath=sys.argv[1], repo="user_default",
                                               enable_on_install=True)
assert res == {"FINISHED"}, res
assert addon_utils.check(%(mod)r) == (True, True), addon_utils.check(%(mod)r)
print("INSTALL-OK", flush=True)
os._exit(0)
""" % {"mod": MOD}

# A fresh Blender on the same user folder: the extensions' site-packages go on sys.path at
# startup, as after a restart; the extension's own DTW module picks its backend, compiles (or
# loads from numba's cache) and must give numpy's result.
RUN = r"""
import importlib, json, os, sys, time
import bpy, addon_utils
import numpy as np
addon_utils.enable(%(mod)r, default_set=True)
assert addon_utils.check(%(mod)r)[1], addon_utils.check(%(mod)r)
dtw = importlib.import_module(%(mod)r + ".addon.core.dtw")
import numba
out = {"numba": numba.__version__, "numba_file": numba.__file__, "numpy": np.__version__,
       "dtw_file": dtw.__file__, "auto": dtw.resolve_backend("auto")}
messages = []
out["warm_up_s"] = dtw.warm_up(progress=messages.append)
out["compile_messages"] = messages
out["status"] = {k: (v if isinstance(v, (bool, int, float, str, type(None))) else str(v))
                 for k, v in dtw.backend_status().items()}
rng = np.random.default_rng(3)
q = rng.normal(size=(2, 3, 30, 4))
q /= np.linalg.norm(q, axis=-1, keepdims=True)
x, y = q[0], q[1][:, :24]
t0 = time.perf_counter()
fast = dtw.dtw(x, y, backend="numba")
out["first_call_s"] = time.perf_counter() - t0
ref = dtw.dtw(x, y, backend="numpy")
out["cost_numba"] = [float(c) for c in fast.cost]
out["cost_numpy"] = [float(c) for c in ref.cost]
out["paths_equal"] = bool(np.array_equal(fast.path_i, ref.path_i) and
                          np.array_equal(fast.path_j, ref.path_j) and
                          np.array_equal(fast.path_valid, ref.path_valid))
print("RUN " + json.dumps(out), flush=True)
os._exit(0)
""" % {"mod": MOD}


def _child(script, args, user, tmp_path, name):
    path = tmp_path / name
    path.write_text(script)
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(user))
    env.pop("NUMBA_DISABLE_JIT", None)
    env.pop("NUMBA_CACHE_DIR", None)
    env.pop("AVERAGE_ACTIONS_DTW_BACKEND", None)
    return subprocess.run([sys.executable, str(path), *args], capture_output=True, text=True,
                          timeout=600, env=env, cwd=str(tmp_path))


def _run(user, tmp_path):
    proc = _child(RUN, [], user, tmp_path, "run.py")
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("RUN ")]
    assert proc.returncode == 0 and lines, (proc.stdout + proc.stderr)[-4000:]
    return json.loads(lines[-1][4:])


def test_installed_zip_runs_the_compiled_backend(linux_zip, lock, tmp_path):
    user = tmp_path / "user"
    proc = _child(INSTALL, [str(linux_zip)], user, tmp_path, "install.py")
    assert proc.returncode == 0 and "INSTALL-OK" in proc.stdout, (proc.stdout + proc.stderr)[-4000:]
    site = user / "extensions" / ".local" / "lib" / f"python{PYTHON}" / "site-packages"
    assert (site / "numba" / "__init__.py").is_file() and (site / "llvmlite").is_dir()
    extension = user / "extensions" / "user_default" / "average_actions"

    first = _run(user, tmp_path)
    print("first run", first)
    # the bundled numba, from the extensions' site-packages, not from this environment
    assert first["numba"] == lock.pins["numba"], first
    assert Path(first["numba_file"]).resolve().is_relative_to(site.resolve()), first
    assert Path(first["dtw_file"]).resolve().is_relative_to(extension.resolve()), first
    assert first["auto"] == "numba", first
    assert first["status"]["available"] is True and first["status"]["compiled"] is True, first
    assert first["status"]["version"] == lock.pins["numba"] and first["status"]["reason"] == "", first
    assert first["compile_messages"], first  # a fresh install compiles
    assert first["paths_equal"], first
    assert first["cost_numba"] == pytest.approx(first["cost_numpy"], rel=1e-12, abs=1e-12), first
    # numba's cache goes beside the installed module
    assert list((extension / "addon" / "core" / "__pycache__").glob("dtw_kernels.*.nbi")), \
        sorted(p.name for p in (extension / "addon" / "core").rglob("*"))

    # a second Blender loads the kernels from that cache: no compile
    second = _run(user, tmp_path)
    print("second run", second)
    assert second["auto"] == "numba" and second["status"]["compiled"] is True, second
    assert second["compile_messages"] == [], second
    assert second["cost_numba"] == first["cost_numba"] and second["paths_equal"], second


FALLBACK = r"""
import importlib, json, os, sys
import bpy, addon_utils
import numpy as np
out = {"blender": list(bpy.app.version)}
try:
    res = bpy.ops.extensions.package_install_files(filepath=sys.argv[1], repo="user_default",
                                                   enable_on_install=True)
except RuntimeError as ex:
    out["refused"] = str(ex)
    print("FALLBACK " + json.dumps(out), flush=True)
    os._exit(0)
assert res == {"FINISHED"}, res
assert addon_utils.check(%(mod)r) == (True, True), addon_utils.check(%(mod)r)
dtw = importlib.import_module(%(mod)r + ".addon.core.dtw")
out["auto"] = dtw.resolve_backend("auto")
out["status"] = {k: (v if isinstance(v, (bool, int, float, str, type(None))) else str(v))
                 for k, v in dtw.backend_status().items()}
q = np.random.default_rng(0).normal(size=(2, 3, 12, 4))
q /= np.linalg.norm(q, axis=-1, keepdims=True)
out["cost"] = [float(c) for c in dtw.dtw(q[0], q[1]).cost]
print("FALLBACK " + json.dumps(out), flush=True)
os._exit(0)
""" % {"mod": MOD}


def test_zip_for_another_python_is_refused_or_falls_back_to_numpy(lock, tmp_path):
    """The cp313 zip in a Python 3.11 Blender: since 4.3 Blender refuses it (the wheels' Python
    is not its own); 4.2.0 ignores the wheels' Python tag, installs them, they cannot load, and
    the extension still enables with DTW on numpy, the status saying why."""
    other = "3.13" if PYTHON == "3.11" else "3.11"
    _fetch(lock, [other], ["linux-x64"])
    built = be.build(platforms=["linux-x64"], pythons=[other], plain=False, out_dir=tmp_path / "dist",
                     builder=_builder(), log=lambda m: None)
    proc = _child(FALLBACK, [str(built[0].path)], tmp_path / "user", tmp_path, "fallback.py")
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("FALLBACK ")]
    assert proc.returncode == 0 and lines, (proc.stdout + proc.stderr)[-4000:]
    run = json.loads(lines[-1][len("FALLBACK "):])
    if tuple(run["blender"]) >= (4, 3):
        assert "refused" in run and f"({other})" in run["refused"], run
        return
    assert "refused" not in run, run
    assert run["auto"] == "numpy", run
    assert run["status"]["available"] is False and run["status"]["reason"], run
    assert len(run["cost"]) == 3 and all(c > 0 for c in run["cost"]), run
