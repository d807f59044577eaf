"""Render in a child process, so that a crash (or a missing GPU context) is a clear
``RenderError``: ``render`` for the batch command, ``start_render`` for the panel. No bpy here."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from ...core.options import (ENGINES, LAYOUTS, RENDER_KINDS as KINDS, OptionError,
                             RenderOptions, parse_render_kinds, settings_of)

JOB_SCRIPT = Path(__file__).resolve().with_name("job.py")
FRAMINGS = settings_of(RenderOptions)["framing"][0].values


class RenderError(RuntimeError):
    """A render that did not produce its files; the message names the engine and the cause."""

    def __init__(self, message, *, returncode=None, stderr_tail=""):
        super().__init__(message)
        self.returncode = returncode
        self.stderr_tail = stderr_tail


class RenderCancelled(RenderError):
    pass


def default_blender():
    """``[bpy.app.binary_path]`` if a real Blender executable, else None (the bpy module)."""
    try:
        import bpy
    except ImportError:
        return None
    p = Path(bpy.app.binary_path or "")
    real = p.is_file() and os.access(p, os.X_OK) and p.name.lower().startswith("blender")
    return [str(p)] if real else None


def _text(path: Path) -> str:
    try:
        return path.read_text(errors="replace")
    except OSError:
        return ""


def _tail(path: Path, n: int) -> str:
    lines = [ln for ln in _text(path).splitlines() if not ln.startswith("AA-PROGRESS")]
    return "\n".join(lines[-n:])


def _signal_name(number: int) -> str:
    try:
        return signal.Signals(number).name
    except ValueError:
        return f"signal {number}"


class ChildRender:
    """One render child: ``start()``, then ``poll()`` until it returns True, then ``result()``;
    or ``wait()``. ``progress`` is ``(kind, done, total, label)`` of the last report."""

    def __init__(self, blend_path, out_dir, job: dict, *, blender=None, name="render"):
        self.blend_path = Path(blend_path).resolve()
        self.out_dir = Path(out_dir).resolve()
        self.job = dict(job, kinds=normalize_kinds(job.get("kinds") or ["kick-frames"]))
        self.engine = self.job.get("engine", "WORKBENCH")
        self.blender = blender if blender is not None else default_blender()  # argv prefix
        self.name = name
        self.work = self.out_dir / "renders" / ".work"
        self.stdout_path = self.out_dir / "renders" / "logs" / f"{name}.stdout.log"
        self.stderr_path = self.stdout_path.with_name(f"{name}.stderr.log")
        self.manifest_path = self.work / f"{name}.manifest.json"
        self.proc = None
        self.progress = (self.job["kinds"][0], 0, 1, "starting")
        self._cancelled = False

    def start(self) -> "ChildRender":
        if not self.blend_path.is_file():
            raise RenderError(f"no such .blend file: {self.blend_path}")
        self.stdout_path.parent.mkdir(parents=True, exist_ok=True)
        self.work.mkdir(parents=True, exist_ok=True)
        self.manifest_path.unlink(missing_ok=True)
        job_json = self.work / f"{self.name}.job.json"
        if self.blender:
            cmd = list(self.blender) + ["-b", str(self.blend_path), "--factory-startup", "--python-exit-code",
                                        "1", "--python", str(JOB_SCRIPT), "--", str(job_json)]
        else:
            cmd = [sys.executable, str(JOB_SCRIPT), "--blend", str(self.blend_path), "--", str(job_json)]
        job = dict(self.job, blend=str(self.blend_path), out_dir=str(self.out_dir),
                   manifest=str(self.manifest_path))
        job_json.write_text(json.dumps(job, indent=1, default=lambda a: a.tolist()))  # numpy
        env = {"PYTHONUNBUFFERED": "1", **os.environ}
        with open(self.stdout_path, "wb") as out, open(self.stderr_path, "wb") as err:
            self.proc = subprocess.Popen(cmd, stdout=out, stderr=err, stdin=subprocess.DEVNULL,
                                         env=env, start_new_session=True)
        return self

    def fraction(self) -> float:
        kind, done, total, _ = self.progress
        kinds = self.job["kinds"]
        i = kinds.index(kind) if kind in kinds else 0
        return min(1.0, (i + done / max(total, 1)) / len(kinds))

    def poll(self) -> bool:
        """Read the last progress report; True once the child has ended."""
        text = "\n" + _text(self.stdout_path)
        text = text[:text.rfind("\n")]  # whole lines: the last one may be unfinished
        last = text[text.rfind("\nAA-PROGRESS ") + 1:].split("\n")[0].split(" ", 4)
        if len(last) >= 4 and last[0] == "AA-PROGRESS":
            self.progress = (last[1], int(last[2]), int(last[3]), "".join(last[4:]))
        return self.proc.poll() is not None

    def cancel(self):
        self._cancelled = True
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
        """The manifest (paths as ``Path``) of a finished child; raises ``RenderError`` otherwise."""
        rc = self.proc.returncode
        if self._cancelled:
            raise RenderCancelled(f"{self._what()} was cancelled", returncode=rc)
        if rc is None:
            raise RenderError(f"{self._what()} is still running")
        err, out = _tail(self.stderr_path, 15), _tail(self.stdout_path, 8)
        tail = "\n".join(t for t in (err, out and f"(standard output:)\n{out}") if t)
        if rc != 0 or not self.manifest_path.is_file():
            how = (f"exited with code {rc}" if rc > 0 else "exited without writing its results"
                   if rc == 0 else f"was killed by {_signal_name(-rc)}")
            raise RenderError(
                f"{self._what()} failed: the Blender child process {how} "
                f"(log: {self.stderr_path}). Last lines of its error output:\n{tail}",
                returncode=rc, stderr_tail=tail)
        manifest = json.loads(self.manifest_path.read_text())
        for m in manifest["kinds"].values():
            m["files"] = [Path(p) for p in m.get("files", [])]
            for key in ("contact_sheet", "mp4"):
                if m.get(key):
                    m[key] = Path(m[key])
            missing = [str(p) for p in m["files"] if not p.is_file() or p.stat().st_size == 0]
            if not m["files"] or missing:
                raise RenderError(f"{self._what()}: the child reported success but "
                                  f"{'these files are missing: ' + ', '.join(missing) if missing else 'wrote no image'}",
                                  returncode=rc, stderr_tail=tail)
        return manifest


def normalize_kinds(kinds) -> list[str]:
    """``"kick_frames, turntable"`` or a sequence of kinds -> the kinds, each once."""
    try:
        return parse_render_kinds(kinds)
    except OptionError as exc:
        raise RenderError(str(exc)) from None


def build_job(kinds, *, frames=None, resolution=RenderOptions().resolution, engine="WORKBENCH",
              samples=None, layout="overlay", average_obj=None, take_objs=(), paths=None,
              take_lengths=None, take_starts=None, frame_step=1, framing="auto",
              **extra) -> dict:
    """The child's job (JSON-ready) from the render options; raises ``RenderError``."""
    if average_obj is None:
        raise RenderError("render needs the average's armature object (average_obj)")
    for name, value, choices in (("layout", layout, LAYOUTS), ("framing", framing, FRAMINGS)):
        if value not in choices:
            raise RenderError(f"{name} must be one of {', '.join(choices)}, not {value!r}")
    w, h = (int(v) for v in resolution)
    if w < 16 or h < 16:
        raise RenderError(f"resolution {w}x{h} is too small")
    kinds, e = normalize_kinds(kinds), (engine or "WORKBENCH").upper()
    if e not in ENGINES and not e.startswith("BLENDER_"):
        raise RenderError(f"unknown render engine {engine!r}; choose from {', '.join(ENGINES)}")
    name = (lambda o: o if isinstance(o, str) else o.name)
    return dict({
        "kinds": kinds, "engine": e, "resolution": [w, h], "samples": samples, "layout": layout,
        "average": name(average_obj), "takes": [name(o) for o in take_objs or ()],
        "paths": paths, "take_lengths": take_lengths, "take_starts": take_starts,
        "frames": None if frames is None else sorted({int(f) for f in frames}),
        "frame_step": int(frame_step), "framing": framing,
    }, **extra)


def start_render(out_dir, kinds=KINDS, *, blend_path=None, blender=None, **options) -> ChildRender:
    """Start a render child (the modal operator polls it); see ``render`` for the options.
    Without ``blend_path`` the open file is saved as a copy under ``out_dir/renders/.work``."""
    job = build_job(kinds, **options)
    if blend_path is None:
        import bpy
        blend_path = Path(out_dir).resolve() / "renders" / ".work" / "scene.blend"
        blend_path.parent.mkdir(parents=True, exist_ok=True)
        bpy.ops.wm.save_as_mainfile(filepath=str(blend_path), copy=True, check_existing=False,
                                    compress=False, relative_remap=False)
    return ChildRender(blend_path, out_dir, job, blender=blender, name="-".join(job["kinds"])).start()


def render(out_dir, kinds=KINDS, *, blend_path=None, progress=None, **options) -> dict:
    """Render ``kinds`` of ``average_obj`` (``take_objs`` aligned by ``paths``) into
    ``out_dir/renders/`` (options: ``build_job``'s); ``{kind: manifest, "blender", "log"}`` with
    ``Path`` values; raises ``RenderError``."""
    child = start_render(out_dir, kinds, blend_path=blend_path, **options)
    manifest = child.wait(progress)
    if blend_path is None:
        child.blend_path.unlink(missing_ok=True)
    return dict(manifest["kinds"], blender=manifest.get("blender"), log=child.stderr_path)
