"""MAGSAC++ sigma-consensus scoring: a quality that marginalises over the noise scale (Barath et al., CVPR 2020).

With ``scoring="magsac"`` the engine's ``threshold`` is the *largest* plausible inlier residual tau_max (the
user's upper bound, not a tuned value): the noise scale sigma is taken as unknown and uniform on
(0, sigma_max], sigma_max = tau_max / k, k the 0.99 quantile of the chi distribution with ``dof`` degrees of
freedom (dof 2: 3.035, 3: 3.368, 4: 3.644; as MAGSAC++ and OpenCV's USAC_MAGSAC). Marginalising the
inlier likelihood over sigma gives, for a residual r <= tau_max, with x = r^2 / (2 sigma_max^2),

    rho(r) = sigma_max^2 / 2 * lgamma_a(x) + r^2 / 4 * (ugamma_b(x) - ugamma_b(k^2 / 2)),

a = (dof + 1) / 2, b = (dof - 1) / 2 (lower / upper incomplete gamma functions, unnormalised), and the
constant rho(tau_max) beyond. Costs here are rescaled so that an outlier costs tau_max^2 (as in MSAC), so the
numbers compare with MSAC costs. rho is smooth and grows like r^2 near 0 and flattens towards tau_max: a
model is not judged by one hard cut, so a threshold several times too large costs little.
The IRLS weight of the sigma-consensus++ refit is w(r) = ugamma_b(x) - ugamma_b(k^2 / 2) (0 beyond tau_max).

Closed forms (no table, no scipy) for dof in {2, 3, 4}: the incomplete gamma functions of orders 0.5 .. 2.5
reduce to erf / exp. Kernels are numba-compiled and batched over models x rows.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

#: 0.99 quantile of the chi distribution (sqrt of chi-square) by degrees of freedom
SIGMA_QUANTILE = {2: 3.034854, 3: 3.368214, 4: 3.643721}
_SQRT_PI = math.sqrt(math.pi)


@nb.njit(cache=True, nogil=True, inline="always")
def _lower_a(x, dof):
    """Lower incomplete gamma gamma((dof + 1) / 2, x), unnormalised."""
    if dof == 2:
        s = math.sqrt(x)
        return 0.5 * _SQRT_PI * math.erf(s) - s * math.exp(-x)
    if dof == 3:
        return 1.0 - (1.0 + x) * math.exp(-x)
    s = math.sqrt(x)
    g15 = 0.5 * _SQRT_PI * math.erf(s) - s * math.exp(-x)
    return 1.5 * g15 - x * s * math.exp(-x)


@nb.njit(cache=True, nogil=True, inline="always")
def _upper_b(x, dof):
    """Upper incomplete gamma Gamma((dof - 1) / 2, x), unnormalised."""
    if dof == 2:
        return _SQRT_PI * math.erfc(math.sqrt(x))
    if dof == 3:
        return math.exp(-x)
    s = math.sqrt(x)
    return 0.5 * _SQRT_PI * math.erfc(s) + s * math.exp(-x)


@nb.njit(cache=True, nogil=True)
def magsac_constants(threshold, dof, k):
    """(tau^2, 1 / (2 sigma_max^2), Gamma_b(k^2/2), scale) with scale making the outlier loss tau^2."""
    sigma2 = (threshold / k) ** 2
    t2 = threshold * threshold
    ub_k = _upper_b(0.5 * k * k, dof)
    out = 0.5 * sigma2 * _lower_a(0.5 * k * k, dof)
    return t2, 0.5 / sigma2, ub_k, t2 / out, sigma2


@nb.njit(cache=True, nogil=True, inline="always")
def _rho(r2, t2, inv2s2, ub_k, scale, sigma2, dof):
    if not r2 < t2:
        return t2
    x = r2 * inv2s2
    return scale * (0.5 * sigma2 * _lower_a(x, dof) + 0.25 * r2 * (_upper_b(x, dof) - ub_k))


@nb.njit(cache=True, nogil=True)
def magsac_cost_kernel(res, threshold, dof, k):
    """Cost (M,) (sum of rho, outliers and NaN at tau^2) and inlier count r <= tau (M,) of residuals (M, N)."""
    t2, inv2s2, ub_k, scale, sigma2 = magsac_constants(threshold, dof, k)
    M, N = res.shape
    cost = np.empty(M)
    cnt = np.zeros(M, dtype=np.int64)
    for m in range(M):
        acc = 0.0
        c = 0
        for i in range(N):
            r = res[m, i]
            r2 = r * r
            acc += _rho(r2, t2, inv2s2, ub_k, scale, sigma2, dof)
            if r <= threshold:
                c += 1
        cost[m] = acc
        cnt[m] = c
    return cost, cnt


@nb.njit(cache=True, nogil=True)
def magsac_weights_kernel(r, threshold, dof, k):
    """sigma-consensus++ IRLS weights (N,) of residuals r (N,): Gamma_b(x) - Gamma_b(k^2/2), 0 beyond tau."""
    t2, inv2s2, ub_k, scale, sigma2 = magsac_constants(threshold, dof, k)
    w = np.zeros(r.shape[0])
    for i in range(r.shape[0]):
        r2 = r[i] * r[i]
        if r2 < t2:
            w[i] = _upper_b(r2 * inv2s2, dof) - ub_k
    return w


@nb.njit(cache=True, nogil=True)
def sampson_magsac_kernel(Fs, x1, x2, threshold, dof, k):
    """Fused Sampson + MAGSAC++ scoring: cost (M,) and inlier count (Sampson <= threshold) (M,)."""
    t2, inv2s2, ub_k, scale, sigma2 = magsac_constants(threshold, dof, k)
    M = Fs.shape[0]
    N = x1.shape[0]
    cost = np.empty(M)
    cnt = np.zeros(M, dtype=np.int64)
    for m in range(M):
        F = Fs[m]
        acc = 0.0
        c = 0
        for i in range(N):
            u1, v1, u2, v2 = x1[i, 0], x1[i, 1], x2[i, 0], x2[i, 1]
            a0 = F[0, 0] * u1 + F[0, 1] * v1 + F[0, 2]
            a1 = F[1, 0] * u1 + F[1, 1] * v1 + F[1, 2]
            a2 = F[2, 0] * u1 + F[2, 1] * v1 + F[2, 2]
            b0 = F[0, 0] * u2 + F[1, 0] * v2 + F[2, 0]
            b1 = F[0, 1] * u2 + F[1, 1] * v2 + F[2, 1]
            e = u2 * a0 + v2 * a1 + a2
            den = a0 * a0 + a1 * a1 + b0 * b0 + b1 * b1
            if den > 0.0:
                r2 = e * e / den
                acc += _rho(r2, t2, inv2s2, ub_k, scale, sigma2, dof)
                if r2 < t2:
                    c += 1
            else:
                acc += t2
        cost[m] = acc
        cnt[m] = c
    return cost, cnt


def model_dof(model) -> int:
    """Degrees of freedom of a model's residual for MAGSAC++ (``model.magsac_dof``; default 2)."""
    d = int(getattr(model, "magsac_dof", 2))
    if d not in SIGMA_QUANTILE:
        raise ValueError(f"magsac_dof must be one of {sorted(SIGMA_QUANTILE)}, got {d}")
    return d


def magsac_cost(res: np.ndarray, threshold: float, dof: int = 2):
    """(cost (M,), inlier count (M,)) of a residual matrix (M, N) (or (N,)) under MAGSAC++ at tau = threshold."""
    res = np.ascontiguousarray(np.atleast_2d(np.asarray(res, dtype=np.float64)))
    return magsac_cost_kernel(res, float(threshold), int(dof), SIGMA_QUANTILE[int(dof)])


def magsac_weights(r: np.ndarray, threshold: float, dof: int = 2) -> np.ndarray:
    """IRLS weights (N,) of residuals (N,) (sigma-consensus++), 0 beyond the threshold."""
    r = np.ascontiguousarray(np.asarray(r, dtype=np.float64).reshape(-1))
    return magsac_weights_kernel(r, float(threshold), int(dof), SIGMA_QUANTILE[int(dof)])
