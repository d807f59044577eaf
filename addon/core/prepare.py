"""Real recordings made ready for averaging: pose frames, frame rates, headings, translations.

:func:`prepare_takes` applies, in this order, what recordings from other sources than the
100 Hz karate set need (each step's rule is in its module):

1. leading or trailing rest/T-pose frames are trimmed (:mod:`posefix`), unless
   ``options.keep_pose_frames``;
2. takes at different frame rates are resampled by SLERP to one rate, the highest or
   ``options.resample_fps`` (:mod:`timebase`); the result carries that rate;
3. takes that face or travel more than 45 degrees away from the lead take are reported, and
   with ``options.align_heading`` turned about the up axis to its heading and moved to its
   start (:mod:`heading`);
4. the joints whose translation is averaged: those with position channels in every take (a
   joint with position channels in some takes only is reported and keeps the lead take's).

Every step that changes something says so in ``warnings``. :func:`average_recordings` is
the one computation of every path (the numpy command line, the Blender batch, the sidebar):
these steps, then :func:`pipeline.average_takes` (average and measure).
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
    up: str | None
    warnings: list = field(default_factory=list)
    trimmed: dict = field(default_factory=dict)  # take name -> (leading, trailing) frames

    def positions(self):
        """Per take ``(T, P, 3)`` translations of the position joints (None when there are none)."""
        if not self.position_joints:
            return None
        return [t.positions[:, self.position_joints] for t in self.takes]


def _position_joints(takes, warnings) -> list:
    sets = [set(t.position_joints) for t in takes]
    common = sorted(set.intersection(*sets)) if sets else []
    some = sorted(set.union(*sets) - set(common)) if sets else []
    if some:
        names = [takes[0].bones[j] for j in some]
        warnings.append(f"translation of {', '.join(names[:6])}{' ...' if len(names) > 6 else ''} is "
                        f"recorded in some takes only; it is not averaged")
    return common


def prepare_takes(takes, options: AverageOptions | None = None) -> Prepared:
    """The takes made ready for averaging (see the module docstring for the steps).

    Parameters
    ----------
    takes : list of :class:`takes.Take`
        The lead take first; all on one skeleton.
    options : AverageOptions
        ``keep_pose_frames``, ``resample_fps``, ``align_heading`` and ``up`` are used.
    """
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
    if any(not timebase.same_rate(r, fps) for r in rates):
        changed = []
        for k, (t, r) in enumerate(zip(out, rates)):
            if not timebase.same_rate(r, fps):
                q, p = timebase.resample_to_rate(t.quats, t.positions, r, fps)
                root = None if t.root_positions is None else p[:, 0].copy()
                out[k] = replace(t, quats=q, positions=p, root_positions=root, fps=fps)
                changed.append(f"{t.name} ({r:g} fps)")
        warnings.append(f"resampled {', '.join(changed[:5])}{' ...' if len(changed) > 5 else ''} "
                        f"to {fps:g} fps")
    up = None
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
    joints = _position_joints(out, warnings)
    return Prepared(out, float(fps), joints, up, warnings, trimmed)


def average_recordings(takes, options: AverageOptions, *, progress=None, should_stop=None):
    """The takes prepared (:func:`prepare_takes`), averaged and measured
    (:func:`pipeline.average_takes`) with every position joint's translation.

    Parameters
    ----------
    takes : list of :class:`takes.Take`
        The lead take first, all on one skeleton (joint 0 the root).
    options : AverageOptions (validated)
    progress, should_stop : see :func:`pipeline.average_takes`.

    Returns
    -------
    prep : Prepared
    result : AverageResult
        Its ``warnings`` start with the preparation's; its frame rate is ``prep.fps``.
    """
    prep = prepare_takes(takes, options)
    result = average_takes([t.quats for t in prep.takes], options.replace(fps=prep.fps),
                           positions=prep.positions(), position_joints=prep.position_joints,
                           fps=prep.fps, bone_names=list(takes[0].bones),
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
