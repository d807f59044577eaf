"""Which bones are the body: not a bone without a length (or whose children all start where
it starts), nor one that never moves while the figure does (a static root, a helper)."""
from __future__ import annotations

import numpy as np

STILL = 1e-3   # of the rig's size: a bone moving less than this never moved
LENGTH = 1e-3  # of the rig's size: a bone shorter than this has no length


def helper_mask(parents, rest_heads, rest_tails, heads, tails) -> np.ndarray:
    """``(B,)`` bool, True for the helper bones; ``parents (B,)`` (-1 a root), rest
    ``(B, 3)`` and posed ``(F, B, 3)`` heads and tails in the armature's space."""
    rh, rt = np.asarray(rest_heads, float), np.asarray(rest_tails, float)
    h, t = np.asarray(heads, float), np.asarray(tails, float)
    parents = np.asarray(parents)
    size = float(np.linalg.norm(np.ptp(np.concatenate([rh, rt]), axis=0))) or 1.0
    no_length = np.linalg.norm(rt - rh, axis=1) < LENGTH * size
    for b in range(len(rh)):  # every child starts where the bone starts
        kids = parents == b
        if kids.any() and np.all(np.linalg.norm(rh[kids] - rh[b], axis=1) < LENGTH * size):
            no_length[b] = True
    moved = np.zeros(len(rh))
    if len(h) > 1:
        moved = np.maximum(np.ptp(h, axis=0).max(-1), np.ptp(t, axis=0).max(-1))
    still = moved < STILL * size
    if still.all():  # nothing moves (one frame, a held pose): keep every bone
        still[:] = False
    return no_length | still


def frame_range(obj) -> tuple[int, int]:
    """The frames of ``obj``'s action (rounded), else the scene's."""
    import bpy
    from ..action_compat import active_action
    act = active_action(obj)
    if act is None:
        return bpy.context.scene.frame_start, bpy.context.scene.frame_end
    return tuple(int(round(f)) for f in act.frame_range)


def helper_bones(arm_obj) -> set:
    """Names of ``arm_obj``'s helper bones, its pose sampled at about 40 frames."""
    import bpy
    bones = list(arm_obj.data.bones)
    if not bones:
        return set()
    scene = bpy.context.scene
    f0, f1 = frame_range(arm_obj)
    pose = [arm_obj.pose.bones[b.name] for b in bones]
    current, heads, tails = scene.frame_current, [], []
    for f in sorted({*range(f0, f1 + 1, max(1, (f1 - f0) // 40)), f1}):
        scene.frame_set(f)
        heads.append([tuple(pb.head) for pb in pose])
        tails.append([tuple(pb.tail) for pb in pose])
    scene.frame_set(current)
    mask = helper_mask([bones.index(b.parent) if b.parent else -1 for b in bones],
                       [tuple(b.head_local) for b in bones], [tuple(b.tail_local) for b in bones],
                       heads, tails)
    return {b.name for b, m in zip(bones, mask) if m}


def hide_helpers(arm_obj) -> set:
    """Hide ``arm_obj``'s helper bones in the viewport; returns their names."""
    names = helper_bones(arm_obj)
    for name in names:
        arm_obj.data.bones[name].hide = True
    return names
