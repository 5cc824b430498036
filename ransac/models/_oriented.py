"""The oriented epipolar constraint for the fundamental matrix (numba kernels of :mod:`ransac.models.fundamental`).

A correspondence (x1, x2) of a point in front of both cameras satisfies more than x2^T F x1 = 0: the epipolar
line F^T x2 in image 1 and the line e1 x x1 through the epipole e1 (F e1 = 0) and x1 are the same line *with
the same orientation up to one sign common to all points* (Chum, Werner, Matas, "Epipolar geometry estimation
via RANSAC benefits from the oriented epipolar constraint", ICPR 2004; OpenCV's USAC checks it on every
minimal sample). The sign of s = (F^T x2) . (e1 x x1) therefore splits the correspondences into two sides; a
side flip of F (F -> -F) flips every s, so only the partition matters. A mismatch can lie within the Sampson
threshold of its epipolar line and still be on the wrong side: no 3-D point in front of both cameras explains it.

Near an epipole the side is noise (a point within its noise of e1 in image 1, or of e2 in image 2, can fall on
either side), so points within ``radius`` pixels of an epipole count on both sides.

Here a model's side is the one with the lower MSAC cost (each side counting the other's points as outliers);
the residual of a correspondence on the other side is +inf. Kernels take (x1, x2) (N, 2) pixel arrays.
"""
from __future__ import annotations

import numba as nb
import numpy as np

_FASTMATH = {"reassoc", "contract", "arcp", "nsz"}


@nb.njit(cache=True, nogil=True)
def epipoles(F):
    """(e1, e2) homogeneous, unnormalised: F e1 = 0 and e2^T F = 0, each the largest cross product of two rows
    (e1) / columns (e2) of the rank-2 F."""
    e1 = np.zeros(3)
    e2 = np.zeros(3)
    b1 = -1.0
    b2 = -1.0
    for k in range(3):
        a = 0 if k < 2 else 1
        b = 1 if k == 0 else 2
        c0 = F[a, 1] * F[b, 2] - F[a, 2] * F[b, 1]
        c1 = F[a, 2] * F[b, 0] - F[a, 0] * F[b, 2]
        c2 = F[a, 0] * F[b, 1] - F[a, 1] * F[b, 0]
        n = c0 * c0 + c1 * c1 + c2 * c2
        if n > b1:
            b1 = n
            e1[0], e1[1], e1[2] = c0, c1, c2
        d0 = F[1, a] * F[2, b] - F[2, a] * F[1, b]
        d1 = F[2, a] * F[0, b] - F[0, a] * F[2, b]
        d2 = F[0, a] * F[1, b] - F[1, a] * F[0, b]
        n = d0 * d0 + d1 * d1 + d2 * d2
        if n > b2:
            b2 = n
            e2[0], e2[1], e2[2] = d0, d1, d2
    return e1, e2


@nb.njit(cache=True, nogil=True, inline="always")
def _constants(F, R2):
    """Per F: its nine entries, the epipoles (g: e1, h: e2) and the squared epipole bands (q1, q2)."""
    e1, e2 = epipoles(F)
    return (F[0, 0], F[0, 1], F[0, 2], F[1, 0], F[1, 1], F[1, 2], F[2, 0], F[2, 1], F[2, 2],
            e1[0], e1[1], e1[2], e2[0], e2[1], e2[2], R2 * e1[2] * e1[2], R2 * e2[2] * e2[2])


@nb.njit(cache=True, nogil=True, inline="always")
def _row(fc, x, y, xp, yp):
    """(e, den, s, near) of the correspondence (x, y) -> (xp, yp) under :func:`_constants` ``fc``: the epipolar
    error e = x2^T F x1 and Sampson denominator (r^2 = e^2 / den), the side s = (F^T x2) . (e1 x x1), and
    whether it lies within the band of an epipole."""
    f0, f1, f2, f3, f4, f5, f6, f7, f8, g0, g1, g2, h0, h1, h2, q1, q2 = fc
    a0 = f0 * x + f1 * y + f2
    a1 = f3 * x + f4 * y + f5
    a2 = f6 * x + f7 * y + f8
    b0 = f0 * xp + f3 * yp + f6
    b1 = f1 * xp + f4 * yp + f7
    b2 = f2 * xp + f5 * yp + f8
    e = xp * a0 + yp * a1 + a2
    den = a0 * a0 + a1 * a1 + b0 * b0 + b1 * b1
    m0 = g1 - g2 * y  # e1 x x1 (its first two entries are also e1 - e1z x1, rotated)
    m1 = g2 * x - g0
    m2 = g0 * y - g1 * x
    s = b0 * m0 + b1 * m1 + b2 * m2
    dx = h0 - h2 * xp
    dy = h1 - h2 * yp
    return e, den, s, (m0 * m0 + m1 * m1 <= q1) | (dx * dx + dy * dy <= q2)


@nb.njit(cache=True, nogil=True, fastmath=_FASTMATH)
def _sides(F, u1, v1, u2, v2, R2, r2_out, side_out):
    """Sampson r^2 (inf where the denominator vanishes) and side (+1, -1; 0 = near an epipole, either side) of
    every point under F, into r2_out / side_out (branch-free loop)."""
    fc = _constants(F, R2)
    for i in range(u1.shape[0]):
        e, den, s, near = _row(fc, u1[i], v1[i], u2[i], v2[i])
        r2_out[i] = e * e / den if den > 0.0 else np.inf
        side_out[i] = 0 if near else (1 if s > 0.0 else (-1 if s < 0.0 else 0))


@nb.njit(cache=True, nogil=True, fastmath=_FASTMATH)
def _score_one(F, u1, v1, u2, v2, t2, R2):
    """(cost, count) of both sides of one F: MSAC sums and inlier counts (one branch-free pass: SIMD)."""
    fc = _constants(F, R2)
    cp = 0.0
    cn = 0.0
    kp = 0.0
    kn = 0.0
    for i in range(u1.shape[0]):
        e, den, s, near = _row(fc, u1[i], v1[i], u2[i], v2[i])
        r2 = e * e / max(den, 1e-300)
        inl = (r2 < t2) & (den > 0.0)
        c = r2 if inl else t2
        ok = inl & ~near
        cp += t2 if ok & (s < 0.0) else c
        cn += t2 if ok & (s > 0.0) else c
        kp += 1.0 if inl & (near | (s >= 0.0)) else 0.0
        kn += 1.0 if inl & (near | (s <= 0.0)) else 0.0
    return cp, cn, int(kp), int(kn)


@nb.njit(cache=True, nogil=True)
def oriented_score_kernel(Fs, x1, x2, threshold, msac, radius):
    """(cost (M,), inlier count (M,)) of each F over the points with the oriented constraint: the MSAC cost
    sum(min(r^2, t^2)) of the better side (lower cost), a point of the other side costing t^2 (``msac=False``:
    cost = -count of inliers on that same side). Inlier: r < threshold and not on the other side."""
    M = Fs.shape[0]
    u1 = np.ascontiguousarray(x1[:, 0])
    v1 = np.ascontiguousarray(x1[:, 1])
    u2 = np.ascontiguousarray(x2[:, 0])
    v2 = np.ascontiguousarray(x2[:, 1])
    t2 = threshold * threshold
    R2 = radius * radius
    cost = np.empty(M)
    ninl = np.empty(M, dtype=np.int64)
    for m in range(M):
        cp, cn, kp, kn = _score_one(Fs[m], u1, v1, u2, v2, t2, R2)
        if msac:
            if cp <= cn:
                cost[m], ninl[m] = cp, kp
            else:
                cost[m], ninl[m] = cn, kn
        else:  # the count of the side of lower MSAC cost, the side the mask and the residuals use
            k = kp if cp <= cn else kn
            cost[m], ninl[m] = -float(k), k
    return cost, ninl


@nb.njit(cache=True, nogil=True)
def oriented_residuals_kernel(Fs, x1, x2, threshold, radius):
    """Sampson distances (M, N) of each F, +inf for the points on the other side than the F's (the side of
    lower MSAC cost at ``threshold``; points within ``radius`` px of an epipole are on both sides)."""
    M = Fs.shape[0]
    N = x1.shape[0]
    u1 = np.ascontiguousarray(x1[:, 0])
    v1 = np.ascontiguousarray(x1[:, 1])
    u2 = np.ascontiguousarray(x2[:, 0])
    v2 = np.ascontiguousarray(x2[:, 1])
    t2 = threshold * threshold
    R2 = radius * radius
    r2 = np.empty(N)
    side = np.empty(N, dtype=np.int8)
    out = np.empty((M, N))
    for m in range(M):
        _sides(Fs[m], u1, v1, u2, v2, R2, r2, side)
        cp = 0.0
        cn = 0.0
        for i in range(N):
            c = r2[i] if r2[i] < t2 else t2
            cp += c if side[i] >= 0 else t2
            cn += c if side[i] <= 0 else t2
        bad = -1 if cp <= cn else 1
        for i in range(N):
            out[m, i] = np.inf if side[i] == bad else np.sqrt(r2[i])
    return out


@nb.njit(cache=True, nogil=True)
def oriented_sample_mask(x1, x2, samples, Fs, owner, radius):
    """(M,) bool: F of sample ``owner[m]`` puts all of that sample's points on one side (those within
    ``radius`` px of an epipole excepted) -- a sample's F that splits them cannot be the true one."""
    M = Fs.shape[0]
    keep = np.ones(M, dtype=np.bool_)
    s = samples.shape[1]
    u1 = np.empty(s)
    v1 = np.empty(s)
    u2 = np.empty(s)
    v2 = np.empty(s)
    r2 = np.empty(s)
    side = np.empty(s, dtype=np.int8)
    for m in range(M):
        idx = samples[owner[m]]
        for j in range(s):
            u1[j], v1[j] = x1[idx[j], 0], x1[idx[j], 1]
            u2[j], v2[j] = x2[idx[j], 0], x2[idx[j], 1]
        _sides(Fs[m], u1, v1, u2, v2, radius * radius, r2, side)
        pos = False
        neg = False
        for j in range(s):
            pos |= side[j] > 0
            neg |= side[j] < 0
        keep[m] = not (pos and neg)
    return keep
