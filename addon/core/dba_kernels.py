"""Compiled DBA update (numba): the next average straight from the warping paths.

Imported by :mod:`dtw_backends` only when the numba backend runs; the numpy update in :mod:`dba`
is the reference. One thread per bone sums ``w q q^T`` (10 entries) per average frame in the
numpy update's order (path steps from the end, then takes), so both give the same matrices; a
cyclic Jacobi solver gives the dominant eigenvector, with the signs of
:func:`markley.average_from_matrices`.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .dtw_kernels import _OPTS

JACOBI_SWEEPS = 30  # a 4 x 4 cyclic Jacobi converges in 4-6 sweeps


@njit(**_OPTS)
def _dominant(m, v, out):
    """The unit eigenvector of the largest eigenvalue of the symmetric ``m`` (4 x 4, destroyed)
    into ``out`` (4,); ``v`` (4 x 4) is work space."""
    for a in range(4):
        for c in range(4):
            v[a, c] = 1.0 if a == c else 0.0
    scale = 0.0
    for a in range(4):
        for c in range(4):
            scale += m[a, c] * m[a, c]
    for _ in range(JACOBI_SWEEPS):
        off = 0.0
        for a in range(3):
            for c in range(a + 1, 4):
                off += m[a, c] * m[a, c]
        if off <= 1e-34 * scale:
            break
        for p in range(3):
            for q in range(p + 1, 4):
                apq = m[p, q]
                if apq == 0.0:
                    continue
                theta = (m[q, q] - m[p, p]) / (2.0 * apq)
                t = 1.0 / (abs(theta) + np.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    t = -t
                c = 1.0 / np.sqrt(t * t + 1.0)
                s = t * c
                for k in range(4):
                    mkp = m[k, p]
                    mkq = m[k, q]
                    m[k, p] = c * mkp - s * mkq
                    m[k, q] = s * mkp + c * mkq
                for k in range(4):
                    mpk = m[p, k]
                    mqk = m[q, k]
                    m[p, k] = c * mpk - s * mqk
                    m[q, k] = s * mpk + c * mqk
                m[p, q] = 0.0
                m[q, p] = 0.0
                for k in range(4):
                    vkp = v[k, p]
                    vkq = v[k, q]
                    v[k, p] = c * vkp - s * vkq
                    v[k, q] = s * vkp + c * vkq
    best = 0
    for a in range(1, 4):
        if m[a, a] > m[best, best]:
            best = a
    norm = 0.0
    for a in range(4):
        norm += v[a, best] * v[a, best]
    norm = np.sqrt(norm)
    for a in range(4):
        out[a] = v[a, best] / norm


@njit(**_OPTS)
def _signed(e, ref, use_ref):
    """``e`` with ``w > 0`` (the first significant component decides), then agreeing with
    ``ref`` when ``use_ref`` and their dot product is negative."""
    lead = 0.0
    for a in range(4):
        if abs(e[a]) > 1e-12:
            lead = e[a]
            break
    if lead < 0.0:
        for a in range(4):
            e[a] = -e[a]
    if use_ref:
        d = e[0] * ref[0] + e[1] * ref[1] + e[2] * ref[2] + e[3] * ref[3]
        if d < 0.0:
            for a in range(4):
                e[a] = -e[a]


@njit(parallel=True, **_OPTS)
def update_kernel(takes, path_i, path_j, path_valid, n_l, per_bone, per_take, reference, use_ref, out):
    """The next average ``out (L, B, 4)`` of ``takes (K, T, B, 4)`` along the paths ``(S, P)`` of
    :class:`dtw.DTWResult`: problem ``p = b * K + k`` when ``per_bone``, else ``p = k``.
    ``per_take``: a pair weighs one over its take's frames aligned to its average frame.
    ``reference (L, B, 4)``: the signs to agree with when ``use_ref``."""
    n_k = takes.shape[0]
    n_b = takes.shape[2]
    n_s = path_i.shape[0]
    for b in prange(n_b):
        acc = np.zeros((n_l, 10))
        cnt = np.zeros((n_k, n_l))
        if per_take:
            for k in range(n_k):
                p = b * n_k + k if per_bone else k
                for s in range(n_s):
                    if path_valid[s, p]:
                        cnt[k, path_i[s, p]] += 1.0
        for s in range(n_s):
            for k in range(n_k):
                p = b * n_k + k if per_bone else k
                if not path_valid[s, p]:
                    continue
                i = path_i[s, p]
                j = path_j[s, p]
                q0 = takes[k, j, b, 0]
                q1 = takes[k, j, b, 1]
                q2 = takes[k, j, b, 2]
                q3 = takes[k, j, b, 3]
                a = acc[i]
                w = 1.0 / cnt[k, i] if per_take else 1.0  # (q q) * 1.0 is exactly q q
                a[0] += (q0 * q0) * w
                a[1] += (q0 * q1) * w
                a[2] += (q0 * q2) * w
                a[3] += (q0 * q3) * w
                a[4] += (q1 * q1) * w
                a[5] += (q1 * q2) * w
                a[6] += (q1 * q3) * w
                a[7] += (q2 * q2) * w
                a[8] += (q2 * q3) * w
                a[9] += (q3 * q3) * w
        m = np.empty((4, 4))
        v = np.empty((4, 4))
        e = np.empty(4)
        for i in range(n_l):
            _unpack(acc[i], m)
            _dominant(m, v, e)
            _signed(e, reference[i, b], use_ref)
            for c in range(4):
                out[i, b, c] = e[c]


@njit(**_OPTS)
def _unpack(a, m):
    """The symmetric 4 x 4 matrix of its 10 upper entries (row by row)."""
    n = 0
    for r in range(4):
        for c in range(r, 4):
            m[r, c] = a[n]
            m[c, r] = a[n]
            n += 1
