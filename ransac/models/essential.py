"""Essential matrix between two calibrated views: parameters E (3, 3), x2n^T E x1n = 0.

Data rows are correspondences ``[x1n, y1n, x2n, y2n]`` in *normalised* image coordinates
(K^-1 applied to pixels, z = 1 dropped). Relative pose convention X2 = R @ X1 + t, E = [t]x R.
Residuals are Sampson distances in normalised units: a pixel threshold is converted by the API as
``threshold_px / f_mean`` (the mean focal length of both cameras, as OpenCV does with one camera).
"""
from __future__ import annotations

import numba as nb
import numpy as np

from ransac.geometry import sampson_score_kernel, sampson_terms
from ransac.models._pairs import PointPairRows

_SOLVERS = ("5pt", "8pt")


class EssentialModel(PointPairRows):
    """Essential matrix from >= 5 (``solver="5pt"``) or >= 8 (``solver="8pt"``) calibrated correspondences.

    Minimal fit: every real solution of the five-point problem (up to 10 per sample), or the eight-point
    solution projected onto the essential manifold. Non-minimal fit: weighted eight-point least squares
    projected onto the manifold (two equal singular values, one zero). Residual: Sampson distance.
    ``score`` is the engine's fast-path hook (fused numba Sampson kernel, no (M, N) matrix).
    """

    param_shape = (3, 3)
    #: coordinates per point of a data row (the significance test's background, ransac.significance)
    point_dim = 2
    # Non-minimal fit with ``nonlinear_scale`` (normalised units, the threshold): the eight-point E is
    # decomposed (cheirality on the given rows) and polished by a few Cauchy-robust Levenberg-Marquardt
    # steps on the Sampson error (ransac.refine_pose) -- the algebraic eight-point error is biased, most
    # of all for forward motion, and LO-RANSAC keeps whichever refit scores best.

    def __init__(self, solver: str = "5pt", nonlinear_scale: float | None = None, nonlinear_iterations: int = 3):
        if solver not in _SOLVERS:
            raise ValueError(f"solver must be one of {', '.join(map(repr, _SOLVERS))}; got {solver!r}")
        self.solver = solver
        # fit(): eight-point, then (if a scale is given) a few robust LM steps on the Sampson error
        self.nonlinear_scale = nonlinear_scale
        self.nonlinear_iterations = int(nonlinear_iterations)
        if nonlinear_scale is not None:
            # LO-RANSAC (ransac.refine.local_optimize) with fits that are LM-polished: two threshold steps and
            # one final refit (instead of 4 + 3) gave the same errors 10-15% faster at 50% outliers, N = 200
            self.lo_factors = (3.0, 1.0)
            self.lo_final_iterations = 1
        self.sample_size = 5 if solver == "5pt" else 8

    def minimal_fit(self, data: np.ndarray, samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x1, x2 = self._xy(data)
        samples = np.ascontiguousarray(samples, dtype=np.int64)
        if self.solver == "5pt":
            from ransac.solvers.five_point import five_point_batch

            Es, owner = five_point_batch(x1, x2, samples)
        else:
            Es, owner = _eight_point_samples(x1, x2, samples)
        return Es, owner

    def fit(self, data: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray | None:
        data = np.asarray(data, dtype=np.float64)
        if len(data) < 8:
            return None
        x1 = np.ascontiguousarray(data[:, 0:2])
        x2 = np.ascontiguousarray(data[:, 2:4])
        if self.nonlinear_scale is None:
            return _eight_point_weighted(x1, x2, weights)
        E = _eight_point_fast(x1, x2, weights)
        if E is None:
            return None
        return _sampson_polish(E, x1, x2, weights, self.nonlinear_scale, self.nonlinear_iterations)

    def residuals(self, models: np.ndarray, data: np.ndarray) -> np.ndarray:
        x1, x2 = self._xy(data)
        models = np.ascontiguousarray(np.asarray(models, dtype=np.float64).reshape(-1, 3, 3))
        return sampson_residuals_kernel(models, x1, x2)

    def score(self, models: np.ndarray, data: np.ndarray, threshold: float, scoring: str):
        x1, x2 = self._xy(data)
        models = np.ascontiguousarray(np.asarray(models, dtype=np.float64).reshape(-1, 3, 3))
        return sampson_score_kernel(models, x1, x2, float(threshold), scoring == "msac")

    #: MAGSAC++ (scoring="magsac", ransac.magsac): the Sampson distance is a residual in R^4
    magsac_dof = 4

    def magsac_score(self, models: np.ndarray, data: np.ndarray, threshold: float):
        from ransac.magsac import SIGMA_QUANTILE, sampson_magsac_kernel

        x1, x2 = self._xy(data)
        models = np.ascontiguousarray(np.asarray(models, dtype=np.float64).reshape(-1, 3, 3))
        return sampson_magsac_kernel(models, x1, x2, float(threshold), 4, SIGMA_QUANTILE[4])


@nb.njit(cache=True, nogil=True)
def sampson_residuals_kernel(Es, x1, x2):
    """Sampson distances (M, N) of every model in Es (M, 3, 3) to the points x1, x2 (N, 2) (compiled).

    Same formula as :func:`ransac.geometry.sampson_distance`; a vanishing denominator gives +inf.
    """
    M = Es.shape[0]
    N = x1.shape[0]
    out = np.empty((M, N))
    for m in range(M):
        E = Es[m]
        for i in range(N):
            e, den = sampson_terms(E, x1[i, 0], x1[i, 1], x2[i, 0], x2[i, 1])
            out[m, i] = abs(e) / np.sqrt(den) if den > 0.0 else np.inf
    return out


def _eight_point_samples(x1, x2, samples):
    from ransac.solvers.eight_point import eight_point_batch

    return eight_point_batch(x1, x2, samples)


def _eight_point_weighted(x1, x2, weights):
    from ransac.solvers.eight_point import eight_point

    return eight_point(x1, x2, weights)


@nb.njit(cache=True, nogil=True)
def _epipolar_normal_matrix(x1, x2, w):
    """A^T W A (9, 9) of the linear epipolar system x2^T E x1 = 0 (rows outer(x2h, x1h)); w (N,) or empty."""
    A = np.zeros((9, 9))
    a = np.empty(9)
    weighted = w.shape[0] == x1.shape[0]
    for i in range(x1.shape[0]):
        u1, v1, u2, v2 = x1[i, 0], x1[i, 1], x2[i, 0], x2[i, 1]
        a[0], a[1], a[2] = u2 * u1, u2 * v1, u2
        a[3], a[4], a[5] = v2 * u1, v2 * v1, v2
        a[6], a[7], a[8] = u1, v1, 1.0
        wi = w[i] if weighted else 1.0
        for j in range(9):
            wa = wi * a[j]
            for k in range(j, 9):
                A[j, k] += wa * a[k]
    for j in range(9):
        for k in range(j):
            A[j, k] = A[k, j]
    return A


def _eight_point_fast(x1, x2, weights):
    """Weighted linear eight-point E on normalised points (no Hartley scaling: they are already ~unit),
    projected onto the essential manifold; the starting point of the LM polish. None when degenerate."""
    w = np.zeros(0) if weights is None else np.ascontiguousarray(weights, dtype=np.float64)
    if weights is not None and np.count_nonzero(w > 0) < 8:
        return None
    ev, V = np.linalg.eigh(_epipolar_normal_matrix(x1, x2, w))
    if not np.isfinite(ev).all() or ev[1] <= 1e-14 * max(ev[-1], 1e-300):
        return None
    U, _, Vt = np.linalg.svd(V[:, 0].reshape(3, 3))
    E = U @ np.diag([1.0, 1.0, 0.0]) @ Vt
    return E / np.sqrt(2.0)


def _sampson_polish(E, x1, x2, weights, scale, iterations):
    from ransac.refine_pose import refine_relative_pose, skew

    # any of the four decompositions will do: they all give +-E, and the Sampson cost ignores the sign
    R, t = any_pose(E)
    res = refine_relative_pose(R, t, x1, x2, scale=scale, loss="cauchy", max_iterations=iterations,
                               weights=weights)
    E2 = skew(res.t) @ res.R
    return E2 / np.linalg.norm(E2)


def any_pose(E: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One (R, t) with [t]x R = +-E (no cheirality test; use ransac.geometry.choose_pose for that)."""
    U, _, Vt = np.linalg.svd(E)
    if np.linalg.det(U) < 0:
        U = -U
    if np.linalg.det(Vt) < 0:
        Vt = -Vt
    W = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    return U @ W @ Vt, U[:, 2].copy()
