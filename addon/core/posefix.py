"""Rest-pose (T-pose) frames at the ends of takes, and trimming.

Many recordings start (or end) with one or a few frames of the skeleton's rest pose, often a
T-pose at the origin, before the actor's first real frame. Averaged with the rest, such a frame
smears into the average's first frames. :func:`detect_pose_frames` finds them;
:func:`trim` removes frames.

The rule (:func:`detect_pose_frames`)
-------------------------------------
A leading (or trailing) run of frames is a pose run when

1. it lasts at most ``MAX_POSE_SECONDS`` (0.1 s; at least one frame at any rate),
2. in each of its frames at least ``MIN_REST_SHARE`` (90 %) of the joints are within
   ``REST_TOLERANCE_DEG`` (5 deg) of their rest rotation (the identity, or ``rest``), and
3. the step from its last frame to the take's first real frame (the first after the run) is a
   jump: more than ``JUMP_FACTOR`` (5) times the take's median frame-to-frame step, measured
   as the mean rotation angle over all joints, or as the largest position change of a joint.
   The median is floored (0.01 deg; for positions 1e-4 of the median joint translation of
   the first frame, a bone length) so that a take that hardly moves does not turn every small
   step into a jump.

The run is the longest one from the end that satisfies 1 and 2; a run without the jump of 3 is
not trimmed (a take that starts by standing in its rest pose and moves off smoothly keeps its
frames).
A run longer than 0.1 s is kept as part of the take: a held rest pose is motion.

Measured (tests/fixtures/realdata.py, 60 fps 100-joint walks, 5 takes): the T-pose frame has
100 % of the joints at rest, the walk frames 49 to 66 %; the rotation step after the T-pose is
8.1 to 8.7 deg (mean over the joints) against a median step of 0.31 to 0.33 deg (25 to 28
times), and the root moves 266 to 283 cm against a median step of 2.0 to 2.3 cm (123 to 137
times). In the 240 real karate takes no frame has more than 40 % of its joints within 5 deg of
the identity, and nothing is trimmed.

Conventions: quaternions ``(w, x, y, z)``, time on axis 0; positions in file units.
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


def _quats(quats) -> np.ndarray:
    q = np.asarray(quats, dtype=np.float64)
    if q.ndim != 3 or q.shape[-1] != 4 or q.shape[0] < 1:
        raise ValueError(f"quats must be (frames, bones, 4) with at least one frame, got shape {q.shape}")
    return q


def rest_share(quats, rest=None, tolerance_deg: float = REST_TOLERANCE_DEG) -> np.ndarray:
    """Share ``(T,)`` of the joints within ``tolerance_deg`` of their rest rotation, per frame.

    Parameters
    ----------
    quats : array ``(T, B, 4)`` (w, x, y, z)
    rest : array ``(B, 4)``, optional; default the identity for every joint.
    tolerance_deg : float
    """
    q = _quats(quats)
    r = np.array([1.0, 0.0, 0.0, 0.0]) if rest is None else np.asarray(rest, dtype=np.float64)
    if rest is not None and r.shape != (q.shape[1], 4):
        raise ValueError(f"rest rotations must be ({q.shape[1]}, 4) (w, x, y, z), got shape {r.shape}")
    return np.mean(np.degrees(quat_angle(q, r[None])) <= tolerance_deg, axis=1)


def frame_steps(quats, positions=None):
    """Frame-to-frame steps: mean rotation angle over joints (deg) and largest joint move.

    Parameters
    ----------
    quats : array ``(T, B, 4)``
    positions : array ``(T, J, 3)``, optional

    Returns
    -------
    rot_steps : ndarray ``(T-1,)`` degrees, mean over the joints of the angle between frames.
    pos_steps : ndarray ``(T-1,)`` or None, the largest distance any joint moves between frames.
    """
    q = _quats(quats)
    rot = np.degrees(quat_angle(q[1:], q[:-1])).mean(axis=1) if q.shape[0] > 1 else np.zeros(0)
    pos = None
    if positions is not None:
        p = np.asarray(positions, dtype=np.float64)
        if p.ndim != 3 or p.shape[0] != q.shape[0] or p.shape[-1] != 3:
            raise ValueError(f"positions must be ({q.shape[0]}, joints, 3), got shape {p.shape}")
        pos = np.linalg.norm(np.diff(p, axis=0), axis=-1).max(axis=1) if p.shape[0] > 1 else np.zeros(0)
    return rot, pos


def _run(is_rest: np.ndarray, limit: int) -> int:
    n = 0
    while n < is_rest.shape[0] and is_rest[n]:
        n += 1
    return n if n <= limit else 0


def detect_pose_frames(quats, positions, fps, rest=None):
    """Leading and trailing rest-pose (T-pose) frames of a take.

    Parameters
    ----------
    quats : array ``(T, B, 4)``
        Local rotations (w, x, y, z).
    positions : array ``(T, J, 3)`` or None
        Joint translations (:attr:`takes.Take.positions`); a root that jumps from the origin to
        the actor's place is a jump too.
    fps : float
        Frames per second: the pose run lasts at most 0.1 s (``max(1, round(0.1 * fps))``
        frames).
    rest : array ``(B, 4)``, optional
        Every joint's rest rotation; default the identity (a BVH rest pose is the OFFSETs with
        zero rotations).

    Returns
    -------
    n_lead, n_trail : int
        Frames to drop at the start and at the end (0: none). They never leave fewer than two
        frames.
    reason : str or None
        One line saying what was found, e.g. ``"frame 0 is a rest pose (100 % of joints within
        5 deg) followed by a jump of 8.5 deg (median step 0.31 deg)"``; None when nothing was.

    Notes
    -----
    The rule and the figures it was tuned on are in the module docstring.
    """
    q = _quats(quats)
    n_t, n_b = q.shape[:2]
    rate = frame_rate(fps)
    p = None if positions is None else np.asarray(positions, dtype=np.float64)
    rot, pos = frame_steps(q, p)
    if n_t < 3:
        return 0, 0, None
    share = rest_share(q, rest)
    is_rest = share >= MIN_REST_SHARE
    limit = max(1, int(round(MAX_POSE_SECONDS * rate)))
    rot_floor = max(float(np.median(rot)), _MIN_ROT_STEP_DEG)
    pos_floor = None
    if pos is not None:
        size = float(np.median(np.linalg.norm(p[0], axis=-1))) if p.shape[1] else 0.0
        pos_floor = max(float(np.median(pos)), _MIN_POS_STEP_SHARE * max(size, 1e-12))

    def jump(step_index):
        """(is a jump, description) of the step between frames step_index and step_index + 1."""
        r = rot[step_index]
        if r > JUMP_FACTOR * rot_floor:
            return True, f"a jump of {r:.1f} deg (median step {rot_floor:.2f} deg)"
        if pos is not None and pos[step_index] > JUMP_FACTOR * pos_floor:
            return True, f"a jump of {pos[step_index]:.3g} in position (median step {pos_floor:.3g})"
        return False, ""

    reasons, cut = [], [0, 0]  # frames to drop at the start, at the end
    for end, flags in enumerate((is_rest, is_rest[::-1])):
        n = _run(flags, limit)
        if not n or cut[0] + n > n_t - 2:
            continue
        ok, what = jump(n - 1 if end == 0 else n_t - 1 - n)  # the step out of the run
        if ok:
            first, last = (0, n - 1) if end == 0 else (n_t - n, n_t - 1)
            frames = f"frame {first}" if n == 1 else f"frames {first}-{last}"
            pct = 100.0 * float(share[first:last + 1].min())
            reasons.append(f"{frames} {'is a' if n == 1 else 'are'} rest pose ({pct:.0f} % of "
                           f"joints within {REST_TOLERANCE_DEG:g} deg) "
                           f"{'after' if end else 'followed by'} {what}")
            cut[end] = n
    return cut[0], cut[1], ("; ".join(reasons) if reasons else None)


def _check_trim(start, end, n_frames, what="trim"):
    for name, value in (("start", start), ("end", end)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
            raise ValueError(f"{what} {name} must be a whole number of frames >= 0, got {value!r}")
    if int(start) + int(end) > n_frames - 1:
        raise ValueError(f"{what} of {start} + {end} frames leaves nothing of {n_frames} frames "
                         f"(at least one must remain)")


def trim(take, start: int, end: int):
    """A copy of a :class:`takes.Take` without its first ``start`` and last ``end`` frames.

    Parameters
    ----------
    take : takes.Take
        ``quats (T, B, 4)``, ``positions (T, J, 3)`` or None, ``root_positions (T, 3)`` or None.
    start, end : int, >= 0
        Frames to drop at the start and at the end (e.g. from :func:`detect_pose_frames`); at
        least one frame must remain.

    Returns
    -------
    takes.Take
        ``quats``, ``positions`` and ``root_positions`` cut to ``T - start - end`` frames;
        every other field kept. ``take`` itself when nothing is cut.
    """
    n = take.n_frames
    _check_trim(start, end, n, what=f"trim of take {take.name}")
    if start == 0 and end == 0:
        return take
    cut = slice(int(start), n - int(end))
    return dataclasses.replace(
        take,
        quats=np.asarray(take.quats)[cut].copy(),
        positions=None if take.positions is None else np.asarray(take.positions)[cut].copy(),
        root_positions=None if take.root_positions is None else np.asarray(take.root_positions)[cut].copy(),
    )

