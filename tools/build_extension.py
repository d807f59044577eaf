#!/usr/bin/env python3
"""Build the Average Actions extension zips.

Two kinds of zip, both made by Blender's own extension builder:

- the plain zip, ``average_actions-<version>.zip``: the extension without any wheel, built from
  the repository root exactly like ``blender --command extension build``. DTW runs on numpy
  there (or on a numba that the Blender's own Python already has, e.g. Debian's python3-numba);
- one zip per platform and Python, ``average_actions-<version>-<platform>-cp3XX.zip``
  (platform as Blender spells it in split builds: ``linux_x64``, ``windows_x64``,
  ``macos_arm64``), which bundles the numba and llvmlite wheels pinned in
  ``tools/wheels.lock``. Blender installs them into its extensions' site-packages and the DTW
  kernels run compiled. Never numpy: every Blender ships its own.

One zip per Python, not one for all: Blender 4.2.0's installer ignores a wheel's Python tag and
would install the cp311 and the cp313 wheels of one module over each other. Official Blender 4.2
to 5.0 builds run Python 3.11 (cp311; the generated manifest caps those zips at
``blender_version_max = "5.1.0"``), Blender 5.1 and Debian's blender 4.3 run Python 3.13 (cp313).

The repository's own ``blender_manifest.toml`` never lists wheels (so the plain build works
from a fresh checkout); every platform zip is built from a staging copy of the extension with a
generated manifest that adds ``platforms`` and ``wheels``, by
``blender_ext build --split-platforms``. The wheels are downloaded at build time with
``pip download`` (binary only, no dependencies, for the target platform and Python), checked
against the sha256 in ``tools/wheels.lock`` and kept in ``~/.cache/average-actions/wheels``
(``$AVERAGE_ACTIONS_CACHE/wheels``); nothing downloaded is committed. Every zip built is then
checked by Blender's validator and against the lock (the wheels it holds, their hashes).

Usage::

    python tools/build_extension.py                        # the plain zip and all six platform zips
    python tools/build_extension.py --platform linux-x64 --python 3.11 --no-plain
    python tools/build_extension.py --plain-only
    python tools/build_extension.py --blender /path/to/blender ...   # Blender's own builder
    python tools/build_extension.py --update-lock          # after changing a pin in wheels.lock

The builder is, in this order: ``--blender BLENDER`` (``BLENDER --command extension ...``),
``--builder PATH/blender_ext.py`` (run with this Python), the ``bpy`` module of this Python,
or ``blender`` on the PATH.

Exit status: 0 built; 2 bad arguments, lock, manifest, build or validation; 3 the wheels could
not be downloaded (no network to the package index, and not in the cache).
"""
from __future__ import annotations

import argparse
import dataclasses
import hashlib
import importlib.util
import os
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
LOCK = REPO / "tools" / "wheels.lock"
MANIFEST = "blender_manifest.toml"
# What goes into the extension (the manifest's [build] excludes keep the rest out of the zip).
EXTENSION_FILES = ("__init__.py", MANIFEST, "LICENSE", "addon")

# Blender platform -> the platform tag given to ``pip download`` (pip also accepts older
# manylinux / macOS tags than this one). numba's macOS wheels need macOS 12 or newer.
PLATFORMS = {
    "linux-x64": "manylinux_2_28_x86_64",
    "windows-x64": "win_amd64",
    "macos-arm64": "macosx_12_0_arm64",
}
# Highest Blender (exclusive) whose official builds run this Python.
BLENDER_VERSION_MAX = {"3.11": "5.1.0"}

EXIT_ERROR = 2
EXIT_DOWNLOAD = 3


class BuildError(Exception):
    """Bad lock, manifest, build or validation: one line naming the file."""


class WheelDownloadError(BuildError):
    """``pip download`` failed (typically: no network to the package index)."""


def default_cache() -> Path:
    root = os.environ.get("AVERAGE_ACTIONS_CACHE") or Path.home() / ".cache" / "average-actions"
    return Path(root) / "wheels"


# --------------------------------------------------------------------------------------------
# The lock

@dataclasses.dataclass(frozen=True)
class Wheel:
    """One pinned wheel: ``filename`` as on the package index, its ``sha256`` (hex)."""

    filename: str
    sha256: str

    @property
    def name(self) -> str:
        return self.filename.split("-")[0]

    @property
    def version(self) -> str:
        return self.filename.split("-")[1]

    @property
    def python(self) -> str:
        """``"3.11"`` for a ``cp311`` wheel."""
        tag = self.filename.split("-")[-3]
        return f"{tag[2]}.{tag[3:]}"

    @property
    def platform(self) -> str | None:
        """The Blender platform (``linux-x64``, ``windows-x64``, ``macos-arm64``) or None."""
        return wheel_platform(self.filename)


def wheel_platform(filename: str) -> str | None:
    tags = filename[:-len(".whl")].split("-")[-1].split(".")
    for tag in tags:
        if tag.startswith("manylinux") and tag.endswith("_x86_64"):
            return "linux-x64"
        if tag == "win_amd64":
            return "windows-x64"
        if tag.startswith("macosx_") and tag.endswith("_arm64"):
            return "macos-arm64"
    return None


@dataclasses.dataclass
class Lock:
    path: Path
    pins: dict[str, str]          # name -> version
    wheels: list[Wheel]

    def select(self, python: str, platform: str) -> list[Wheel]:
        return [w for w in self.wheels if w.python == python and w.platform == platform]

    @property
    def pythons(self) -> list[str]:
        return sorted({w.python for w in self.wheels}, key=lambda v: tuple(map(int, v.split("."))))


def read_lock(path: Path = LOCK) -> Lock:
    """Read ``tools/wheels.lock``; every error names the file and line."""
    pins: dict[str, str] = {}
    wheels: list[Wheel] = []
    try:
        lines = Path(path).read_text().splitlines()
    except OSError as ex:
        raise BuildError(f"{path}: cannot read the wheel lock ({ex.strerror})") from None
    for no, raw in enumerate(lines, 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        if len(parts) == 1 and "==" in parts[0]:
            name, version = parts[0].split("==", 1)
            if not name or not version:
                raise BuildError(f"{path}:{no}: a pin is NAME==VERSION, found {raw.strip()!r}")
            pins[name.lower()] = version
        elif len(parts) == 2 and parts[0].endswith(".whl"):
            filename, sha = parts
            if len(sha) != 64 or any(c not in "0123456789abcdef" for c in sha):
                raise BuildError(f"{path}:{no}: {filename}: the sha256 must be 64 lower-case hex digits")
            if len(filename[:-4].split("-")) not in (5, 6) or not filename.split("-")[-3].startswith("cp"):
                raise BuildError(f"{path}:{no}: {filename} is not a CPython wheel file name")
            w = Wheel(filename, sha)
            if w.platform is None:
                raise BuildError(f"{path}:{no}: {filename}: platform not one of {', '.join(PLATFORMS)}")
            wheels.append(w)
        else:
            raise BuildError(f"{path}:{no}: expected NAME==VERSION or 'FILE.whl SHA256', found {raw.strip()!r}")
    if not pins:
        raise BuildError(f"{path}: no NAME==VERSION pin")
    if "numpy" in pins or any(w.name.lower() == "numpy" for w in wheels):
        raise BuildError(f"{path}: numpy must not be bundled (Blender ships its own)")
    for w in wheels:
        if pins.get(w.name.lower()) != w.version:
            raise BuildError(f"{path}: {w.filename} does not match the pin "
                             f"{w.name}=={pins.get(w.name.lower(), '?')}")
    return Lock(Path(path), pins, wheels)


def sha256_of(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


# --------------------------------------------------------------------------------------------
# Downloading wheels into the cache

def _pip_download(pins: dict[str, str], python: str, platform: str, dest: Path) -> None:
    cmd = [sys.executable, "-m", "pip", "download", "--disable-pip-version-check", "-q",
           "--only-binary=:all:", "--no-deps", "--implementation", "cp",
           "--python-version", python, "--platform", PLATFORMS[platform], "-d", str(dest),
           *(f"{n}=={v}" for n, v in sorted(pins.items()))]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=1200)
    except subprocess.TimeoutExpired:
        raise WheelDownloadError(f"pip download for {platform} Python {python} timed out") from None
    if proc.returncode != 0:
        tail = [ln for ln in (proc.stderr + proc.stdout).splitlines()
                if ln.strip() and "is ignored: it is neither a file nor a directory" not in ln]
        raise WheelDownloadError(
            f"pip download for {platform} Python {python} failed: {tail[-1] if tail else proc.returncode}")


def fetch_wheels(lock: Lock, pythons, platforms, cache: Path | None = None,
                 offline: bool = False, log=print) -> dict[tuple[str, str], list[Path]]:
    """The cached wheel files for every (python, platform), downloading what is missing.

    Returns ``{(python, platform): [Path, ...]}``. A cached file is used only when its sha256
    equals the lock's; a download whose hash differs raises ``BuildError`` (not a network
    problem: the lock or the index is wrong); a failed download raises ``WheelDownloadError``.
    """
    cache = Path(cache or default_cache())
    cache.mkdir(parents=True, exist_ok=True)
    result = {}
    for python in pythons:
        for platform in platforms:
            wanted = lock.select(python, platform)
            if not wanted:
                raise BuildError(f"{lock.path}: no wheel for {platform} Python {python}")
            missing = [w for w in wanted
                       if not (cache / w.filename).is_file() or sha256_of(cache / w.filename) != w.sha256]
            if missing:
                if offline:
                    raise WheelDownloadError(f"{cache}: {missing[0].filename} is not cached (--offline)")
                log(f"downloading {', '.join(w.filename for w in missing)}")
                with tempfile.TemporaryDirectory(dir=cache, prefix=".download-") as tmp:
                    _pip_download(lock.pins, python, platform, Path(tmp))
                    for w in missing:
                        got = Path(tmp) / w.filename
                        if not got.is_file():
                            found = sorted(p.name for p in Path(tmp).glob("*.whl"))
                            raise BuildError(f"{lock.path}: pip downloaded {found} for {platform} "
                                             f"Python {python}, not {w.filename}")
                        digest = sha256_of(got)
                        if digest != w.sha256:
                            raise BuildError(f"{lock.path}: {w.filename} has sha256 {digest}, "
                                             f"the lock says {w.sha256}")
                        os.replace(got, cache / w.filename)
            result[(python, platform)] = [cache / w.filename for w in wanted]
    return result


def update_lock(lock: Lock, pythons, platforms, cache: Path | None = None, log=print) -> Lock:
    """Download the pinned versions for every (python, platform) and rewrite the lock's wheel
    lines with the files pip chose and their hashes (pip checks them against the index)."""
    cache = Path(cache or default_cache())
    cache.mkdir(parents=True, exist_ok=True)
    wheels = []
    for python in pythons:
        for platform in platforms:
            with tempfile.TemporaryDirectory(dir=cache, prefix=".download-") as tmp:
                _pip_download(lock.pins, python, platform, Path(tmp))
                for got in sorted(Path(tmp).glob("*.whl")):
                    wheels.append(Wheel(got.name, sha256_of(got)))
                    os.replace(got, cache / got.name)
                    log(f"locked {got.name}")
    header = [ln for ln in lock.path.read_text().splitlines()
              if ".whl" not in ln.split("#", 1)[0]]
    body = [f"{w.filename} {w.sha256}" for w in sorted(wheels, key=lambda w: w.filename)]
    lock.path.write_text("\n".join(header + body) + "\n")
    return read_lock(lock.path)


# --------------------------------------------------------------------------------------------
# Blender's builder

def _scripts_of_bpy() -> Path | None:
    spec = importlib.util.find_spec("bpy")
    if spec is None or not spec.origin:
        return None
    root = Path(spec.origin).resolve().parent
    for d in sorted(root.glob("[0-9]*.[0-9]*")):
        if (d / "scripts" / "addons_core").is_dir():
            return d / "scripts"
    return None


class Builder:
    """Runs Blender's extension command line: ``blender_ext.py`` with this Python, or a Blender
    binary's ``--command extension``."""

    def __init__(self, command: list[str], valid_tags: Path | None, label: str):
        self.command = command
        self.valid_tags = valid_tags
        self.label = label

    @classmethod
    def from_blender(cls, blender: str) -> "Builder":
        exe = shutil.which(blender) or blender
        if not Path(exe).is_file():
            raise BuildError(f"--blender {blender}: no such program")
        return cls([exe, "--background", "--factory-startup", "--command", "extension"], None,
                   f"{exe} --command extension")

    @classmethod
    def from_script(cls, script) -> "Builder":
        script = Path(script)
        if not script.is_file():
            raise BuildError(f"--builder {script}: no such file")
        # scripts/addons_core/bl_pkg/cli/blender_ext.py -> scripts/modules/.../tags.py
        tags = script.resolve().parents[3] / "modules" / "_bpy_internal" / "extensions" / "tags.py"
        return cls([sys.executable, str(script)], tags if tags.is_file() else None, str(script))

    @classmethod
    def find(cls, blender: str | None = None, builder: str | None = None) -> "Builder":
        if blender:
            return cls.from_blender(blender)
        if builder:
            return cls.from_script(builder)
        scripts = _scripts_of_bpy()
        if scripts is not None:
            return cls.from_script(scripts / "addons_core" / "bl_pkg" / "cli" / "blender_ext.py")
        if shutil.which("blender"):
            return cls.from_blender("blender")
        raise BuildError("no Blender extension builder: pass --blender PATH or --builder "
                         "blender_ext.py, or run with a Python that has the bpy module")

    def run(self, *args: str) -> str:
        cmd = [*self.command, *args]
        if self.valid_tags is not None:
            cmd += ["--valid-tags", str(self.valid_tags)]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
        out = proc.stdout + proc.stderr
        if proc.returncode != 0:
            lines = [ln for ln in out.splitlines() if ln.strip()]
            raise BuildError(f"{self.label} {args[0]} {args[-1]}: "
                             f"{lines[-1] if lines else 'exit ' + str(proc.returncode)}")
        return out

    def build(self, source: Path, out_dir: Path, split_platforms: bool = False) -> str:
        args = ["build", "--source-dir", str(source), "--output-dir", str(out_dir)]
        if split_platforms:
            args.insert(1, "--split-platforms")
        return self.run(*args)

    def validate(self, path: Path) -> str:
        out = self.run("validate", str(path))
        if "Success" not in out:
            raise BuildError(f"{path}: Blender's validator did not report success: {out.strip()[-300:]}")
        return out


# --------------------------------------------------------------------------------------------
# Building

def read_manifest(source: Path = REPO) -> tuple[str, dict]:
    import tomllib
    path = Path(source) / MANIFEST
    text = path.read_text()
    try:
        return text, tomllib.loads(text)
    except tomllib.TOMLDecodeError as ex:
        raise BuildError(f"{path}: {ex}") from None


def generated_manifest(text: str, data: dict, python: str, platforms, wheel_names) -> str:
    """The repository's manifest with ``platforms``, ``wheels`` (and for Python 3.11
    ``blender_version_max``) added as top-level keys, before the first table."""
    for key in ("platforms", "wheels"):
        if key in data:
            raise BuildError(f"{REPO / MANIFEST}: must not set '{key}' (tools/build_extension.py "
                             "adds it to the platform builds; the plain build has none)")
    add = [f"# Generated by tools/build_extension.py: the numba and llvmlite wheels for Python {python}.",
           "platforms = [" + ", ".join(f'"{p}"' for p in platforms) + "]",
           "wheels = ["]
    add += [f'  "./wheels/{name}",' for name in wheel_names]
    add.append("]")
    if python in BLENDER_VERSION_MAX and "blender_version_max" not in data:
        add.append(f'blender_version_max = "{BLENDER_VERSION_MAX[python]}"')
    lines = text.splitlines()
    first_table = next((i for i, ln in enumerate(lines) if ln.lstrip().startswith("[")), len(lines))
    return "\n".join(lines[:first_table] + add + [""] + lines[first_table:]) + "\n"


def _copy_extension(dest: Path) -> None:
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for name in EXTENSION_FILES:
        src = REPO / name
        if src.is_dir():
            shutil.copytree(src, dest / name, ignore=ignore)
        else:
            shutil.copy2(src, dest / name)


def _link_or_copy(src: Path, dst: Path) -> None:
    try:
        os.symlink(src, dst)
    except OSError:
        shutil.copy2(src, dst)


@dataclasses.dataclass
class Built:
    path: Path
    platform: str | None      # None: the plain zip
    python: str | None
    wheels: list[str]

    @property
    def size(self) -> int:
        return self.path.stat().st_size


def check_zip(path: Path, expected: list[Wheel]) -> None:
    """The zip's manifest lists exactly ``expected`` and holds each of them with its hash;
    no numpy anywhere."""
    import tomllib
    with zipfile.ZipFile(path) as zf:
        names = zf.namelist()
        try:
            manifest = tomllib.loads(zf.read(MANIFEST).decode())
        except KeyError:
            raise BuildError(f"{path}: no {MANIFEST}") from None
        listed = manifest.get("wheels", [])
        generated = manifest.get("build", {}).get("generated", {})
        if "wheels" in generated:
            listed = generated["wheels"]
        want = sorted(f"./wheels/{w.filename}" for w in expected)
        if sorted(listed) != want:
            raise BuildError(f"{path}: its manifest lists the wheels {sorted(listed)}, expected {want}")
        in_zip = sorted(n for n in names if n.endswith(".whl"))
        if in_zip != sorted(f"wheels/{w.filename}" for w in expected):
            raise BuildError(f"{path}: holds the wheels {in_zip}, expected "
                             f"{sorted(w.filename for w in expected)}")
        for w in expected:
            h = hashlib.sha256()
            with zf.open(f"wheels/{w.filename}") as fh:
                for block in iter(lambda: fh.read(1 << 20), b""):
                    h.update(block)
            if h.hexdigest() != w.sha256:
                raise BuildError(f"{path}: wheels/{w.filename} differs from the lock's sha256")
        if [n for n in names if "numpy" in n.lower()]:
            raise BuildError(f"{path}: holds numpy files; Blender ships its own numpy")


def build_plain(builder: Builder, out_dir: Path, validate: bool = True) -> Built:
    _, data = read_manifest()
    out_dir.mkdir(parents=True, exist_ok=True)
    builder.build(REPO, out_dir)
    path = out_dir / f"{data['id']}-{data['version']}.zip"
    if not path.is_file():
        raise BuildError(f"{path}: the builder did not write it")
    check_zip(path, [])
    if validate:
        builder.validate(path)
    return Built(path, None, None, [])


def build_platforms(builder: Builder, lock: Lock, python: str, platforms, out_dir: Path,
                    wheel_files: dict, validate: bool = True) -> list[Built]:
    """One zip per platform for ``python``: a staging copy with the generated manifest and
    the cached wheels, built with ``--split-platforms``."""
    text, data = read_manifest()
    out_dir.mkdir(parents=True, exist_ok=True)
    tag = "cp" + python.replace(".", "")
    built = []
    with tempfile.TemporaryDirectory(prefix=f"average-actions-{tag}-") as tmp:
        stage = Path(tmp) / "extension"
        stage.mkdir()
        _copy_extension(stage)
        (stage / "wheels").mkdir()
        names = []
        for platform in platforms:
            for path in wheel_files[(python, platform)]:
                _link_or_copy(path, stage / "wheels" / path.name)
                names.append(path.name)
        (stage / MANIFEST).write_text(generated_manifest(text, data, python, platforms, names))
        out_tmp = Path(tmp) / "out"
        out_tmp.mkdir()
        builder.build(stage, out_tmp, split_platforms=True)
        for platform in platforms:
            blender_name = platform.replace("-", "_")
            got = out_tmp / f"{data['id']}-{data['version']}-{blender_name}.zip"
            if not got.is_file():
                raise BuildError(f"{got}: the builder did not write it "
                                 f"(found {sorted(p.name for p in out_tmp.iterdir())})")
            dest = out_dir / f"{data['id']}-{data['version']}-{blender_name}-{tag}.zip"
            shutil.move(str(got), dest)
            expected = lock.select(python, platform)
            check_zip(dest, expected)
            if validate:
                builder.validate(dest)
            built.append(Built(dest, platform, python, [w.filename for w in expected]))
    return built


def build(*, platforms=None, pythons=None, plain: bool = True, out_dir=None, cache=None,
          builder: Builder | None = None, validate: bool = True, offline: bool = False,
          lock_path: Path = LOCK, log=print) -> list[Built]:
    """Build the plain zip (``plain``) and the platform zips for ``platforms`` x ``pythons``
    (None: all in the lock; empty: none) into ``out_dir`` (default ``dist/``, created)."""
    out_dir = Path(out_dir or REPO / "dist")
    builder = builder or Builder.find()
    built = []
    if plain:
        built.append(build_plain(builder, out_dir, validate))
        log(f"built {built[-1].path}")
    if platforms is None or pythons is None:
        lock = read_lock(lock_path)
        platforms = list(PLATFORMS) if platforms is None else platforms
        pythons = lock.pythons if pythons is None else pythons
    if platforms and pythons:
        lock = read_lock(lock_path)
        for p in platforms:
            if p not in PLATFORMS:
                raise BuildError(f"--platform {p}: not one of {', '.join(PLATFORMS)}")
        for py in pythons:
            if py not in lock.pythons:
                raise BuildError(f"--python {py}: {lock.path} has wheels for {', '.join(lock.pythons)}")
        files = fetch_wheels(lock, pythons, platforms, cache, offline=offline, log=log)
        for py in pythons:
            for b in build_platforms(builder, lock, py, platforms, out_dir, files, validate):
                built.append(b)
                log(f"built {b.path}")
    return built


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--platform", action="append", choices=list(PLATFORMS),
                    help="a platform to build (repeatable; default: all)")
    ap.add_argument("--python", action="append", metavar="X.Y",
                    help="a Python version to build for (repeatable; default: every one in the lock)")
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--no-plain", action="store_true", help="skip the plain zip (no wheels)")
    g.add_argument("--plain-only", action="store_true", help="only the plain zip")
    ap.add_argument("--output-dir", default=str(REPO / "dist"), help="default: dist/ (created)")
    ap.add_argument("--cache", default=None, help=f"wheel cache (default: {default_cache()})")
    ap.add_argument("--blender", help="a Blender binary whose '--command extension' builds")
    ap.add_argument("--builder", help="Blender's bl_pkg/cli/blender_ext.py, run with this Python")
    ap.add_argument("--no-validate", action="store_true", help="skip Blender's validator")
    ap.add_argument("--offline", action="store_true", help="use cached wheels only")
    ap.add_argument("--update-lock", action="store_true",
                    help="download the pinned versions and rewrite the wheel lines of the lock")
    args = ap.parse_args(argv)

    def log(msg):
        print(msg, file=sys.stderr, flush=True)

    try:
        if args.update_lock:
            lock = read_lock()
            update_lock(lock, args.python or lock.pythons, args.platform or list(PLATFORMS),
                        args.cache, log=log)
            return 0
        t0 = time.perf_counter()
        builder = Builder.find(args.blender, args.builder)
        built = build(platforms=[] if args.plain_only else args.platform,
                      pythons=[] if args.plain_only else args.python,
                      plain=not args.no_plain, out_dir=args.output_dir, cache=args.cache,
                      builder=builder, validate=not args.no_validate, offline=args.offline,
                      log=log)
    except WheelDownloadError as ex:
        log(f"build_extension: {ex}")
        return EXIT_DOWNLOAD
    except BuildError as ex:
        log(f"build_extension: {ex}")
        return EXIT_ERROR
    print(f"{'zip':60s} {'MB':>7s}  wheels")
    for b in built:
        print(f"{str(b.path):60s} {b.size / 1e6:7.1f}  {', '.join(b.wheels) or '-'}")
    log(f"{len(built)} zip(s) in {time.perf_counter() - t0:.1f} s"
        f"{'' if args.no_validate else ', each validated by ' + builder.label}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
