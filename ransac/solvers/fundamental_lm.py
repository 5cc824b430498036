"""Levenberg-Marquardt refinement of a fundamental matrix on the (weighted) Sampson error.

F (rank 2) is parametrised as F = U diag(1, s, 0) V^T with U, V rotations updated multiplicatively
(U <- U exp([a]x), V <- V exp([b]x)) and s >= 0 the ratio of its two singular values: 7 degrees of freedom,
rank 2 at every step. The cost is sum_i w_i r_i^2 with r_i the signed Sampson residual
(x2^T F x1) / sqrt((F x1)_1^2 + (F x1)_2^2 + (F^T x2)_1^2 + (F^T x2)_2^2) -- the first-order geometric
distance of the correspondence (x1, x2) in R^4 to the epipolar variety, the residual the engine scores.

Coordinates are moved to each image's centroid and scaled by ONE common factor (mean distance sqrt(2) over
both images): a uniform scaling of R^4 scales every Sampson distance by the same factor, so the minimiser is
the pixel-space one, and the system is well conditioned. Jacobians are analytic (dr/dF, then dF/dparams).
"""
from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["refine_fundamental", "fit_fundamental"]


@nb.njit(cache=True, nogil=True)
def _skew_times(a, M):
    """[e_a]x @ M for the unit axis a (0, 1, 2) and a 3x3 M."""
    out = np.zeros((3, 3))
    if a == 0:      # [[0,0,0],[0,0,-1],[0,1,0]]
        out[1, :] = -M[2, :]
        out[2, :] = M[1, :]
    elif a == 1:    # [[0,0,1],[0,0,0],[-1,0,0]]
        out[0, :] = M[2, :]
        out[2, :] = -M[0, :]
    else:           # [[0,-1,0],[1,0,0],[0,0,0]]
        out[0, :] = -M[1, :]
        out[1, :] = M[0, :]
    return out


@nb.njit(cache=True, nogil=True)
def _exp(w):
    th = np.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    W = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    if th < 1e-9:
        return np.eye(3) + W + 0.5 * (W @ W)
    return np.eye(3) + (np.sin(th) / th) * W + ((1.0 - np.cos(th)) / (th * th)) * (W @ W)


@nb.njit(cache=True, nogil=True)
def _compose(U, s, V):
    S = np.zeros((3, 3))
    S[0, 0] = 1.0
    S[1, 1] = s
    return U @ S @ V.T


@nb.njit(cache=True, nogil=True)
def _cost(F, u1, v1, u2, v2, w, s2):
    acc = 0.0
    for i in range(u1.shape[0]):
        a0 = F[0, 0] * u1[i] + F[0, 1] * v1[i] + F[0, 2]
        a1 = F[1, 0] * u1[i] + F[1, 1] * v1[i] + F[1, 2]
        a2 = F[2, 0] * u1[i] + F[2, 1] * v1[i] + F[2, 2]
        b0 = F[0, 0] * u2[i] + F[1, 0] * v2[i] + F[2, 0]
        b1 = F[0, 1] * u2[i] + F[1, 1] * v2[i] + F[2, 1]
        e = u2[i] * a0 + v2[i] * a1 + a2
        d = a0 * a0 + a1 * a1 + b0 * b0 + b1 * b1
        if d > 0.0:
            r2 = e * e / d
            acc += w[i] * (r2 if s2 <= 0.0 else s2 * np.log1p(r2 / s2))
    return acc


@nb.njit(cache=True, nogil=True)
def _lm(F0, u1, v1, u2, v2, w, max_iterations, s2):
    """LM on (U, s, V); returns (F, initial cost, final cost, iterations)."""
    U0, S0, Vt0 = np.linalg.svd(F0)
    U = U0.copy()
    V = Vt0.T.copy()
    if np.linalg.det(U) < 0:
        U = -U
    if np.linalg.det(V) < 0:
        V = -V
    s = S0[1] / S0[0] if S0[0] > 0 else 0.0
    F = _compose(U, s, V)
    c0 = _cost(F, u1, v1, u2, v2, w, s2)
    cost = c0
    lam = 1e-4
    n = u1.shape[0]
    it = 0
    G = np.zeros((9, 7))
    g = np.zeros(9)
    JtJ = np.zeros((7, 7))
    Jtr = np.zeros(7)
    J = np.zeros(7)
    Sd = np.zeros((3, 3))
    Sd[1, 1] = 1.0
    for it in range(1, max_iterations + 1):
        # dF/dparams (9 x 7): U [e_a]x S V^T, -U S [e_a]x V^T, U diag(0,1,0) V^T
        S = np.zeros((3, 3))
        S[0, 0] = 1.0
        S[1, 1] = s
        SVt = S @ V.T
        US = U @ S
        for a in range(3):
            D1 = U @ _skew_times(a, SVt)
            D2 = -(US @ _skew_times(a, V.T))
            for j in range(3):
                for k in range(3):
                    G[3 * j + k, a] = D1[j, k]
                    G[3 * j + k, 3 + a] = D2[j, k]
        D3 = U @ Sd @ V.T
        for j in range(3):
            for k in range(3):
                G[3 * j + k, 6] = D3[j, k]
        JtJ[:, :] = 0.0
        Jtr[:] = 0.0
        for i in range(n):
            if w[i] == 0.0:
                continue
            x0, y0, x1, y1 = u1[i], v1[i], u2[i], v2[i]
            a0 = F[0, 0] * x0 + F[0, 1] * y0 + F[0, 2]
            a1 = F[1, 0] * x0 + F[1, 1] * y0 + F[1, 2]
            a2 = F[2, 0] * x0 + F[2, 1] * y0 + F[2, 2]
            b0 = F[0, 0] * x1 + F[1, 0] * y1 + F[2, 0]
            b1 = F[0, 1] * x1 + F[1, 1] * y1 + F[2, 1]
            e = x1 * a0 + y1 * a1 + a2
            d = a0 * a0 + a1 * a1 + b0 * b0 + b1 * b1
            if d <= 0.0:
                continue
            sd = np.sqrt(d)
            r = e / sd
            # dr/dF_jk = x2_j x1_k / sd - 0.5 e d^-1.5 dd/dF_jk
            q = e / (d * sd)
            isd = 1.0 / sd
            # g_jk = x2_j x1_k / sd - (e / (2 d sd)) dd/dF_jk, dd/dF_jk = 2 a_j x1_k [j < 2] + 2 b_k x2_j [k < 2]
            g[0] = x1 * x0 * isd - q * (a0 * x0 + b0 * x1)
            g[1] = x1 * y0 * isd - q * (a0 * y0 + b1 * x1)
            g[2] = x1 * isd - q * a0
            g[3] = y1 * x0 * isd - q * (a1 * x0 + b0 * y1)
            g[4] = y1 * y0 * isd - q * (a1 * y0 + b1 * y1)
            g[5] = y1 * isd - q * a1
            g[6] = x0 * isd - q * b0
            g[7] = y0 * isd - q * b1
            g[8] = isd
            for p in range(7):
                acc = 0.0
                for q in range(9):
                    acc += g[q] * G[q, p]
                J[p] = acc
            wi = w[i] if s2 <= 0.0 else w[i] / (1.0 + r * r / s2)
            for p in range(7):
                Jtr[p] += wi * J[p] * r
                for m in range(p, 7):
                    JtJ[p, m] += wi * J[p] * J[m]
        for p in range(7):
            for m in range(p):
                JtJ[p, m] = JtJ[m, p]
        improved = False
        rel = 0.0
        for _ in range(8):
            A = JtJ.copy()
            for p in range(7):
                A[p, p] += lam * (JtJ[p, p] + 1e-12)
            dx = np.linalg.solve(A, -Jtr)
            Un = U @ _exp(dx[0:3])
            Vn = V @ _exp(dx[3:6])
            sn = abs(s + dx[6])
            Fn = _compose(Un, sn, Vn)
            cn = _cost(Fn, u1, v1, u2, v2, w, s2)
            if cn < cost:
                rel = (cost - cn) / max(cost, 1e-300)
                U, V, s, F, cost = Un, Vn, sn, Fn, cn
                lam = max(lam * 0.1, 1e-10)
                improved = True
                break
            lam *= 10.0
        if not improved or rel < 1e-10:
            break
    return F, c0, cost, it


@nb.njit(cache=True, nogil=True)
def _normalise_pair(x1, x2):
    """Centred coordinates of both images times ONE common scale (mean distance sqrt(2) over both):
    (u1, v1, u2, v2) contiguous arrays, the scale s and the centroids c1, c2."""
    n = x1.shape[0]
    c1x = c1y = c2x = c2y = 0.0
    for i in range(n):
        c1x += x1[i, 0]
        c1y += x1[i, 1]
        c2x += x2[i, 0]
        c2y += x2[i, 1]
    c1x /= n
    c1y /= n
    c2x /= n
    c2y /= n
    d = 0.0
    for i in range(n):
        d += np.sqrt((x1[i, 0] - c1x) ** 2 + (x1[i, 1] - c1y) ** 2) + np.sqrt((x2[i, 0] - c2x) ** 2
                                                                             + (x2[i, 1] - c2y) ** 2)
    d /= 2.0 * n
    s = np.sqrt(2.0) / d if d > 0.0 else 1.0
    u1 = np.empty(n)
    v1 = np.empty(n)
    u2 = np.empty(n)
    v2 = np.empty(n)
    for i in range(n):
        u1[i] = s * (x1[i, 0] - c1x)
        v1[i] = s * (x1[i, 1] - c1y)
        u2[i] = s * (x2[i, 0] - c2x)
        v2[i] = s * (x2[i, 1] - c2y)
    return u1, v1, u2, v2, s, c1x, c1y, c2x, c2y


def _transforms(s, c1x, c1y, c2x, c2y):
    T1 = np.array([[s, 0.0, -s * c1x], [0.0, s, -s * c1y], [0.0, 0.0, 1.0]])
    T2 = np.array([[s, 0.0, -s * c2x], [0.0, s, -s * c2y], [0.0, 0.0, 1.0]])
    return T1, T2


def refine_fundamental(F, x1, x2, weights=None, max_iterations: int = 10):
    """F (3, 3), unit Frobenius norm, minimising sum_i w_i r_i^2 (Sampson residuals, pixels) from ``F``.

    x1, x2 (N, 2) pixels (the rows to fit: the caller picks inliers / a band); ``weights`` (N,) >= 0 or None.
    Never worse than the start (LM accepts only decreasing steps). Returns (F, initial cost, final cost,
    iterations), costs in pixels^2. Needs at least 7 rows with positive weight to be meaningful.
    """
    x1 = np.ascontiguousarray(x1, dtype=np.float64)
    x2 = np.ascontiguousarray(x2, dtype=np.float64)
    w = np.ones(len(x1)) if weights is None else np.ascontiguousarray(weights, dtype=np.float64)
    u1, v1, u2, v2, s, c1x, c1y, c2x, c2y = _normalise_pair(x1, x2)
    T1, T2 = _transforms(s, c1x, c1y, c2x, c2y)
    F = np.asarray(F, dtype=np.float64)
    # F_n = T2^-T F T1^-1 with T^-1 = [[1/s, 0, c], [0, 1/s, c], [0, 0, 1]]
    Ti1 = np.array([[1.0 / s, 0.0, c1x], [0.0, 1.0 / s, c1y], [0.0, 0.0, 1.0]])
    Ti2 = np.array([[1.0 / s, 0.0, c2x], [0.0, 1.0 / s, c2y], [0.0, 0.0, 1.0]])
    Fn = Ti2.T @ F @ Ti1
    Fn = Fn / np.linalg.norm(Fn)
    Fr, c0, c1, it = _lm(np.ascontiguousarray(Fn), u1, v1, u2, v2, w, int(max_iterations), 0.0)
    Fp = T2.T @ Fr @ T1
    return Fp / np.linalg.norm(Fp), c0 / s**2, c1 / s**2, int(it)


def fit_fundamental(x1, x2, weights=None, max_iterations: int = 10, scale: float | None = None):
    """Non-minimal F from N >= 8 pixel correspondences: weighted linear eight-point (in the common-scale
    normalisation above), rank 2 by SVD, then LM on the weighted Sampson error -- least squares, or with
    ``scale`` (pixels) the Cauchy loss sum w s^2 log(1 + r^2 / s^2) (IRLS weights 1 / (1 + r^2 / s^2) in the
    normal equations). F (3, 3), unit Frobenius norm, or None when the linear system is degenerate (fewer
    than 8 rows with positive weight, or a non-unique null space)."""
    from ransac.models.essential import _epipolar_normal_matrix

    x1 = np.ascontiguousarray(x1, dtype=np.float64)
    x2 = np.ascontiguousarray(x2, dtype=np.float64)
    w = np.ones(len(x1)) if weights is None else np.ascontiguousarray(weights, dtype=np.float64)
    if np.count_nonzero(w > 0) < 8:
        return None
    u1, v1, u2, v2, s, c1x, c1y, c2x, c2y = _normalise_pair(x1, x2)
    T1, T2 = _transforms(s, c1x, c1y, c2x, c2y)
    ev, V = np.linalg.eigh(_epipolar_normal_matrix(np.column_stack((u1, v1)), np.column_stack((u2, v2)), w))
    if not np.isfinite(ev).all() or ev[1] <= 1e-14 * max(ev[-1], 1e-300):
        return None
    U, S, Vt = np.linalg.svd(V[:, 0].reshape(3, 3))
    Fn = U @ np.diag([S[0], S[1], 0.0]) @ Vt
    s2 = 0.0 if scale is None else float(scale * s) ** 2
    Fr, _, _, _ = _lm(np.ascontiguousarray(Fn / np.linalg.norm(Fn)), u1, v1, u2, v2, w, int(max_iterations), s2)
    Fp = T2.T @ Fr @ T1
    n = np.linalg.norm(Fp)
    return Fp / n if np.isfinite(n) and n > 0 else None
