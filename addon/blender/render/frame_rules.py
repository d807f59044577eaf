"""Which frames the stills show and their labels (numpy only): a kick's phases, else the feet's
touch-downs and lift-offs, else the turning points of the joint moving most."""
from __future__ import annotations

import re

import numpy as np

from ...core import feet
from ...core.timebase import runs

KICK_RISE = 0.25    # of the figure's height: an effector rising this much is a kick
GAP_SECONDS = 0.25  # chosen frames (rules 2 and 3) are at least this far apart
MOST = 8            # at most this many frames (rules 2 and 3)

_KICK_LABELS = (("highest_frame", "highest"), ("max_speed_frame", "fastest"),
                ("rise_frame", "rise"), ("return_frame", "return"), ("start", "start"),
                ("end", "end"))


def is_kick(effector_z, figure_height: float) -> bool:
    """True when the effector's height ``(F,)`` spans at least ``KICK_RISE`` of the figure's."""
    z = np.asarray(effector_z, float)
    return bool(len(z)) and float(np.ptp(z)) >= KICK_RISE * float(figure_height)


def kick_labels(frames, info) -> list[str]:
    """The kick rule's phase of each frame (``info`` from ``pick_frames``)."""
    return [next((label for key, label in _KICK_LABELS if info.get(key) == f), "kick")
            for f in frames]


def joint_label(name: str) -> str:
    """``"RightToeBase"`` -> ``"right toe"``, ``"mixamorig:LeftHand"`` -> ``"left hand"``."""
    words = re.sub(r"([a-z])([A-Z])", r"\1 \2", name.split(":")[-1]).replace("_", " ").lower()
    words = re.sub(r"[^a-z0-9 .]", " ", words)
    side = ("left " if re.search(r"\bleft\b|(^|[ .])l$|^l ", words) else
            "right " if re.search(r"\bright\b|(^|[ .])r$|^r ", words) else "")
    for part in ("toe", "foot", "ankle", "heel", "hand", "finger", "thumb", "wrist", "elbow",
                 "knee", "head", "shoulder", "hip"):
        if part in words:
            return side + part
    return words.strip()


def spaced(candidates, scores, gap: int) -> list[int]:
    """``candidates`` (best ``scores`` first) ``gap`` apart, at most ``MOST`` spread evenly."""
    kept: list[int] = []
    for i in np.argsort(-np.asarray(scores, float), kind="stable"):
        if all(abs(int(candidates[i]) - k) >= gap for k in kept):
            kept.append(int(candidates[i]))
    kept.sort()
    if len(kept) > MOST:
        kept = [kept[int(round(k))] for k in np.linspace(0, len(kept) - 1, MOST)]
    return kept


def _with_ends(chosen, labels, n, gap):
    """Add the first and the last frame where they are ``gap`` from every chosen one."""
    out = dict(zip(chosen, labels))
    for i, label in ((0, "start"), (n - 1, "end")):
        if all(abs(i - k) >= gap for k in out):
            out[i] = label
    keys = sorted(out)
    return keys, [out[k] for k in keys]


def extremes(rel, names, fps: float, forward_xy=None):
    """``(indices, labels, joint name)`` where the joint moving most in ``rel (F, J, 3)``
    (minus the hips', z up) turns back; ``forward_xy`` the travel's direction or None."""
    rel = np.asarray(rel, float)
    n = len(rel)
    gap = max(1, int(round(GAP_SECONDS * fps)))
    if n < 3 or not len(names):
        return _with_ends([], [], n, gap) + (None,)
    j = int(np.argmax(rel.var(axis=0).sum(-1)))
    p = rel[:, j] - rel[:, j].mean(0)
    axis = np.linalg.svd(p, full_matrices=False)[2][0]
    if abs(axis[2]) > 0.7:
        toward, words = np.array([0.0, 0.0, 1.0]), ("highest", "lowest")
    elif forward_xy is not None and np.linalg.norm(forward_xy) > 0:
        toward, words = np.array([*forward_xy, 0.0], float), ("ahead", "behind")
    else:
        toward, words = np.zeros(3), ("out", "back")
    s = p @ (axis if axis @ toward >= 0 else -axis)
    k = max(1, int(round(0.05 * fps)))  # 0.05 s of smoothing: one noisy frame turns nothing
    s = np.convolve(np.pad(s, k, mode="edge"), np.ones(2 * k + 1) / (2 * k + 1), mode="valid")
    d = np.sign(np.diff(s))
    turns = [i for i in range(1, n - 1) if d[i - 1] != d[i] and d[i - 1] != 0]
    mid, half = 0.5 * (s.max() + s.min()), 0.5 * float(np.ptp(s)) or 1.0
    turns = [i for i in turns if abs(s[i] - mid) > 0.5 * half]  # real swings, not wiggles
    chosen = spaced(turns, [abs(s[i] - mid) for i in turns], gap)
    who = joint_label(names[j])
    labels = [f"{who} {words[0] if s[i] > mid else words[1]}" for i in chosen]
    return _with_ends(chosen, labels, n, gap) + (names[j],)


def motion_frames(names, parents, positions, root, fps: float, forward_xy=None):
    """``(indices, labels, rule)``: the feet's touch-downs and lift-offs (rule ``"contacts"``),
    else ``"extremes"``, of world ``positions (F, J, 3)`` (z up); ``root (F, 3)`` the hips'."""
    gap = max(1, int(round(GAP_SECONDS * fps)))
    pos = np.asarray(positions, float)
    ground = feet.ground_of(pos, names, parents, "Z")
    events = []
    if ground.feet and len(pos) >= 3:
        mask = feet.contacts(pos, ground, fps)
        for k, j in enumerate(ground.feet):
            who = joint_label(names[j])
            for start, end in runs(mask[:, k]):
                if start > 0:
                    events.append((start, f"{who} down"))
                if end + 1 < len(pos):
                    events.append((end + 1, f"{who} up"))
    if events:
        idx, labels = (list(e) for e in zip(*sorted(events)))
        keep = spaced(idx, [0.0] * len(idx), gap)   # ties: the earliest event of a cluster
        first = dict(zip(idx[::-1], labels[::-1]))
        keep, labels = _with_ends(keep, [first[i] for i in keep], len(positions), gap)
        return keep, labels, "contacts"
    rel = np.asarray(positions, float) - np.asarray(root, float)[:, None, :]
    return (*extremes(rel, names, fps, forward_xy)[:2], "extremes")
