"""3-D plane: parameters ``(nx, ny, nz, d)`` with unit normal n and ``n . x + d = 0``.

The sign is fixed so that the largest-magnitude component of n is positive.
Residual: the point-to-plane distance ``|n . x + d|`` (data rows ``[x, y, z]``).
"""
from __future__ import annotations

import numba
import numpy as np

from ransac.models._score import score_kernel
from ransac.models.homography import kernel_layout

# |sin| of the angle between the two edge vectors of a sample below this counts as collinear
_COLLINEAR_SIN = 1e-9


#: points per block: a block of rows stays in L1 while every model is scored on it
_BLOCK = 1024


@numba.njit(inline="always")
def _residual2(p, X, i):
    """Squared distance (n . x + d)^2 of point row i to plane p = (nx, ny, nz, d)."""
    r = p[0] * X[i, 0] + p[1] * X[i, 1] + p[2] * X[i, 2] + p[3]
    return r * r


#: cost and inlier count of planes P (M, 4) on points X (N, 3) (ransac.models._score)
_score_kernel = score_kernel("plane_score", _residual2, _BLOCK, module=__name__)


@numba.njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _weighted_scatter(x, w):
    """Weighted centroid c (3,), scatter sum_i w_i (x_i - c)(x_i - c)^T and the number of rows with w > 0.

    ``w`` empty means unit weights; rows with w <= 0 are ignored. Two passes (centroid,
    then centred moments) keep the scatter accurate for data far from the origin.
    """
    n = x.shape[0]
    unit = w.shape[0] == 0
    sw = 0.0
    c = np.zeros(3)
    count = 0
    for i in range(n):
        wi = 1.0 if unit else w[i]
        if wi > 0:
            sw += wi
            count += 1
            for j in range(3):
                c[j] += wi * x[i, j]
    S = np.zeros((3, 3))
    if count == 0:
        return c, S, 0
    for j in range(3):
        c[j] /= sw
    s00 = s01 = s02 = s11 = s12 = s22 = 0.0
    for i in range(n):
        wi = 1.0 if unit else w[i]
        if wi > 0:
            a = x[i, 0] - c[0]
            b = x[i, 1] - c[1]
            d = x[i, 2] - c[2]
            s00 += wi * a * a
            s01 += wi * a * b
            s02 += wi * a * d
            s11 += wi * b * b
            s12 += wi * b * d
            s22 += wi * d * d
    S[0, 0] = s00
    S[0, 1] = S[1, 0] = s01
    S[0, 2] = S[2, 0] = s02
    S[1, 1] = s11
    S[1, 2] = S[2, 1] = s12
    S[2, 2] = s22
    return c, S, count


@numba.njit(cache=True)
def _minimal_kernel(data, samples, eps, out, ok):
    for b in range(samples.shape[0]):
        i0, i1, i2 = samples[b, 0], samples[b, 1], samples[b, 2]
        ax = data[i1, 0] - data[i0, 0]
        ay = data[i1, 1] - data[i0, 1]
        az = data[i1, 2] - data[i0, 2]
        bx = data[i2, 0] - data[i0, 0]
        by = data[i2, 1] - data[i0, 1]
        bz = data[i2, 2] - data[i0, 2]
        nx = ay * bz - az * by
        ny = az * bx - ax * bz
        nz = ax * by - ay * bx
        nn = np.sqrt(nx * nx + ny * ny + nz * nz)
        la = ax * ax + ay * ay + az * az
        lb = bx * bx + by * by + bz * bz
        good = nn > 0 and nn > eps * np.sqrt(la * lb)
        ok[b] = good
        if not good:
            continue
        nx /= nn
        ny /= nn
        nz /= nn
        # canonical sign: the largest |component| positive
        big = nx
        if abs(ny) > abs(big):
            big = ny
        if abs(nz) > abs(big):
            big = nz
        if big < 0:
            nx, ny, nz = -nx, -ny, -nz
        # offset from the sample's centroid (symmetric in the three points)
        cx = (data[i0, 0] + data[i1, 0] + data[i2, 0]) / 3.0
        cy = (data[i0, 1] + data[i1, 1] + data[i2, 1]) / 3.0
        cz = (data[i0, 2] + data[i1, 2] + data[i2, 2]) / 3.0
        out[b, 0] = nx
        out[b, 1] = ny
        out[b, 2] = nz
        out[b, 3] = -(nx * cx + ny * cy + nz * cz)


def _minimal_planes(data, samples):
    """Planes (B, 4) through each 3-point sample and the (B,) mask of non-collinear samples."""
    data = np.ascontiguousarray(data, dtype=np.float64)
    samples = np.ascontiguousarray(samples, dtype=np.int64)
    out = np.zeros((len(samples), 4))
    ok = np.zeros(len(samples), dtype=np.bool_)
    _minimal_kernel(data, samples, _COLLINEAR_SIN, out, ok)
    return out, ok


@numba.njit(cache=True)
def _fit_kernel(x, w):
    """Total-least-squares plane (4,) of the rows of x with weights w (empty: unit), and ok."""
    c, S, count = _weighted_scatter(x, w)
    plane = np.zeros(4)
    if count < 3:
        return plane, False
    ev, V = np.linalg.eigh(S)
    # need a unique smallest direction with two well-spread in-plane directions
    if not (np.isfinite(ev[0]) and np.isfinite(ev[2]) and ev[1] > 1e-12 * max(ev[2], 1e-300)):
        return plane, False
    n0, n1, n2 = V[0, 0], V[1, 0], V[2, 0]
    big = n0
    if abs(n1) > abs(big):
        big = n1
    if abs(n2) > abs(big):
        big = n2
    if big < 0:                        # canonical sign (see the module docstring)
        n0, n1, n2 = -n0, -n1, -n2
    plane[0] = n0
    plane[1] = n1
    plane[2] = n2
    plane[3] = -(n0 * c[0] + n1 * c[1] + n2 * c[2])
    return plane, True


class PlaneModel:
    """Plane through 3-D points.

    Minimal fit: the plane through 3 points (collinear samples give none).
    Non-minimal fit: weighted centroid plus the eigenvector of the smallest
    eigenvalue of the weighted scatter matrix (total least squares, the SVD fit).
    """

    sample_size = 3
    param_shape = (4,)
    data_dim = 3
    #: coordinates per point of a data row (the significance test's background, ransac.significance)
    point_dim = 3

    def valid_samples(self, data: np.ndarray, samples: np.ndarray) -> np.ndarray:
        """False for samples of three (nearly) collinear or coincident points."""
        models, ok = _minimal_planes(data, samples)
        return ok

    def minimal_fit(self, data: np.ndarray, samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        models, ok = _minimal_planes(data, samples)
        idx = np.flatnonzero(ok)
        return models[idx], idx

    def fit(self, data: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray | None:
        x = np.ascontiguousarray(np.asarray(data, dtype=np.float64)[:, :3])
        if weights is None:
            w = np.empty(0)
        else:
            w = np.ascontiguousarray(np.asarray(weights, dtype=np.float64).reshape(-1))
            if len(w) != len(x):
                raise ValueError(f"weights must have {len(x)} entries, got {len(w)}")
        plane, ok = _fit_kernel(x, w)
        return plane if ok else None

    def residuals(self, models: np.ndarray, data: np.ndarray) -> np.ndarray:
        m = np.asarray(models, dtype=np.float64).reshape(-1, 4)
        r = m[:, :3] @ data[:, :3].T
        r += m[:, 3:4]
        return np.abs(r, out=r)

    def score(self, models: np.ndarray, data: np.ndarray, threshold: float, scoring: str):
        """Fused scoring ``(cost (M,), num_inliers (M,))`` without the (M, N) residual matrix.

        MSAC cost is ``sum(min(r^2, t^2))``, RANSAC cost is ``-num_inliers`` (inlier: r <= threshold).
        """
        P = np.ascontiguousarray(np.asarray(models, dtype=np.float64).reshape(-1, 4))
        X = kernel_layout(data, 3)
        cost = np.empty(len(P))
        count = np.empty(len(P), dtype=np.int64)
        _score_kernel(P, X, float(threshold) ** 2, scoring == "msac", np.inf, cost, count)
        return cost, count
