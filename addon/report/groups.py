"""Body parts of bones for the report: a bone's name says where a limb starts (``LeftUpLeg``),
the hierarchy the rest (a bone below a limb's first bone is in that limb, ``LeftToePinky`` under
``LeftFoot`` in the left leg; one below the spine and head that starts no limb stays there)."""
from __future__ import annotations

import re

GROUPS = ("Spine and head", "Left arm", "Right arm", "Left leg", "Right leg", "Other")
_CENTRE = ("hip", "pelvis", "root", "spine", "chest", "torso", "neck", "head", "abdomen",
           "waist", "jaw", "belly", "back")
_ARM = ("shoulder", "clavicle", "collar", "arm", "elbow", "hand", "wrist", "finger", "thumb",
        "index", "middle", "ring", "pinky", "little")
_FOOT = ("toe", "foot", "ankle", "heel")  # a leg's even beside a finger word (``PinkyToe1``)
_LEG = ("thigh", "upleg", "leg", "knee", "shin", "calf", "hip") + _FOOT


def _side(name: str):
    """"Left", "Right" or None: a side word, or a lone l / r (``hand.L``, ``thigh_l``, ``LHip``)."""
    low = name.lower()
    if "left" in low:
        return "Left"
    if "right" in low:
        return "Right"
    if re.search(r"(^|[^a-z])l([^a-z]|$)", low) or re.match(r"^[lL](?=[A-Z])", name):
        return "Left"
    if re.search(r"(^|[^a-z])r([^a-z]|$)", low) or re.match(r"^[rR](?=[A-Z])", name):
        return "Right"
    return None


def bone_group(name: str) -> str:
    """The body part of a bone by its name alone (one of ``GROUPS``)."""
    low = name.lower()
    side = _side(name)
    has = lambda words: any(w in low for w in words)  # noqa: E731
    if side and (has(_FOOT) or has(_LEG) and not has(_ARM)):
        return f"{side} leg"
    if side and has(_ARM):
        return f"{side} arm"
    return "Spine and head" if has(_CENTRE) else "Other"


def group_bones(names, parents=None) -> list:
    """``[(group, [bone indices])]`` in ``GROUPS`` order, empty groups left out; ``parents``
    (B,) every bone's parent index (-1: a root), or None to group by the names alone."""
    names = [str(n) for n in names]
    n = len(names)
    groups: list = [None] * n

    def above(j):
        p = -1 if parents is None else int(parents[j])
        return p if 0 <= p < n and p != j else None

    for i in range(n):
        chain = [i]  # i and its ancestors not grouped yet, nearest first
        while (p := above(chain[-1])) is not None and groups[p] is None and p not in chain:
            chain.append(p)
        for j in reversed(chain):
            p = above(j)
            up = None if p is None else groups[p]
            own = bone_group(names[j])
            groups[j] = up if up in GROUPS[1:5] or (own == "Other" and up is not None) else own
    return [(g, [i for i, x in enumerate(groups) if x == g]) for g in GROUPS if g in groups]
