"""BVH writer: :func:`write_bvh` (iterative, so any depth of hierarchy can be written)."""

from __future__ import annotations

import math
import os
import warnings as _warnings
from typing import Iterator

import numpy as np

from .model import _CANONICAL_CHANNELS, DEFAULT_FPS, BvhData, BvhError, BvhJoint, BvhWarning

#: Indentation stops growing at this depth, so a very deep hierarchy stays linear in size.
MAX_INDENT = 32


def _fmt(value: float) -> str:
    """Shortest text that reads back as exactly the same float64, never in exponent form."""
    value = float(value)
    if value == 0.0:
        return "0.0"
    text = repr(value)
    return np.format_float_positional(value, unique=True, trim="0") if "e" in text else text


def _depth_first(path: str, joints: list[BvhJoint]) -> tuple[list[int], dict[int, list[int]]]:
    """Joint indices in depth-first order (children in index order) and every joint's children
    (-1: the roots); no recursion."""
    children: dict[int, list[int]] = {i: [] for i in range(-1, len(joints))}
    for i, joint in enumerate(joints):
        if joint.parent not in children or joint.parent == i:
            raise BvhError(path, 0, f"joint {joint.name!r} has an invalid parent {joint.parent}")
        children[joint.parent].append(i)
    order: list[int] = []
    stack = list(reversed(children[-1]))
    while stack:
        i = stack.pop()
        order.append(i)
        stack.extend(reversed(children[i]))
    if len(order) != len(joints):
        raise BvhError(path, 0, "the joint parents contain a cycle")
    return order, children


def _hierarchy_lines(joints: list[BvhJoint], children: dict[int, list[int]]) -> Iterator[str]:
    """The HIERARCHY section, line by line, depth first; no recursion."""
    yield "HIERARCHY"
    # Stack items: (joint, depth, closing). A joint is opened, its children follow, and its
    # End Site and closing brace come when it is popped a second time.
    stack = [(root, 0, False) for root in reversed(children[-1])]
    while stack:
        i, depth, closing = stack.pop()
        joint = joints[i]
        ind = "\t" * min(depth, MAX_INDENT)
        if closing:
            if joint.end_site is not None:
                yield f"{ind}\tEnd Site"
                yield f"{ind}\t{{"
                yield f"{ind}\t\tOFFSET {' '.join(_fmt(v) for v in joint.end_site)}"
                yield f"{ind}\t}}"
            yield f"{ind}}}"
            continue
        yield f"{ind}{'ROOT' if joint.parent < 0 else 'JOINT'} {joint.name}"
        yield f"{ind}{{"
        yield f"{ind}\tOFFSET {' '.join(_fmt(v) for v in joint.offset)}"
        yield f"{ind}\tCHANNELS {len(joint.channels)}{''.join(' ' + c for c in joint.channels)}"
        stack.append((i, depth, True))
        stack.extend((c, depth + 1, False) for c in reversed(children[i]))


def write_bvh(path, data: BvhData) -> None:
    """Write ``data`` as a BVH file (tabs, ``\\n`` line ends, values that read back exactly),
    joints depth first; a frame time that is not positive becomes 1/100 s (with a warning).
    Raises :class:`BvhError` naming ``path`` when the data cannot make a valid file."""
    path_str = os.fspath(path)
    joints = data.joints
    if not joints:
        raise BvhError(path_str, 0, "cannot write a BVH without joints")
    names = [j.name for j in joints]
    if len(set(names)) != len(names):
        raise BvhError(path_str, 0, "cannot write duplicate joint names")
    for joint in joints:
        name = joint.name
        if not name.strip() or name != name.strip() or any(c in name for c in "{}\r\n"):
            raise BvhError(path_str, 0, f"invalid joint name {name!r}")
        for c in joint.channels:
            if c not in _CANONICAL_CHANNELS.values():
                raise BvhError(path_str, 0, f"unknown channel name {c!r} in joint {name!r}")
        if not np.all(np.isfinite(joint.offset)) or (
                joint.end_site is not None and not np.all(np.isfinite(joint.end_site))):
            raise BvhError(path_str, 0, f"joint {name!r} has an offset that is not finite")
    n_channels = sum(len(j.channels) for j in joints)
    motion = np.asarray(data.motion, dtype=np.float64)
    if motion.ndim != 2 or motion.shape[1] != n_channels:
        raise BvhError(path_str, 0, f"motion has shape {motion.shape}, expected (frames, {n_channels})")
    if motion.shape[0] == 0:
        raise BvhError(path_str, 0, "cannot write a BVH without frames")
    if not np.all(np.isfinite(motion)):
        raise BvhError(path_str, 0, "motion contains NaN or infinite values")
    order, children = _depth_first(path_str, joints)

    starts = np.cumsum([0] + [len(j.channels) for j in joints])
    motion = motion[:, np.concatenate([np.arange(starts[i], starts[i + 1]) for i in order]).astype(np.intp)]

    frame_time = float(data.frame_time) if data.frame_time is not None else 0.0
    if not (frame_time > 0.0) or not math.isfinite(frame_time):
        _warnings.warn(f"{path_str}: frame time {data.frame_time} is not valid; writing "
                       f"{1.0 / DEFAULT_FPS:g} s ({DEFAULT_FPS:g} fps)", BvhWarning, stacklevel=2)
        frame_time = 1.0 / DEFAULT_FPS

    with open(path_str, "w", encoding="utf-8", newline="\n") as handle:
        handle.writelines(line + "\n" for line in _hierarchy_lines(joints, children))
        handle.write(f"MOTION\nFrames: {motion.shape[0]}\nFrame Time: {_fmt(frame_time)}\n")
        handle.writelines(" ".join(map(_fmt, row)) + "\n" for row in motion.tolist())

