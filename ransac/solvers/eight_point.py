"""Normalised eight-point solvers: essential matrix (normalised coordinates) and fundamental matrix (pixels).

Epipolar convention x2^T M x1 = 0. Points are Hartley-normalised inside (centroid to the origin, mean
distance sqrt(2)), the linear system is solved, the result is de-normalised and then projected: onto the
essential manifold (singular values (1, 1, 0)) for E, onto rank 2 for F. Every returned matrix has unit
Frobenius norm (so an essential matrix has singular values (1/sqrt2, 1/sqrt2, 0)); its sign is arbitrary.
"""
from __future__ import annotations

import numba as nb
import numpy as np

from ransac._checks import as_points, check_same_length

__all__ = [
    "eight_point",
    "eight_point_batch",
    "eight_point_fundamental",
    "eight_point_fundamental_batch",
]

# relative size of the 2nd-smallest eigenvalue of A^T A below which the null space is not unique (degenerate)
_DEGENERATE_EIG = 1e-14
# up to this many rows the linear system is solved by SVD (accurate), above by eigh of A^T A (fast)
_SVD_ROWS = 64
# relative pivot size below which the minimal (8x9) system is rank deficient
_DEGENERATE_PIVOT = 1e-10


# ----------------------------------------------------------------------------------------------------------
# non-minimal (weighted) least squares, numpy
# ----------------------------------------------------------------------------------------------------------
def _hartley(x: np.ndarray, w: np.ndarray | None = None) -> np.ndarray:
    """3x3 similarity T moving the (weighted) centroid to the origin and the mean distance to sqrt(2)."""
    if w is None:
        c = x.mean(axis=0)
        d = np.sqrt(((x - c) ** 2).sum(axis=1)).mean()
    else:
        c = w @ x / w.sum()
        d = w @ np.sqrt(((x - c) ** 2).sum(axis=1)) / w.sum()
    s = np.sqrt(2.0) / d if d > 0 else 1.0
    return np.array([[s, 0.0, -s * c[0]], [0.0, s, -s * c[1]], [0.0, 0.0, 1.0]])


def _linear_epipolar(x1, x2, weights):
    """Least-squares M (3x3, de-normalised, not projected) minimising sum w (x2^T M x1)^2, or None."""
    n = len(x1)
    if weights is not None:
        try:
            w = np.asarray(weights, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            raise ValueError("weights must be a numeric (N,) array") from None
        if w.shape != (n,):
            raise ValueError(f"weights must have shape ({n},), got {np.shape(weights)}")
        if not np.isfinite(w).all() or (w < 0).any():
            raise ValueError("weights must be finite and >= 0")
        keep = w > 0
        if keep.sum() < 8:
            return None
        x1, x2, w = x1[keep], x2[keep], w[keep]
    else:
        w = None
    # weighted normalisation: integer weights then give exactly the fit to repeated rows
    T1 = _hartley(x1, w)
    T2 = _hartley(x2, w)
    p1 = x1 * T1[0, 0] + T1[:2, 2]
    p2 = x2 * T2[0, 0] + T2[:2, 2]
    A = np.empty((len(p1), 9))
    A[:, 0] = p2[:, 0] * p1[:, 0]
    A[:, 1] = p2[:, 0] * p1[:, 1]
    A[:, 2] = p2[:, 0]
    A[:, 3] = p2[:, 1] * p1[:, 0]
    A[:, 4] = p2[:, 1] * p1[:, 1]
    A[:, 5] = p2[:, 1]
    A[:, 6] = p1[:, 0]
    A[:, 7] = p1[:, 1]
    A[:, 8] = 1.0
    if len(A) <= _SVD_ROWS:
        # few rows: SVD of the (weighted) system itself, no squaring of its condition number
        Aw = A if w is None else A * np.sqrt(w)[:, None]
        if len(Aw) < 9:
            Aw = np.vstack([Aw, np.zeros((9 - len(Aw), 9))])
        _, sv, Vt = np.linalg.svd(Aw)
        if not np.isfinite(sv).all() or sv[0] <= 0 or sv[7] < np.sqrt(_DEGENERATE_EIG) * sv[0]:
            return None
        Mn = Vt[8].reshape(3, 3)
    else:
        AtA = A.T @ (A if w is None else A * w[:, None])
        evals, evecs = np.linalg.eigh(AtA)
        if not np.isfinite(evals).all() or evals[-1] <= 0 or evals[1] < _DEGENERATE_EIG * evals[-1]:
            return None
        Mn = evecs[:, 0].reshape(3, 3)
    return T2.T @ Mn @ T1


def _check_pair(x1, x2, min_rows):
    x1 = as_points(x1, "x1", 2, min_rows=min_rows)
    x2 = as_points(x2, "x2", 2, min_rows=min_rows)
    check_same_length(x1, x2, "x1", "x2")
    return x1, x2


def _project_essential(M):
    U, s, Vt = np.linalg.svd(M)
    if not np.isfinite(s).all() or s[1] <= 0:
        return None
    E = U @ np.diag([1.0, 1.0, 0.0]) @ Vt
    return E / np.sqrt(2.0)


def eight_point(x1, x2, weights=None) -> np.ndarray | None:
    """Essential matrix from N >= 8 NORMALISED correspondences (weighted linear least squares).

    Minimises sum_i w_i (x2_i^T E x1_i)^2 over the Hartley-normalised system, then projects onto the
    essential manifold. ``weights`` (N,) >= 0 (IRLS). Returns E (3, 3), unit Frobenius norm, or None when
    the points are degenerate (fewer than 8 with positive weight, or a non-unique null space).
    """
    x1, x2 = _check_pair(x1, x2, 8)
    M = _linear_epipolar(x1, x2, weights)
    return None if M is None else _project_essential(M)


def eight_point_fundamental(x1, x2, weights=None) -> np.ndarray | None:
    """Fundamental matrix from N >= 8 PIXEL correspondences: Hartley-normalised eight-point, rank 2 enforced.

    Returns F (3, 3) with x2^T F x1 = 0, unit Frobenius norm, or None when degenerate.
    """
    x1, x2 = _check_pair(x1, x2, 8)
    M = _linear_epipolar(x1, x2, weights)
    if M is None:
        return None
    U, s, Vt = np.linalg.svd(M)
    if not np.isfinite(s).all() or s[1] <= 0:
        return None
    F = U @ np.diag([s[0], s[1], 0.0]) @ Vt
    return F / np.linalg.norm(F)


# ----------------------------------------------------------------------------------------------------------
# batched minimal solver, numba
# ----------------------------------------------------------------------------------------------------------
@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _nullspace_gj(A, tol):
    """Null space of an (r, c) matrix (r < c, full row rank expected) by Gauss-Jordan with full pivoting.

    Returns (basis (c - r, c), ok); ok is False when a pivot falls below tol * |first pivot| (rank < r).
    A is overwritten.
    """
    r, c = A.shape
    perm = np.arange(c)
    basis = np.zeros((c - r, c))
    first = 0.0
    for k in range(r):
        bi = k
        bj = k
        bv = 0.0
        for i in range(k, r):
            for j in range(k, c):
                v = abs(A[i, j])
                if v > bv:
                    bv = v
                    bi = i
                    bj = j
        if k == 0:
            first = bv
            if first == 0.0 or not np.isfinite(first):
                return basis, False
        elif bv <= tol * first:
            return basis, False
        if bi != k:
            for j in range(c):
                tmp = A[k, j]
                A[k, j] = A[bi, j]
                A[bi, j] = tmp
        if bj != k:
            for i in range(r):
                tmp = A[i, k]
                A[i, k] = A[i, bj]
                A[i, bj] = tmp
            tp = perm[k]
            perm[k] = perm[bj]
            perm[bj] = tp
        p = A[k, k]
        for i in range(r):
            if i != k:
                fct = A[i, k] / p
                if fct != 0.0:
                    for j in range(k, c):
                        A[i, j] -= fct * A[k, j]
    for f in range(r, c):
        b = basis[f - r]
        b[perm[f]] = 1.0
        for k in range(r):
            b[perm[k]] = -A[k, f] / A[k, k]
        nrm = 0.0
        for j in range(c):
            nrm += b[j] * b[j]
        nrm = np.sqrt(nrm)
        for j in range(c):
            b[j] /= nrm
    return basis, True


@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _hartley_sample(x, idx, out):
    """Hartley-normalise the rows x[idx] into out (k, 2); returns (s, cx, cy) of T = [[s,0,-s cx],[0,s,-s cy],[0,0,1]]."""
    k = idx.shape[0]
    cx = 0.0
    cy = 0.0
    for i in range(k):
        cx += x[idx[i], 0]
        cy += x[idx[i], 1]
    cx /= k
    cy /= k
    d = 0.0
    for i in range(k):
        dx = x[idx[i], 0] - cx
        dy = x[idx[i], 1] - cy
        d += np.sqrt(dx * dx + dy * dy)
    d /= k
    s = np.sqrt(2.0) / d if d > 0.0 else 1.0
    for i in range(k):
        out[i, 0] = s * (x[idx[i], 0] - cx)
        out[i, 1] = s * (x[idx[i], 1] - cy)
    return s, cx, cy


@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _epipolar_rows(p1, p2, A):
    for i in range(p1.shape[0]):
        u1 = p1[i, 0]
        v1 = p1[i, 1]
        u2 = p2[i, 0]
        v2 = p2[i, 1]
        A[i, 0] = u2 * u1
        A[i, 1] = u2 * v1
        A[i, 2] = u2
        A[i, 3] = v2 * u1
        A[i, 4] = v2 * v1
        A[i, 5] = v2
        A[i, 6] = u1
        A[i, 7] = v1
        A[i, 8] = 1.0


@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _denormalise(Mn, s1, c1x, c1y, s2, c2x, c2y):
    """T2^T Mn T1 for the Hartley similarities T = [[s,0,-s cx],[0,s,-s cy],[0,0,1]]."""
    # (Mn T1): columns 0, 1 scaled by s1; column 2 = Mn[:, 2] - s1 (cx Mn[:, 0] + cy Mn[:, 1])
    A = np.empty((3, 3))
    for i in range(3):
        A[i, 0] = s1 * Mn[i, 0]
        A[i, 1] = s1 * Mn[i, 1]
        A[i, 2] = Mn[i, 2] - s1 * (c1x * Mn[i, 0] + c1y * Mn[i, 1])
    # T2^T A: rows 0, 1 scaled by s2; row 2 = A[2] - s2 (cx A[0] + cy A[1])
    out = np.empty((3, 3))
    for j in range(3):
        out[0, j] = s2 * A[0, j]
        out[1, j] = s2 * A[1, j]
        out[2, j] = A[2, j] - s2 * (c2x * A[0, j] + c2y * A[1, j])
    return out


@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _sym3_eig(A):
    """Eigen-decomposition of a symmetric 3x3 matrix by cyclic Jacobi rotations (no LAPACK call).

    Returns (w (3,), V (3, 3)) with w descending and V[:, k] the unit eigenvector of w[k].
    """
    a = A.copy()
    V = np.zeros((3, 3))
    for k in range(3):
        V[k, k] = 1.0
    for _ in range(30):
        off = a[0, 1] * a[0, 1] + a[0, 2] * a[0, 2] + a[1, 2] * a[1, 2]
        diag = a[0, 0] * a[0, 0] + a[1, 1] * a[1, 1] + a[2, 2] * a[2, 2]
        if off <= 1e-36 * diag or off == 0.0:
            break
        for p, q in ((0, 1), (0, 2), (1, 2)):
            apq = a[p, q]
            if apq == 0.0:
                continue
            theta = (a[q, q] - a[p, p]) / (2.0 * apq)
            t = (1.0 if theta >= 0.0 else -1.0) / (abs(theta) + np.sqrt(theta * theta + 1.0))
            c = 1.0 / np.sqrt(t * t + 1.0)
            sn = t * c
            for k in range(3):  # a <- a J (columns p, q)
                akp = a[k, p]
                akq = a[k, q]
                a[k, p] = c * akp - sn * akq
                a[k, q] = sn * akp + c * akq
            for k in range(3):  # a <- J^T a (rows p, q)
                apk = a[p, k]
                aqk = a[q, k]
                a[p, k] = c * apk - sn * aqk
                a[q, k] = sn * apk + c * aqk
            for k in range(3):
                vkp = V[k, p]
                vkq = V[k, q]
                V[k, p] = c * vkp - sn * vkq
                V[k, q] = sn * vkp + c * vkq
    # order = np.argsort(-w), spelled out (numba's sort compiles slowly): its insertion sort for short arrays,
    # stable, NaN last
    neg = np.empty(3)
    order = np.empty(3, dtype=np.int64)
    for k in range(3):
        neg[k] = -a[k, k]
        order[k] = k
    for i in range(1, 3):
        r = order[i]
        v = neg[r]
        j = i
        while j > 0 and _lt_nan_last(v, neg[order[j - 1]]):
            order[j] = order[j - 1]
            j -= 1
        order[j] = r
    w = np.empty(3)
    Vs = np.empty((3, 3))
    for k in range(3):
        w[k] = a[order[k], order[k]]
        for i in range(3):
            Vs[i, k] = V[i, order[k]]
    return w, Vs


@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _lt_nan_last(a, b):
    """numba's (and NumPy's) sort order of floats: a < b, NaN after everything."""
    return a < b or (np.isnan(b) and not np.isnan(a))


@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _mv(M, V, k):
    """M @ V[:, k] for 3x3 arrays (no BLAS call)."""
    out = np.empty(3)
    for i in range(3):
        out[i] = M[i, 0] * V[0, k] + M[i, 1] * V[1, k] + M[i, 2] * V[2, k]
    return out


@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _project3(M, essential, out):
    """Write into out the projection of M onto the essential manifold (singular values (1, 1, 0)/sqrt2) or,
    if not essential, onto rank 2 (unit Frobenius norm). Uses the eigenvectors of M^T M; False if rank < 2.
    """
    MtM = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            MtM[i, j] = M[0, i] * M[0, j] + M[1, i] * M[1, j] + M[2, i] * M[2, j]
    w, V = _sym3_eig(MtM)
    if not (w[0] > 0.0) or not np.isfinite(w[0]) or not (w[1] > 1e-24 * w[0]):
        return False
    if essential:
        # u_k = M v_k / s_k (k = 0, 1), Gram-Schmidt for safety; E = (u0 v0^T + u1 v1^T) / sqrt(2)
        u0 = _mv(M, V, np.int64(0))
        u0 /= np.sqrt(np.dot(u0, u0))
        u1 = _mv(M, V, np.int64(1))
        u1 -= np.dot(u0, u1) * u0
        nu = np.sqrt(np.dot(u1, u1))
        if not (nu > 0.0):
            return False
        u1 /= nu
        r = 1.0 / np.sqrt(2.0)
        for i in range(3):
            for j in range(3):
                out[i, j] = r * (u0[i] * V[j, 0] + u1[i] * V[j, 1])
    else:
        # F = M (I - v2 v2^T): drops the smallest singular value exactly
        v2 = V[:, 2].copy()
        Mv = _mv(M, V, np.int64(2))
        nrm = 0.0
        for i in range(3):
            for j in range(3):
                out[i, j] = M[i, j] - Mv[i] * v2[j]
                nrm += out[i, j] * out[i, j]
        nrm = 1.0 / np.sqrt(nrm)
        for i in range(3):
            for j in range(3):
                out[i, j] *= nrm
    return True


@nb.njit(cache=True, nogil=True)
def _eight_point_batch_kernel(x1, x2, samples, essential):
    B = samples.shape[0]
    out = np.empty((B, 3, 3))
    owner = np.empty(B, dtype=np.int64)
    p1 = np.empty((8, 2))
    p2 = np.empty((8, 2))
    A = np.empty((8, 9))
    m = 0
    for b in range(B):
        idx = samples[b]
        s1, c1x, c1y = _hartley_sample(x1, idx, p1)
        s2, c2x, c2y = _hartley_sample(x2, idx, p2)
        _epipolar_rows(p1, p2, A)
        basis, ok = _nullspace_gj(A, _DEGENERATE_PIVOT)
        if not ok:
            continue
        M = _denormalise(basis[0].reshape(3, 3), s1, c1x, c1y, s2, c2x, c2y)
        if not _project3(M, essential, out[m]):
            continue
        owner[m] = b
        m += 1
    return out[:m].copy(), owner[:m].copy()


def _check_batch(x1, x2, samples, k):
    x1 = as_points(x1, "x1", 2)
    x2 = as_points(x2, "x2", 2)
    check_same_length(x1, x2, "x1", "x2")
    s = np.asarray(samples)
    if s.ndim != 2 or s.shape[1] != k or (s.size and not np.issubdtype(s.dtype, np.integer)):
        raise ValueError(f"samples must be an integer array of shape (B, {k}), got {s.dtype} {s.shape}")
    s = np.ascontiguousarray(s, dtype=np.int64)
    if s.size and (s.min() < 0 or s.max() >= len(x1)):
        raise ValueError(f"samples contain indices outside [0, {len(x1)})")
    return x1, x2, s


def eight_point_batch(x1, x2, samples) -> tuple[np.ndarray, np.ndarray]:
    """Minimal eight-point essential matrices for a batch of samples of NORMALISED correspondences.

    ``samples`` (B, 8) int rows into x1/x2 (N, 2). Returns (Es (M, 3, 3), owner (M,)), M <= B: one E per
    non-degenerate sample, on the essential manifold, unit Frobenius norm.
    """
    x1, x2, s = _check_batch(x1, x2, samples, 8)
    return _eight_point_batch_kernel(x1, x2, s, True)


def eight_point_fundamental_batch(x1, x2, samples) -> tuple[np.ndarray, np.ndarray]:
    """Minimal eight-point fundamental matrices (rank 2, unit norm) for samples (B, 8) of PIXEL correspondences."""
    x1, x2, s = _check_batch(x1, x2, samples, 8)
    return _eight_point_batch_kernel(x1, x2, s, False)
