"""Which bones are the body: the rule the renders and the baked armature's display share.

A bone is not part of the figure when

- it has no length of its own: its rest length is (near) zero, or every child starts where it
  starts (an importer gives such a joint an invented tail, e.g. a static ``Root`` at the hips'
  rest place);
- it never moves in the armature's space (the space of the root's parent) while the figure
  does: a static root whose child carries the travel, a helper at the origin.

``helper_mask`` is the rule on arrays; ``helper_bones`` samples an armature's pose with bpy;
``hide_helpers`` hides those bones in the viewport (display only: the bones, their keys and
the exported data stay as they are).
"""
from __future__ import annotations

import numpy as np

STILL = 1e-3   # of the rig's size: a bone moving less than this never moved
LENGTH = 1e-3  # of the rig's size: a bone shorter than this has no length


def helper_mask(parents, rest_heads, rest_tails, heads, tails) -> np.ndarray:
    """``(B,)`` bool, True for the bones that are not part of the figure.

    Parameters
    ----------
    parents : sequence of int, ``(B,)``
        Parent index of each bone (-1 for a root).
    rest_heads, rest_tails : array ``(B, 3)``
        Rest positions in the armature's space.
    heads, tails : array ``(F, B, 3)``
        Posed positions in the armature's space over sampled frames.
    """
    rh, rt = np.asarray(rest_heads, float), np.asarray(rest_tails, float)
    h, t = np.asarray(heads, float), np.asarray(tails, float)
    n = len(rh)
    pts = np.concatenate([rh, rt]) if n else np.zeros((1, 3))
    size = float(np.linalg.norm(np.ptp(pts, axis=0))) or 1.0
    length = np.linalg.norm(rt - rh, axis=1)
    no_length = length < LENGTH * size
    for b in range(n):
        kids = [c for c in range(n) if parents[c] == b]
        if kids and np.all(np.linalg.norm(rh[kids] - rh[b], axis=1) < LENGTH * size):
            no_length[b] = True
    moved = np.zeros(n)
    if len(h) > 1:
        moved = np.maximum(np.ptp(h, axis=0).max(-1), np.ptp(t, axis=0).max(-1))
    still = moved < STILL * size
    if not np.any(~still):  # nothing moves (one frame, a held pose): keep every bone
        still[:] = False
    return no_length | still


def helper_bones(arm_obj) -> set:
    """Names of the bones of ``arm_obj`` that are not part of the figure (``helper_mask``),
    its pose sampled at about 40 frames over its action (else the scene's frames)."""
    import bpy
    from .. import action_compat
    scene = bpy.context.scene
    act = action_compat.active_action(arm_obj)
    f0, f1 = act.frame_range if act is not None else (scene.frame_start, scene.frame_end)
    f0, f1 = int(round(f0)), int(round(f1))
    bones = list(arm_obj.data.bones)
    if not bones:
        return set()
    index = {b.name: i for i, b in enumerate(bones)}
    parents = [index[b.parent.name] if b.parent else -1 for b in bones]
    rest_h = np.array([tuple(b.head_local) for b in bones])
    rest_t = np.array([tuple(b.tail_local) for b in bones])
    current = scene.frame_current
    heads, tails = [], []
    pose = [arm_obj.pose.bones[b.name] for b in bones]
    for f in sorted({*range(f0, f1 + 1, max(1, (f1 - f0) // 40)), f1}):
        scene.frame_set(f)
        heads.append([tuple(pb.head) for pb in pose])
        tails.append([tuple(pb.tail) for pb in pose])
    scene.frame_set(current)
    mask = helper_mask(parents, rest_h, rest_t, np.array(heads), np.array(tails))
    return {b.name for b, m in zip(bones, mask) if m}


def hide_helpers(arm_obj) -> set:
    """Hide the bones of ``arm_obj`` that are not part of the figure in the viewport (bone
    display only); returns their names. For the baked average: ``hide_helpers(obj)``."""
    names = helper_bones(arm_obj)
    for name in names:
        arm_obj.data.bones[name].hide = True
    return names
