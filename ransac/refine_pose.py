"""Non-linear refinement of a relative pose on the essential manifold.

Convention: X2 = R @ X1 + t (camera 2 from camera 1), ``t`` unit norm, E = [t]x R,
points are *normalised* image coordinates (K^-1 applied), so x2^T E x1 = 0 for
a perfect correspondence.  The cost is a robust loss of the Sampson distance
(first-order geometric error, normalised units), minimised by Levenberg-Marquardt
over a rotation increment (R <- R exp([w]x), w in so(3)) and a unit translation
moved on the sphere (t <- exp_t(a b1 + b b2), b1, b2 an orthonormal basis of the
tangent plane at t).  Jacobians are analytic and vectorised over points.
"""
from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from ransac.geometry import _cross3, _mm3, _set3, sampson_terms

__all__ = ["refine_relative_pose", "RefineResult", "sampson_residuals", "skew", "so3_exp"]


def skew(v: np.ndarray) -> np.ndarray:
    """[v]x, the 3x3 cross-product matrix of v (3,)."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def so3_exp(w: np.ndarray) -> np.ndarray:
    """Rodrigues: the rotation exp([w]x) for an axis-angle vector w (3,)."""
    theta = float(np.linalg.norm(w))
    W = skew(w)
    if theta < 1e-8:
        return np.eye(3) + W + 0.5 * W @ W
    return np.eye(3) + (np.sin(theta) / theta) * W + ((1.0 - np.cos(theta)) / theta**2) * (W @ W)


def _tangent_basis(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors orthogonal to the unit vector t and to each other."""
    a = np.eye(3)[int(np.argmin(np.abs(t)))]
    b1 = np.cross(t, a)
    b1 /= np.linalg.norm(b1)
    b2 = np.cross(t, b1)
    return b1, b2


def _sphere_step(t: np.ndarray, b1: np.ndarray, b2: np.ndarray, a: float, b: float) -> np.ndarray:
    v = a * b1 + b * b2
    n = float(np.hypot(a, b))
    if n < 1e-12:
        out = t + v
    else:
        out = np.cos(n) * t + (np.sin(n) / n) * v
    return out / np.linalg.norm(out)


def sampson_residuals(E: np.ndarray, x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
    """Signed Sampson residuals (N,) of E for homogeneous points x1, x2 (N, 3)."""
    Ex1 = x1 @ E.T
    Etx2 = x2 @ E
    c = np.einsum("ij,ij->i", x2, Ex1)
    d = Ex1[:, 0] ** 2 + Ex1[:, 1] ** 2 + Etx2[:, 0] ** 2 + Etx2[:, 1] ** 2
    return c / np.sqrt(np.maximum(d, 1e-300))


def _loss(r2: np.ndarray, scale: float, loss: str) -> tuple[float, np.ndarray]:
    """Robust cost sum(rho(r)) and IRLS weights rho'(r^2) for squared residuals r2."""
    s2 = scale * scale
    if loss == "cauchy":
        return float(0.5 * s2 * np.log1p(r2 / s2).sum()), 1.0 / (1.0 + r2 / s2)
    if loss == "huber":
        r = np.sqrt(r2)
        inner = r <= scale
        cost = np.where(inner, 0.5 * r2, scale * r - 0.5 * s2).sum()
        w = np.where(inner, 1.0, scale / np.maximum(r, 1e-300))
        return float(cost), w
    if loss == "ls":
        return float(0.5 * r2.sum()), np.ones_like(r2)
    raise ValueError(f"loss must be 'cauchy', 'huber' or 'ls'; got {loss!r}")


def _residuals_and_jacobian(R, t, b1, b2, x1, x2):
    """Sampson residuals r (N,) and their Jacobian J (N, 5) w.r.t. (w, a, b)."""
    E = skew(t) @ R
    # derivative generators dE/dp_j for p = (w0, w1, w2, a, b)
    G = np.empty((5, 3, 3))
    TR = skew(t) @ R
    for k in range(3):
        G[k] = TR @ skew(np.eye(3)[k])
    G[3] = skew(b1) @ R
    G[4] = skew(b2) @ R

    Ex1 = x1 @ E.T                      # (N,3)
    Etx2 = x2 @ E                       # (N,3)
    c = np.einsum("ij,ij->i", x2, Ex1)  # (N,)
    d = Ex1[:, 0] ** 2 + Ex1[:, 1] ** 2 + Etx2[:, 0] ** 2 + Etx2[:, 1] ** 2
    d = np.maximum(d, 1e-300)
    sd = np.sqrt(d)
    r = c / sd

    Gx1 = x1 @ G.transpose(0, 2, 1)         # (5,N,3) = G_j x1
    Gtx2 = x2 @ G                           # (5,N,3) = G_j^T x2
    dc = (Gx1 * x2).sum(axis=2)             # (5,N)
    dd = 2.0 * (Ex1[:, 0] * Gx1[:, :, 0] + Ex1[:, 1] * Gx1[:, :, 1]
                + Etx2[:, 0] * Gtx2[:, :, 0] + Etx2[:, 1] * Gtx2[:, :, 1])
    J = (dc / sd - 0.5 * c / (d * sd) * dd).T  # (N,5)
    return r, J


_LOSS_CODES = {"cauchy": 0, "huber": 1, "ls": 2}


@nb.njit(cache=True, nogil=True, inline="always")
def _rho_w(r2, s2, code):
    """(rho(r), weight rho'(r^2)) of one squared residual for loss ``code`` at squared scale s2."""
    if code == 0:
        return 0.5 * s2 * np.log1p(r2 / s2), 1.0 / (1.0 + r2 / s2)
    if code == 1:
        if r2 <= s2:
            return 0.5 * r2, 1.0
        r = np.sqrt(r2)
        s = np.sqrt(s2)
        return s * r - 0.5 * s2, s / r
    return 0.5 * r2, 1.0


@nb.njit(cache=True, nogil=True)
def _cost_kernel(E, x1, x2, s2, code, pw):
    """Robust cost sum(pw_i rho(sampson_i)) of E over normalised points x1, x2 (N, 2); pw (N,) or empty."""
    weighted = pw.shape[0] == x1.shape[0]
    total = 0.0
    for i in range(x1.shape[0]):
        c, d = sampson_terms(E, x1[i, 0], x1[i, 1], x2[i, 0], x2[i, 1])
        if d < 1e-300:
            d = 1e-300
        rho, _ = _rho_w(c * c / d, s2, code)
        total += pw[i] * rho if weighted else rho
    return total


@nb.njit(cache=True, nogil=True)
def _normal_kernel(E, G, x1, x2, s2, code, pw):
    """Gauss-Newton normal equations (H = J^T W J (5,5), g = J^T W r (5,)) of the robust Sampson cost.

    W = diag(pw_i rho'(r_i^2)); pw (N,) per-point weights or an empty array for all ones.
    """
    weighted = pw.shape[0] == x1.shape[0]
    H = np.zeros((5, 5))
    g = np.zeros(5)
    J = np.empty(5)
    for i in range(x1.shape[0]):
        u1, v1, u2, v2 = x1[i, 0], x1[i, 1], x2[i, 0], x2[i, 1]
        a0 = E[0, 0] * u1 + E[0, 1] * v1 + E[0, 2]
        a1 = E[1, 0] * u1 + E[1, 1] * v1 + E[1, 2]
        a2 = E[2, 0] * u1 + E[2, 1] * v1 + E[2, 2]
        b0 = E[0, 0] * u2 + E[1, 0] * v2 + E[2, 0]
        b1 = E[0, 1] * u2 + E[1, 1] * v2 + E[2, 1]
        c = u2 * a0 + v2 * a1 + a2
        d = a0 * a0 + a1 * a1 + b0 * b0 + b1 * b1
        if d < 1e-300:
            continue
        sd = np.sqrt(d)
        r = c / sd
        _, w = _rho_w(r * r, s2, code)
        if weighted:
            w *= pw[i]
        k = 0.5 * c / (d * sd)
        for j in range(5):
            ga0 = G[j, 0, 0] * u1 + G[j, 0, 1] * v1 + G[j, 0, 2]
            ga1 = G[j, 1, 0] * u1 + G[j, 1, 1] * v1 + G[j, 1, 2]
            ga2 = G[j, 2, 0] * u1 + G[j, 2, 1] * v1 + G[j, 2, 2]
            gb0 = G[j, 0, 0] * u2 + G[j, 1, 0] * v2 + G[j, 2, 0]
            gb1 = G[j, 0, 1] * u2 + G[j, 1, 1] * v2 + G[j, 2, 1]
            dc = u2 * ga0 + v2 * ga1 + ga2
            dd = 2.0 * (a0 * ga0 + a1 * ga1 + b0 * gb0 + b1 * gb1)
            J[j] = dc / sd - k * dd
        for a in range(5):
            wa = w * J[a]
            g[a] += wa * r
            for b in range(a, 5):
                H[a, b] += wa * J[b]
    for a in range(5):
        for b in range(a):
            H[a, b] = H[b, a]
    return H, g


@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _skew_nb(v):
    S = np.zeros((3, 3))
    S[0, 1] = -v[2]
    S[0, 2] = v[1]
    S[1, 0] = v[2]
    S[1, 2] = -v[0]
    S[2, 0] = -v[1]
    S[2, 1] = v[0]
    return S


@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _exp_nb(w):
    theta = np.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    W = _skew_nb(w)
    W2 = _mm3(W, W)
    if theta < 1e-8:
        a, b = 1.0, 0.5
    else:
        a, b = np.sin(theta) / theta, (1.0 - np.cos(theta)) / (theta * theta)
    out = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            out[i, j] = a * W[i, j] + b * W2[i, j]
    for k in range(3):
        out[k, k] += 1.0
    return out


@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _basis_nb(t):
    k = 0
    if abs(t[1]) < abs(t[k]):
        k = 1
    if abs(t[2]) < abs(t[k]):
        k = 2
    e = np.zeros(3)
    e[k] = 1.0
    b1 = _cross3(t, e)
    nb1 = np.sqrt(b1[0] * b1[0] + b1[1] * b1[1] + b1[2] * b1[2])
    for k in range(3):
        b1[k] /= nb1
    b2 = _cross3(t, b1)
    return b1, b2


@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _solve_spd(A, g):
    """x with A x = g for a symmetric positive definite 5x5 A (Cholesky); ok False if not SPD."""
    n = A.shape[0]
    L = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1):
            acc = A[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            if i == j:
                if acc <= 0.0:
                    return np.zeros(n), False
                L[i, i] = np.sqrt(acc)
            else:
                L[i, j] = acc / L[j, j]
    y = np.zeros(n)
    for i in range(n):
        acc = g[i]
        for k in range(i):
            acc -= L[i, k] * y[k]
        y[i] = acc / L[i, i]
    x = np.zeros(n)
    for i in range(n - 1, -1, -1):
        acc = y[i]
        for k in range(i + 1, n):
            acc -= L[k, i] * x[k]
        x[i] = acc / L[i, i]
    return x, True


@nb.njit(cache=True, nogil=True)
def _lm_kernel(R, t, x1, x2, s2, code, max_iterations, pw):
    """Levenberg-Marquardt on (R, t) (see the module docstring); returns (R, t, initial, final, iterations)."""
    initial = _cost_kernel(_mm3(_skew_nb(t), R), x1, x2, s2, code, pw)
    cur_R = R.copy()
    cur_t = t.copy()
    cur = initial
    lam = 1e-4
    it = 0
    G = np.empty((5, 3, 3))
    ek = np.empty(3)
    ng = np.empty(5)
    new_t = np.empty(3)
    while it < max_iterations:
        it += 1
        b1, b2 = _basis_nb(cur_t)
        TR = _mm3(_skew_nb(cur_t), cur_R)
        for k in range(3):
            for j in range(3):
                ek[j] = 1.0 if j == k else 0.0
            _set3(G, k, _mm3(TR, _skew_nb(ek)))
        _set3(G, np.int64(3), _mm3(_skew_nb(b1), cur_R))
        _set3(G, np.int64(4), _mm3(_skew_nb(b2), cur_R))
        H, g = _normal_kernel(TR, G, x1, x2, s2, code, pw)
        improved = False
        rel = 0.0
        for _ in range(8):
            A = H.copy()
            for k in range(5):
                A[k, k] += lam * (H[k, k] + 1e-12)
            for k in range(5):
                ng[k] = -g[k]
            delta, ok = _solve_spd(A, ng)
            if not ok:
                lam *= 10.0
                continue
            new_R = _mm3(cur_R, _exp_nb(delta[:3]))
            nv = np.sqrt(delta[3] * delta[3] + delta[4] * delta[4])
            cn, sn = (1.0, 1.0) if nv < 1e-12 else (np.cos(nv), np.sin(nv) / nv)
            for k in range(3):  # t + v, or cos(|v|) t + sin(|v|) / |v| v, for v = delta_3 b1 + delta_4 b2
                v = delta[3] * b1[k] + delta[4] * b2[k]
                new_t[k] = cur_t[k] + v if nv < 1e-12 else cn * cur_t[k] + sn * v
            nt = np.sqrt(new_t[0] * new_t[0] + new_t[1] * new_t[1] + new_t[2] * new_t[2])
            for k in range(3):
                new_t[k] /= nt
            c = _cost_kernel(_mm3(_skew_nb(new_t), new_R), x1, x2, s2, code, pw)
            if c < cur:
                rel = (cur - c) / max(cur, 1e-300)
                cur_R, cur_t, cur = new_R, new_t.copy(), c
                lam = max(lam * 0.1, 1e-10)
                improved = True
                break
            lam *= 10.0
        if not improved or rel < 1e-7:
            break
    return cur_R, cur_t, initial, cur, it


@dataclass
class RefineResult:
    """Outcome of :func:`refine_relative_pose`: refined (R, t), costs before/after, iterations, whether kept."""
    R: np.ndarray
    t: np.ndarray
    initial_cost: float
    final_cost: float
    iterations: int
    improved: bool


def refine_relative_pose(R, t, x1n, x2n, *, scale: float, loss: str = "cauchy",
                         max_iterations: int = 10, weights=None) -> RefineResult:
    """Refine (R, t) by robust Levenberg-Marquardt on the Sampson error (normalised coordinates).

    ``x1n``, ``x2n`` (N, 2) are normalised points (typically the RANSAC inliers), ``scale`` the
    loss scale in normalised units (the threshold), ``loss`` "cauchy" | "huber" | "ls".
    The returned pose is the input one unless the robust cost decreased (``improved``).
    """
    R = np.asarray(R, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    t = t / np.linalg.norm(t)
    if loss not in _LOSS_CODES:
        raise ValueError(f"loss must be 'cauchy', 'huber' or 'ls'; got {loss!r}")
    code = _LOSS_CODES[loss]
    s2 = float(scale) ** 2
    x1 = np.ascontiguousarray(x1n, dtype=np.float64)
    x2 = np.ascontiguousarray(x2n, dtype=np.float64)
    pw = np.zeros(0) if weights is None else np.ascontiguousarray(weights, dtype=np.float64).reshape(-1)
    if weights is not None and pw.shape[0] != x1.shape[0]:
        raise ValueError(f"weights must have one value per point ({x1.shape[0]}), got {pw.shape[0]}")

    if len(x1) < 5:
        c = _cost_kernel(skew(t) @ R, x1, x2, s2, code, pw)
        return RefineResult(R, t, c, c, 0, False)
    cur_R, cur_t, initial, cur_cost, it = _lm_kernel(np.ascontiguousarray(R), t, x1, x2, s2, code,
                                                     int(max_iterations), pw)
    if not np.isfinite(cur_cost):
        return RefineResult(R, t, initial, initial, it, False)
    if cur_cost < initial:
        # re-orthonormalise the rotation (exp-map updates keep it orthonormal to rounding): two Newton-Schulz
        # steps of the polar decomposition, R <- R (3 I - R^T R) / 2, converge quadratically from there
        for _ in range(2):
            cur_R = 0.5 * cur_R @ (3.0 * np.eye(3) - cur_R.T @ cur_R)
        return RefineResult(cur_R, cur_t, initial, cur_cost, it, True)
    return RefineResult(R, t, initial, initial, it, False)

