"""Pure-Python BVH (Biovision Hierarchy) reader and writer.

Only the standard library and numpy are used, so this package runs outside Blender.

Reading::

    data = read_bvh("walk.bvh")          # BvhData
    data.joints[0].name                  # "Hips"
    data.motion.shape                    # (frames, channels), float64, file column order
    data.motion[:, data.channel_columns(0)]

Every problem in a file raises :class:`BvhError` (a ``ValueError``) with a one-line message
that names the file exactly as given (a relative path stays relative), the line and, where
one applies, the joint and channel, for example
``takes/walk.bvh, line 142: frame 37 of 50 has 23 values, expected 24``. At most 60
characters of an offending token are quoted, so a file of NUL bytes or a one-token file of
128 MiB is never echoed whole.

What is accepted
----------------
- Text in UTF-8 (with or without a byte-order mark) or, when it is not valid UTF-8, Latin-1:
  joint names keep their characters either way. Line ends ``\\n``, ``\\r\\n`` or ``\\r``; any
  spaces and tabs; blank lines.
- Braces glued to names or keywords (``ROOT Hips{``, ``}}``); joint names of several words
  (``JOINT Left Arm``).
- A hierarchy of any depth and width (it is parsed with an explicit stack, not recursion;
  100,000 nested joints read in a few seconds).
- ``CHANNELS`` with any of the six channel names in any order (names are case-insensitive);
  the list may continue on the next line. A joint has all three rotation channels or none
  (a joint without rotation channels keeps its rest pose). Joints with one or two rotation
  channels are rejected: the average of their rotations would need the missing axes, which
  such a joint cannot store.
- Frame values may continue over several lines as long as every frame ends at a line end
  (the values of one frame and of the next are never on one line). Blender's own BVH
  importer reads one frame per line, so such a file gets a :class:`BvhWarning` saying so.
- ``Frame Time`` of zero or below (every file of the Shorin-Ryu karate data set says
  ``Frame Time: 0.0``) is not an error: it is reported as a warning (``warnings.warn`` and
  ``BvhData.warnings``) and the frame time falls back to ``1 / fps`` (the ``fps`` argument)
  or to 100 Hz.

What is rejected (each with the line)
-------------------------------------
- An empty file, a UTF-16 file, binary garbage: the file must start with ``HIERARCHY``.
- Missing or misplaced parts: ``ROOT``, a joint's name, ``{``, ``OFFSET`` (three numbers on
  its line), ``CHANNELS`` (count, then that many known, distinct channel names), ``End Site``
  blocks, unbalanced braces, a missing ``MOTION``, ``Frames:`` or ``Frame Time:`` line, and
  the file ending (truncated) anywhere in them.
- A second ``ROOT`` (a file holds one skeleton), duplicate joint names (the message gives
  both lines), joint names longer than 1000 bytes or with control characters, more than 6
  channels, a hierarchy without any channel.
- Numbers that are not plain ASCII decimals: ``nan``, ``inf``, ``1,5``, ``--1``, ``0x10``,
  ``1_0``, Unicode digits such as ``²`` or ``٥``; counts (``Frames:``, ``CHANNELS``) must be
  ASCII digits too.
- Any value (offset, position, angle) larger than 1e6 in magnitude (10 km in centimetres, 2,777
  turns in degrees), including values such as ``1e999`` that overflow to infinity: later sums
  and products over frames and takes then stay far from overflow.
- A ``Frame Time`` that is not a finite number, or whose rate is outside 0.1 to 100,000
  frames per second (e.g. ``1e-300``).
- A frame with too few or too many values (the message gives the frame, counted from 1 as
  ``frame k of N``, the values found and expected, and the line), ``Frames: 0``, no frames,
  and a ``Frames:`` count that differs from the number of frames in the file.

Memory stays within a small multiple of the file's size (the bytes of the file, the motion
array, and about 1 MiB of text at a time); a garbage file fails on its first token.
"""

from .model import (
    DEFAULT_FPS,
    MAX_ABS_VALUE,
    MAX_FPS,
    MAX_NAME_BYTES,
    MIN_FPS,
    POSITION_CHANNELS,
    ROTATION_CHANNELS,
    BvhData,
    BvhError,
    BvhJoint,
    BvhWarning,
)
from .reader import read_bvh
from .writer import write_bvh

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
    "MAX_ABS_VALUE",
    "MIN_FPS",
    "MAX_FPS",
    "MAX_NAME_BYTES",
]
