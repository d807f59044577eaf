"""The BVH data model: :class:`BvhJoint`, :class:`BvhData`, :class:`BvhError`, limits."""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

DEFAULT_FPS = 100.0
POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")
_CANONICAL_CHANNELS = {name.lower(): name for name in POSITION_CHANNELS + ROTATION_CHANNELS}

#: Largest magnitude accepted for any number of a file (offsets, positions, angles): 10 km in
#: centimetres, 1 km in millimetres, 2,777 turns in degrees. Sums and products of such values
#: over many frames and takes stay far from float64 overflow.
MAX_ABS_VALUE = 1e6
#: Frame rates a ``Frame Time`` may stand for (frames per second).
MIN_FPS = 0.1
MAX_FPS = 100000.0
#: Longest joint name accepted, in bytes of the file.
MAX_NAME_BYTES = 1000
#: At most this many characters of an offending token are quoted in a message.
QUOTE_CHARS = 60


def decode_text(data: bytes) -> str:
    """``data`` as UTF-8, or Latin-1 when it is not valid UTF-8 (every byte then is a character)."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return data.decode("latin-1")


def quote(token, length: int | None = None, limit: int = QUOTE_CHARS) -> str:
    """A short, one-line quotation of ``token`` (bytes or str) for a message.

    At most ``limit`` characters of the token are shown (control characters escaped, as
    ``repr`` does); a longer token ends in ``...`` and says its full length in bytes.
    ``length`` is the token's full length in bytes when ``token`` is already a cut-off prefix.
    """
    if isinstance(token, (bytes, bytearray, memoryview)):
        token = bytes(token)
        full = len(token) if length is None else int(length)
        prefix = token[: limit * 4]
        cut = full > len(prefix)
        text = None
        if cut:  # the prefix may end inside a UTF-8 character
            for trim in range(4):
                try:
                    text = prefix[: len(prefix) - trim].decode("utf-8")
                    break
                except UnicodeDecodeError:
                    pass
        if text is None:
            text = decode_text(prefix)
        unit = "bytes"
    else:
        text = str(token)
        full = len(text) if length is None else int(length)
        cut = full > len(text)
        unit = "characters"
    pieces = []
    used = 0
    for index, char in enumerate(text):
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
    shown = "'" + "".join(pieces) + "'"
    if cut:
        shown = f"{shown[:-1]}...' ({full} {unit})"
    return shown


class BvhError(ValueError):
    """A BVH file that cannot be read (or data that cannot be written).

    ``str(error)`` is ``"<path>, line <n>: <reason>"``, with the path exactly as it was given
    (relative stays relative), or ``"<path>: <reason>"`` when no line applies (a missing file,
    data to write). The parts are also available as ``error.path`` (the path as given, or
    ``"<data>"``), ``error.line`` (1-based, 0 when no line applies) and ``error.reason``.
    The message is always a single line.
    """

    def __init__(self, path, line: int, reason: str):
        self.path = os.fspath(path) if path is not None else "<data>"
        self.line = int(line)
        self.reason = " ".join(str(reason).splitlines())
        where = f"{self.path}, line {self.line}" if self.line > 0 else self.path
        super().__init__(f"{where}: {self.reason}")


class BvhWarning(UserWarning):
    """A recoverable problem in a BVH file (for example ``Frame Time: 0.0``)."""


def _vector3(values) -> np.ndarray:
    array = np.asarray(values, dtype=np.float64)
    return array if array.shape == (3,) else array.reshape(3)


@dataclass
class BvhJoint:
    """One joint of the hierarchy.

    ``offset`` ``(3,)`` is the position relative to the parent joint (in the parent's frame),
    ``channels`` the channel names as in the file (e.g. ``["Zrotation", "Yrotation",
    "Xrotation"]``), ``end_site`` ``(3,)`` the End Site offset or None, ``children`` joint
    indices.
    """

    name: str
    parent: int
    offset: np.ndarray
    channels: list[str]
    end_site: np.ndarray | None = None
    children: list[int] = field(default_factory=list)

    def __post_init__(self):
        self.offset = _vector3(self.offset)
        if self.end_site is not None:
            self.end_site = _vector3(self.end_site)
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
