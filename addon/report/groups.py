"""Body parts of bones by their names, for grouping the report's per-bone plots and tables."""
from __future__ import annotations

import re

GROUPS = ("Spine and head", "Left arm", "Right arm", "Left leg", "Right leg", "Other")
_CENTRE = ("hip", "pelvis", "root", "spine", "chest", "torso", "neck", "head", "abdomen",
           "waist", "jaw", "belly", "back")
_ARM = ("shoulder", "clavicle", "collar", "arm", "elbow", "hand", "wrist", "finger", "thumb",
        "index", "middle", "ring", "pinky", "little")
_LEG = ("thigh", "upleg", "leg", "knee", "shin", "calf", "foot", "toe", "ankle", "heel")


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
    """The body part of a bone by its name (one of ``GROUPS``), "Other" when nothing matches."""
    low = name.lower()
    side = _side(name)
    if side and any(w in low for w in _LEG + ("hip",)) and not any(w in low for w in _ARM):
        return f"{side} leg"
    if side and any(w in low for w in _ARM):
        return f"{side} arm"
    if any(w in low for w in _CENTRE):
        return "Spine and head"
    return "Other"


def group_bones(names) -> list:
    """``[(group, [bone indices])]`` in ``GROUPS`` order, empty groups left out."""
    by = {g: [] for g in GROUPS}
    for i, n in enumerate(names):
        by[bone_group(str(n))].append(i)
    return [(g, by[g]) for g in GROUPS if by[g]]
