"""The whole averaging pipeline in one call: :func:`average_takes`.

takes (quaternions per frame and bone)
  -> sign continuity and sign agreement between takes
  -> nearest-neighbour resampling to the longest take       (paper 2.4)
  -> DBA with the cost 1 - |q . p| and Markley averaging     (paper 2.2)
  -> Gaussian Markley smoothing                              (paper 2.3)
  -> normalized DTW distances to every take                  (paper 3, Table 1, Fig. 9)
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from . import dtw as _dtw
from .dba import align, dba
from .feet import feet_of_run, foot_joints
from .engine import Engine
from .measures import bone_distances, bone_statistics, measure
from .options import AverageOptions
from .progress import emit
from .resample import resample_nearest
from .rotations import make_continuous
from .smoothing import smooth_positions, smooth_quaternions
from .stillness import moving_bones
from .takes import unit_quaternions
from .timemap import average_along_time_maps, take_time_maps, time_map_window

METRICS_SCHEMA_VERSION = 1
OUTLIER_FACTOR = 2.0


def json_array(a, nd=12):
    """``a`` (any shape) rounded to ``nd`` decimals as nested lists; JSON has no NaN or infinity: not finite is null."""
    a = np.round(np.asarray(a, dtype=np.float64), nd)
    return np.where(np.isfinite(a), a, None).tolist()


@dataclass
class AverageResult:
    """Everything one averaging run produced. Shapes: K takes, L frames, B bones."""

    raw: np.ndarray  # (L, B, 4) DBA average before smoothing
    smoothed: np.ndarray  # (L, B, 4)
    root_smoothed: np.ndarray | None  # (L, 3)
    resampled: np.ndarray  # (K, L, B, 4) sign-aligned takes after resampling
    bone_names: list
    take_names: list
    take_lengths: list
    frames: int
    mode: str
    iterations: int
    converged: bool
    cost_history: list
    normalized_distance: np.ndarray  # (K, B) smoothed average to every take
    normalized_distance_raw: np.ndarray  # (K, B) raw average to every take
    bone_mean: np.ndarray  # (B,)
    bone_std: np.ndarray  # (B,)
    bone_mean_raw: np.ndarray  # (B,)
    bone_std_raw: np.ndarray  # (B,)
    whole_body_distance: np.ndarray  # (K,)
    paths: list  # K arrays (n, 2): [average frame, take frame]
    spread_deg: np.ndarray  # (L, B)
    seconds: dict = field(default_factory=dict)
    settings: dict = field(default_factory=dict)
    initial_take: int = 0
    positions_raw: np.ndarray | None = None  # (L, P, 3) translations of the position joints
    positions_smoothed: np.ndarray | None = None  # (L, P, 3)
    position_joints: list = field(default_factory=list)  # bone index of every position column
    fps: float | None = None  # frame rate of the average (None: unknown)
    stop_reason: str = "iterations"  # why DBA stopped: tolerance, unchanged, cycle, iterations
    moving: np.ndarray | None = None  # (B,) bool: bones that move (between takes or in time)
    warnings: list = field(default_factory=list)
    outlier_takes: list = field(default_factory=list)  # indices of takes far from the others
    played: np.ndarray | None = None  # (D, B, 4) the average as written and keyed (tempo)
    played_positions: np.ndarray | None = None  # (D, P, 3)
    feet: dict | None = None  # contacts and skating of the takes and the average (feet.feet_of_run)
    parents: list | None = None  # (B,) every bone's parent index (-1: a root), when known

    @property
    def output(self) -> np.ndarray:
        """The rotations to write and key: the smoothed average, retimed when ``tempo="mean"``."""
        return self.smoothed if self.played is None else self.played

    @property
    def output_positions(self):
        return self.positions_smoothed if self.played is None else self.played_positions

    @property
    def moving_mean_distance(self) -> float:
        """Mean normalized distance over the moving bones only (all bones when none is still)."""
        nd = np.asarray(self.normalized_distance)
        if self.moving is None or not np.any(self.moving):
            return float(np.mean(nd))
        return float(np.mean(nd[:, self.moving]))

    @property
    def worst_bone(self) -> str:
        """The bone whose mean normalized distance to the takes is the largest."""
        return self.bone_names[int(np.argmax(self.bone_mean))]

    @property
    def mean_distance(self) -> float:
        """Mean normalized distance over every take and bone."""
        return float(np.mean(self.normalized_distance))

    def to_metrics(self) -> dict:
        """The JSON-ready ``metrics.json`` document."""

        return {
            "schema_version": METRICS_SCHEMA_VERSION,
            "mode": self.mode,
            "takes": list(self.take_names),
            "take_frames": [int(n) for n in self.take_lengths],
            "bones": list(self.bone_names),
            "frames": int(self.frames),
            "iterations": int(self.iterations),
            "converged": bool(self.converged),
            "initial_take": int(self.initial_take),
            **{k: json_array(getattr(self, k)) for k in ("normalized_distance", "normalized_distance_raw", "bone_mean",
                                                  "bone_std", "bone_mean_raw", "bone_std_raw")},
            "worst_bone": self.worst_bone,
            "mean_distance": json_array(self.mean_distance),
            "whole_body_distance": json_array(self.whole_body_distance),
            "cost_history": json_array(self.cost_history),
            "cost_history_window": [int(w) for w in self.settings.get("history_window", [])],
            "paths": [np.asarray(p, dtype=np.int64).tolist() for p in self.paths],
            "seconds": {k: round(float(v), 6) for k, v in self.seconds.items()},
            "settings": dict(self.settings),
            "stop_reason": self.stop_reason,
            "moving_bones": None if self.moving is None else [bool(m) for m in self.moving],
            "mean_distance_moving": json_array(self.moving_mean_distance),
            "frame_rate": None if self.fps is None else round(float(self.fps), 6),
            "position_joints": [self.bone_names[j] for j in self.position_joints],
            "warnings_core": list(self.warnings),
            "outlier_takes": [self.take_names[k] for k in self.outlier_takes],
            "frames_written": int(self.output.shape[0]),
            "feet": self.feet,
        }


def _unit_takes(takes, bone_names, take_names):
    """Every take ``(T_k, B, 4)`` checked and normalized (a ``(T, 4)`` take is one bone)."""
    arrays = []
    for t, name in zip(takes, take_names):
        a = np.asarray(t, dtype=np.float64)
        arrays.append(unit_quaternions(a[:, None, :] if a.ndim == 2 and a.shape[-1] == 4 else a, name,
                                       bone_names))
        if arrays[-1].shape[1] != arrays[0].shape[1]:
            raise ValueError(f"{name}: has {arrays[-1].shape[1]} bones, the first take has {arrays[0].shape[1]}")
    return arrays


def agree_signs(takes):
    """Sign continuity along time, then every take's bones flipped to agree with the first take
    (the same rotations; the paper's literal cost ``1 - q . p`` needs the signs)."""
    out = [make_continuous(t, axis=0) for t in takes]
    ref = out[0]
    for k in range(1, len(out)):
        n = min(len(ref), len(out[k]))
        agree = np.sum(out[k][:n] * ref[:n], axis=(0, 2))  # (B,)
        out[k] = out[k] * np.where(agree < 0, -1.0, 1.0)[None, :, None]
    return out


def average_takes(takes, options: AverageOptions | None = None, *, root_positions=None, positions=None,
                  position_joints=None, fps=None, bone_names=None, take_names=None, root_index: int = 0,
                  parents=None, offsets=None, progress=None, should_stop=None,
                  chunk_bytes: int = _dtw.DEFAULT_CHUNK_BYTES, **settings) -> AverageResult:
    """Average several takes of one motion into one.

    Parameters
    ----------
    takes : list of arrays ``(T_k, B, 4)``, rotations (w, x, y, z) at one rate.
    options : AverageOptions, optional (the paper's method); keyword ``settings`` override fields.
    positions : list of ``(T_k, P, 3)``, translations of the bones ``position_joints``, optional.
    root_positions : list of ``(T_k, 3)``, the root's alone; both ignored without root_translation.
    fps : float, optional, the takes' rate (for the settings in seconds).
    bone_names, take_names : labels for the result and for error messages.
    parents, offsets : ``(B,)`` and ``(B, 3)``, optional: measure (and lock) the feet (:mod:`feet`).
    progress : callable receiving :class:`progress.ProgressEvent` objects, optional.
    should_stop : callable, optional; True cancels the run (it raises :class:`dtw.Cancelled`).
    chunk_bytes : working memory of one chunk of alignment problems (:func:`dtw.dtw`).

    Raises
    ------
    OptionError
        A setting out of range (the message names it); ``ValueError`` for malformed takes.
    """
    opts = (options or AverageOptions()).replace(**settings).validated()
    engine = Engine.from_options(opts, should_stop=should_stop, chunk_bytes=chunk_bytes)
    if not opts.root_translation:
        root_positions = positions = None
    if positions is not None and root_positions is not None:
        raise ValueError("give positions or root_positions, not both")
    if root_positions is not None:  # the root's track is one position joint
        positions = [np.asarray(r, dtype=np.float64)[:, None] for r in root_positions]
        position_joints = [root_index]
    seconds = {}
    t0 = time.perf_counter()
    if takes is None or len(takes) == 0:
        raise ValueError("no takes to average")
    take_names = list(take_names) if take_names is not None else [f"take_{k}" for k in range(len(takes))]
    if len(take_names) != len(takes):
        raise ValueError(f"{len(take_names)} take names for {len(takes)} takes")
    arrays = _unit_takes(takes, bone_names, take_names)
    n_b = arrays[0].shape[1]
    bone_names = list(bone_names) if bone_names is not None else [f"bone_{b}" for b in range(n_b)]
    if len(bone_names) != n_b:
        raise ValueError(f"{len(bone_names)} bone names for {n_b} bones")
    foot_joints(bone_names, opts.foot_joints)  # a name that is no bone: said before averaging
    if not 0 <= root_index < n_b:
        raise ValueError(f"root bone index {root_index} is not one of the {n_b} bones")
    joints = list(position_joints or [])
    if positions is not None:
        if any(not 0 <= j < n_b for j in joints) or len(set(joints)) != len(joints):
            raise ValueError(f"position joints {joints} must be distinct bone indices below {n_b}")
        if len(positions) != len(arrays):
            raise ValueError(f"{len(positions)} position tracks for {len(arrays)} takes")
        positions = [np.asarray(p, dtype=np.float64) for p in positions]
        for p, a, name in zip(positions, arrays, take_names):
            if p.shape != (a.shape[0], len(joints), 3):
                raise ValueError(f"{name}: positions must be ({a.shape[0]}, {len(joints)}, 3), got {p.shape}")
            if not np.all(np.isfinite(p)):
                raise ValueError(f"{name}: positions contain NaN or infinite values")
    lengths = [a.shape[0] for a in arrays]
    prepared = agree_signs(arrays)
    n_l = max(lengths)
    resampled = np.stack([resample_nearest(a, n_l) for a in prepared])
    moving = moving_bones(resampled)
    pos_res = None if positions is None else np.stack([resample_nearest(p, n_l) for p in positions])
    warnings = []
    window = opts.window_frames(fps)
    if window > n_l:
        warnings.append(f"smoothing window of {window} frames is longer than the average "
                        f"({n_l} frames); using {n_l}")
        window = n_l
    if opts.starts is not None and opts.starts > len(resampled):
        warnings.append(f"starts: {opts.starts} asked for, but there are only {len(resampled)} takes to start "
                        f"from; {len(resampled)} used")
    seconds["prepare"] = time.perf_counter() - t0

    if engine.name() == "numba":
        compiling = []
        seconds["compile"] = _dtw.warm_up(lambda _message: compiling.append(emit(progress, "compile", 0.0)))
        if compiling:
            emit(progress, "compile", 1.0, f"done in {seconds['compile']:.1f} s")

    t0 = time.perf_counter()
    res = dba(resampled, opts, lengths=lengths, positions=pos_res, position_joints=joints,
              progress=progress, engine=engine, take_names=take_names, smoothing=window)
    if opts.starts is None and res.runs == 1 and len(resampled) > 1:
        warnings.append(f"starts auto: a budget of {opts.budget:g} times the first run's work fits no further "
                        f"run; the result is the first run's (raise the budget)")
    seconds["start"] = res.start_seconds  # choosing the starting take (the medoid search)
    seconds["dba"] = time.perf_counter() - t0 - res.start_seconds
    kw = dict(cost=opts.cost, band=opts.band, engine=engine)
    pos_avg, al = res.positions, res.alignment  # the time map and the feet follow its paths
    time_map = pos_avg is not None and opts.translation_timing == "time-map"
    if al is None and (time_map or (parents is not None and offsets is not None)):
        al = align(res.average, resampled, mode=opts.mode, **kw)
    if time_map:
        maps = take_time_maps(al, len(positions), n_l, time_map_window(fps), np.flatnonzero(moving))
        pos_avg = average_along_time_maps(maps, positions)

    t0 = time.perf_counter()
    raw = make_continuous(res.average, axis=0)
    smoothed = make_continuous(smooth_quaternions(raw, window), axis=0)
    pos_smoothed = None if pos_avg is None else np.stack(
        [smooth_positions(pos_avg[:, c], window) for c in range(len(joints))], axis=1)
    feet = None
    if parents is not None and offsets is not None:
        smoothed, pos_smoothed, feet = feet_of_run(
            arrays, positions, joints, smoothed, pos_smoothed, al, parents=list(parents), offsets=offsets,
            names=bone_names, take_names=take_names, fps=fps, up=opts.up, given=opts.foot_joints,
            lock=opts.feet == "lock",
            distance=lambda avg, bones: bone_distances(avg, resampled[:, :, bones], **kw)[0])
    root_smoothed = (None if root_index not in joints or pos_smoothed is None
                     else pos_smoothed[:, joints.index(root_index)].copy())
    seconds["smoothing"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    emit(progress, "measure", 0.0, "distances to every take")
    per_bone = al if opts.mode == "per-bone" else None  # bounds the smoothed average's costs
    m = measure(smoothed, resampled, spread_mode=opts.mode, previous=per_bone, **kw)
    emit(progress, "measure", 0.7, "the unsmoothed average")
    # the raw average needs only its per-bone distances (Table 1 before smoothing): the costs of its
    # own per-bone alignment where signs do not count or did not change
    if per_bone is not None and (opts.cost == "abs" or np.array_equal(raw, res.average)):
        nd_raw = _dtw.normalized_distance(per_bone.cost, n_l, n_l)
        mean_raw, std_raw = bone_statistics(nd_raw)
    else:
        nd_raw, mean_raw, std_raw, _ = bone_distances(raw, resampled, **kw)
    emit(progress, "measure", 1.0)
    seconds["measures"] = time.perf_counter() - t0
    played = played_pos = None
    if opts.tempo == "mean":
        from .tempo import retime_to_mean

        played, played_pos, _src = retime_to_mean(smoothed, pos_smoothed, m.paths, lengths)
        played = make_continuous(played, axis=0)
    # outliers: takes more than OUTLIER_FACTOR times the median take's distance (from three takes on)
    per_take = np.mean(m.normalized_distance, axis=1)
    med = float(np.median(per_take))
    outliers = ([int(k) for k in np.flatnonzero(per_take > OUTLIER_FACTOR * med)]
                if len(per_take) >= 3 and np.isfinite(med) and med > 0 else [])
    for k in outliers:
        warnings.append(f"{take_names[k]} is far from the other takes (distance {per_take[k] / med:.1f} x "
                        f"the median take's); leave it out with --exclude if it is a failed take")
    seconds["total"] = sum(seconds.values())

    settings_out = {
        "mode": opts.mode, "iterations": int(opts.iterations), "tolerance": float(opts.tolerance),
        "window": int(window), "window_seconds": None if fps is None else round(window / float(fps), 6),
        "weighting": opts.weighting, "tempo": opts.tempo, "init": opts.init, "seed": int(opts.seed),
        "band": None if opts.band is None else float(opts.band), "cost": opts.cost,
        "root_index": int(root_index), "schedule": opts.schedule,
        "starts": "auto" if opts.starts is None else int(opts.starts), "budget": float(opts.budget),
        "levels": int(opts.levels), "level_rounds": [[int(f), int(n)] for f, n in res.levels],
        "settle": bool(opts.settle), "step": float(opts.step), "cells": int(res.cells), "runs": int(res.runs),
        "stages": [[int(w), int(n)] for w, n in res.stages],
        "history_window": [int(w) for w in res.history_window],
        "alignment_backend": engine.name(), "threads": int(opts.threads),
        "translation_timing": opts.translation_timing, "feet": opts.feet, "foot_joints": opts.foot_joints,
        "root_translation": bool(opts.root_translation), "keep_pose_frames": bool(opts.keep_pose_frames),
        "align_heading": bool(opts.align_heading), "up": opts.up,
        "resample_fps": None if opts.resample_fps is None else float(opts.resample_fps),
    }
    return AverageResult(
        raw=raw, smoothed=smoothed, root_smoothed=root_smoothed, resampled=resampled,
        bone_names=bone_names, take_names=take_names,
        take_lengths=lengths, frames=n_l, mode=opts.mode, iterations=res.iterations,
        converged=res.converged, cost_history=list(res.cost_history),
        normalized_distance=m.normalized_distance, normalized_distance_raw=nd_raw,
        bone_mean=m.bone_mean, bone_std=m.bone_std, bone_mean_raw=mean_raw, bone_std_raw=std_raw,
        whole_body_distance=m.whole_body_distance, paths=m.paths, spread_deg=m.spread_deg,
        seconds=seconds, settings=settings_out, initial_take=res.initial_take,
        positions_raw=pos_avg, positions_smoothed=pos_smoothed, position_joints=joints,
        fps=None if fps is None else float(fps), stop_reason=res.stop_reason,
        moving=moving, warnings=warnings, outlier_takes=outliers,
        played=played, played_positions=played_pos, feet=feet,
    )
