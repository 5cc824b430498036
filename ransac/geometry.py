"""Epipolar geometry of two views: Sampson distance, triangulation, essential-matrix decomposition, cheirality.

Conventions: relative pose X2 = R @ X1 + t (camera 2 from camera 1); E = [t]x R, so x2^T E x1 = 0 for
homogeneous image points x1 (view 1) and x2 (view 2); F = K2^-T E K1^-1. "Normalised" coordinates are
K^-1 applied to pixels (z = 1 dropped). All arrays are float64.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from ransac._checks import as_points, check_positive, check_same_length
from ransac.solvers.dlt import _adj3

__all__ = [
    "skew",
    "essential_from_pose",
    "fundamental_from_essential",
    "sampson_distance",
    "sampson_score",
    "sampson_score_kernel",
    "triangulate",
    "decompose_essential",
    "choose_pose",
]


def skew(v) -> np.ndarray:
    """The 3x3 cross-product matrix [v]x, so that skew(v) @ w == np.cross(v, w)."""
    v = np.asarray(v, dtype=np.float64)
    if v.shape != (3,):
        raise ValueError(f"v must be a 3-vector, got shape {v.shape}")
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def essential_from_pose(R, t) -> np.ndarray:
    """E = [t]x R for the relative pose X2 = R @ X1 + t (not normalised: |E|_F = sqrt(2) |t|)."""
    R = _as_matrix(R, "R")
    t = np.asarray(t, dtype=np.float64)
    if t.shape != (3,) or not np.isfinite(t).all():
        raise ValueError(f"t must be a finite 3-vector, got shape {t.shape}")
    return skew(t) @ R


def fundamental_from_essential(E, K1, K2=None) -> np.ndarray:
    """F = K2^-T E K1^-1 (pixel-coordinate epipolar constraint x2_px^T F x1_px = 0); K2 defaults to K1."""
    from ransac._checks import check_camera_matrix

    E = _as_matrix(E, "E")
    K1 = check_camera_matrix(K1, "K1")
    K2 = K1 if K2 is None else check_camera_matrix(K2, "K2")
    return np.linalg.inv(K2).T @ E @ np.linalg.inv(K1)


def _as_matrix(M, name: str) -> np.ndarray:
    try:
        M = np.asarray(M, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a numeric 3x3 matrix") from None
    if M.shape != (3, 3):
        raise ValueError(f"{name} must be a 3x3 matrix, got shape {M.shape}")
    if not np.isfinite(M).all():
        raise ValueError(f"{name} contains NaN or inf")
    return M


def _as_matrices(F, name: str) -> tuple[np.ndarray, bool]:
    """F as a C-contiguous (M, 3, 3) float64 stack, plus whether a single (3, 3) matrix was given."""
    try:
        F = np.asarray(F, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a numeric (3, 3) or (M, 3, 3) array") from None
    shape = F.shape
    single = F.ndim == 2
    if single:
        F = F[None]
    if F.ndim != 3 or F.shape[1:] != (3, 3):
        raise ValueError(f"{name} must have shape (3, 3) or (M, 3, 3), got {shape}")
    if not np.isfinite(F).all():
        raise ValueError(f"{name} contains NaN or inf")
    return np.ascontiguousarray(F), single


# ----------------------------------------------------------------------------------------------------------
# Sampson distance
# ----------------------------------------------------------------------------------------------------------
def sampson_distance(F, x1, x2) -> np.ndarray:
    """First-order geometric (Sampson) distance of correspondences to epipolar geometries.

    ``F`` is one (3, 3) matrix or a stack (M, 3, 3) (fundamental in pixels, or essential with normalised
    points); ``x1``, ``x2`` are (N, 2) points of views 1 and 2 with x2^T F x1 = 0 for a perfect match.
    Returns sqrt((x2^T F x1)^2 / ((F x1)_0^2 + (F x1)_1^2 + (F^T x2)_0^2 + (F^T x2)_1^2)) in the units of
    the points, shape (N,) for one matrix or (M, N) for a stack. A point where the denominator vanishes
    (it lies on both epipoles) gets +inf.
    """
    Fs, single = _as_matrices(F, "F")
    x1 = as_points(x1, "x1", 2)
    x2 = as_points(x2, "x2", 2)
    check_same_length(x1, x2, "x1", "x2")
    h1 = np.concatenate([x1, np.ones((len(x1), 1))], axis=1)
    h2 = np.concatenate([x2, np.ones((len(x2), 1))], axis=1)
    Fx1 = np.matmul(h1[None], Fs.transpose(0, 2, 1))  # (M, N, 3): rows F @ x1
    Ftx2 = np.matmul(h2[None], Fs)  # (M, N, 3): rows F^T @ x2
    e = np.einsum("mni,ni->mn", Fx1, h2)
    den = Fx1[..., 0] ** 2 + Fx1[..., 1] ** 2 + Ftx2[..., 0] ** 2 + Ftx2[..., 1] ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.where(den > 0.0, np.abs(e) / np.sqrt(np.where(den > 0.0, den, 1.0)), np.inf)
    return d[0] if single else d


@nb.njit(cache=True, nogil=True, fastmath={"reassoc", "contract", "arcp", "nsz"}, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _score_one(f0, f1, f2, f3, f4, f5, f6, f7, f8, u1, v1, u2, v2, t2):
    """MSAC sum and inlier count of one model over structure-of-arrays points (branch-free: SIMD)."""
    acc = 0.0
    cnt = 0
    for i in range(u1.shape[0]):
        a0 = f0 * u1[i] + f1 * v1[i] + f2
        a1 = f3 * u1[i] + f4 * v1[i] + f5
        a2 = f6 * u1[i] + f7 * v1[i] + f8
        b0 = f0 * u2[i] + f3 * v2[i] + f6
        b1 = f1 * u2[i] + f4 * v2[i] + f7
        e = u2[i] * a0 + v2[i] * a1 + a2
        den = a0 * a0 + a1 * a1 + b0 * b0 + b1 * b1
        r2 = e * e / max(den, 1e-300)
        inl = (r2 < t2) & (den > 0.0)
        acc += r2 if inl else t2
        cnt += 1 if inl else 0
    return acc, cnt


@nb.njit(cache=True, nogil=True)
def sampson_score_kernel(Fs, x1, x2, threshold, msac):
    """Fused Sampson scoring (numba): cost (M,) and inlier count (M,) of each model over all points.

    Inlier: Sampson squared error r^2 < threshold^2. MSAC cost = sum(min(r^2, threshold^2));
    RANSAC cost = -num_inliers. The points are copied once into four contiguous coordinate arrays; each
    model's nine entries then stay in registers while one branch-free loop, which LLVM vectorises, runs
    over the points (for N up to a few thousand the arrays stay in L1/L2; faster here than chunks of
    models: 1.5 ns per point-model). No early exit. A point with a vanishing denominator is an outlier.
    """
    M = Fs.shape[0]
    u1 = np.ascontiguousarray(x1[:, 0])
    v1 = np.ascontiguousarray(x1[:, 1])
    u2 = np.ascontiguousarray(x2[:, 0])
    v2 = np.ascontiguousarray(x2[:, 1])
    t2 = threshold * threshold
    cost = np.empty(M)
    ninl = np.empty(M, dtype=np.int64)
    for m in range(M):
        acc, cnt = _score_one(Fs[m, 0, 0], Fs[m, 0, 1], Fs[m, 0, 2], Fs[m, 1, 0], Fs[m, 1, 1], Fs[m, 1, 2],
                              Fs[m, 2, 0], Fs[m, 2, 1], Fs[m, 2, 2], u1, v1, u2, v2, t2)
        ninl[m] = cnt
        cost[m] = acc if msac else -float(cnt)
    return cost, ninl


def sampson_score(Fs, x1, x2, threshold: float, msac: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Cost (M,) and number of inliers (M,) of each model in ``Fs`` (M, 3, 3) over the points (N, 2).

    Same distance as :func:`sampson_distance`; ``threshold`` in the units of the points. Inlier:
    distance < threshold. ``msac=True``: cost = sum(min(r^2, threshold^2)); else cost = -num_inliers
    (the engine's ``score`` hook contract: lower is better). Validates inputs, then runs the numba kernel
    :func:`sampson_score_kernel` (call that directly from compiled code).
    """
    Fs, _ = _as_matrices(Fs, "Fs")
    x1 = as_points(x1, "x1", 2)
    x2 = as_points(x2, "x2", 2)
    check_same_length(x1, x2, "x1", "x2")
    threshold = check_positive(threshold, "threshold")
    return sampson_score_kernel(Fs, x1, x2, threshold, bool(msac))


# ----------------------------------------------------------------------------------------------------------
# Triangulation and pose recovery
# ----------------------------------------------------------------------------------------------------------
def triangulate(R, t, x1n, x2n) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Midpoint triangulation of normalised correspondences for the pose X2 = R @ X1 + t.

    Returns ``(X1, depth1, depth2)``: the midpoints of the closest approach of the two rays, (N, 3) in the
    camera-1 frame (units of t), and their depths (z) in camera 1 and camera 2. Parallel rays (no parallax,
    or t = 0) give depth +inf in both cameras and X1 = +-inf along the ray (never NaN).
    """
    R = _as_matrix(R, "R")
    t = np.asarray(t, dtype=np.float64)
    if t.shape != (3,) or not np.isfinite(t).all():
        raise ValueError(f"t must be a finite 3-vector, got shape {t.shape}")
    x1n = as_points(x1n, "x1n", 2)
    x2n = as_points(x2n, "x2n", 2)
    check_same_length(x1n, x2n, "x1n", "x2n")
    return _triangulate(R, t, x1n, x2n)


def _triangulate(R, t, x1n, x2n):
    return _triangulate_kernel(np.ascontiguousarray(R, dtype=np.float64), np.ascontiguousarray(t, dtype=np.float64),
                               np.ascontiguousarray(x1n, dtype=np.float64), np.ascontiguousarray(x2n, dtype=np.float64))


@nb.njit(cache=True, nogil=True)
def rotation_inliers_kernel(Rs, x1n, x2n, threshold):
    """Inlier masks (B, N) of rotation-only models x2 ~ R x1 (pure camera rotation), Rs (B, 3, 3): the
    transfer distance (normalised units) from x2n to R @ [x1n, 1] projected is below ``threshold``
    (points that R turns behind the camera are outliers)."""
    n_models, n = Rs.shape[0], x1n.shape[0]
    out = np.zeros((n_models, n), dtype=np.bool_)
    t2 = threshold * threshold
    for b in range(n_models):
        r00, r01, r02 = Rs[b, 0, 0], Rs[b, 0, 1], Rs[b, 0, 2]
        r10, r11, r12 = Rs[b, 1, 0], Rs[b, 1, 1], Rs[b, 1, 2]
        r20, r21, r22 = Rs[b, 2, 0], Rs[b, 2, 1], Rs[b, 2, 2]
        for i in range(n):
            u, v = x1n[i, 0], x1n[i, 1]
            z = r20 * u + r21 * v + r22
            if z > 1e-9:
                dx = (r00 * u + r01 * v + r02) / z - x2n[i, 0]
                dy = (r10 * u + r11 * v + r12) / z - x2n[i, 1]
                out[b, i] = dx * dx + dy * dy < t2
    return out


@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _det3(A):
    return (A[0, 0] * (A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1]) - A[0, 1] * (A[1, 0] * A[2, 2] - A[1, 2] * A[2, 0])
            + A[0, 2] * (A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0]))


@nb.njit(cache=True, nogil=True, fastmath={"contract"}, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _mm3(A, B):
    """The 3x3 product A @ B as scalar loops (numba's ``@`` goes through BLAS and its linalg layer, which
    compile slowly). Each entry accumulates from 0.0 in k order with fused multiply-adds: the same bits as
    the BLAS dgemm numba calls (checked on 20,000 random pairs)."""
    C = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            acc = 0.0
            for k in range(3):
                acc += A[i, k] * B[k, j]
            C[i, j] = acc
    return C


@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _cross3(a, b):
    """np.cross of two 3-vectors (same formula as numba's, without its shape checks)."""
    out = np.empty(3)
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
    return out


@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _set3(G, k, M):
    """G[k] = M for a 3x3 M, element by element (an array assignment compiles numba's shape-mismatch error
    message, string formatting included)."""
    for i in range(3):
        for j in range(3):
            G[k, i, j] = M[i, j]


@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _sumsq3(A):
    """np.sum(A * A) of a 3x3 matrix, in the same (row-major) order."""
    acc = 0.0
    for i in range(3):
        for j in range(3):
            acc += A[i, j] * A[i, j]
    return acc


@nb.njit(cache=True, nogil=True)
def _proper_rotation(S):
    """The rotation R maximising trace(R^T S) (3x3 correlation matrix S).

    For det(S) > 0 that is the orthogonal polar factor U V^T of S, found by the scaled Newton iteration
    X <- (g X + X^-T / g) / 2 (a few 3x3 inverses; a LAPACK SVD per call costs far more); otherwise, or
    when the iteration does not settle, U diag(1, 1, det(U V^T)) V^T from the SVD. Scalar loops, not
    whole-array expressions (which compile several times slower); the same numbers.
    """
    d = _det3(S)
    scale = np.sqrt(_sumsq3(S))
    if d > 1e-12 * scale * scale * scale:
        X = np.empty((3, 3))
        for i in range(3):
            for j in range(3):
                X[i, j] = S[i, j]
        C = np.empty((3, 3))
        Xit = np.empty((3, 3))
        Xn = np.empty((3, 3))
        for _ in range(30):
            _adj3(X, C)
            dX = _det3(X)
            sit = 0.0
            for j in range(3):  # column-major: the order numba summed the transposed (F-ordered) X^-T in
                for i in range(3):
                    Xit[i, j] = C[j, i] / dX  # inverse transpose = adjugate^T / det
                    sit += Xit[i, j] * Xit[i, j]
            # Frobenius-norm scaling (Higham) speeds up the first steps; none near convergence
            g = np.sqrt(np.sqrt(sit / _sumsq3(X)))
            delta = 0.0
            for i in range(3):
                for j in range(3):
                    Xn[i, j] = 0.5 * (g * X[i, j] + Xit[i, j] / g)
                    e = Xn[i, j] - X[i, j]
                    delta += e * e
            X, Xn = Xn, X
            if delta < 1e-28 * 3.0:
                return X
    U, _, Vt = np.linalg.svd(S)
    if _det3(_mm3(U, Vt)) < 0:
        for i in range(3):
            U[i, 2] = -U[i, 2]
    return _mm3(U, Vt)


@nb.njit(cache=True, nogil=True)
def fit_rotation_kernel(b1, b2, x1n, x2n, pairs, threshold):
    """Robust rotation-only fit b2 ~ R b1 (unit bearings; x1n/x2n the same points normalised): each row
    (i, j) of ``pairs`` gives a 2-point rotation (the two bearing pairs plus their cross product), the one
    with the most inliers (:func:`rotation_inliers_kernel`) is refitted by least squares on its inliers, at
    most twice. Returns (R, inlier mask)."""
    n = b1.shape[0]
    R_best = np.eye(3)
    best = -1
    Rs = np.empty((1, 3, 3))
    S = np.empty((3, 3))
    for k in range(pairs.shape[0]):
        i, j = pairs[k, 0], pairs[k, 1]
        ca = _cross3(b1[i], b1[j])
        cc = _cross3(b2[i], b2[j])
        for r in range(3):  # S = outer(b2_i, b1_i) + outer(b2_j, b1_j) + outer(cc, ca)
            for c in range(3):
                S[r, c] = b2[i, r] * b1[i, c] + b2[j, r] * b1[j, c] + cc[r] * ca[c]
        _set3(Rs, np.int64(0), _proper_rotation(S))
        cnt = rotation_inliers_kernel(Rs, x1n, x2n, threshold)[0].sum()
        if cnt > best:
            best = cnt
            R_best = Rs[0].copy()
    _set3(Rs, np.int64(0), R_best)
    inl = rotation_inliers_kernel(Rs, x1n, x2n, threshold)[0]
    R = R_best
    for _ in range(2):
        if inl.sum() < 2:
            break
        S = np.zeros((3, 3))
        for i in range(n):
            if inl[i]:
                for r in range(3):  # S += outer(b2_i, b1_i)
                    for c in range(3):
                        S[r, c] += b2[i, r] * b1[i, c]
        R = _proper_rotation(S)
        _set3(Rs, np.int64(0), R)
        new = rotation_inliers_kernel(Rs, x1n, x2n, threshold)[0]
        same = True
        for i in range(n):
            if new[i] != inl[i]:
                same = False
                break
        if same:
            break
        inl = new
    return R, inl


@nb.njit(cache=True, nogil=True)
def _midpoint(R, t, c, u1, v1, u2, v2):
    """Midpoint of the closest approach of ray 1 (u1, v1, 1) and ray 2 (R^T (u2, v2, 1) from the camera-2
    centre c = -R^T t), camera-1 frame; ok False when the rays are (nearly) parallel."""
    b0 = R[0, 0] * u2 + R[1, 0] * v2 + R[2, 0]
    b1 = R[0, 1] * u2 + R[1, 1] * v2 + R[2, 1]
    b2 = R[0, 2] * u2 + R[1, 2] * v2 + R[2, 2]
    aa = u1 * u1 + v1 * v1 + 1.0
    bb = b0 * b0 + b1 * b1 + b2 * b2
    ab = u1 * b0 + v1 * b1 + b2
    ac = u1 * c[0] + v1 * c[1] + c[2]
    bc = b0 * c[0] + b1 * c[1] + b2 * c[2]
    det = aa * bb - ab * ab
    if not det > 1e-15 * aa * bb:
        return 0.0, 0.0, 0.0, False
    d1 = (ac * bb - ab * bc) / det
    d2 = (ab * ac - aa * bc) / det
    return (0.5 * (d1 * u1 + c[0] + d2 * b0), 0.5 * (d1 * v1 + c[1] + d2 * b1),
            0.5 * (d1 + c[2] + d2 * b2), True)


@nb.njit(cache=True, nogil=True)
def _triangulate_kernel(R, t, x1n, x2n):
    """Compiled midpoint triangulation (see :func:`triangulate`): X1 (N, 3), depth1, depth2."""
    n = x1n.shape[0]
    X = np.empty((n, 3))
    d1 = np.empty(n)
    d2 = np.empty(n)
    c = np.empty(3)
    for k in range(3):
        c[k] = -(R[0, k] * t[0] + R[1, k] * t[1] + R[2, k] * t[2])
    for i in range(n):
        u1, v1 = x1n[i, 0], x1n[i, 1]
        X0, X1, X2, ok = _midpoint(R, t, c, u1, v1, x2n[i, 0], x2n[i, 1])
        if ok:
            X[i, 0], X[i, 1], X[i, 2] = X0, X1, X2
            d1[i] = X2
            d2[i] = R[2, 0] * X0 + R[2, 1] * X1 + R[2, 2] * X2 + t[2]
        else:  # parallel rays: the point is at infinity along ray 1, in front of both cameras
            X[i, 0] = math.copysign(np.inf, u1)
            X[i, 1] = math.copysign(np.inf, v1)
            X[i, 2] = np.inf
            d1[i] = np.inf
            d2[i] = np.inf
    return X, d1, d2


@nb.njit(cache=True, nogil=True)
def _cheirality_votes(R, t, x1n, x2n):
    """(parallax-weighted votes, count, in_front (N,)) of the pose (R, t): points with positive finite
    depth in both cameras, each weighted by sin of the angle between its two rays (see choose_pose)."""
    n = x1n.shape[0]
    front = np.zeros(n, dtype=np.bool_)
    c = np.empty(3)
    for k in range(3):
        c[k] = -(R[0, k] * t[0] + R[1, k] * t[1] + R[2, k] * t[2])
    votes = 0.0
    count = 0
    for i in range(n):
        u1, v1, u2, v2 = x1n[i, 0], x1n[i, 1], x2n[i, 0], x2n[i, 1]
        X0, X1, X2, ok = _midpoint(R, t, c, u1, v1, u2, v2)
        if not ok:
            continue
        z2 = R[2, 0] * X0 + R[2, 1] * X1 + R[2, 2] * X2 + t[2]
        if not (X2 > 0.0 and z2 > 0.0 and X2 < np.inf and z2 < np.inf):
            continue
        front[i] = True
        count += 1
        votes += np.sqrt(_parallax_sin2(R, u1, v1, u2, v2))
    return votes, count, front


@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _parallax_sin2(R, u1, v1, u2, v2):
    """sin^2 of the angle between ray 1 a = (u1, v1, 1) and ray 2 b = R^T (u2, v2, 1): |a x b|^2 / (|a| |b|)^2."""
    b0 = R[0, 0] * u2 + R[1, 0] * v2 + R[2, 0]
    b1 = R[0, 1] * u2 + R[1, 1] * v2 + R[2, 1]
    b2 = R[0, 2] * u2 + R[1, 2] * v2 + R[2, 2]
    q0 = v1 * b2 - b1
    q1 = b0 - u1 * b2
    q2 = u1 * b1 - v1 * b0
    return (q0 * q0 + q1 * q1 + q2 * q2) / ((u1 * u1 + v1 * v1 + 1.0) * (b0 * b0 + b1 * b1 + b2 * b2))


@nb.njit(cache=True, nogil=True)
def sampson_terms(E, u1, v1, u2, v2):
    """(e, den) of one correspondence: e = x2^T E x1 and den = (E x1)_0^2 + (E x1)_1^2 + (E^T x2)_0^2 +
    (E^T x2)_1^2, so the Sampson distance is |e| / sqrt(den) (compiled helper of the fused kernels)."""
    a0 = E[0, 0] * u1 + E[0, 1] * v1 + E[0, 2]
    a1 = E[1, 0] * u1 + E[1, 1] * v1 + E[1, 2]
    a2 = E[2, 0] * u1 + E[2, 1] * v1 + E[2, 2]
    b0 = E[0, 0] * u2 + E[1, 0] * v2 + E[2, 0]
    b1 = E[0, 1] * u2 + E[1, 1] * v2 + E[2, 1]
    return u2 * a0 + v2 * a1 + a2, a0 * a0 + a1 * a1 + b0 * b0 + b1 * b1


@nb.njit(cache=True, nogil=True)
def front_inlier_cost(R, t, x1n, x2n, thr, min_parallax=0.0, s2=0.0):
    """MSAC cost with cheirality of the pose (R, t): sum over points of r^2 for Sampson inliers (r < thr,
    E = [t]x R) that triangulate in front of both cameras, thr^2 for every other point. Parallel rays, and
    rays whose parallax (sin of the angle between them) is below ``min_parallax`` (their depth sign is
    noise), count as in front. With ``s2`` > 0 the per-point cost is the Cauchy loss s2 log(1 + r^2 / s2)
    instead of r^2 (and s2 log(1 + thr^2 / s2) for the others): the truncated robust cost that the
    refinement at loss scale sqrt(s2) lowers. Returns (cost, in_front_inlier (N,) bool). Compiled; inputs
    contiguous."""
    n = x1n.shape[0]
    E = np.empty((3, 3))
    for j in range(3):
        E[0, j] = t[1] * R[2, j] - t[2] * R[1, j]
        E[1, j] = t[2] * R[0, j] - t[0] * R[2, j]
        E[2, j] = t[0] * R[1, j] - t[1] * R[0, j]
    c = np.empty(3)
    for k in range(3):
        c[k] = -(R[0, k] * t[0] + R[1, k] * t[1] + R[2, k] * t[2])
    t2 = thr * thr
    cauchy = s2 > 0.0
    out = s2 * np.log1p(t2 / s2) if cauchy else t2
    use = np.zeros(n, dtype=np.bool_)
    cost = 0.0
    for i in range(n):
        u1, v1, u2, v2 = x1n[i, 0], x1n[i, 1], x2n[i, 0], x2n[i, 1]
        e, den = sampson_terms(E, u1, v1, u2, v2)
        r2 = e * e / den if den > 0.0 else np.inf
        if not r2 < t2:
            cost += out
            continue
        X0, X1, X2, ok = _midpoint(R, t, c, u1, v1, u2, v2)
        if ok and not (X2 > 0.0 and R[2, 0] * X0 + R[2, 1] * X1 + R[2, 2] * X2 + t[2] > 0.0):
            if min_parallax <= 0.0 or _parallax_sin2(R, u1, v1, u2, v2) >= min_parallax * min_parallax:
                cost += out
                continue
        use[i] = True
        cost += s2 * np.log1p(r2 / s2) if cauchy else r2
    return cost, use


def decompose_essential(E) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The two rotations and the unit translation of an essential matrix: poses (R1|R2, +-t).

    E = U diag(s, s, 0) V^T with det U = det V = +1; R1 = U W V^T, R2 = U W^T V^T (proper rotations),
    t = U[:, 2] (unit norm; its sign is not determined by E). Pick among the four with :func:`choose_pose`.
    """
    E = _as_matrix(E, "E")
    U, _, Vt = np.linalg.svd(E)
    if np.linalg.det(U) < 0:
        U = -U
    if np.linalg.det(Vt) < 0:
        Vt = -Vt
    W = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    R1 = U @ W @ Vt
    R2 = U @ W.T @ Vt
    t = U[:, 2].copy()
    return R1, R2, t


def choose_pose(E, x1n, x2n) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cheirality test: the (R, t) of the four decompositions of E with the most points in front of both cameras.

    ``x1n``, ``x2n``: (N, 2) normalised correspondences. Far-point guard: each point in front of both cameras
    votes with the parallax of its two rays (sin of the angle between them), so points at (near) infinity,
    whose depth sign is decided by noise, carry (almost) no weight; ties go to the plain count.
    Returns ``(R, t, in_front)``: t unit norm, in_front (N,) bool = positive finite depth in both cameras for
    the chosen pose (far points included).
    """
    x1n = as_points(x1n, "x1n", 2)
    x2n = as_points(x2n, "x2n", 2)
    check_same_length(x1n, x2n, "x1n", "x2n")
    R1, R2, t = decompose_essential(E)
    x1n = np.ascontiguousarray(x1n)
    x2n = np.ascontiguousarray(x2n)
    best = None
    for R, tt in ((R1, t), (R1, -t), (R2, t), (R2, -t)):
        votes, count, front = _cheirality_votes(np.ascontiguousarray(R), np.ascontiguousarray(tt), x1n, x2n)
        key = (float(votes), int(count))
        if best is None or key > best[0]:
            best = (key, R, tt, front)
    _, R, tt, front = best
    return R, tt.copy(), front
