"""Compare a new take against a reference: where, when and by how much it leaves the normal range.

The take is brought to the reference's rate and length, aligned to the average, and per average
frame ``i`` and bone ``b`` its deviation ``d[i, b]`` (degrees) is measured in spreads of the
reference takes, ``z = (d - f mean) / max(f std, spread_floor_deg)`` with the new-take factor
``f = sqrt((K + 1) / (K - 1))``; then flagged intervals, per-bone scores and the timing of every
tenth and kick phase. ``docs/COMPARE.md`` has the method step by step.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np

from . import dtw as _dtw
from .dba import align
from .kick import PHASES, kick_phases
from .measures import aligned_angles
from .pipeline import agree_signs, json_array
from .reference import Reference, euler_near, middle_frames
from .resample import nearest_indices
from .timebase import frame_rate, runs, slerp
from .rotations import make_continuous
from .takes import unit_quaternions

SCHEMA_VERSION = 1


@dataclass
class Comparison:
    """One take compared against a :class:`Reference`; L average frames, B bones.

    ``deviation_deg``, ``spreads``, ``band_mean_deg``, ``band_std_deg``, ``beyond``, ``flagged``,
    ``take_time_bone_s``: (L, B); ``pct``, ``take_time_s``: (L,); ``take_euler_deg``: (L, B, 3);
    ``bone_distance``, ``bone_score``, ``bone_percentile``: (B,); ``intervals``: {bone: [dict]}
    in time order; ``flagged_bones`` worst first. Their meanings: ``docs/COMPARE.md``.
    """

    take: str
    bones: list
    fps: float
    take_fps: float
    take_frames: int
    mode: str
    deviation_deg: np.ndarray
    spreads: np.ndarray
    band_mean_deg: np.ndarray
    band_std_deg: np.ndarray
    beyond: np.ndarray
    flagged: np.ndarray
    pct: np.ndarray
    take_time_s: np.ndarray
    take_time_bone_s: np.ndarray
    take_euler_deg: np.ndarray
    bone_distance: np.ndarray
    bone_score: np.ndarray
    bone_percentile: np.ndarray
    intervals: dict
    flagged_bones: list
    timing: dict
    settings: dict = field(default_factory=dict)
    reference_takes: int = 0

    @property
    def duration_s(self) -> float:
        return (self.take_frames - 1) / self.fps

    @property
    def share_beyond_spreads(self) -> float:
        """Share of all bone-frames at least ``threshold_spreads`` spreads out (degrees aside)."""
        return float(np.mean(self.spreads >= self.settings["threshold_spreads"]))

    def to_json(self, per_frame: bool = True) -> dict:
        """The JSON-ready document (``compare.json``); ``per_frame`` adds the (L, B) arrays."""

        def num(v, nd=6):
            v = float(v)
            return round(v, nd) if math.isfinite(v) else None

        doc = {
            "schema_version": SCHEMA_VERSION,
            "take": self.take,
            "bones": list(self.bones),
            "fps": num(self.fps),
            "take_fps": num(self.take_fps),
            "take_frames": int(self.take_frames),
            "duration_s": num(self.duration_s),
            "mode": self.mode,
            "reference_takes": int(self.reference_takes),
            "settings": dict(self.settings),
            "bone_distance": json_array(self.bone_distance, 9),
            "bone_score": json_array(self.bone_score, 4),
            "bone_percentile": json_array(self.bone_percentile, 2),
            "flagged_bones": list(self.flagged_bones),
            "intervals": {b: [[num(iv["start_s"], 4), num(iv["end_s"], 4), num(iv["max_deg"], 3)]
                              for iv in ivs] for b, ivs in self.intervals.items()},
            "intervals_detail": {b: [{k: (num(v, 4) if isinstance(v, float) else v) for k, v in iv.items()}
                                     for iv in ivs] for b, ivs in self.intervals.items()},
            "share_beyond_spreads": num(self.share_beyond_spreads),
            "timing": self.timing,
        }
        if per_frame:
            doc["per_frame"] = {k: json_array(getattr(self, k), 4 if k == "take_time_s" else 3) for k in (
                "pct", "take_time_s", "deviation_deg", "spreads", "band_mean_deg", "band_std_deg")}
        return doc

    def to_json_text(self, per_frame: bool = True) -> str:
        return json.dumps(self.to_json(per_frame=per_frame), indent=1)


def resample_rate(q, fps_in: float, fps_out: float) -> np.ndarray:
    """Quaternions ``(T, B, 4)`` at ``fps_in`` resampled in time to ``fps_out`` (slerp between
    the two neighbouring frames); the first frame is kept, the last output frame is the last
    one at or before the input's end."""
    q = make_continuous(np.asarray(q, dtype=np.float64), axis=0)
    n_t = q.shape[0]
    if n_t < 2 or fps_in == fps_out:
        return q.copy()
    n_out = int(math.floor((n_t - 1) * fps_out / fps_in + 1e-9)) + 1
    src = np.arange(n_out) * (fps_in / fps_out)
    i0 = np.minimum(np.floor(src).astype(np.intp), n_t - 2)
    f = src - i0
    return slerp(q[i0], q[i0 + 1], np.broadcast_to(f[:, None], (n_out, q.shape[1])))


def timing_table(take_time_s, reference: Reference, phases=None) -> dict:
    """How long the take spends on every tenth of the motion and every kick phase.

    ``take_time_s`` (L,): the take's own time at every average frame. The rows' fields and the
    verdict rule: ``docs/COMPARE.md`` (``compare.json``, ``timing``).
    """
    tt = np.asarray(take_time_s, dtype=np.float64)
    ref = reference.take_time_s
    n_l = tt.shape[0]
    fps = reference.fps

    def seg(i0, i1):
        take_s, ref_s, avg_s = tt[i1] - tt[i0], ref[:, i1] - ref[:, i0], (i1 - i0) / fps
        mean = float(np.mean(ref_s))
        std = float(np.std(ref_s, ddof=1)) if len(ref_s) > 1 else 0.0
        tol = max(2.0 * std, 0.1 * abs(mean), 2.0 / fps)
        return {
            "take_s": round(float(take_s), 4), "reference_mean_s": round(mean, 4),
            "reference_std_s": round(std, 4),
            "ratio": round(float(take_s / mean), 4) if mean > 0 else None,
            "slope": round(float(take_s / avg_s), 4) if avg_s > 0 else None,
            "verdict": "slower" if take_s > mean + tol else ("faster" if take_s < mean - tol else "as usual"),
        }

    bounds = [int(b) for b in np.round(np.linspace(0, n_l - 1, 11)).astype(int)]
    tenths = [{"from_pct": 10 * n, "to_pct": 10 * (n + 1), "from_frame": i0, "to_frame": i1, **seg(i0, i1)}
              for n, (i0, i1) in enumerate(zip(bounds, bounds[1:]))]
    out = {"total": seg(0, n_l - 1), "tenths": tenths, "phases": None, "phase_source": None}
    if phases is not None:
        marks = sorted(phases["frames"].items(), key=lambda kv: (kv[1], PHASES.index(kv[0])))
        # two phases on one frame (e.g. top speed at the return) make no stretch
        out["phases"] = [{"from": a, "to": b, "from_frame": int(i0), "to_frame": int(i1),
                          "from_pct": round(100.0 * i0 / max(n_l - 1, 1), 2),
                          "to_pct": round(100.0 * i1 / max(n_l - 1, 1), 2), **seg(int(i0), int(i1))}
                         for (a, i0), (b, i1) in zip(marks, marks[1:]) if i1 > i0]
        out["phase_source"] = {"effector": phases["effector"], "up": phases["up"],
                               "frames": {k: int(v) for k, v in phases["frames"].items()},
                               "take_s": {k: round(float(tt[int(v)]), 4)
                                          for k, v in phases["frames"].items()}}
    return out


def _per_frame(values, i, n_l, reduce):
    """Per average frame ``i`` (0..L-1) the mean / min / max of ``values`` at the path steps."""
    counts = np.bincount(i, minlength=n_l)
    if reduce == "mean":
        return np.bincount(i, weights=values, minlength=n_l) / np.maximum(counts, 1)
    out = np.full(n_l, np.inf if reduce == "min" else -np.inf)
    (np.minimum if reduce == "min" else np.maximum).at(out, i, values)
    return out


def compare_take(reference: Reference, take_quats, *, take_name: str, fps: float,
                 mode: str = "whole-body", threshold_spreads: float = 2.0,
                 threshold_deg: float = 10.0, min_seconds: float = 0.05,
                 spread_floor_deg: float = 2.0, cost: str = "abs", band=None,
                 bone_names=None, new_take_factor: bool = True) -> Comparison:
    """Compare one take against a reference (the method: the module docstring).

    Parameters
    ----------
    reference : Reference
    take_quats : (T, B, 4), rotations (w, x, y, z) in the reference's bone order or named by
        ``bone_names`` (then picked by name, extra bones ignored).
    take_name : str, for the result and for error messages.
    fps : float, the take's rate (resampled to the reference's when another).
    mode : "whole-body" or "per-bone" (needs a reference built with ``per_bone=True``).
    threshold_spreads, threshold_deg, min_seconds, spread_floor_deg : :class:`options.CompareOptions`.
    cost, band : the DTW cost and Sakoe-Chiba band of the alignment.
    new_take_factor : scale the reference's spread by ``sqrt((K+1)/(K-1))``.
    """
    fps = frame_rate(fps, f"{take_name}: frame rate")
    avg = reference.average
    n_l, n_b = avg.shape[:2]
    names = list(reference.bone_names)
    q = unit_quaternions(take_quats, take_name, names if bone_names is None else bone_names, 2)
    if bone_names is not None:
        given = [str(n) for n in bone_names]
        if len(given) != q.shape[1]:
            raise ValueError(f"{take_name}: {len(given)} bone names for {q.shape[1]} bones")
        missing = [n for n in names if n not in given]
        if missing:
            raise ValueError(f"{take_name}: bone {missing[0]} of the reference is missing from the take")
        q = q[:, [given.index(n) for n in names]]
    if q.shape[1] != n_b:
        raise ValueError(f"{take_name}: has {q.shape[1]} bones, the reference has {n_b}")
    if mode == "per-bone" and reference.spread_mean_bone_deg is None:
        raise ValueError("this reference holds no per-bone spreads (written by an older version): "
                         "average the takes again, or compare in whole-body mode")

    work_fps = float(reference.fps)
    resampled = abs(fps - work_fps) > 1e-9 * work_fps
    if resampled:
        q = resample_rate(q, fps, work_fps)
    q = agree_signs([avg, q])[1]  # continuous, and with the average's signs (the "dot" cost needs them)
    n_t = q.shape[0]
    to_take = nearest_indices(n_t, n_l)  # resampled frame -> take frame at work_fps
    y = q[to_take]  # (L, B, 4), as the reference takes were resampled

    whole = align(avg, y[None], mode="whole-body", cost=cost, band=band)
    per_bone = align(avg, y[None], mode="per-bone", cost=cost, band=band)
    # the warp the deviations are measured along (the reference's spreads were measured so)
    dev_al = per_bone if mode == "per-bone" else None  # None: the whole-body warp, every bone
    dev = aligned_angles(avg, y[None], whole if dev_al is None else dev_al)[0]
    bone_distance = _dtw.normalized_distance(per_bone.cost[0], n_l, n_l)
    ref_d = reference.distances
    ref_mean = ref_d.mean(axis=0)
    bone_score = np.where(ref_mean > 0, bone_distance / np.where(ref_mean > 0, ref_mean, 1.0), np.nan)
    bone_percentile = 100.0 * np.mean(ref_d < bone_distance[None, :], axis=0)

    take_time = _per_frame(to_take[whole.j], whole.i, n_l, "mean") / work_fps
    t_first, t_last, mid = (np.empty((n_l, n_b), dtype=np.int64) for _ in range(3))
    t_bone = np.empty((n_l, n_b))
    for b in range(n_b):
        if dev_al is None:
            i, j = whole.i, whole.j
        else:
            sel = dev_al.bone == b
            i, j = dev_al.i[sel], dev_al.j[sel]
        tf = to_take[j]
        t_first[:, b] = _per_frame(tf, i, n_l, "min").astype(np.int64)
        t_last[:, b] = _per_frame(tf, i, n_l, "max").astype(np.int64)
        t_bone[:, b] = _per_frame(tf, i, n_l, "mean") / work_fps
        mid[:, b] = middle_frames(i, j, n_l)

    mean, std = ((reference.spread_mean_deg, reference.spread_std_deg) if mode == "whole-body"
                 else (reference.spread_mean_bone_deg, reference.spread_std_bone_deg))
    n_k = reference.n_takes
    factor = math.sqrt((n_k + 1) / (n_k - 1)) if (new_take_factor and n_k > 1) else 1.0
    band_mean = mean * factor
    band_std = np.maximum(std * factor, float(spread_floor_deg))
    z = (dev - band_mean) / band_std
    beyond = (z >= float(threshold_spreads)) & (dev > float(threshold_deg))

    flagged = np.zeros_like(beyond)
    intervals = {}
    severity = {}
    pct = 100.0 * np.arange(n_l) / max(n_l - 1, 1)
    for b in range(n_b):
        ivs = []
        for i0, i1 in runs(beyond[:, b]):
            f0, f1 = int(t_first[i0, b]), int(t_last[i1, b])
            if (f1 - f0 + 1) / work_fps < float(min_seconds) - 1e-9:
                continue
            flagged[i0:i1 + 1, b] = True
            seg = slice(i0, i1 + 1)
            ivs.append({
                "start_s": f0 / work_fps, "end_s": f1 / work_fps,
                "start_pct": float(pct[i0]), "end_pct": float(pct[i1]),
                "max_deg": float(dev[seg, b].max()), "max_spreads": float(z[seg, b].max()),
                "max_excess_deg": float((dev[seg, b] - band_mean[seg, b]).max()),
                "start_frame": f0, "end_frame": f1, "from_average_frame": int(i0),
                "to_average_frame": int(i1),
            })
        if ivs:
            intervals[names[b]] = ivs
            severity[names[b]] = max(iv["max_excess_deg"] for iv in ivs)
    flagged_bones = sorted(severity, key=lambda n: (-severity[n], names.index(n)))

    euler = np.empty((n_l, n_b, 3))
    e_ref = np.radians(reference.euler_average_deg)
    for b in range(n_b):
        euler[:, b] = np.degrees(euler_near(y[mid[:, b], b], e_ref[:, b], reference.orders[b]))

    phases = None
    if reference.joint_positions is not None and reference.parents is not None:
        phases = kick_phases(reference.joint_positions, reference.parents, names)
    phases = phases if phases is not None and phases["effector"] is not None else None
    timing = timing_table(take_time, reference, phases)
    if phases is None:
        timing["phase_note"] = ("the reference has no joint positions (build it with the skeleton's "
                                "offsets and parents) so the kick phases are unknown")

    settings = {
        "mode": mode, "threshold_spreads": float(threshold_spreads), "threshold_deg": float(threshold_deg),
        "min_seconds": float(min_seconds), "spread_floor_deg": float(spread_floor_deg), "cost": cost,
        "band": None if band is None else float(band), "new_take_factor": round(factor, 6),
        "resampled_from_fps": fps if resampled else None,
    }
    return Comparison(
        take=str(take_name), bones=names, fps=work_fps, take_fps=fps, take_frames=int(n_t), mode=mode,
        deviation_deg=dev, spreads=z, band_mean_deg=band_mean, band_std_deg=band_std, beyond=beyond,
        flagged=flagged, pct=pct, take_time_s=take_time, take_time_bone_s=t_bone, take_euler_deg=euler,
        bone_distance=bone_distance, bone_score=bone_score, bone_percentile=bone_percentile,
        intervals=intervals, flagged_bones=flagged_bones, timing=timing, settings=settings, reference_takes=n_k,
    )
