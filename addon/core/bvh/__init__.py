"""Pure-Python BVH (Biovision Hierarchy) reader and writer (standard library and numpy only).

``read_bvh("walk.bvh")`` gives a :class:`BvhData`: ``joints[0].name``, ``motion``
``(frames, channels)`` float64 in file column order, ``motion[:, data.channel_columns(0)]``.
Every problem in a file raises :class:`BvhError` (a ``ValueError``) with one line naming the
file as given, the line and, where one applies, the joint and channel, for example
``takes/walk.bvh, line 142: frame 37 of 50 has 23 values, expected 24``; what is accepted and
rejected is in docs/BAD_INPUT.md.
"""

from .model import (DEFAULT_FPS, MAX_ABS_VALUE, MAX_FPS, MAX_NAME_BYTES, MIN_FPS, POSITION_CHANNELS,
                    ROTATION_CHANNELS, BvhData, BvhError, BvhJoint, BvhWarning)
from .reader import read_bvh
from .writer import write_bvh

__all__ = ["BvhError", "BvhWarning", "BvhJoint", "BvhData", "read_bvh", "write_bvh", "DEFAULT_FPS",
           "POSITION_CHANNELS", "ROTATION_CHANNELS", "MAX_ABS_VALUE", "MIN_FPS", "MAX_FPS", "MAX_NAME_BYTES"]
