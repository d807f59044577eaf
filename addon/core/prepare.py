"""Real recordings made ready for averaging, and averaged (:func:`average_recordings`, the one
computation of the command line, the Blender batch and the sidebar).

:func:`prepare_takes`, each step noted in ``warnings``: rest-pose end frames trimmed
(:mod:`posefix`), other rates resampled by SLERP (:mod:`timebase`), headings checked or aligned
(:mod:`heading`); translations averaged for joints with position channels in every take.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from . import heading, posefix, timebase
from .options import AverageOptions
from .pipeline import average_takes


@dataclass
class Prepared:
    """Takes ready for :func:`average_takes`: same rate, trimmed, optionally turned."""

    takes: list
    fps: float
    position_joints: list
    warnings: list = field(default_factory=list)
    trimmed: dict = field(default_factory=dict)  # take name -> (leading, trailing) frames


def prepare_takes(takes, options: AverageOptions | None = None) -> Prepared:
    """The takes (:class:`takes.Take`, the lead take first, one skeleton) made ready for
    averaging by the module docstring's steps (``options``: ``keep_pose_frames``,
    ``resample_fps``, ``align_heading``, ``up``)."""
    opts = options or AverageOptions()
    warnings = []
    out = list(takes)
    trimmed = {}
    if not opts.keep_pose_frames:
        for k, t in enumerate(out):
            if t.n_frames < 4:
                continue
            lead, trail, _reason = posefix.detect_pose_frames(t.quats, t.positions, t.fps)
            if lead or trail:
                out[k] = posefix.trim(t, lead, trail)
                trimmed[t.name] = (int(lead), int(trail))
                parts = [f"{n} {w} frame{'s' if n > 1 else ''}" for n, w in ((lead, "first"), (trail, "last")) if n]
                warnings.append(f"{t.name}: trimmed its {' and '.join(parts)} (a rest or T-pose; "
                                f"--keep-pose-frames keeps them)")
    rates = [timebase.nominal_rate(t.fps) for t in out]
    fps = timebase.common_rate(rates, opts.resample_fps)
    changed = []
    for k, (t, r) in enumerate(zip(out, rates)):
        if not timebase.same_rate(r, fps):
            q, p = timebase.resample_to_rate(t.quats, t.positions, r, fps)
            root = None if t.root_positions is None else p[:, 0].copy()
            out[k] = replace(t, quats=q, positions=p, root_positions=root, fps=fps)
            changed.append(f"{t.name} ({r:g} fps)")
    if changed:
        warnings.append(f"resampled {', '.join(changed[:5])}{' ...' if len(changed) > 5 else ''} "
                        f"to {fps:g} fps")
    try:
        up = heading.up_axis(out[0], up=opts.up)
        warnings.extend(heading.heading_warnings(out, up))
        if opts.align_heading and len(out) > 1:
            out = heading.align_heading(out, up)
            warnings.append(f"turned every take to {out[0].name}'s heading about the {up} axis")
    except ValueError as exc:  # a skeleton without hips or legs to tell a heading from
        if opts.align_heading:
            raise
        warnings.append(f"headings not checked: {exc}")
    sets = [set(t.position_joints) for t in out]
    joints = sorted(set.intersection(*sets))
    some = [out[0].bones[j] for j in sorted(set.union(*sets) - set(joints))]
    if some:
        warnings.append(f"translation of {', '.join(some[:6])}{' ...' if len(some) > 6 else ''} is "
                        f"recorded in some takes only; it is not averaged")
    return Prepared(out, float(fps), joints, warnings, trimmed)


def average_recordings(takes, options: AverageOptions, *, progress=None, should_stop=None):
    """``(Prepared, AverageResult)``: the takes (:class:`takes.Take`, the lead take first, one
    skeleton) by :func:`prepare_takes` then :func:`pipeline.average_takes` (``progress``,
    ``should_stop`` as there); the result's ``warnings`` start with the preparation's."""
    prep = prepare_takes(takes, options)
    joints = prep.position_joints
    result = average_takes([t.quats for t in prep.takes], options.replace(fps=prep.fps),
                           positions=[t.positions[:, joints] for t in prep.takes] if joints else None,
                           position_joints=joints, fps=prep.fps, bone_names=list(takes[0].bones),
                           take_names=[t.name for t in prep.takes], progress=progress,
                           should_stop=should_stop, parents=list(takes[0].parents),
                           offsets=takes[0].offsets)
    result.warnings[:0] = prep.warnings  # the report shows every note on the takes
    result.parents = list(takes[0].parents)  # the report groups bones along the hierarchy
    return prep, result


def bone_positions_for_writing(result, n_joints: int):
    """``(L, J, 3)`` translations for :func:`takes.bvh_from_average`: the averaged joints'
    translations as written (smoothed, retimed with ``tempo="mean"``), NaN for joints the
    average does not carry (they keep the template's values)."""
    pos = result.output_positions
    if pos is None:
        return None
    out = np.full((pos.shape[0], n_joints, 3), np.nan)
    out[:, result.position_joints] = pos
    return out
