"""Render in a child process, so that a missing GPU context (which aborts Blender's process
instead of raising) or any crash becomes a clear ``RenderError`` in the caller; ``render`` and
``start_render`` are the entries of the batch command and the panel.

No bpy at import time: the batch command and the system tests import this from plain Python.
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

from ...core.options import ENGINES, LAYOUTS, RENDER_KINDS as KINDS, RenderOptions, settings_of

JOB_SCRIPT = Path(__file__).with_name("job.py")
DEFAULT_RESOLUTION = RenderOptions().resolution
FRAMINGS = settings_of(RenderOptions)["framing"][0].values


class RenderError(RuntimeError):
    """A render that did not produce its files; the message names the engine and the cause."""

    def __init__(self, message, *, engine=None, returncode=None, stderr_tail=""):
        super().__init__(message)
        self.engine = engine
        self.returncode = returncode
        self.stderr_tail = stderr_tail


class RenderCancelled(RenderError):
    pass


def default_blender():
    """The Blender to launch: $AVERAGE_ACTIONS_BLENDER, else bpy.app.binary_path when it is a
    real Blender executable, else None (the PyPI bpy module: run ``sys.executable``)."""
    env = os.environ.get("AVERAGE_ACTIONS_BLENDER")
    if env:
        return env.split()
    try:
        import bpy
    except ImportError:
        return None
    p = Path(bpy.app.binary_path or "")
    real = p.is_file() and os.access(p, os.X_OK) and p.name.lower().startswith("blender")
    return [bpy.app.binary_path] if real else None


def _tail(path: Path, n: int = 25) -> str:
    try:
        lines = path.read_text(errors="replace").splitlines()
    except OSError:
        return ""
    lines = [ln for ln in lines if not ln.startswith("AA-PROGRESS")]
    return "\n".join(lines[-n:])


def _signal_name(rc: int) -> str:
    try:
        return signal.Signals(-rc).name
    except ValueError:
        return f"signal {-rc}"


class ChildRender:
    """One render child: ``start()``, then ``poll()`` until it returns True, then ``result()``;
    or ``wait()``. ``progress`` is ``(kind, done, total, label)`` of the last report."""

    def __init__(self, blend_path, out_dir, job: dict, *, blender=None, chroot=None,
                 timeout=None, name="render"):
        self.blend_path = Path(blend_path).resolve()
        self.out_dir = Path(out_dir).resolve()
        self.job = dict(job)
        self.job["kinds"] = normalize_kinds(self.job.get("kinds")
                                            or [self.job.get("kind", "kick-frames")])
        self.engine = self.job.get("engine", "WORKBENCH")
        self.blender = blender if blender is not None else default_blender()
        if isinstance(self.blender, (str, Path)):
            self.blender = [str(self.blender)]
        self.chroot = Path(chroot).resolve() if chroot else None
        self.timeout = timeout
        self.name = name
        self.work = self.out_dir / "renders" / ".work"
        self.log_dir = self.out_dir / "renders" / "logs"
        self.stdout_path = self.log_dir / f"{name}.stdout.log"
        self.stderr_path = self.log_dir / f"{name}.stderr.log"
        self.manifest_path = self.work / f"{name}.manifest.json"
        self.proc = None
        self.progress = (self.job["kinds"][0], 0, 1, "starting")
        self._read = 0
        self._t0 = None
        self._cancelled = False

    # paths as the child sees them (inside the chroot when there is one)
    def _child(self, p) -> str:
        p = Path(p).resolve()
        if self.chroot is None:
            return str(p)
        try:
            return "/" + str(p.relative_to(self.chroot))
        except ValueError:
            raise RenderError(f"{p} is outside the chroot {self.chroot}") from None

    def _host(self, p) -> Path:
        return Path(p) if self.chroot is None else self.chroot / str(p).lstrip("/")

    @staticmethod
    def _copy_package(dest: Path) -> Path:
        """Copy what the render child imports (``blender/render/*.py``,
        ``blender/action_compat.py`` and the numpy-only ``core/*.py`` modules, in their package
        folders, the packages' ``__init__`` files empty) to ``dest``; return the job script."""
        render = JOB_SCRIPT.parent
        blender = render.parent
        (dest / "blender" / "render").mkdir(parents=True, exist_ok=True)
        (dest / "core").mkdir(parents=True, exist_ok=True)
        for init in ("__init__.py", "blender/__init__.py", "core/__init__.py"):
            (dest / init).write_text("")
        shutil.copy2(blender / "action_compat.py", dest / "blender" / "action_compat.py")
        for f in (blender.parent / "core").glob("*.py"):
            if f.name != "__init__.py":
                shutil.copy2(f, dest / "core" / f.name)
        for f in render.glob("*.py"):
            shutil.copy2(f, dest / "blender" / "render" / f.name)
        return dest / "blender" / "render" / "job.py"

    def command(self) -> list[str]:
        script = JOB_SCRIPT
        if self.chroot is not None:  # the child cannot see the host's files: give it a copy
            script = self._copy_package(self.work / "render_pkg")
        job_json = self.work / f"{self.name}.job.json"
        if self.blender:
            prefix = (["chroot", str(self.chroot)] if self.chroot else []) + list(self.blender)
            return prefix + ["-b", self._child(self.blend_path), "--factory-startup",
                             "--python-exit-code", "1", "--python", self._child(script),
                             "--", self._child(job_json)]
        if self.chroot is not None:
            raise RenderError("a chroot render needs the Blender binary inside it")
        return [sys.executable, str(script), "--blend", str(self.blend_path), "--",
                str(job_json)]

    def start(self) -> "ChildRender":
        if not self.blend_path.is_file():
            raise RenderError(f"no such .blend file: {self.blend_path}", engine=self.engine)
        self.work.mkdir(parents=True, exist_ok=True)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        if self.manifest_path.exists():
            self.manifest_path.unlink()
        cmd = self.command()
        job = dict(self.job, blend=self._child(self.blend_path),
                   out_dir=self._child(self.out_dir), manifest=self._child(self.manifest_path))
        (self.work / f"{self.name}.job.json").write_text(json.dumps(job, indent=1))
        env = dict(os.environ)
        env.setdefault("PYTHONUNBUFFERED", "1")
        with open(self.stdout_path, "wb") as out, open(self.stderr_path, "wb") as err:
            self.proc = subprocess.Popen(cmd, stdout=out, stderr=err, stdin=subprocess.DEVNULL,
                                         env=env, start_new_session=True)
        self._t0 = time.monotonic()
        return self

    def _update_progress(self):
        try:
            with open(self.stdout_path, "rb") as f:
                f.seek(self._read)
                chunk = f.read()
        except OSError:
            return
        if not chunk:
            return
        cut = chunk.rfind(b"\n") + 1
        self._read += cut
        for line in chunk[:cut].decode(errors="replace").splitlines():
            if line.startswith("AA-PROGRESS "):
                parts = line.split(" ", 4)
                if len(parts) >= 4:
                    self.progress = (parts[1], int(parts[2]), int(parts[3]),
                                     parts[4] if len(parts) > 4 else "")

    def fraction(self) -> float:
        kind, done, total, _ = self.progress
        kinds = self.job["kinds"]
        i = kinds.index(kind) if kind in kinds else 0
        return min(1.0, (i + done / max(total, 1)) / len(kinds))

    def poll(self) -> bool:
        self._update_progress()
        if self.proc.poll() is not None:
            return True
        if self.timeout and time.monotonic() - self._t0 > self.timeout:
            self._stop()
            raise RenderError(f"{self._what()} timed out after {self.timeout:.0f} s",
                              engine=self.engine, stderr_tail=_tail(self.stderr_path))
        return False

    def _stop(self):
        if self.proc and self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()

    def cancel(self):
        self._cancelled = True
        self._stop()

    def _what(self):
        return f"{'+'.join(self.job['kinds'])} render with engine {self.engine}"

    def wait(self, progress=None) -> dict:
        """``result()`` once the child ends; ``progress(fraction, label)`` on each new report."""
        last = None
        while not self.poll():
            if progress is not None and self.progress != last:
                last = self.progress
                progress(self.fraction(), f"{last[0]}: {last[3]}")
            time.sleep(0.2)
        return self.result()

    def result(self) -> dict:
        """The manifest (host paths) of a finished child; raises ``RenderError`` otherwise."""
        rc = self.proc.returncode
        if self._cancelled:
            raise RenderCancelled(f"{self._what()} was cancelled", engine=self.engine,
                                  returncode=rc)
        err, out = _tail(self.stderr_path, 15), _tail(self.stdout_path, 8)
        tail = "\n".join(t for t in (err, out and f"(standard output:)\n{out}") if t)
        if rc is None:
            raise RenderError(f"{self._what()} is still running", engine=self.engine)
        if rc != 0 or not self.manifest_path.is_file():
            how = (f"was killed by {_signal_name(rc)}" if rc < 0 else
                   f"exited with code {rc}" if rc else "exited without writing its results")
            raise RenderError(
                f"{self._what()} failed: the Blender child process {how} "
                f"(log: {self.stderr_path}). Last lines of its error output:\n{tail}",
                engine=self.engine, returncode=rc, stderr_tail=tail)
        manifest = json.loads(self.manifest_path.read_text())
        for kind, m in manifest["kinds"].items():
            m["files"] = [self._host(p) for p in m.get("files", [])]
            for key in ("contact_sheet", "mp4"):
                if m.get(key):
                    m[key] = self._host(m[key])
            missing = [str(p) for p in m["files"] if not Path(p).is_file()
                       or Path(p).stat().st_size == 0]
            if not m["files"] or missing:
                raise RenderError(f"{self._what()}: the child reported success but "
                                  f"{'these files are missing: ' + ', '.join(missing) if missing else 'wrote no image'}",
                                  engine=self.engine, returncode=rc, stderr_tail=tail)
        return manifest


def normalize_kinds(kinds) -> list[str]:
    """``"kick_frames, turntable"`` or a sequence of kinds -> the kinds, each once."""
    if isinstance(kinds, str):
        kinds = [k for k in kinds.replace(" ", "").split(",") if k]
    out = []
    for k in (k.replace("_", "-").lower() for k in kinds):
        if k not in KINDS:
            raise RenderError(f"unknown render kind {k!r}; choose from {', '.join(KINDS)}")
        if k not in out:
            out.append(k)
    return out


def build_job(kinds, *, frames=None, resolution=DEFAULT_RESOLUTION, engine="WORKBENCH", samples=None,
              layout="overlay", average_obj=None, take_objs=(), paths=None, take_lengths=None,
              take_starts=None, frame_step=1, kick_ghosts=False, framing="auto", **extra) -> dict:
    """The child's job (JSON-ready) from the render options; raises ``RenderError``."""
    if average_obj is None:
        raise RenderError("render needs the average's armature object (average_obj)")
    if layout not in LAYOUTS:
        raise RenderError(f"layout must be one of {', '.join(LAYOUTS)}, not {layout!r}")
    if framing not in FRAMINGS:
        raise RenderError(f"framing must be one of {', '.join(FRAMINGS)}, not {framing!r}")
    w, h = (int(v) for v in resolution)
    if w < 16 or h < 16:
        raise RenderError(f"resolution {w}x{h} is too small")
    kinds, e = normalize_kinds(kinds), (engine or "WORKBENCH").upper()
    if e not in ENGINES and not e.startswith("BLENDER_"):
        raise RenderError(f"unknown render engine {engine!r}; choose from {', '.join(ENGINES)}",
                          engine=engine)
    name = (lambda o: o if isinstance(o, str) else o.name)
    return dict({
        "kinds": kinds, "engine": e,
        "resolution": [w, h], "samples": None if samples is None else int(samples),
        "layout": layout, "average": name(average_obj),
        "takes": [name(o) for o in take_objs or ()],
        "paths": None if paths is None else [[[int(a), int(b)] for a, b in p] for p in paths],
        "take_lengths": None if take_lengths is None else [float(n) for n in take_lengths],
        "take_starts": None if take_starts is None else [float(s) for s in take_starts],
        "frames": None if frames is None else sorted({int(f) for f in frames}),
        "frame_step": int(frame_step), "kick_ghosts": bool(kick_ghosts), "framing": framing,
    }, **extra)


def start_render(out_dir, kinds=KINDS, *, blend_path=None, blender=None, chroot=None,
                 timeout=None, **options) -> ChildRender:
    """Start a render child (the modal operator polls it); see ``render`` for the options.
    Without ``blend_path`` the open file is saved as a copy under ``out_dir/renders/.work``."""
    job = build_job(kinds, **options)
    out_dir = Path(out_dir).resolve()
    if blend_path is None:
        import bpy
        blend_path = out_dir / "renders" / ".work" / "scene.blend"
        blend_path.parent.mkdir(parents=True, exist_ok=True)
        bpy.ops.wm.save_as_mainfile(filepath=str(blend_path), copy=True, check_existing=False,
                                    compress=False, relative_remap=False)
    return ChildRender(blend_path, out_dir, job, blender=blender, chroot=chroot, timeout=timeout,
                       name="-".join(job["kinds"])).start()


def render(out_dir, kinds=KINDS, *, blend_path=None, progress=None, **options) -> dict:
    """Render kick frames and/or the turntable of ``average_obj`` (and ``take_objs`` aligned by
    ``paths``, ``AverageResult.paths``) into ``out_dir/renders/``; the options are
    ``build_job``'s and ``start_render``'s. ``framing``: ``auto``, ``follow``, ``path`` or
    ``fixed`` (``RenderOptions.framing``).

    Returns ``{"kick-frames": {"frames", "files", "contact_sheet", ...},
    "turntable": {"files", "mp4", ...}, "blender": version}`` with ``Path`` values.
    ``progress(fraction, label)`` is called while the child runs. Raises ``RenderError``.
    """
    child = start_render(out_dir, kinds, blend_path=blend_path, **options)
    manifest = child.wait(progress)
    if blend_path is None:
        try:
            child.blend_path.unlink()
        except OSError:
            pass
    return dict(manifest["kinds"], blender=manifest.get("blender"), log=child.stderr_path)
