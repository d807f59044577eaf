"""How close an average is to its takes (the paper's section 3, Table 1 and Fig. 9).

The normalized DTW distance between two sequences is their DTW cost divided by the sum of their
lengths. It is computed per bone (every bone aligned on its own, as in the paper) and for the
whole body (one alignment per take over all bones, divided by the number of bones as well, so
that it reads on the same scale as the per-bone values).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import dtw as _dtw
from .dba import align
from .engine import Engine
from .rotations import quat_angle


@dataclass
class Measures:
    normalized_distance: np.ndarray  # (K, B)
    bone_mean: np.ndarray  # (B,)
    bone_std: np.ndarray  # (B,)
    whole_body_distance: np.ndarray  # (K,)
    paths: list  # K arrays (n, 2) [average frame, take frame], whole-body alignment
    spread_deg: np.ndarray  # (L, B) mean angle between the average and the frames aligned to it


def bone_statistics(values):
    """Mean and sample standard deviation over axis 0, the takes (0 with a single take)."""
    d = np.asarray(values, dtype=np.float64)
    mean = d.mean(axis=0)
    return mean, (d.std(axis=0, ddof=1) if d.shape[0] > 1 else np.zeros_like(mean))


def aligned_angles(average, takes, al, per_take: bool = False) -> np.ndarray:
    """``(G, L, B)`` mean angle (degrees) between average frame ``i`` and the take frames the
    alignment ``al`` gives it, per bone: per take (G = K) or over every take (G = 1)."""
    n_l, n_b = average.shape[:2]
    n_g = takes.shape[0] if per_take else 1
    g = al.take if per_take else 0
    if al.bone is None:  # every step aligns every bone
        ang = quat_angle(average[al.i], takes[al.take, al.j]).ravel()
        idx = ((g * n_l + al.i)[:, None] * n_b + np.arange(n_b)).ravel()
    else:
        ang = quat_angle(average[al.i, al.bone], takes[al.take, al.j, al.bone])
        idx = (g * n_l + al.i) * n_b + al.bone
    counts = np.bincount(idx, minlength=n_g * n_l * n_b)
    sums = np.bincount(idx, weights=ang, minlength=n_g * n_l * n_b)
    return np.degrees(sums / np.maximum(counts, 1)).reshape(n_g, n_l, n_b)


def bone_distances(average, takes, *, cost="abs", band=None, engine: Engine | None = None, paths=False,
                   previous=None):
    """Per-bone normalized distances ``(K, B)`` of ``average`` to every take, their mean and
    standard deviation over the takes, and the per-bone alignment (with paths if asked).
    ``previous``: a per-bone alignment of a nearby average whose paths bound the costs (same results)."""
    takes = np.asarray(takes, dtype=np.float64)
    al = align(average, takes, mode="per-bone", cost=cost, band=band, engine=engine, paths=paths,
               previous=previous)
    nd = _dtw.normalized_distance(al.cost, len(average), takes.shape[1])
    mean, std = bone_statistics(nd)
    return nd, mean, std, al


def measure(average, takes, *, cost="abs", band=None, spread_mode="per-bone",
            engine: Engine | None = None, previous=None) -> Measures:
    """Distances of ``average`` ``(L, B, 4)`` to every take ``(K, T, B, 4)`` (``previous``: see
    :func:`bone_distances`)."""
    average = np.asarray(average, dtype=np.float64)
    takes = np.asarray(takes, dtype=np.float64)
    n_k, n_t, n_b = takes.shape[:3]
    n_l = average.shape[0]
    kw = dict(cost=cost, band=band, engine=engine)
    # the per-bone paths are needed only for the spread of per-bone mode
    nd, mean, std, per_bone = bone_distances(average, takes, paths=spread_mode == "per-bone",
                                             previous=previous, **kw)
    whole = align(average, takes, mode="whole-body", **kw)
    wb = _dtw.normalized_distance(whole.cost, n_l, n_t) / n_b
    # every take's path sorted by (average frame, take frame)
    pairs = np.stack([whole.i, whole.j], axis=1)[np.lexsort((whole.j, whole.i, whole.take))].astype(np.int64)
    paths = np.split(pairs, np.cumsum(np.bincount(whole.take, minlength=n_k))[:-1])
    spread = aligned_angles(average, takes, per_bone if spread_mode == "per-bone" else whole)[0]
    return Measures(nd, mean, std, wb, paths, spread)
