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
from contextlib import suppress
from functools import partial
from itertools import chain
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .model import (_CANONICAL_CHANNELS, DEFAULT_FPS, MAX_ABS_VALUE, MAX_FPS, MAX_NAME_BYTES, MIN_FPS,
                    ROTATION_CHANNELS, BvhData, BvhError, BvhJoint, BvhWarning, decode_text, quote)

_BOM = b"\xef\xbb\xbf"
# Line ends are \n, \r\n and \r (as an editor counts lines); other whitespace separates tokens.
_TOKEN_RE = re.compile(rb"\r\n?|\n|[{}]|[^\s{}]+")
_EOL_RE = re.compile(rb"\r\n?|\n")
_NON_SPACE_RE = re.compile(rb"\S")
# ASCII digits only (a bytes pattern: \d would be [0-9] too, spelled out for the reader).
_NUMBER_RE = re.compile(rb"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_NON_FINITE = {s + w for s in (b"", b"+", b"-") for w in (b"nan", b"inf", b"infinity")}
_SP = rb"[ \t\x0b\x0c]*"  # spaces within a line
_FRAMES_RE = re.compile(_SP + rb"frames" + _SP + b":" + _SP + rb"(.*?)" + _SP, re.I | re.S)
_FRAME_TIME_RE = re.compile(_SP + rb"frame[ \t\x0b\x0c]+time" + _SP + b":" + _SP + rb"(.*?)" + _SP, re.I | re.S)
# Bytes a chunk of frame lines may hold for the fast path.
_MOTION_BYTES = b"0123456789eE.+- \t\r\n\x0b\x0c"
_CHANNEL_BYTES = {name.encode(): canonical for name, canonical in _CANONICAL_CHANNELS.items()}
_TOKEN_CAP = 4096  # bytes of a token kept; longer tokens are only quoted
_LINE_CAP = 4096  # bytes of a header line (MOTION, Frames, Frame Time) looked at
_NUMBER_CAP = 400  # longest number token (the longest float64 written out is 326 characters)
_CHUNK = 1 << 20
_LIMIT = "1e6"  # MAX_ABS_VALUE as written in messages


_name = partial(quote, limit=40)  # a joint name quoted for a message


class _Tok(NamedTuple):
    text: bytes  # at most _TOKEN_CAP bytes
    line: int
    length: int  # full length in the file

    def quoted(self) -> str:
        return quote(self.text, self.length)


class _Tokens:
    """Hierarchy tokens, read lazily; they end at a line whose first token is MOTION."""

    def __init__(self, path: str, raw: bytes, pos: int):
        self.error = partial(BvhError, path)  # error(line, reason)
        self.raw = raw
        self._eof_line = 1
        self._gen = self._tokens(pos)
        self._peeked: _Tok | None = None
        self.motion_line: int | None = None
        self.motion_end: int | None = None

    def _tokens(self, pos: int):
        """The tokens from ``pos``, counting lines, until a line starting with MOTION."""
        raw = self.raw
        line, at_start = 1, True
        for match in _TOKEN_RE.finditer(raw, pos):
            start, stop = match.span()
            if raw[start] in (10, 13):
                line += 1
                at_start = True
                continue
            length = stop - start
            text = raw[start:start + min(length, _TOKEN_CAP)]
            if at_start and length == 6 and text.upper() == b"MOTION":
                self.motion_line, self.motion_end = line, stop
                return
            at_start = False
            yield _Tok(text, line, length)
        self._eof_line = line - 1 if line > 1 and raw[-1] in (10, 13) else line

    def peek(self) -> _Tok | None:
        if self._peeked is None:
            self._peeked = next(self._gen, None)
        return self._peeked

    def take(self) -> _Tok | None:
        token = self.peek()
        self._peeked = None
        return token

    @property
    def end_line(self) -> int:
        """The line where the tokens ran out: MOTION's, or the file's last line."""
        return self._eof_line if self.motion_line is None else self.motion_line

    @property
    def end_name(self) -> str:
        return "MOTION" if self.motion_line is not None else "the end of the file"

    def found(self, token: _Tok | None) -> tuple[int, str]:
        """The line and the quotation of ``token``, or where and what the tokens ran out at."""
        return (self.end_line, self.end_name) if token is None else (token.line, token.quoted())

    def expect(self, what: str, word: bytes | None = None, wrong: str = "") -> _Tok:
        """The next token; with ``word``, it must be that keyword (any case) or the error is
        ``"<wrong>, found <token>"`` (default ``wrong``: ``"expected <what>"``)."""
        token = self.take()
        if token is None:
            raise self.error(self.end_line, f"expected {what}, reached {self.end_name}")
        if word is not None and token.text.upper() != word:
            raise self.error(token.line, f"{wrong or 'expected ' + what}, found {token.quoted()}")
        return token

    def rest_of_line(self, line: int) -> list[_Tok]:
        """Consume the remaining tokens on ``line`` (not braces)."""
        out = []
        while True:
            token = self.peek()
            if token is None or token.line != line or token.text in (b"{", b"}"):
                return out
            out.append(self.take())


def _number(token: bytes, length: int, limit: float = MAX_ABS_VALUE) -> tuple[float, str | None]:
    """``(value, None)``, or ``(nan, why)`` when ``token`` (``length`` bytes in the file) is not
    a finite number this reader accepts, at most ``limit`` in magnitude."""
    if length <= _NUMBER_CAP and _NUMBER_RE.fullmatch(token):
        value = float(token)
        if math.isfinite(value) and abs(value) <= limit:
            return value, None
        why = f"is larger than {_LIMIT} in magnitude" if math.isfinite(value) else "is not a finite number"
    elif token.lower() in _NON_FINITE:
        why = "is not a finite number"
    elif any(c.isdigit() for c in decode_text(token[:_NUMBER_CAP]) if not c.isascii()):
        why = "is not a number (only the ASCII digits 0-9 count)"
    elif b"," in token and _NUMBER_RE.fullmatch(token.replace(b",", b".")):
        why = "is not a number (the decimal point must be '.')"
    else:
        why = "is not a number"
    return math.nan, f"{quote(token, length)} {why}"


def _offset_values(tok: _Tokens, line: int, what: str) -> list[float]:
    """The three numbers after OFFSET; they must be on the OFFSET line."""
    tokens = tok.rest_of_line(line)
    values = []
    for token in tokens[:3]:
        value, problem = _number(token.text, token.length)
        if problem is not None:
            raise tok.error(token.line, f"{what}: {problem}")
        values.append(value)
    if len(tokens) != 3:
        raise tok.error(line, f"{what} has {len(tokens)} values, expected 3")
    return values


def _joint_header(tok: _Tokens, keyword: _Tok, parent: int, first_line: dict) -> tuple[BvhJoint, int]:
    """Name, '{', OFFSET and CHANNELS of a joint; returns the joint and the line of its '{'."""
    kind = "ROOT" if parent < 0 else "JOINT"
    kline = keyword.line
    name_tokens = tok.rest_of_line(kline)
    if not name_tokens:
        raise tok.error(kline, f"{kind} without a joint name")
    joined = b" ".join(t.text for t in name_tokens)
    name_bytes = sum(t.length for t in name_tokens) + len(name_tokens) - 1
    if name_bytes > MAX_NAME_BYTES:
        raise tok.error(kline, f"joint name {quote(joined, name_bytes)} is too long; at most {MAX_NAME_BYTES} "
                               f"bytes are accepted")
    name = decode_text(joined)
    shown = _name(name)
    if not name.isprintable() and any(ord(c) < 32 or 127 <= ord(c) < 160 for c in name):
        raise tok.error(kline, f"joint name {shown} contains a control character")
    if name in first_line:
        raise tok.error(kline, f"duplicate joint name {shown} (first defined on line {first_line[name]})")
    first_line[name] = kline
    brace = tok.expect(f"'{{' after joint {shown}", b"{")
    token = tok.expect(f"OFFSET of joint {shown}", b"OFFSET", f"missing OFFSET in joint {shown}")
    offset = _offset_values(tok, token.line, f"OFFSET of joint {shown}")
    cline = tok.expect(f"CHANNELS of joint {shown}", b"CHANNELS", f"missing CHANNELS in joint {shown}").line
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
            raise tok.error(ctoken.line, f"unknown channel name {ctoken.quoted()} in joint {shown} (expected "
                                         f"Xposition, Yposition, Zposition, Xrotation, Yrotation or Zrotation)")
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
        raise tok.error(cline, f"joint {shown} has {len(rotations)} rotation channel"
                               f"{'s' if len(rotations) > 1 else ''} ({' '.join(rotations)}); a joint needs "
                               f"Xrotation, Yrotation and Zrotation, or no rotation channel")
    return BvhJoint(name, parent, np.array(offset), channels), brace.line


def _end_site(tok: _Tokens, keyword: _Tok, joint: BvhJoint) -> None:
    name = _name(joint.name)
    site = tok.expect("Site after End")
    if site.text.upper() != b"SITE":
        raise tok.error(site.line, f"expected 'End Site' in joint {name}, found 'End' and {site.quoted()}")
    if joint.end_site is not None:
        raise tok.error(keyword.line, f"joint {name} has two End Sites")
    tok.expect(f"'{{' after the End Site of joint {name}", b"{")
    token = tok.expect(f"OFFSET of the End Site of joint {name}", b"OFFSET",
                       f"missing OFFSET in the End Site of joint {name}")
    end = _offset_values(tok, token.line, f"End Site OFFSET of joint {name}")
    tok.expect(f"'}}' closing the End Site of joint {name}", b"}", f"unbalanced braces: expected "
               f"'}}' closing the End Site of joint {name}")
    joint.end_site = np.array(end)


def _parse_hierarchy(tok: _Tokens) -> list[BvhJoint]:
    for word, step, missing in ((b"HIERARCHY", tok.take, "missing HIERARCHY: the file must start with HIERARCHY"),
                                (b"ROOT", tok.peek, "missing ROOT after HIERARCHY")):
        token = step()
        if token is None or token.text.upper() != word:
            line, found = tok.found(token)
            raise tok.error(line, f"{missing}, found {found}")

    joints: list[BvhJoint] = []
    first_line: dict[str, int] = {}
    stack: list[tuple[int, int]] = []  # open joints: (index, line of its '{')
    while True:
        token = tok.peek()
        if token is None:
            if stack:
                index, open_line = stack[-1]
                raise tok.error(tok.end_line, f"unbalanced braces: reached {tok.end_name} but '{{' of joint "
                                              f"{_name(joints[index].name)} (line {open_line}) is not closed")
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
        else:
            index, open_line = stack[-1]
            if token.text == b"}" or upper == b"END":
                tok.take()
                if upper == b"END":
                    _end_site(tok, token, joints[index])
                else:
                    stack.pop()
                continue
            if upper == b"ROOT":
                raise tok.error(token.line, f"unbalanced braces: ROOT inside joint {_name(joints[index].name)} "
                                            f"(its '{{' on line {open_line} is not closed)")
            if upper != b"JOINT":
                raise tok.error(token.line, f"expected JOINT, End Site or '}}' in joint "
                                            f"{_name(joints[index].name)}, found {token.quoted()}")
            joints[index].children.append(len(joints))
        tok.take()  # a ROOT or a JOINT
        joint, open_line = _joint_header(tok, token, stack[-1][0] if stack else -1, first_line)
        stack.append((len(joints), open_line))
        joints.append(joint)
    if tok.motion_line is None:
        raise tok.error(tok.end_line, "missing MOTION section after the hierarchy")
    return joints


# --------------------------------------------------------------------------------------------
# MOTION
# --------------------------------------------------------------------------------------------


def _shown(text: bytes, length: int) -> str:
    """Quote part of a header line: its full length is known only when the line was cut."""
    return quote(text.strip(), length if length > _LINE_CAP else None)


def _header_lines(raw: bytes, pos: int, line: int):
    """Per line from ``pos`` (number ``line``): ``(text cut at _LINE_CAP bytes, full length, number, next pos)``."""
    while pos < len(raw):
        match = _EOL_RE.search(raw, pos)
        end, after = (match.span() if match else (len(raw), len(raw)))
        yield raw[pos:min(end, pos + _LINE_CAP)], end - pos, line, after
        pos, line = after, line + 1


def _column_name(joints: list[BvhJoint], col: int) -> str:
    for joint in joints:
        if col < len(joint.channels):
            return f"{_name(joint.name)} {joint.channels[col]}"
        col -= len(joint.channels)
    return "?"


class _Motion:
    """Frame values into one ``(frames, channels)`` array, chunk by chunk."""

    def __init__(self, path: str, joints: list[BvhJoint], declared: int, remaining: int):
        self.error = partial(BvhError, path)  # error(line, reason)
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
        """Parse the complete lines of ``chunk`` (the first is line ``first_line``); returns their count."""
        lines = chunk.splitlines()
        n = self.n
        if not self.pending and not chunk.translate(None, _MOTION_BYTES):
            splits = [ln.split() for ln in lines]
            counts = set(map(len, splits)) - {0}
            if not counts:
                return len(lines)
            if counts == {n}:
                with suppress(ValueError):  # a token float() refuses: the exact path names it
                    values = np.array(list(map(float, chain.from_iterable(splits))), dtype=np.float64)
                    if bool(np.all(np.abs(values) <= MAX_ABS_VALUE)):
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
            value, problem = _number(token, len(token))
            if problem is not None:
                col = base + j
                where = (f"value {col + 1} ({_column_name(self.joints, col)})" if col < n
                         else f"value {col + 1} (a frame has {n})")
                raise self.error(lineno, f"{self.label(k)}, {where}: {problem}")
            values.append(value)
        total = base + len(values)
        if total > n:
            if base:
                raise self.error(self.pending_line, f"{self.label(k)} has {base} values, expected {n}; line "
                                                    f"{lineno} holds {len(values)} more, {total} in all (a "
                                                    f"frame must end at a line end)")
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
            lines = (f" on lines {self.pending_line} to {self.pending_line + self.pending_lines - 1}"
                     if self.pending_lines > 1 else "")
            raise self.error(self.pending_line, f"{self.label(k)} has {len(self.pending)} values{lines}, "
                                                f"expected {n}; the file ends there (is it truncated?)")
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
    file_frame_time, problem = _number(text, length, math.inf) if text else (0.0, "is missing")
    if problem is not None:
        raise BvhError(path, line, f"Frame Time: {problem}")
    if file_frame_time <= 0.0:
        fallback, source = (float(fps), "the given fps") if fps is not None else (DEFAULT_FPS, "the default")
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
    lines = _header_lines(raw, tok.motion_end, tok.motion_line)
    item = next(lines, None)
    if item is not None and item[0].strip():
        raise BvhError(path, item[2], f"unexpected text after MOTION: {_shown(item[0], item[1])}")
    if not sum(len(j.channels) for j in joints):
        raise BvhError(path, tok.motion_line, "the hierarchy has no channels, so no motion")
    nonblank = (item for item in lines if item[0].strip())

    def header(pattern, previous_line: int, missing: str, expected: str):
        item = next(nonblank, None)
        if item is None:
            raise BvhError(path, previous_line, f"missing {missing} (the file ends)")
        match = pattern.fullmatch(item[0])
        if not match:
            raise BvhError(path, item[2], f"expected {expected}, found {_shown(item[0], item[1])}")
        return match, *item[1:]

    match, length, frames_line, _ = header(_FRAMES_RE, tok.motion_line, "'Frames:' line after MOTION",
                                           "'Frames: <count>'")
    count = match.group(1)
    if not count:
        raise BvhError(path, frames_line, "'Frames:' has no count")
    if not count.isdigit():  # bytes: ASCII digits only
        raise BvhError(path, frames_line, f"Frames: {_shown(count, length)} is not a whole number "
                                          f"(digits 0-9)")
    if len(count) > 18:
        raise BvhError(path, frames_line, f"Frames: {quote(count)} is too large")
    declared = int(count)

    match, length, time_line, pos = header(_FRAME_TIME_RE, frames_line, "'Frame Time:' line after "
                                           "'Frames:'", "'Frame Time: <seconds>'")
    value = match.group(1)
    frame_time, file_frame_time = _frame_time(path, value, len(value) if length <= _LINE_CAP else
                                              length - match.start(1), time_line, fps, warn_list)

    lineno = time_line + 1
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
    """Read a BVH file: a :class:`BvhData`, ``motion`` ``(n_frames, n_channels)`` float64.

    ``fps`` (0.1 to 100000) is used only when the file's ``Frame Time`` is zero or negative
    (then a :class:`BvhWarning` is issued and kept in ``BvhData.warnings``); the fallback
    without it is 100 Hz. Raises :class:`BvhError` (one line naming the file as given and the
    line) on any problem of the file, ``ValueError`` for ``fps`` out of range.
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
        missing = None if p.is_file() else "not a file" if p.exists() else "file does not exist"
        raw = b"" if missing else p.read_bytes()
    except (OSError, ValueError) as exc:
        reason = getattr(exc, "strerror", None) or str(exc)
        raise BvhError(path_str, 0, f"cannot read the file: {reason}") from exc
    if missing:
        raise BvhError(path_str, 0, missing)
    start = len(_BOM) if raw.startswith(_BOM) else 0
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise BvhError(path_str, 1, "the file is UTF-16 text; save it as UTF-8 or ASCII")
    if not _NON_SPACE_RE.search(raw, start):
        raise BvhError(path_str, 1, "file is empty")

    tok = _Tokens(path_str, raw, start)
    joints = _parse_hierarchy(tok)
    warn_list: list[str] = []
    motion, frame_time, file_frame_time = _parse_motion(path_str, raw, tok, joints, fps, warn_list)
    return BvhData(path_str, joints, motion, frame_time, warn_list, file_frame_time)
