"""Rest-pose (T-pose) frames at the ends of takes, and trimming.

A leading (or trailing) run of frames is a pose run, trimmed, when

1. it lasts at most ``MAX_POSE_SECONDS`` (0.1 s; at least one frame at any rate; a longer
   held rest pose is motion),
2. in each of its frames at least ``MIN_REST_SHARE`` (90 %) of the joints are within
   ``REST_TOLERANCE_DEG`` (5 deg) of the identity (a BVH rest pose: offsets, no rotation), and
3. the step out of it is a jump: more than ``JUMP_FACTOR`` (5) times the take's median
   frame-to-frame step, as the mean rotation angle over the joints or as the largest position
   change of a joint. The median is floored (0.01 deg; for positions 1e-4 of the median joint
   translation of the first frame) so that a take that hardly moves has no jumps.

The run is the longest one from the end that satisfies 1 and 2. The figures the rule was tuned
on are in ``docs/REAL_DATA.md``. Quaternions ``(w, x, y, z)``, time on axis 0.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .rotations import quat_angle
from .timebase import frame_rate

MAX_POSE_SECONDS = 0.1
MIN_REST_SHARE = 0.9
REST_TOLERANCE_DEG = 5.0
JUMP_FACTOR = 5.0
_MIN_ROT_STEP_DEG = 0.01
_MIN_POS_STEP_SHARE = 1e-4


def detect_pose_frames(quats, positions, fps):
    """Leading and trailing rest-pose (T-pose) frames of a take (the rule of the module doc).

    ``quats (T, B, 4)`` local rotations, ``positions (T, J, 3)`` or None joint translations (a
    root jumping from the origin to the actor's place is a jump too), ``fps`` frames per second.
    Returns ``(n_lead, n_trail, reason)``: the frames to drop at each end (never leaving fewer
    than two) and one line, e.g. ``"frame 0 is a rest pose (100 % of joints within 5 deg)
    followed by a jump of 8.5 deg (median step 0.31 deg)"``, or None when nothing was found.
    """
    q = np.asarray(quats, dtype=np.float64)
    n_t = q.shape[0]
    rate = frame_rate(fps)
    if n_t < 3:
        return 0, 0, None
    p = None if positions is None else np.asarray(positions, dtype=np.float64)
    # every frame-to-frame step: the mean angle over the joints, the largest joint move
    rot = np.degrees(quat_angle(q[1:], q[:-1])).mean(axis=1)
    pos = None if p is None else np.linalg.norm(np.diff(p, axis=0), axis=-1).max(axis=1)
    share = np.mean(np.degrees(quat_angle(q, np.array([1.0, 0.0, 0.0, 0.0]))) <= REST_TOLERANCE_DEG, axis=1)
    is_rest = share >= MIN_REST_SHARE
    limit = max(1, int(round(MAX_POSE_SECONDS * rate)))
    rot_floor = max(float(np.median(rot)), _MIN_ROT_STEP_DEG)
    if pos is not None:
        size = float(np.median(np.linalg.norm(p[0], axis=-1))) if p.shape[1] else 0.0
        pos_floor = max(float(np.median(pos)), _MIN_POS_STEP_SHARE * max(size, 1e-12))

    reasons, cut = [], [0, 0]  # frames to drop at the start, at the end
    for end, flags in enumerate((is_rest, is_rest[::-1])):
        n = int(np.argmin(flags)) if not flags.all() else n_t  # the run of rest frames from this end
        if not n or n > limit or cut[0] + n > n_t - 2:
            continue
        step = n - 1 if end == 0 else n_t - 1 - n  # the step out of the run
        if rot[step] > JUMP_FACTOR * rot_floor:
            what = f"a jump of {rot[step]:.1f} deg (median step {rot_floor:.2f} deg)"
        elif pos is not None and pos[step] > JUMP_FACTOR * pos_floor:
            what = f"a jump of {pos[step]:.3g} in position (median step {pos_floor:.3g})"
        else:
            continue
        first, last = (0, n - 1) if end == 0 else (n_t - n, n_t - 1)
        frames = f"frame {first}" if n == 1 else f"frames {first}-{last}"
        pct = 100.0 * float(share[first:last + 1].min())
        reasons.append(f"{frames} {'is a' if n == 1 else 'are'} rest pose ({pct:.0f} % of "
                       f"joints within {REST_TOLERANCE_DEG:g} deg) "
                       f"{'after' if end else 'followed by'} {what}")
        cut[end] = n
    return cut[0], cut[1], ("; ".join(reasons) if reasons else None)


def trim(take, start: int, end: int):
    """A copy of a :class:`takes.Take` without its first ``start`` and last ``end`` frames
    (``quats``, ``positions`` and ``root_positions`` cut; ``take`` itself when nothing is)."""
    if start == 0 and end == 0:
        return take
    cut = slice(int(start), take.n_frames - int(end))

    def part(a):
        return None if a is None else np.asarray(a)[cut].copy()
    return dataclasses.replace(take, quats=part(take.quats), positions=part(take.positions),
                               root_positions=part(take.root_positions))
