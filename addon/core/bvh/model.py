"""Pure-Python BVH (Biovision Hierarchy) reader and writer.

Only the standard library and numpy are used, so this module runs outside Blender.

Reading::

    data = read_bvh("walk.bvh")          # BvhData
    data.joints[0].name                  # "Hips"
    data.motion.shape                    # (frames, channels), float64, file column order
    data.motion[:, data.channel_columns(0)]

Every problem in a file raises :class:`BvhError`, whose message names the file and the line,
for example ``walk.bvh, line 42: frame 37 has 57 values, expected 63``.

A ``Frame Time`` of zero or below (every file of the Shorin-Ryu karate data set says
``Frame Time: 0.0``) is not an error: it is reported as a warning (``warnings.warn`` and
``BvhData.warnings``) and the frame time falls back to ``1 / fps`` (the ``fps`` argument) or
to 100 Hz.
"""

from __future__ import annotations

import math
import os
import re
import warnings as _warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np

__all__ = [
    "BvhError",
    "BvhWarning",
    "BvhJoint",
    "BvhData",
    "read_bvh",
    "write_bvh",
    "DEFAULT_FPS",
    "POSITION_CHANNELS",
    "ROTATION_CHANNELS",
]

DEFAULT_FPS = 100.0
POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")
_CANONICAL_CHANNELS = {name.lower(): name for name in POSITION_CHANNELS + ROTATION_CHANNELS}


class BvhError(ValueError):
    """A BVH file that cannot be read (or data that cannot be written).

    ``str(error)`` is ``"<file name>, line <n>: <reason>"``; the parts are also available as
    ``error.path`` (full path as given), ``error.line`` (1-based, 0 when no line applies, e.g. a
    missing file) and ``error.reason``.
    """

    def __init__(self, path, line: int, reason: str):
        self.path = os.fspath(path) if path is not None else "<data>"
        self.line = int(line)
        self.reason = reason
        super().__init__(f"{Path(self.path).name}, line {self.line}: {reason}")


class BvhWarning(UserWarning):
    """A recoverable problem in a BVH file (for example ``Frame Time: 0.0``)."""


@dataclass
class BvhJoint:
    """One joint of the hierarchy.

    ``offset`` is the position relative to the parent joint (in the parent's frame),
    ``channels`` the channel names as in the file (e.g. ``["Zrotation", "Yrotation",
    "Xrotation"]``), ``end_site`` the End Site offset or None, ``children`` joint indices.
    """

    name: str
    parent: int
    offset: np.ndarray
    channels: list[str]
    end_site: np.ndarray | None = None
    children: list[int] = field(default_factory=list)

    def __post_init__(self):
        self.offset = np.asarray(self.offset, dtype=np.float64).reshape(3)
        if self.end_site is not None:
            self.end_site = np.asarray(self.end_site, dtype=np.float64).reshape(3)
        self.channels = list(self.channels)
        self.children = [int(c) for c in self.children]


@dataclass
class BvhData:
    """A parsed BVH file.

    ``motion`` is ``(n_frames, n_channels)`` float64 in file column order (joint after joint,
    each joint's channels in its file order); positions in file units, rotations in degrees.
    ``frame_time`` is the frame time in seconds actually used (the fallback when the file's
    value was invalid; the file's own value is kept in ``file_frame_time``).
    """

    path: str | None
    joints: list[BvhJoint]
    motion: np.ndarray
    frame_time: float
    warnings: list[str] = field(default_factory=list)
    file_frame_time: float | None = None

    def __post_init__(self):
        self.motion = np.asarray(self.motion, dtype=np.float64)
        if self.motion.ndim == 1 and self.motion.size == 0:
            self.motion = self.motion.reshape(0, self.n_channels)

    # --- sizes -------------------------------------------------------------------------------
    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    @property
    def n_frames(self) -> int:
        return int(self.motion.shape[0])

    @property
    def n_channels(self) -> int:
        return sum(len(j.channels) for j in self.joints)

    @property
    def joint_names(self) -> list[str]:
        return [j.name for j in self.joints]

    @property
    def parents(self) -> list[int]:
        return [j.parent for j in self.joints]

    # --- look-ups ----------------------------------------------------------------------------
    def joint_index(self, name: str) -> int:
        for i, joint in enumerate(self.joints):
            if joint.name == name:
                return i
        raise KeyError(f"no joint named {name!r} (joints: {', '.join(self.joint_names)})")

    def _index(self, joint) -> int:
        return self.joint_index(joint) if isinstance(joint, str) else int(joint)

    def channel_start(self, joint_index) -> int:
        i = self._index(joint_index)
        return sum(len(j.channels) for j in self.joints[:i])

    def channel_columns(self, joint_index) -> slice:
        """Columns of ``motion`` holding this joint's channels (a slice, file order)."""
        i = self._index(joint_index)
        start = self.channel_start(i)
        return slice(start, start + len(self.joints[i].channels))

    def rotation_channels(self, joint_index) -> list[str]:
        """Rotation channel names of the joint in file order, e.g. ["Zrotation", ...]."""
        return [c for c in self.joints[self._index(joint_index)].channels if c in ROTATION_CHANNELS]

    def position_channels(self, joint_index) -> list[str]:
        """Position channel names of the joint in file order, e.g. ["Xposition", ...]."""
        return [c for c in self.joints[self._index(joint_index)].channels if c in POSITION_CHANNELS]

    def _columns(self, joint_index, kinds) -> np.ndarray:
        i = self._index(joint_index)
        start = self.channel_start(i)
        return np.array([start + k for k, c in enumerate(self.joints[i].channels) if c in kinds],
                        dtype=np.intp)

    def rotation_columns(self, joint_index) -> np.ndarray:
        """Columns of ``motion`` of the joint's rotation channels, in file order (int array)."""
        return self._columns(joint_index, ROTATION_CHANNELS)

    def position_columns(self, joint_index) -> np.ndarray:
        """Columns of ``motion`` of the joint's position channels, in file order (int array)."""
        return self._columns(joint_index, POSITION_CHANNELS)

    def rotations_deg(self, joint_index) -> np.ndarray:
        """``(n_frames, 3)`` rotation values in degrees ordered X, Y, Z (NOT file order).

        The order in which they apply is ``rotation_channels(joint_index)``: channels
        "Zrotation Yrotation Xrotation" mean matrix = Rz @ Ry @ Rx.
        """
        i = self._index(joint_index)
        names = self.rotation_channels(i)
        cols = self.rotation_columns(i)
        out = np.zeros((self.n_frames, 3))
        for name, col in zip(names, cols):
            out[:, "XYZ".index(name[0])] = self.motion[:, col]
        return out

    def copy(self) -> "BvhData":
        return BvhData(
            path=self.path,
            joints=[
                BvhJoint(
                    j.name,
                    j.parent,
                    j.offset.copy(),
                    list(j.channels),
                    None if j.end_site is None else j.end_site.copy(),
                    list(j.children),
                )
                for j in self.joints
            ],
            motion=self.motion.copy(),
            frame_time=self.frame_time,
            warnings=list(self.warnings),
            file_frame_time=self.file_frame_time,
        )


# ============================================================================================
# Reading
# ============================================================================================

_NUMBER_RE = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")


class _Tokens:
    """Whitespace tokens of the hierarchy part, each with its 1-based line number."""

    def __init__(self, path, lines: list[str], stop_keyword: str = "MOTION"):
        self.path = path
        self.items: list[tuple[str, int]] = []
        self.stop_line: int | None = None  # line of the MOTION keyword
        for lineno, line in enumerate(lines, start=1):
            parts = line.split()
            if parts and parts[0].upper() == stop_keyword:
                self.stop_line = lineno
                break
            for part in parts:
                # "{" and "}" may be glued to names ("Hips{"): split them off.
                for piece in re.split(r"([{}])", part):
                    if piece:
                        self.items.append((piece, lineno))
        self.last_line = self.stop_line if self.stop_line is not None else max(len(lines), 1)
        self.pos = 0

    def error(self, line: int, reason: str) -> BvhError:
        return BvhError(self.path, line, reason)

    def peek(self) -> tuple[str | None, int]:
        if self.pos < len(self.items):
            return self.items[self.pos]
        return None, self.last_line

    def next(self, what: str) -> tuple[str, int]:
        token, line = self.peek()
        if token is None:
            where = "MOTION" if self.stop_line is not None else "the end of the file"
            raise self.error(line, f"expected {what}, reached {where}")
        self.pos += 1
        return token, line

    def rest_of_line(self, line: int) -> list[str]:
        """Consume the remaining tokens on ``line`` (not braces)."""
        out = []
        while self.pos < len(self.items):
            token, tline = self.items[self.pos]
            if tline != line or token in "{}":
                break
            out.append(token)
            self.pos += 1
        return out

    def number(self, what: str) -> float:
        token, line = self.next(what)
        if not _NUMBER_RE.match(token):
            if token.lower() in ("nan", "+nan", "-nan", "inf", "+inf", "-inf", "infinity"):
                raise self.error(line, f"{what} is {token}: not a finite number")
            raise self.error(line, f"{what}: {token!r} is not a number")
        value = float(token)
        if not math.isfinite(value):
            raise self.error(line, f"{what} is {token}: not a finite number")
        return value


def _offset_values(tok: _Tokens, line: int, what: str) -> list[float]:
    """The three numbers after OFFSET; they must be on the OFFSET line."""
    values: list[float] = []
    for _ in range(3):
        token, tline = tok.peek()
        if token is None or tline != line:
            raise tok.error(line, f"{what} has {len(values)} values, expected 3")
        values.append(tok.number(what))
    extra, eline = tok.peek()
    if extra is not None and eline == line and extra not in "{}":
        listed = 3 + len(tok.rest_of_line(line))
        raise tok.error(line, f"{what} has {listed} values, expected 3")
    return values


def _parse_hierarchy(tok: _Tokens) -> list[BvhJoint]:
    token, line = tok.peek()
    if token is None or token.upper() != "HIERARCHY":
        found = "MOTION" if token is None and tok.stop_line is not None else (
            "the end of the file" if token is None else repr(token))
        raise tok.error(line, f"missing HIERARCHY: the file must start with HIERARCHY, found {found}")
    tok.next("HIERARCHY")

    joints: list[BvhJoint] = []
    first_line: dict[str, int] = {}

    def parse_joint(parent: int, keyword_line: int) -> None:
        name_tokens = tok.rest_of_line(keyword_line)
        if not name_tokens:
            raise tok.error(keyword_line, "joint without a name")
        name = " ".join(name_tokens)
        if name in first_line:
            raise tok.error(
                keyword_line, f"duplicate joint name {name!r} (first defined on line {first_line[name]})"
            )
        first_line[name] = keyword_line
        brace, bline = tok.next(f"'{{' after joint {name!r}")
        if brace != "{":
            raise tok.error(bline, f"expected '{{' after joint {name!r}, found {brace!r}")
        open_line = bline

        token, tline = tok.next(f"OFFSET of joint {name!r}")
        if token.upper() != "OFFSET":
            raise tok.error(tline, f"missing OFFSET in joint {name!r}, found {token!r}")
        offset = _offset_values(tok, tline, f"OFFSET of joint {name!r}")

        token, tline = tok.next(f"CHANNELS of joint {name!r}")
        if token.upper() != "CHANNELS":
            raise tok.error(tline, f"missing CHANNELS in joint {name!r}, found {token!r}")
        count_token, cline = tok.next(f"channel count of joint {name!r}")
        if not count_token.isdigit():
            raise tok.error(cline, f"channel count of joint {name!r}: {count_token!r} is not a whole number")
        count = int(count_token)
        if count > 6:
            raise tok.error(cline, f"joint {name!r} has {count} channels; at most 6 are possible")
        channels: list[str] = []
        for _ in range(count):
            ctoken, ctline = tok.peek()
            if ctoken is None or (ctline != cline and ctoken.lower() not in _CANONICAL_CHANNELS):
                raise tok.error(
                    cline, f"CHANNELS of joint {name!r} declares {count} channels but lists {len(channels)}"
                )
            tok.next("channel name")
            canonical = _CANONICAL_CHANNELS.get(ctoken.lower())
            if canonical is None:
                raise tok.error(
                    ctline,
                    f"unknown channel name {ctoken!r} in joint {name!r} "
                    f"(expected {', '.join(POSITION_CHANNELS + ROTATION_CHANNELS)})",
                )
            if canonical in channels:
                raise tok.error(ctline, f"channel {canonical} appears twice in joint {name!r}")
            channels.append(canonical)

        extra, eline = tok.peek()
        if extra is not None and eline == cline and extra.lower() in _CANONICAL_CHANNELS:
            listed = count + len(tok.rest_of_line(cline))
            raise tok.error(
                cline, f"CHANNELS of joint {name!r} declares {count} channels but lists {listed}"
            )
        index = len(joints)
        joints.append(BvhJoint(name, parent, np.array(offset), channels))
        if parent >= 0:
            joints[parent].children.append(index)

        while True:
            token, tline = tok.peek()
            if token is None:
                where = "MOTION" if tok.stop_line is not None else "the end of the file"
                raise tok.error(
                    tline,
                    f"unbalanced braces: reached {where} but '{{' of joint {name!r} "
                    f"(line {open_line}) is not closed",
                )
            upper = token.upper()
            if token == "}":
                tok.next("'}'")
                return
            if upper == "JOINT":
                tok.next("JOINT")
                parse_joint(index, tline)
            elif upper == "END":
                tok.next("End Site")
                site, sline = tok.next("Site after End")
                if site.upper() != "SITE":
                    raise tok.error(sline, f"expected 'End Site', found 'End {site}'")
                if joints[index].end_site is not None:
                    raise tok.error(tline, f"joint {name!r} has two End Sites")
                brace, bline = tok.next("'{' after End Site")
                if brace != "{":
                    raise tok.error(bline, f"expected '{{' after End Site, found {brace!r}")
                token, oline = tok.next(f"OFFSET of the End Site of {name!r}")
                if token.upper() != "OFFSET":
                    raise tok.error(oline, f"missing OFFSET in the End Site of joint {name!r}, found {token!r}")
                end = _offset_values(tok, oline, f"End Site OFFSET of joint {name!r}")
                close, cl = tok.next("'}' closing the End Site")
                if close != "}":
                    raise tok.error(
                        cl, f"unbalanced braces: expected '}}' closing the End Site of {name!r}, found {close!r}"
                    )
                joints[index].end_site = np.array(end)
            elif upper == "ROOT":
                raise tok.error(
                    tline,
                    f"unbalanced braces: ROOT inside joint {name!r} (its '{{' on line {open_line} is not closed)",
                )
            else:
                raise tok.error(
                    tline, f"expected JOINT, End Site or '}}' in joint {name!r}, found {token!r}"
                )

    token, line = tok.peek()
    if token is None or token.upper() != "ROOT":
        found = "MOTION" if token is None and tok.stop_line is not None else (
            "the end of the file" if token is None else repr(token))
        raise tok.error(line, f"missing ROOT after HIERARCHY, found {found}")
    while True:
        token, line = tok.peek()
        if token is None:
            break
        if token.upper() != "ROOT":
            if token == "}":
                raise tok.error(line, "unbalanced braces: '}' without a matching '{'")
            raise tok.error(line, f"expected ROOT or MOTION, found {token!r}")
        tok.next("ROOT")
        parse_joint(-1, line)
    if tok.stop_line is None:
        raise tok.error(tok.last_line, "missing MOTION section after the hierarchy")
    return joints


_FRAMES_RE = re.compile(r"^\s*Frames\s*:\s*(.*?)\s*$", re.IGNORECASE)
_FRAME_TIME_RE = re.compile(r"^\s*Frame\s+Time\s*:\s*(.*?)\s*$", re.IGNORECASE)


def _next_nonblank(lines: list[str], start: int) -> int:
    """Index (0-based) of the first non-blank line at or after ``start`` (len(lines) if none)."""
    i = start
    while i < len(lines) and not lines[i].strip():
        i += 1
    return i


def _parse_motion(path, lines: list[str], motion_line: int, n_channels: int, fps, warn_list):
    # motion_line is 1-based (the MOTION keyword).
    extra = lines[motion_line - 1].split()[1:]
    if extra:
        raise BvhError(path, motion_line, f"unexpected text after MOTION: {' '.join(extra)!r}")
    i = _next_nonblank(lines, motion_line)
    if i >= len(lines):
        raise BvhError(path, motion_line, "missing 'Frames:' line after MOTION")
    match = _FRAMES_RE.match(lines[i])
    if not match:
        raise BvhError(path, i + 1, f"expected 'Frames: <count>', found {lines[i].strip()!r}")
    frames_line = i + 1
    if not match.group(1).isdigit():
        raise BvhError(path, frames_line, f"Frames: {match.group(1)!r} is not a whole number")
    declared = int(match.group(1))

    i = _next_nonblank(lines, i + 1)
    if i >= len(lines):
        raise BvhError(path, frames_line, "missing 'Frame Time:' line after 'Frames:'")
    match = _FRAME_TIME_RE.match(lines[i])
    if not match:
        raise BvhError(path, i + 1, f"expected 'Frame Time: <seconds>', found {lines[i].strip()!r}")
    time_line = i + 1
    time_text = match.group(1)
    if not _NUMBER_RE.match(time_text):
        raise BvhError(path, time_line, f"Frame Time: {time_text!r} is not a number")
    file_frame_time = float(time_text)
    frame_time = file_frame_time
    if not (file_frame_time > 0.0) or not math.isfinite(file_frame_time):
        fallback = float(fps) if fps is not None and fps > 0 and math.isfinite(fps) else DEFAULT_FPS
        source = "the given fps" if fps is not None and fps > 0 else "the default"
        message = (
            f"{Path(os.fspath(path)).name}, line {time_line}: Frame Time is {time_text}, which is not "
            f"a valid frame time; using {fallback:g} fps ({source})"
        )
        warn_list.append(message)
        _warnings.warn(message, BvhWarning, stacklevel=3)
        frame_time = 1.0 / fallback

    # Frame values: one frame per line as files do; a frame may also continue over several
    # lines, as long as every frame ends at a line end.
    rows: list[list[float]] = []
    row: list[float] = []
    row_line = 0
    for index in range(i + 1, len(lines)):
        parts = lines[index].split()
        if not parts:
            continue
        lineno = index + 1
        if not row:
            row_line = lineno
        for part in parts:
            if not _NUMBER_RE.match(part):
                if part.lower().lstrip("+-") in ("nan", "inf", "infinity"):
                    raise BvhError(path, lineno, f"frame {len(rows) + 1} contains {part}: not a finite number")
                raise BvhError(path, lineno, f"frame {len(rows) + 1}: {part!r} is not a number")
        if len(row) + len(parts) > n_channels:
            count = len(row) + len(parts)
            raise BvhError(
                path, row_line, f"frame {len(rows) + 1} has {count} values, expected {n_channels}"
            )
        values = [float(p) for p in parts]
        if not all(math.isfinite(v) for v in values):
            raise BvhError(path, lineno, f"frame {len(rows) + 1} has a value that is not finite")
        row.extend(values)
        if len(row) == n_channels:
            rows.append(row)
            row = []
    if row:
        raise BvhError(
            path, row_line, f"frame {len(rows) + 1} has {len(row)} values, expected {n_channels}"
        )
    if declared == 0 or not rows:
        raise BvhError(
            path, frames_line,
            f"the file has no frames (Frames: {declared}, {len(rows)} frame lines)",
        )
    if len(rows) != declared:
        raise BvhError(
            path, frames_line,
            f"Frames: says {declared} but the file has {len(rows)} frames",
        )
    motion = np.array(rows, dtype=np.float64).reshape(len(rows), n_channels)
    return motion, frame_time, file_frame_time


def read_bvh(path, fps: float | None = None) -> BvhData:
    """Read a BVH file.

    ``fps`` is used only when the file's ``Frame Time`` is zero, negative or not finite
    (then a :class:`BvhWarning` is issued and recorded in ``BvhData.warnings``); without it
    the fallback is 100 Hz. Raises :class:`BvhError` naming the file and line on any problem.
    """
    path_str = os.fspath(path)
    p = Path(path_str)
    if not p.exists():
        raise BvhError(path_str, 0, "file does not exist")
    if not p.is_file():
        raise BvhError(path_str, 0, "not a file")
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise BvhError(path_str, 0, f"cannot read the file: {exc.strerror or exc}") from exc
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    if not text.strip():
        raise BvhError(path_str, 1, "file is empty")
    lines = text.splitlines()

    tok = _Tokens(path_str, lines)
    joints = _parse_hierarchy(tok)
    n_channels = sum(len(j.channels) for j in joints)
    warn_list: list[str] = []
    motion, frame_time, file_frame_time = _parse_motion(
        path_str, lines, tok.stop_line, n_channels, fps, warn_list
    )
    return BvhData(
        path=path_str,
        joints=joints,
        motion=motion,
        frame_time=frame_time,
        warnings=warn_list,
        file_frame_time=file_frame_time,
    )


# ============================================================================================
# Writing
# ============================================================================================


def _fmt(value: float) -> str:
    """Shortest text that reads back as exactly the same float64, never in exponent form."""
    value = float(value)
    if value == 0.0:
        return "0.0"
    text = repr(value)
    if "e" in text or "E" in text:
        text = np.format_float_positional(value, unique=True, trim="0")
    return text


def _depth_first(joints: list[BvhJoint]) -> list[int]:
    children: dict[int, list[int]] = {i: [] for i in range(-1, len(joints))}
    for i, joint in enumerate(joints):
        if joint.parent not in children or joint.parent == i:
            raise BvhError(None, 0, f"joint {joint.name!r} has an invalid parent {joint.parent}")
        children[joint.parent].append(i)
    order: list[int] = []

    def visit(i: int) -> None:
        order.append(i)
        for c in children[i]:
            visit(c)

    for root in children[-1]:
        visit(root)
    if len(order) != len(joints):
        raise BvhError(None, 0, "the joint parents contain a cycle")
    return order


def _hierarchy_lines(joints: list[BvhJoint], order: list[int]) -> Iterator[str]:
    children: dict[int, list[int]] = {i: [] for i in range(-1, len(joints))}
    for i in order:
        children[joints[i].parent].append(i)

    def emit(i: int, depth: int) -> Iterator[str]:
        joint = joints[i]
        ind = "\t" * depth
        yield f"{ind}{'ROOT' if joint.parent < 0 else 'JOINT'} {joint.name}"
        yield f"{ind}{{"
        yield f"{ind}\tOFFSET {' '.join(_fmt(v) for v in joint.offset)}"
        yield f"{ind}\tCHANNELS {len(joint.channels)}{''.join(' ' + c for c in joint.channels)}"
        for c in children[i]:
            yield from emit(c, depth + 1)
        if joint.end_site is not None:
            yield f"{ind}\tEnd Site"
            yield f"{ind}\t{{"
            yield f"{ind}\t\tOFFSET {' '.join(_fmt(v) for v in joint.end_site)}"
            yield f"{ind}\t}}"
        yield f"{ind}}}"

    yield "HIERARCHY"
    for root in children[-1]:
        yield from emit(root, 0)


def write_bvh(path, data: BvhData) -> None:
    """Write ``data`` as a standard BVH file (tab indentation, ``\\n`` line ends).

    Values are written with round-trip precision. Joints are written depth first (the order
    ``read_bvh`` returns); motion columns follow. A frame time that is not positive is
    replaced by 1/100 s (with a warning) so the file is valid.
    """
    path_str = os.fspath(path)
    joints = data.joints
    if not joints:
        raise BvhError(path_str, 0, "cannot write a BVH without joints")
    names = [j.name for j in joints]
    if len(set(names)) != len(names):
        raise BvhError(path_str, 0, "cannot write duplicate joint names")
    for joint in joints:
        if not joint.name.strip() or joint.name != joint.name.strip() or "{" in joint.name or "}" in joint.name:
            raise BvhError(path_str, 0, f"invalid joint name {joint.name!r}")
        for c in joint.channels:
            if c not in _CANONICAL_CHANNELS.values():
                raise BvhError(path_str, 0, f"unknown channel name {c!r} in joint {joint.name!r}")
    n_channels = sum(len(j.channels) for j in joints)
    motion = np.asarray(data.motion, dtype=np.float64)
    if motion.ndim != 2 or motion.shape[1] != n_channels:
        raise BvhError(
            path_str, 0, f"motion has shape {motion.shape}, expected (frames, {n_channels})"
        )
    if motion.shape[0] == 0:
        raise BvhError(path_str, 0, "cannot write a BVH without frames")
    if not np.all(np.isfinite(motion)):
        raise BvhError(path_str, 0, "motion contains NaN or infinite values")
    try:
        order = _depth_first(joints)
    except BvhError as exc:
        raise BvhError(path_str, 0, exc.reason) from None

    starts = np.cumsum([0] + [len(j.channels) for j in joints])
    columns = np.concatenate(
        [np.arange(starts[i], starts[i + 1]) for i in order] or [np.zeros(0, dtype=int)]
    ).astype(np.intp)
    motion = motion[:, columns]

    frame_time = float(data.frame_time) if data.frame_time is not None else 0.0
    if not (frame_time > 0.0) or not math.isfinite(frame_time):
        _warnings.warn(
            f"{Path(path_str).name}: frame time {data.frame_time} is not valid; writing "
            f"{1.0 / DEFAULT_FPS:g} s ({DEFAULT_FPS:g} fps)",
            BvhWarning,
            stacklevel=2,
        )
        frame_time = 1.0 / DEFAULT_FPS

    out = list(_hierarchy_lines(joints, order))
    out.append("MOTION")
    out.append(f"Frames: {motion.shape[0]}")
    out.append(f"Frame Time: {_fmt(frame_time)}")
    for row in motion.tolist():
        out.append(" ".join(_fmt(v) for v in row))
    out.append("")
    with open(path_str, "w", encoding="utf-8", newline="\n") as handle:
        handle.write("\n".join(out))
