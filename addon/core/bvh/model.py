"""The BVH data model: :class:`BvhJoint`, :class:`BvhData`, :class:`BvhError`, limits."""

from __future__ import annotations

import copy
import os
from contextlib import suppress
from dataclasses import dataclass, field
from functools import partialmethod

import numpy as np

DEFAULT_FPS = 100.0
POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")
_CANONICAL_CHANNELS = {name.lower(): name for name in POSITION_CHANNELS + ROTATION_CHANNELS}

#: Largest magnitude of any number of a file (10 km in centimetres, 2,777 turns in degrees).
MAX_ABS_VALUE = 1e6
MIN_FPS, MAX_FPS = 0.1, 100000.0  #: frame rates a ``Frame Time`` may stand for
MAX_NAME_BYTES = 1000  #: longest joint name, in bytes of the file
QUOTE_CHARS = 60  #: most characters of an offending token quoted in a message


def decode_text(data: bytes) -> str:
    """``data`` as UTF-8, or Latin-1 when it is not valid UTF-8 (every byte then is a character)."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return data.decode("latin-1")


def quote(token, length: int | None = None, limit: int = QUOTE_CHARS) -> str:
    """``token`` (bytes or str) quoted on one line: at most ``limit`` characters (escaped as
    ``repr`` does), a longer one ending in ``...`` with its full length (``length`` when
    ``token`` is already a cut-off prefix)."""
    if isinstance(token, (bytes, bytearray, memoryview)):
        token = bytes(token)
        full = len(token) if length is None else int(length)
        prefix = token[: limit * 4]
        cut = full > len(prefix)
        for trim in range(4 if cut else 1):  # a cut prefix may end inside a UTF-8 character
            with suppress(UnicodeDecodeError):
                text = prefix[: len(prefix) - trim].decode("utf-8")
                break
        else:
            text = prefix.decode("latin-1")
        unit = "bytes"
    else:
        text = str(token)
        full = len(text) if length is None else int(length)
        cut = full > len(text)
        unit = "characters"
    pieces, used = [], 0
    for char in text:
        if char in "'\\":
            piece = "\\" + char
        elif char.isprintable():
            piece = char
        else:
            piece = repr(char)[1:-1]  # \x00, \n, \u2028 ...
        if used + len(piece) > limit:
            cut = True
            break
        pieces.append(piece)
        used += len(piece)
    return f"'{''.join(pieces)}...' ({full} {unit})" if cut else f"'{''.join(pieces)}'"


class BvhError(ValueError):
    """A BVH file that cannot be read (or data that cannot be written): one line,
    ``"<path>, line <n>: <reason>"``, or ``"<path>: <reason>"`` when no line applies (``line``
    0); ``path`` is as given (``"<data>"`` for None)."""

    def __init__(self, path, line: int, reason: str):
        self.path = os.fspath(path) if path is not None else "<data>"
        self.line = int(line)
        self.reason = " ".join(str(reason).splitlines())
        where = f"{self.path}, line {self.line}" if self.line > 0 else self.path
        super().__init__(f"{where}: {self.reason}")


class BvhWarning(UserWarning):
    """A recoverable problem in a BVH file (for example ``Frame Time: 0.0``)."""


@dataclass
class BvhJoint:
    """One joint: ``offset`` ``(3,)`` from the parent (in its frame), ``channels`` as in the
    file (``["Zrotation", "Yrotation", "Xrotation"]``), ``end_site`` ``(3,)`` or None,
    ``children`` joint indices."""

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
    """A parsed BVH file: ``motion`` ``(n_frames, n_channels)`` float64 in file column order
    (positions in file units, rotations in degrees); ``frame_time`` in seconds as used (the
    fallback when the file's was invalid; the file's is ``file_frame_time``)."""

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

    def joint_index(self, name: str) -> int:
        if name in (names := self.joint_names):
            return names.index(name)
        raise KeyError(f"no joint named {name!r} (joints: {', '.join(self.joint_names)})")

    def _start(self, joint) -> tuple[int, int]:
        """``(index, first column in motion)`` of ``joint`` (an index or a name)."""
        i = self.joint_index(joint) if isinstance(joint, str) else int(joint)
        return i, sum(len(j.channels) for j in self.joints[:i])

    def channel_columns(self, joint) -> slice:
        """Columns of ``motion`` holding the joint's channels (file order)."""
        i, start = self._start(joint)
        return slice(start, start + len(self.joints[i].channels))

    def _channels(self, joint, kinds) -> list[str]:
        """The joint's channel names among ``kinds``, in file order, e.g. ``["Zrotation", ...]``."""
        return [c for c in self.joints[self._start(joint)[0]].channels if c in kinds]

    def _columns(self, joint, kinds) -> np.ndarray:
        """Columns of ``motion`` of the joint's channels among ``kinds``, in file order."""
        i, start = self._start(joint)
        return np.array([start + k for k, c in enumerate(self.joints[i].channels) if c in kinds],
                        dtype=np.intp)

    # Of ``joint`` (an index or a name): its rotation or position channel names, or their columns.
    rotation_channels = partialmethod(_channels, kinds=ROTATION_CHANNELS)
    position_channels = partialmethod(_channels, kinds=POSITION_CHANNELS)
    rotation_columns = partialmethod(_columns, kinds=ROTATION_CHANNELS)
    position_columns = partialmethod(_columns, kinds=POSITION_CHANNELS)

    def rotations_deg(self, joint) -> np.ndarray:
        """``(n_frames, 3)`` rotations in degrees ordered X, Y, Z (not file order; the order they
        apply in is ``rotation_channels``: "Zrotation Yrotation Xrotation" is Rz @ Ry @ Rx)."""
        out = np.zeros((self.n_frames, 3))
        for name, col in zip(self.rotation_channels(joint), self.rotation_columns(joint)):
            out[:, "XYZ".index(name[0])] = self.motion[:, col]
        return out

    def copy(self) -> "BvhData":
        return copy.deepcopy(self)
