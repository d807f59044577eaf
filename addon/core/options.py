"""Every setting of Average Actions, declared once.

Each field of :class:`AverageOptions`, :class:`RenderOptions` and :class:`CompareOptions` carries
a :class:`Setting` (label, help, unit, choices or range) from which the command line, the Blender
properties and docs/SETTINGS.md are built. ``validated()`` raises :class:`OptionError` naming the
setting and its allowed values.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field
from typing import Any

MODES = ("per-bone", "whole-body")
INITS = ("medoid", "longest", "first", "random")
SCHEDULES = ("plain", "coarse-to-fine", "best")
COSTS = ("abs", "dot")
BACKENDS = ("auto", "numba", "numpy")
RENDER_KINDS = ("kick-frames", "turntable")
ENGINES = ("WORKBENCH", "CYCLES", "EEVEE")
LAYOUTS = ("overlay", "row")


class OptionError(ValueError):
    """A setting out of its range or not one of its choices; the message names the setting."""


@dataclass(frozen=True)
class Setting:
    """How one option is shown and checked.

    ``choices``: ``((value, label, description), ...)``; ``minimum`` / ``maximum``: inclusive
    bounds (``exclusive_minimum``: strict); ``optional``: ``None`` allowed (``none_label`` names
    it); ``cli``: the flag (``""``: none); ``panel`` / ``advanced``: where the sidebar shows it.
    """

    label: str
    help: str
    unit: str = ""
    choices: tuple = ()
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False
    optional: bool = False
    none_label: str = ""
    cli: str | None = None
    panel: bool = True
    advanced: bool = False

    @property
    def values(self) -> tuple:
        return tuple(c[0] for c in self.choices)

    def describe_range(self) -> str:
        """``"one of a, b"`` or ``"a whole number >= 0"`` for messages and ``--help``."""
        if self.choices:
            return "one of " + ", ".join(str(v) for v in self.values)
        parts = []
        if self.minimum is not None:
            parts.append(f"{'>' if self.exclusive_minimum else '>='} {_num(self.minimum)}")
        if self.maximum is not None:
            parts.append(f"<= {_num(self.maximum)}")
        return " and ".join(parts)


def _num(v) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def setting(default, **kw) -> Any:
    """A dataclass field with its :class:`Setting`."""
    return field(default=default, metadata={"setting": Setting(**kw)})


def settings_of(cls_or_obj) -> dict:
    """``{name: (Setting, default, type)}`` of an options class, in declaration order."""
    return {f.name: (f.metadata["setting"], f.default, f.type)
            for f in dataclasses.fields(cls_or_obj) if "setting" in f.metadata}


def check_value(name: str, s: Setting, kind: str, value):
    """``value`` converted to the setting's type, or :class:`OptionError` naming ``name``."""
    label = name.replace("_", "-")
    if s.optional and value == s.none_label:  # the word of None ("auto") stands for it
        value = None
    if value is None:
        if s.optional:
            return None
        raise OptionError(f"{label}: a value is required ({s.describe_range()})")
    if s.choices:
        if value not in s.values:
            raise OptionError(f"{label}: {value!r} is not {s.describe_range()}")
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise OptionError(f"{label}: expected true or false, got {value!r}")
        return value
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            else:
                raise OptionError(f"{label}: expected a whole number, got {value!r}")
    elif kind == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise OptionError(f"{label}: expected a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise OptionError(f"{label}: expected a finite number, got {value!r}")
    else:
        return value
    if s.minimum is not None and (value < s.minimum or (s.exclusive_minimum and value <= s.minimum)):
        raise OptionError(f"{label}: {_num(value)} is out of range (expected {s.describe_range()})")
    if s.maximum is not None and value > s.maximum:
        raise OptionError(f"{label}: {_num(value)} is out of range (expected {s.describe_range()})")
    return value


class _Options:
    """Shared behaviour of the option classes."""

    def window_frames(self, fps) -> int:
        """The smoothing window in frames at ``fps`` (``window``, else ``window_seconds`` converted)."""
        if getattr(self, "window", None) is not None:
            return int(self.window)
        return int(round(float(self.window_seconds) * float(fps or 100.0)))

    def validated(self):
        """A copy with every value checked and converted; raises :class:`OptionError`."""
        return dataclasses.replace(self, **{
            name: check_value(name, s, kind.replace("| None", "").strip(), getattr(self, name))
            for name, (s, _default, kind) in settings_of(self).items()})

    def replace(self, **changes):
        """A copy with ``changes``; unknown names raise :class:`OptionError`."""
        unknown = sorted(set(changes) - set(settings_of(self)))
        if unknown:
            raise OptionError(f"unknown setting {', '.join(unknown)}")
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_mapping(cls, values=None, **more):
        """From a dict of settings (unknown names raise :class:`OptionError`), validated."""
        return cls().replace(**{**(values or {}), **more}).validated()


@dataclass(frozen=True)
class AverageOptions(_Options):
    """The settings of one averaging run; :meth:`paper` gives the paper's exact settings."""

    @classmethod
    def paper(cls, **changes) -> "AverageOptions":
        return cls(cost="dot", weighting="per-pair", window=10, keep_pose_frames=True,
                   align_heading=False, translation_timing="aligned-frames",
                   feet="off", levels=1, settle=False, step=1.0, tolerance=1e-5).replace(**changes)

    mode: str = setting(
        "per-bone", label="Mode", choices=(
            ("per-bone", "Per Bone", "Every bone gets its own timing (the paper)"),
            ("whole-body", "Whole Body", "One timing per take for all bones, so the body stays coordinated"),
        ), help="how takes are aligned in time")
    iterations: int = setting(
        100, label="Max Rounds", minimum=0, maximum=10000,
        help="most averaging rounds; each aligns every take to the average and re-averages "
             "(0: the starting take itself)")
    tolerance: float = setting(
        1e-4, label="Stop Below", minimum=0.0, maximum=1.0,
        help="stop once a round improves the fit by less than this fraction (0: run every round)")
    window_seconds: float = setting(
        0.1, label="Smoothing", minimum=0.0, maximum=60.0, unit="s",
        help="width of the Gaussian smoothing of the result in seconds, converted with the takes' "
             "frame rate (the paper's 10 frames at 100 Hz; 0: none)")
    window: int | None = setting(
        None, label="Smoothing Frames", minimum=0, maximum=100000, optional=True,
        none_label="from the seconds", unit="frames", panel=False,
        help="width of the Gaussian smoothing in frames; wins over the seconds when given (0 or 1: none)")
    weighting: str = setting(
        "per-pair", label="Take Weight", choices=(
            ("per-pair", "Per Frame Pair", "Every aligned frame pair counts once (the paper's DBA)"),
            ("per-take", "Per Take", "Every take counts once per frame of the average, however "
                                     "long it lingers there"),
        ), help="how much each take counts in every frame of the average", advanced=True)
    init: str = setting(
        "medoid", label="Start From", choices=(
            ("medoid", "Most Typical Take", "The take closest to all others (medoid)"),
            ("longest", "Longest Take", "The longest take"),
            ("first", "Lead Take", "The first take (in Blender: the active armature)"),
            ("random", "Random Take", "A take chosen at random (see Seed)"),
        ), help="which take the average starts from", advanced=True)
    seed: int = setting(
        0, label="Seed", minimum=0, maximum=2**31 - 1, help="seed of the random start", advanced=True)
    band: float | None = setting(
        None, label="Time Shift Limit", minimum=0.0, maximum=1.0, exclusive_minimum=True,
        optional=True, none_label="no limit",
        help="how far in time a frame may be matched, as a fraction of the length, e.g. 0.1 "
             "(a Sakoe-Chiba band)", advanced=True)
    cost: str = setting(
        "abs", label="Rotation Sign", choices=(
            ("abs", "Ignore Sign", "A rotation and its negated quaternion match: 1 - |q.p|"),
            ("dot", "As Keyed (Paper)", "The paper's 1 - q.p: needs quaternions keyed with "
                                        "consistent signs"),
        ), help="how two rotations are compared when aligning", advanced=True)
    schedule: str = setting(
        "plain", label="Refinement", choices=(
            ("plain", "Direct", "The paper's averaging: every round aligns to the takes themselves"),
            ("coarse-to-fine", "Coarse to Fine",
             "The first 45 % of the rounds align to smoothed takes (a closer fit on some motions, "
             "not on every one)"),
            ("best", "Best of Both",
             "Both, from every start; every bone keeps the closer fit (twice the time)"),
        ), help="how the averaging rounds are spent", advanced=True)
    starts: int | None = setting(
        1, label="Starts", minimum=0, exclusive_minimum=True, maximum=10, optional=True,
        none_label="auto", advanced=True,
        help="how many takes the averaging starts from, or auto: within the start budget, a run from "
             "the mean of the aligned frames as plain 4-vectors (the Euclidean barycenter of Petitjean's "
             "DBA), then further starts and both schedules (the chosen one first). The starts: the "
             "first by the start rule, then the takes closest to the others frame by frame; per bone "
             "every bone keeps its closest run as smoothed, on the first run's timeline, whole-body "
             "the closest run (each start adds a run)")
    budget: float = setting(
        7.0, label="Start Budget", minimum=0.0, exclusive_minimum=True, maximum=100.0, advanced=True,
        help="starts auto: the further runs, the Euclidean barycenter's rounds among them, share this "
             "many times the first run's work (aligned frame pairs, so the result never depends on "
             "the machine)")
    levels: int = setting(
        3, label="Levels", minimum=1, maximum=4, advanced=True,
        help="first rounds on the takes shortened to 1/4 and 1/2 of their frames (each level at "
             "least 128 frames, so only long takes have them), the average carried up, the last "
             "rounds at full length (1: full length only)")
    settle: bool = setting(
        True, label="Settled Bones Stop", advanced=True,
        help="stop aligning a bone whose own fit improves by less than the tolerance: it keeps its "
             "average while the others go on (per-bone mode)")
    step: float = setting(
        2.0, label="Max Step", minimum=1.0, maximum=3.0, advanced=True,
        help="how far a round may move a bone's frames: 1 to the mean of the frames aligned to each "
             "(the paper); above 1 a bone whose fit keeps improving moves further each round, up to "
             "this many times its update along the same arc, and starts again at 1 when its fit "
             "worsens (adaptive over-relaxation: fewer rounds)")
    root_translation: bool = setting(
        True, label="Translation", help="average and key the joints' locations (the root's path)")
    translation_timing: str = setting(
        "time-map", label="Path Timing", advanced=True, choices=(
            ("time-map", "Time Map", "Every take's locations sampled along a smooth, non-decreasing "
                                     "time map from its warping path: a path without steps"),
            ("aligned-frames", "Aligned Frames", "The mean of the take frames aligned to each frame "
                                                 "(as the rotations; steps where a take lingers)"),
        ), help="how the joints' locations are averaged over the takes")
    feet: str = setting(
        "off", label="Plant Feet", choices=(
            ("lock", "Lock", "Feet in contact stay on one spot: the legs solved by two-bone IK, "
                             "the hips lowered where a leg is short"),
            ("off", "Off", "The feet as averaged"),
        ), help="whether the average's feet stay where they touch the floor")
    foot_joints: str | None = setting(
        None, label="Foot Joints", optional=True, panel=False,
        none_label="joints named foot, toe, ankle or heel",
        help="comma-separated names of the joints that touch the floor")
    tempo: str = setting(
        "longest", label="Tempo", choices=(
            ("longest", "Longest Take", "The average lasts as long as the longest take (the paper)"),
            ("mean", "Mean of the Takes", "The average is retimed to the takes' mean duration"),
        ), help="how long the average lasts")
    resample_fps: float | None = setting(
        None, label="Common Frame Rate", minimum=0.0, exclusive_minimum=True, maximum=100000.0,
        optional=True, none_label="the highest", unit="fps", panel=False,
        help="frame rate takes recorded at different rates are resampled to")
    keep_pose_frames: bool = setting(
        False, label="Keep Pose Frames",
        help="keep leading or trailing rest/T-pose frames (by default they are trimmed)")
    align_heading: bool = setting(
        False, label="Align Heading",
        help="turn every take about the up axis to the lead take's heading and move its start "
             "to the lead take's before averaging")
    up: str = setting(
        "auto", label="Up Axis", choices=(
            ("auto", "Automatic", "From the rest pose (hips to head)"),
            ("Y", "Y", "Y is up (most BVH files)"),
            ("Z", "Z", "Z is up"),
        ), help="the takes' up axis, for headings", advanced=True)
    keys: str = setting(
        "every", label="Keys", choices=(
            ("every", "Every Frame", "A key on every frame of every channel"),
            ("reduced", "Reduced", "Few keys per bone (all its channels on the same frames), "
                                   "Bezier, within the key angle and key distance on every frame"),
        ), help="how the averaged action is keyed in Blender (BVH output has every frame)")
    key_error_deg: float = setting(
        0.5, label="Key Angle", minimum=0.0, exclusive_minimum=True, maximum=90.0, unit="deg",
        advanced=True, help="reduced keys: the largest angle between a bone's keyed and averaged "
                            "rotation on any frame")
    key_error_cm: float = setting(
        0.5, label="Key Distance", minimum=0.0, exclusive_minimum=True, maximum=1000.0,
        unit="cm", advanced=True,
        help="reduced keys: the largest distance between a bone's keyed and averaged location on "
             "any frame (file units for centimetre skeletons, else metres)")
    fps: float | None = setting(
        None, label="Frame Rate", minimum=0.0, exclusive_minimum=True, maximum=100000.0,
        optional=True, none_label="100", unit="fps", panel=False,
        help="frame rate of files whose Frame Time is missing or 0")
    backend: str = setting(
        "auto", label="Backend", choices=(
            ("auto", "Automatic", "Compiled (numba) when it loads, else numpy"),
            ("numba", "Compiled", "The compiled alignment kernel (numba)"),
            ("numpy", "NumPy", "The numpy reference implementation"),
        ), help="which implementation aligns the takes", advanced=True)
    threads: int = setting(
        0, label="Threads", minimum=0, maximum=1024, help="threads for the alignment (0: all cores)",
        advanced=True)


@dataclass(frozen=True)
class RenderOptions(_Options):
    """The settings of a render of an average (kick frames, turntable)."""

    engine: str = setting(
        "WORKBENCH", label="Engine", choices=(
            ("WORKBENCH", "Workbench", "Fast, solid shading; works through software OpenGL"),
            ("CYCLES", "Cycles (CPU)", "Path traced on the CPU; slower, soft light and shadows"),
            ("EEVEE", "EEVEE", "Real-time engine; needs a working GPU context"),
        ), help="render engine")
    width: int = setting(960, label="Width", minimum=16, maximum=8192, unit="px", cli="",
                         help="image width")
    height: int = setting(540, label="Height", minimum=16, maximum=8192, unit="px", cli="",
                          help="image height")
    samples: int = setting(
        0, label="Samples", minimum=0, maximum=4096,
        help="render samples (0: the engine's own default; Workbench: anti-aliasing passes)")
    layout: str = setting(
        "overlay", label="Layout", choices=(
            ("overlay", "Overlay", "Takes as translucent ghosts over the average"),
            ("row", "Row", "Average and takes side by side in a row"),
        ), help="turntable: how the takes are placed")
    frame_step: int = setting(1, label="Turntable Step", minimum=1, maximum=100,
                              help="render every n-th frame of the turntable")
    framing: str = setting(
        "auto", label="Framing", choices=(
            ("auto", "From the Motion", "Follow when the root travels more than the figure's "
                                        "height, else one fixed camera"),
            ("follow", "Follow", "The camera rides along the hips (smoothed), the figure about "
                                 "two thirds of the picture's height"),
            ("path", "Path", "One wide shot of the whole motion, looking across its travel"),
            ("fixed", "Fixed", "One camera fitted to the whole motion"),
        ), help="where the camera looks (auto: follow the hips when the root travels more than "
                "the figure's height, else one fixed camera)")

    @property
    def resolution(self) -> tuple:
        return (int(self.width), int(self.height))


def parse_resolution(text: str) -> tuple:
    """``"960x540"`` -> ``(960, 540)``; :class:`OptionError` naming ``resolution`` otherwise."""
    try:
        parts = [int(p) for p in str(text).lower().replace(" ", "").split("x")]
    except ValueError:
        parts = []
    if len(parts) != 2:
        raise OptionError(f"resolution: expected WIDTHxHEIGHT such as 960x540, got {text!r}")
    w, h = parts
    if not (16 <= w <= 8192 and 16 <= h <= 8192):
        raise OptionError(f"resolution: {w}x{h} is out of range (16..8192 each)")
    return (w, h)


def parse_frames(text) -> list | None:
    """Sorted kick-frame numbers from ``"1, 40-60; 80"``; ``None`` for empty text (chosen from
    the motion). :class:`OptionError` names ``frames``."""
    text = (text or "").replace(";", ",").strip()
    if not text:
        return None
    frames = set()
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        m = _FRAME_ITEM.match(part)
        if m is None or (m.group(2) and int(m.group(2)) < int(m.group(1))):
            raise OptionError(f"frames: expected frame numbers such as 1,40-60,80, got {text[:80]!r}")
        a = int(m.group(1))
        b = int(m.group(2)) if m.group(2) else a
        if b - a > 100000:
            raise OptionError(f"frames: the range {part} is too long")
        frames.update(range(a, b + 1))
    if not frames:
        raise OptionError(f"frames: expected frame numbers such as 1,40-60,80, got {text[:80]!r}")
    return sorted(frames)


_FRAME_ITEM = re.compile(r"^([0-9]+)(?:\s*-\s*([0-9]+))?$", re.ASCII)


def parse_render_kinds(text) -> list:
    """``"kick-frames,turntable"`` -> the kinds, checked; :class:`OptionError` names ``render``."""
    items = text if isinstance(text, (list, tuple)) else str(text).split(",")
    kinds = []
    for k in items:
        k = str(k).strip().lower().replace("_", "-")
        if not k:
            continue
        if k not in RENDER_KINDS:
            raise OptionError(f"render: unknown kind {k!r}; expected {', '.join(RENDER_KINDS)}")
        if k not in kinds:
            kinds.append(k)
    if not kinds:
        raise OptionError(f"render: expected {', '.join(RENDER_KINDS)}")
    return kinds


RENDER_KIND_LABELS = {"kick-frames": "Kick Frames", "turntable": "Turntable"}


@dataclass(frozen=True)
class CompareOptions(_Options):
    """The settings of comparing a new take against a reference (armature or ``reference.npz``)."""

    compare_mode: str = setting(
        "whole-body", label="Timing", cli="--mode", choices=(
            ("whole-body", "Whole Body", "One timing for the whole body: 'when' is one moment"),
            ("per-bone", "Per Bone", "Every bone aligned on its own"),
        ), help="how the new take is aligned to the average")
    threshold_spreads: float = setting(
        2.0, label="Spreads", minimum=0.0, maximum=100.0,
        help="a bone is outside the normal range this many spreads of the reference takes away")
    threshold_deg: float = setting(
        10.0, label="Degrees", minimum=0.0, maximum=180.0, unit="deg",
        help="... and more than this many degrees from the average")
    min_seconds: float = setting(
        0.05, label="At Least", minimum=0.0, maximum=60.0, unit="s",
        help="a bone is flagged where it stays outside the range at least this long")
    spread_floor_deg: float = setting(
        2.0, label="Spread Floor", minimum=0.0, exclusive_minimum=True, maximum=90.0, unit="deg", advanced=True,
        help="the smallest spread used, so that a still bone does not give huge scores")
