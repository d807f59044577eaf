"""DBA as Petitjean et al. (2011) and tslearn run it, a start for ``--starts auto``.

The average is not kept on the unit sphere: a round aligns every take to it with the squared
Euclidean cost ``|a - q|^2 = 1 + |a|^2 - 2 a . q`` and replaces every frame by the arithmetic
mean of the take frames aligned to it. Where the rotations of the aligned frames disagree the
mean is shorter than 1, which makes that frame cheaper to stay on; the paper's rounds (unit
averages, the cost ``1 - q . p``) settle elsewhere on some bones. Its result, normalized, is a
start from which the paper's rounds reach those bones' lower costs (docs/PERFORMANCE.md).

The cost runs on the alignment engine (either backend) as its own cost of two channels per
bone: ``2 a`` against ``q`` and ``(1 - |a|^2, 0, 0, 0)`` against ``(1, 0, 0, 0)``, whose local
costs ``1 - 2 a . q`` and ``|a|^2`` add up to ``|a - q|^2``. The signs count, as in tslearn: the
takes' signs are continuous and agreed between them, and a frame a whole turn away (``-q``) does
not match (counting it as a match, ``|a . q|``, settles worse on the karate groups).
"""

from __future__ import annotations

import numpy as np

from .engine import Engine
from .markley import scatter_sum

ROUNDS = 10  # the rounds of this DBA before the paper's rounds go on from its average


def euclidean_dba(takes, average, rounds: int = ROUNDS, *, mode="per-bone", band=None, engine: Engine | None = None):
    """``rounds`` rounds of Euclidean DBA of ``takes`` from ``average``.

    Parameters
    ----------
    takes : array ``(K, T, B, 4)``
        Unit quaternions, every take's signs continuous and agreed between the takes.
    average : array ``(L, B, 4)``
        The start (unit quaternions).
    mode : ``"per-bone"`` (a path per bone and take) or ``"whole-body"`` (one per take).

    Returns
    -------
    average : array ``(L, B, 4)``
        The last round's mean, normalized to unit quaternions.
    cells : int
        Frame pairs times bones aligned.
    """
    engine = engine or Engine()
    takes = np.asarray(takes, dtype=np.float64)
    a = np.asarray(average, dtype=np.float64).copy()
    n_k, n_t, n_b = takes.shape[:3]
    n_l = a.shape[0]
    unit = np.zeros(4)
    unit[0] = 1.0
    per_bone = mode == "per-bone"
    if per_bone:  # problem p = b * K + k, as dba.align
        y = takes.transpose(2, 0, 1, 3).reshape(n_b * n_k, n_t, 1, 4)
        y = np.concatenate([y, np.broadcast_to(unit, y.shape)], axis=2)
    else:
        y = np.concatenate([takes, np.broadcast_to(unit, (n_k, n_t, 1, 4))], axis=2)
    for _ in range(int(rounds)):
        engine.check()
        extra = np.zeros((n_l, n_b, 4))
        if per_bone:
            extra[..., 0] = 1.0 - np.sum(a * a, axis=-1)
            x = np.stack([2.0 * a, extra], axis=2).transpose(1, 0, 2, 3)  # (B, L, 2, 4)
            x = np.repeat(x, n_k, axis=0)
        else:
            extra[:, 0, 0] = 1.0 - np.sum(a * a, axis=(-2, -1))
            x = np.broadcast_to(np.concatenate([2.0 * a, extra[:, :1]], axis=1)[None], (n_k, n_l, n_b + 1, 4))
        p, i, j = engine.dtw(x, y, cost="dot", band=band).pairs()
        take, bone = (p % n_k, p // n_k) if per_bone else (p, None)
        vals = takes[take, j] if bone is None else takes[take, j, bone][:, None]  # (n, B or 1, 4)
        rows = i if bone is None else bone * n_l + i
        size = n_l if bone is None else n_b * n_l
        counts = np.bincount(rows, minlength=size)
        mean = scatter_sum(rows, vals.reshape(len(rows), -1), size) / counts[:, None]
        a = mean.reshape(n_l, n_b, 4) if bone is None else mean.reshape(n_b, n_l, 4).transpose(1, 0, 2)
    norms = np.linalg.norm(a, axis=-1, keepdims=True)
    start = np.asarray(average, dtype=np.float64)
    out = np.where(norms > 0, a / np.where(norms > 0, norms, 1.0), start)
    return out, int(rounds) * n_k * n_b * n_l * n_t
