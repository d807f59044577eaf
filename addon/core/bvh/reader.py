"""BVH reader: :func:`read_bvh`.

The file is read as bytes. The hierarchy is tokenized lazily (a garbage file fails on its
first token, whatever its size) and parsed with an explicit stack (any depth). The motion is
parsed in chunks of about 1 MiB into one preallocated array; a chunk of ordinary frame lines
takes a fast path, anything else the exact path that names the first problem.
"""

from __future__ import annotations

import math
import os
import re
import warnings as _warnings
from itertools import chain
from pathlib import Path

import numpy as np

from .model import (
    _CANONICAL_CHANNELS,
    DEFAULT_FPS,
    MAX_ABS_VALUE,
    MAX_FPS,
    MAX_NAME_BYTES,
    MIN_FPS,
    ROTATION_CHANNELS,
    BvhData,
    BvhError,
    BvhJoint,
    BvhWarning,
    decode_text,
    quote,
)

_BOM = b"\xef\xbb\xbf"
# Line ends are \n, \r\n and \r (as an editor counts lines); other whitespace separates tokens.
_TOKEN_RE = re.compile(rb"\r\n?|\n|[{}]|[^\s{}]+")
_SPLIT_RE = re.compile(rb"[{}]|[^\s{}]+")
_EOL_RE = re.compile(rb"\r\n?|\n")
_NON_SPACE_RE = re.compile(rb"\S")
# ASCII digits only (a bytes pattern: \d would be [0-9] too, spelled out for the reader).
_NUMBER_RE = re.compile(rb"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_NON_FINITE = {s + w for s in (b"", b"+", b"-") for w in (b"nan", b"inf", b"infinity")}
_FRAMES_RE = re.compile(rb"[ \t\x0b\x0c]*frames[ \t\x0b\x0c]*:[ \t\x0b\x0c]*(.*?)[ \t\x0b\x0c]*",
                        re.IGNORECASE | re.DOTALL)
_FRAME_TIME_RE = re.compile(
    rb"[ \t\x0b\x0c]*frame[ \t\x0b\x0c]+time[ \t\x0b\x0c]*:[ \t\x0b\x0c]*(.*?)[ \t\x0b\x0c]*",
    re.IGNORECASE | re.DOTALL)
# Bytes a chunk of frame lines may hold for the fast path.
_MOTION_BYTES = b"0123456789eE.+- \t\r\n\x0b\x0c"
_CHANNEL_BYTES = {name.encode(): canonical for name, canonical in _CANONICAL_CHANNELS.items()}
_TOKEN_CAP = 4096  # bytes of a token kept; longer tokens are only quoted
_LINE_CAP = 4096  # bytes of a header line (MOTION, Frames, Frame Time) looked at
_NUMBER_CAP = 400  # longest number token (the longest float64 written out is 326 characters)
_CHUNK = 1 << 20
_LONG_LINE = 1 << 16  # hierarchy lines longer than this are tokenized without copies
_LIMIT = "1e6"  # MAX_ABS_VALUE as written in messages


def _name(name: str) -> str:
    """A joint name quoted for a message (at most 40 characters)."""
    if len(name) <= 40 and name.isascii() and name.isprintable() and "'" not in name and "\\" not in name:
        return f"'{name}'"
    return quote(name, limit=40)


class _Tok:
    __slots__ = ("text", "line", "length")

    def __init__(self, text: bytes, line: int, length: int):
        self.text = text  # at most _TOKEN_CAP bytes
        self.line = line
        self.length = length  # full length in the file

    def quoted(self) -> str:
        return quote(self.text, self.length)


class _Tokens:
    """Hierarchy tokens, read lazily; they end at a line whose first token is MOTION."""

    def __init__(self, path: str, raw: bytes, pos: int):
        self.path = path
        self.raw = raw
        self.line = 1  # the line being read
        self._eof_line = 1
        self._gen = self._tokens(pos)
        self._peeked: _Tok | None = None
        self._done = False
        self.motion_line: int | None = None
        self.motion_end: int | None = None

    def error(self, line: int, reason: str) -> BvhError:
        return BvhError(self.path, line, reason)

    def _tokens(self, pos: int):
        """Tokens line by line: short lines are split with bytes.split; long lines (and lone
        carriage returns) go through the token pattern without copying the line."""
        raw = self.raw
        size = len(raw)
        line = 1
        while pos < size:
            newline = raw.find(b"\n", pos)
            after = size if newline < 0 else newline + 1
            end = size if newline < 0 else newline
            if end > pos and raw[end - 1] == 13:  # \r\n
                end -= 1
            if after - pos > _LONG_LINE or raw.find(b"\r", pos, end) >= 0:
                at_start = True
                for match in _TOKEN_RE.finditer(raw, pos, after):
                    start, stop = match.span()
                    if raw[start] in (10, 13):
                        line += 1
                        at_start = True
                        continue
                    length = stop - start
                    text = raw[start:start + min(length, _TOKEN_CAP)]
                    if at_start and length == 6 and text.upper() == b"MOTION":
                        self.line = self.motion_line = line
                        self.motion_end = stop
                        return
                    at_start = False
                    self.line = line
                    yield _Tok(text, line, length)
            else:
                segment = raw[pos:end]
                if b"{" in segment or b"}" in segment:
                    parts = _SPLIT_RE.findall(segment)
                else:
                    parts = segment.split()
                if parts:
                    first = parts[0]
                    if len(first) == 6 and first.upper() == b"MOTION":
                        self.line = self.motion_line = line
                        self.motion_end = pos + segment.index(first) + 6
                        return
                    self.line = line
                    for part in parts:
                        length = len(part)
                        yield _Tok(part if length <= _TOKEN_CAP else part[:_TOKEN_CAP], line, length)
                if newline >= 0:
                    line += 1
            pos = after
        self.line = line
        self._eof_line = line - 1 if line > 1 and raw[size - 1] in (10, 13) else line

    def peek(self) -> _Tok | None:
        token = self._peeked
        if token is None and not self._done:
            token = self._peeked = next(self._gen, None)
            if token is None:
                self._done = True
        return token

    def take(self) -> _Tok | None:
        token = self.peek()
        self._peeked = None
        return token

    @property
    def end_line(self) -> int:
        """The line where the tokens ran out: MOTION's, or the file's last line."""
        if self.motion_line is not None:
            return self.motion_line
        return self._eof_line

    @property
    def end_name(self) -> str:
        return "MOTION" if self.motion_line is not None else "the end of the file"

    def expect(self, what: str) -> _Tok:
        token = self.take()
        if token is None:
            raise self.error(self.end_line, f"expected {what}, reached {self.end_name}")
        return token

    def rest_of_line(self, line: int) -> list[_Tok]:
        """Consume the remaining tokens on ``line`` (not braces)."""
        out = []
        while True:
            token = self.peek()
            if token is None or token.line != line or token.text in (b"{", b"}"):
                return out
            out.append(self.take())


def _number_problem(token: bytes, length: int) -> str | None:
    """Why ``token`` is not a number this reader accepts, or None."""
    if length <= _NUMBER_CAP and _NUMBER_RE.fullmatch(token):
        return None
    shown = quote(token, length)
    if token.lower() in _NON_FINITE:
        return f"{shown} is not a finite number"
    text = decode_text(token[:_NUMBER_CAP])
    if any(c.isdigit() for c in text if not c.isascii()):
        return f"{shown} is not a number (only the ASCII digits 0-9 count)"
    if b"," in token and _NUMBER_RE.fullmatch(token.replace(b",", b".")):
        return f"{shown} is not a number (the decimal point must be '.')"
    return f"{shown} is not a number"


def _value_problem(value: float, token: bytes, length: int) -> str | None:
    if not math.isfinite(value):
        return f"{quote(token, length)} is not a finite number"
    if abs(value) > MAX_ABS_VALUE:
        return f"{quote(token, length)} is larger than {_LIMIT} in magnitude"
    return None


def _number(tok: _Tokens, token: _Tok, what: str) -> float:
    problem = _number_problem(token.text, token.length)
    if problem is None:
        value = float(token.text)
        problem = _value_problem(value, token.text, token.length)
        if problem is None:
            return value
    raise tok.error(token.line, f"{what}: {problem}")


def _offset_values(tok: _Tokens, line: int, what: str) -> list[float]:
    """The three numbers after OFFSET; they must be on the OFFSET line."""
    values: list[float] = []
    for _ in range(3):
        token = tok.peek()
        if token is None or token.line != line or token.text in (b"{", b"}"):
            raise tok.error(line, f"{what} has {len(values)} values, expected 3")
        values.append(_number(tok, tok.take(), what))
    extra = tok.peek()
    if extra is not None and extra.line == line and extra.text not in (b"{", b"}"):
        listed = 3 + len(tok.rest_of_line(line))
        raise tok.error(line, f"{what} has {listed} values, expected 3")
    return values


def _joint_header(tok: _Tokens, keyword: _Tok, parent: int, first_line: dict) -> tuple[BvhJoint, int]:
    """Name, '{', OFFSET and CHANNELS of a joint; returns the joint and the line of its '{'."""
    kind = "ROOT" if parent < 0 else "JOINT"
    kline = keyword.line
    name_tokens = tok.rest_of_line(kline)
    if not name_tokens:
        raise tok.error(kline, f"{kind} without a joint name")
    name_bytes = sum(t.length for t in name_tokens) + len(name_tokens) - 1
    if name_bytes > MAX_NAME_BYTES:
        shown = quote(b" ".join(t.text for t in name_tokens), name_bytes)
        raise tok.error(kline, f"joint name {shown} is too long; at most {MAX_NAME_BYTES} "
                               f"bytes are accepted")
    name = decode_text(b" ".join(t.text for t in name_tokens))
    if not name.isprintable() and any(ord(c) < 32 or 127 <= ord(c) < 160 for c in name):
        raise tok.error(kline, f"joint name {_name(name)} contains a control character")
    if name in first_line:
        raise tok.error(kline, f"duplicate joint name {_name(name)} (first defined on line "
                               f"{first_line[name]})")
    first_line[name] = kline
    shown = _name(name)
    brace = tok.expect(f"'{{' after joint {shown}")
    if brace.text != b"{":
        raise tok.error(brace.line, f"expected '{{' after joint {shown}, found {brace.quoted()}")

    token = tok.expect(f"OFFSET of joint {shown}")
    if token.text.upper() != b"OFFSET":
        raise tok.error(token.line, f"missing OFFSET in joint {shown}, found {token.quoted()}")
    offset = _offset_values(tok, token.line, f"OFFSET of joint {shown}")

    token = tok.expect(f"CHANNELS of joint {shown}")
    if token.text.upper() != b"CHANNELS":
        raise tok.error(token.line, f"missing CHANNELS in joint {shown}, found {token.quoted()}")
    cline = token.line
    count_token = tok.peek()
    if count_token is None or count_token.line != cline:
        raise tok.error(cline, f"CHANNELS of joint {shown} has no channel count")
    tok.take()
    if not count_token.text.isdigit() or count_token.length > 3:  # bytes: ASCII digits only
        raise tok.error(cline, f"channel count of joint {shown}: {count_token.quoted()} is "
                               f"not a whole number (digits 0-9)")
    count = int(count_token.text)
    if count > 6:
        raise tok.error(cline, f"joint {shown} has {count} channels; at most 6 are possible")
    channels: list[str] = []
    for _ in range(count):
        ctoken = tok.peek()
        if ctoken is None or (ctoken.line != cline and ctoken.text.lower() not in _CHANNEL_BYTES):
            raise tok.error(cline, f"CHANNELS of joint {shown} declares {count} channels but "
                                   f"lists {len(channels)}")
        tok.take()
        canonical = _CHANNEL_BYTES.get(ctoken.text.lower())
        if canonical is None:
            raise tok.error(
                ctoken.line,
                f"unknown channel name {ctoken.quoted()} in joint {shown} (expected "
                f"Xposition, Yposition, Zposition, Xrotation, Yrotation or Zrotation)",
            )
        if canonical in channels:
            raise tok.error(ctoken.line, f"channel {canonical} appears twice in joint {shown}")
        channels.append(canonical)
    extra = tok.peek()
    if extra is not None and extra.line == cline and extra.text.lower() in _CHANNEL_BYTES:
        listed = count + len(tok.rest_of_line(cline))
        raise tok.error(cline, f"CHANNELS of joint {shown} declares {count} channels but "
                               f"lists {listed}")
    rotations = [c for c in channels if c in ROTATION_CHANNELS]
    if 0 < len(rotations) < 3:
        raise tok.error(
            cline,
            f"joint {shown} has {len(rotations)} rotation channel"
            f"{'s' if len(rotations) > 1 else ''} ({' '.join(rotations)}); a joint needs "
            f"Xrotation, Yrotation and Zrotation, or no rotation channel",
        )
    return BvhJoint(name, parent, np.array(offset), channels), brace.line


def _end_site(tok: _Tokens, keyword: _Tok, joint: BvhJoint) -> None:
    name = _name(joint.name)
    site = tok.expect("Site after End")
    if site.text.upper() != b"SITE":
        raise tok.error(site.line, f"expected 'End Site' in joint {name}, found 'End' and "
                                   f"{site.quoted()}")
    if joint.end_site is not None:
        raise tok.error(keyword.line, f"joint {name} has two End Sites")
    brace = tok.expect(f"'{{' after the End Site of joint {name}")
    if brace.text != b"{":
        raise tok.error(brace.line, f"expected '{{' after the End Site of joint {name}, found "
                                    f"{brace.quoted()}")
    token = tok.expect(f"OFFSET of the End Site of joint {name}")
    if token.text.upper() != b"OFFSET":
        raise tok.error(token.line, f"missing OFFSET in the End Site of joint {name}, found "
                                    f"{token.quoted()}")
    end = _offset_values(tok, token.line, f"End Site OFFSET of joint {name}")
    close = tok.expect(f"'}}' closing the End Site of joint {name}")
    if close.text != b"}":
        raise tok.error(close.line, f"unbalanced braces: expected '}}' closing the End Site of "
                                    f"joint {name}, found {close.quoted()}")
    joint.end_site = np.array(end)


def _parse_hierarchy(tok: _Tokens) -> list[BvhJoint]:
    token = tok.take()
    if token is None or token.text.upper() != b"HIERARCHY":
        found = tok.end_name if token is None else token.quoted()
        line = tok.end_line if token is None else token.line
        raise tok.error(line, f"missing HIERARCHY: the file must start with HIERARCHY, found {found}")
    token = tok.peek()
    if token is None or token.text.upper() != b"ROOT":
        found = tok.end_name if token is None else token.quoted()
        line = tok.end_line if token is None else token.line
        raise tok.error(line, f"missing ROOT after HIERARCHY, found {found}")

    joints: list[BvhJoint] = []
    first_line: dict[str, int] = {}
    stack: list[tuple[int, int]] = []  # open joints: (index, line of its '{')
    while True:
        token = tok.peek()
        if token is None:
            if stack:
                index, open_line = stack[-1]
                raise tok.error(
                    tok.end_line,
                    f"unbalanced braces: reached {tok.end_name} but '{{' of joint "
                    f"{_name(joints[index].name)} (line {open_line}) is not closed",
                )
            break
        upper = token.text.upper()
        if not stack:  # before the root, or after it closed
            if token.text == b"}":
                raise tok.error(token.line, "unbalanced braces: '}' without a matching '{'")
            if upper != b"ROOT":
                raise tok.error(token.line, f"expected ROOT or MOTION, found {token.quoted()}")
            if joints:
                raise tok.error(token.line, f"a second ROOT: a file holds one skeleton (ROOT "
                                            f"{_name(joints[0].name)} on line {first_line[joints[0].name]})")
            tok.take()
            joint, open_line = _joint_header(tok, token, -1, first_line)
            stack.append((len(joints), open_line))
            joints.append(joint)
            continue
        index, open_line = stack[-1]
        if token.text == b"}":
            tok.take()
            stack.pop()
        elif upper == b"JOINT":
            tok.take()
            joint, child_open = _joint_header(tok, token, index, first_line)
            joints[index].children.append(len(joints))
            stack.append((len(joints), child_open))
            joints.append(joint)
        elif upper == b"END":
            tok.take()
            _end_site(tok, token, joints[index])
        elif upper == b"ROOT":
            raise tok.error(
                token.line,
                f"unbalanced braces: ROOT inside joint {_name(joints[index].name)} (its '{{' on "
                f"line {open_line} is not closed)",
            )
        else:
            raise tok.error(
                token.line,
                f"expected JOINT, End Site or '}}' in joint {_name(joints[index].name)}, found "
                f"{token.quoted()}",
            )
    if tok.motion_line is None:
        raise tok.error(tok.end_line, "missing MOTION section after the hierarchy")
    return joints


# --------------------------------------------------------------------------------------------
# MOTION
# --------------------------------------------------------------------------------------------


def _shown(text: bytes, length: int) -> str:
    """Quote part of a header line: its full length is known only when the line was cut."""
    return quote(text.strip(), length if length > _LINE_CAP else None)


class _Lines:
    """Header lines after MOTION: (text at most _LINE_CAP bytes, full length, line number)."""

    def __init__(self, raw: bytes, pos: int, line: int):
        self.raw = raw
        self.pos = pos
        self.line = line  # number of the line that starts at pos

    def next(self):
        raw = self.raw
        if self.pos >= len(raw):
            return None
        match = _EOL_RE.search(raw, self.pos)
        end, after = (match.span() if match else (len(raw), len(raw)))
        text = raw[self.pos:min(end, self.pos + _LINE_CAP)]
        item = (text, end - self.pos, self.line)
        self.pos = after
        self.line += 1
        return item

    def next_nonblank(self):
        while True:
            item = self.next()
            if item is None or item[0].strip():
                return item


def _column_name(joints: list[BvhJoint], col: int) -> str:
    for joint in joints:
        if col < len(joint.channels):
            return f"{_name(joint.name)} {joint.channels[col]}"
        col -= len(joint.channels)
    return "?"


class _Motion:
    """Frame values into one ``(frames, channels)`` array, chunk by chunk."""

    def __init__(self, path: str, joints: list[BvhJoint], declared: int, remaining: int):
        self.path = path
        self.joints = joints
        self.n = n = sum(len(j.channels) for j in joints)
        self.declared = declared
        # A frame of n values takes at least 2n - 1 bytes: no more frames than that fit.
        fit = remaining // max(2 * n - 1, 1) + 1
        self.out = np.empty((min(declared, fit), n))
        self.rows = 0  # complete frames seen (also past the declared count)
        self.pending: list[float] = []  # values of a frame that started on an earlier line
        self.pending_line = 0
        self.pending_lines = 0
        self.spread: tuple[int, int, int] | None = None  # first frame over several lines

    def error(self, line: int, reason: str) -> BvhError:
        return BvhError(self.path, line, reason)

    def label(self, k: int) -> str:
        if k <= self.declared:
            return f"frame {k} of {self.declared}"
        return f"frame {k} (beyond 'Frames: {self.declared}')"

    def _store(self, values: np.ndarray) -> None:
        k = values.shape[0]
        room = self.out.shape[0] - self.rows
        if room > 0:
            self.out[self.rows:self.rows + min(k, room)] = values[:room]
        self.rows += k

    def chunk(self, chunk: bytes, first_line: int) -> int:
        """Parse the complete lines of ``chunk``, the first being ``first_line``; returns the
        number of lines it holds."""
        lines = chunk.splitlines()
        n = self.n
        if not self.pending and not chunk.translate(None, _MOTION_BYTES):
            splits = [ln.split() for ln in lines]
            counts = set(map(len, splits))
            counts.discard(0)
            if not counts:
                return len(lines)
            if counts == {n}:
                tokens = list(chain.from_iterable(splits))
                try:
                    values = np.array(list(map(float, tokens)), dtype=np.float64)
                except ValueError:
                    values = None
                if values is not None and bool(np.all(np.abs(values) <= MAX_ABS_VALUE)):
                    self._store(values.reshape(-1, n))
                    return len(lines)
        for offset, line in enumerate(lines):
            self._line(line, first_line + offset)
        return len(lines)

    def _line(self, line: bytes, lineno: int) -> None:
        parts = line.split()
        if not parts:
            return
        n = self.n
        base = len(self.pending)
        k = self.rows + 1
        values = []
        for j, token in enumerate(parts):
            problem = _number_problem(token, len(token))
            if problem is None:
                value = float(token)
                problem = _value_problem(value, token, len(token))
            if problem is not None:
                col = base + j
                where = (f"value {col + 1} ({_column_name(self.joints, col)})" if col < n
                         else f"value {col + 1} (a frame has {n})")
                raise self.error(lineno, f"{self.label(k)}, {where}: {problem}")
            values.append(value)
        total = base + len(values)
        if total > n:
            if base:
                raise self.error(
                    self.pending_line,
                    f"{self.label(k)} has {base} values, expected {n}; line {lineno} holds "
                    f"{len(values)} more, {total} in all (a frame must end at a line end)",
                )
            raise self.error(lineno, f"{self.label(k)} has {total} values, expected {n}")
        if not base:
            self.pending_line = lineno
            self.pending_lines = 0
        self.pending_lines += 1
        if total == n:
            row = np.array(self.pending + values if base else values, dtype=np.float64)
            self._store(row.reshape(1, n))
            if self.pending_lines > 1 and self.spread is None:
                self.spread = (self.pending_line, k, self.pending_lines)
            self.pending = []
        else:
            self.pending.extend(values)

    def finish(self, frames_line: int) -> np.ndarray:
        n = self.n
        if self.pending:
            k = self.rows + 1
            lines = (f"on lines {self.pending_line} to {self.pending_line + self.pending_lines - 1}"
                     if self.pending_lines > 1 else "")
            raise self.error(
                self.pending_line,
                f"{self.label(k)} has {len(self.pending)} values{' ' + lines if lines else ''}, "
                f"expected {n}; the file ends there (is it truncated?)",
            )
        if self.rows == 0:
            raise self.error(frames_line, f"the file has no frames (Frames: {self.declared}, "
                                          f"no frame lines)")
        if self.declared == 0:
            raise self.error(frames_line, f"Frames: says 0 but the file has {self.rows} frames")
        if self.rows != self.declared:
            hint = " (is it truncated?)" if self.rows < self.declared else ""
            raise self.error(frames_line, f"Frames: says {self.declared} but the file has "
                                          f"{self.rows} frames{hint}")
        return self.out


def _frame_time(path: str, text: bytes, length: int, line: int, fps, warn_list) -> tuple[float, float]:
    problem = _number_problem(text, length) if text else "is missing"
    if problem is not None:
        raise BvhError(path, line, f"Frame Time: {problem}")
    file_frame_time = float(text)
    if not math.isfinite(file_frame_time):
        raise BvhError(path, line, f"Frame Time: {quote(text, length)} is not a finite number")
    if file_frame_time <= 0.0:
        fallback = float(fps) if fps is not None else DEFAULT_FPS
        source = "the given fps" if fps is not None else "the default"
        message = (f"{path}, line {line}: Frame Time is {quote(text, length)[1:-1]}, which is not "
                   f"a valid frame time; using {fallback:g} fps ({source})")
        warn_list.append(message)
        _warnings.warn(message, BvhWarning, stacklevel=4)
        return 1.0 / fallback, file_frame_time
    if not (1.0 / MAX_FPS <= file_frame_time <= 1.0 / MIN_FPS):
        rate = 1.0 / file_frame_time
        raise BvhError(path, line, f"Frame Time: {quote(text, length)} s is {rate:.3g} frames per "
                                   f"second; expected {MIN_FPS:g} to {MAX_FPS:g}")
    return file_frame_time, file_frame_time


def _parse_motion(path: str, raw: bytes, tok: _Tokens, joints: list[BvhJoint], fps, warn_list):
    lines = _Lines(raw, tok.motion_end, tok.motion_line)
    item = lines.next()
    if item is not None and item[0].strip():
        raise BvhError(path, item[2], f"unexpected text after MOTION: "
                                      f"{_shown(item[0], item[1])}")
    if not sum(len(j.channels) for j in joints):
        raise BvhError(path, tok.motion_line, "the hierarchy has no channels, so no motion")

    item = lines.next_nonblank()
    if item is None:
        raise BvhError(path, tok.motion_line, "missing 'Frames:' line after MOTION (the file ends)")
    text, length, frames_line = item
    match = _FRAMES_RE.fullmatch(text)
    if not match:
        raise BvhError(path, frames_line, f"expected 'Frames: <count>', found "
                                          f"{_shown(text, length)}")
    count = match.group(1)
    if not count:
        raise BvhError(path, frames_line, "'Frames:' has no count")
    if not count.isdigit():  # bytes: ASCII digits only
        raise BvhError(path, frames_line, f"Frames: {_shown(count, length)} is not a whole number "
                                          f"(digits 0-9)")
    if len(count) > 18:
        raise BvhError(path, frames_line, f"Frames: {quote(count)} is too large")
    declared = int(count)

    item = lines.next_nonblank()
    if item is None:
        raise BvhError(path, frames_line, "missing 'Frame Time:' line after 'Frames:' (the file ends)")
    text, length, time_line = item
    match = _FRAME_TIME_RE.fullmatch(text)
    if not match:
        raise BvhError(path, time_line, f"expected 'Frame Time: <seconds>', found "
                                        f"{_shown(text, length)}")
    value = match.group(1)
    frame_time, file_frame_time = _frame_time(
        path, value, len(value) if length <= _LINE_CAP else length - match.start(1), time_line,
        fps, warn_list)

    pos, lineno = lines.pos, lines.line
    motion = _Motion(path, joints, declared, len(raw) - pos)
    end = len(raw)
    while pos < end:
        stop = raw.find(b"\n", min(pos + _CHUNK, end))
        stop = end if stop < 0 else stop + 1
        lineno += motion.chunk(raw[pos:stop], lineno)
        pos = stop
    values = motion.finish(frames_line)
    if motion.spread is not None:
        line, k, count = motion.spread
        message = (f"{path}, line {line}: frame {k} continues over {count} lines; this reader "
                   f"joins them, Blender's BVH importer reads one frame per line")
        warn_list.append(message)
        _warnings.warn(message, BvhWarning, stacklevel=3)
    return values, frame_time, file_frame_time


def read_bvh(path, fps: float | None = None) -> BvhData:
    """Read a BVH file.

    Parameters
    ----------
    path : str or os.PathLike
        The file. Messages quote it exactly as given.
    fps : float, optional
        Frame rate used only when the file's ``Frame Time`` is zero or negative (then a
        :class:`BvhWarning` is issued and recorded in ``BvhData.warnings``); without it the
        fallback is 100 Hz. Must be between 0.1 and 100000.

    Returns
    -------
    BvhData
        ``motion`` is ``(n_frames, n_channels)`` float64.

    Raises
    ------
    BvhError
        On any problem of the file, with a one-line message naming the file and the line.
    ValueError
        When ``fps`` is out of range.
    """
    path_str = os.fsdecode(path)
    if fps is not None:
        try:
            rate = float(fps)
        except (TypeError, ValueError):
            raise ValueError(f"fps must be a number, got {fps!r}") from None
        if not (MIN_FPS <= rate <= MAX_FPS):
            raise ValueError(f"fps must be between {MIN_FPS:g} and {MAX_FPS:g}, got {fps!r}")
        fps = rate
    p = Path(path_str)
    try:
        if not p.exists():
            raise BvhError(path_str, 0, "file does not exist")
        if not p.is_file():
            raise BvhError(path_str, 0, "not a file")
        raw = p.read_bytes()
    except (OSError, ValueError) as exc:
        if isinstance(exc, BvhError):
            raise
        reason = getattr(exc, "strerror", None) or str(exc)
        raise BvhError(path_str, 0, f"cannot read the file: {reason}") from exc
    start = len(_BOM) if raw.startswith(_BOM) else 0
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise BvhError(path_str, 1, "the file is UTF-16 text; save it as UTF-8 or ASCII")
    if not _NON_SPACE_RE.search(raw, start):
        raise BvhError(path_str, 1, "file is empty")

    tok = _Tokens(path_str, raw, start)
    joints = _parse_hierarchy(tok)
    warn_list: list[str] = []
    motion, frame_time, file_frame_time = _parse_motion(path_str, raw, tok, joints, fps, warn_list)
    return BvhData(
        path=path_str,
        joints=joints,
        motion=motion,
        frame_time=frame_time,
        warnings=warn_list,
        file_frame_time=file_frame_time,
    )
