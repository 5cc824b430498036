"""Rigid (or similarity) 3-D transform: parameters T_dst_src (4, 4), ``dst = s R src + t``.

Data rows are ``[src x, y, z, dst x, y, z]``; the residual is the distance
``||dst - (s R src + t)||`` in the units of the points.
"""
from __future__ import annotations

import numba
import numpy as np

from ransac.models._score import score_kernel
from ransac.models.homography import kernel_layout
from ransac.solvers.kabsch import kabsch, to_matrix


#: pairs per block: a block of rows stays in L1 while every model is scored on it
_BLOCK = 512


@numba.njit(inline="always")
def _params(T, m):
    # the 12 entries as scalars: indexing the (4, 4) view in the point loop lets LLVM reassociate
    # the sums differently (costs not bit-identical to this form), at the same speed
    return (T[m, 0, 0], T[m, 0, 1], T[m, 0, 2], T[m, 1, 0], T[m, 1, 1], T[m, 1, 2],
            T[m, 2, 0], T[m, 2, 1], T[m, 2, 2], T[m, 0, 3], T[m, 1, 3], T[m, 2, 3])


@numba.njit(inline="always")
def _residual2(p, X, i):
    """Squared distance ||dst - (s R src + t)||^2 of pair row i under p = (s R row-major, t)."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22, tx, ty, tz = p
    ex = r00 * X[i, 0] + r01 * X[i, 1] + r02 * X[i, 2] + tx - X[i, 3]
    ey = r10 * X[i, 0] + r11 * X[i, 1] + r12 * X[i, 2] + ty - X[i, 4]
    ez = r20 * X[i, 0] + r21 * X[i, 1] + r22 * X[i, 2] + tz - X[i, 5]
    return ex * ex + ey * ey + ez * ez


#: cost and inlier count of transforms T (M, 4, 4) on pairs X (N, 6) (ransac.models._score)
_score_kernel = score_kernel("rigid_score", _residual2, _BLOCK, params=_params, module=__name__)


class RigidModel:
    """Rigid transform (``with_scale=False``) or similarity (``with_scale=True``) from point pairs.

    Minimal fit: Kabsch / Umeyama on 3 pairs (collinear samples give none).
    Non-minimal fit: weighted Kabsch / Umeyama on all pairs. R is always a
    proper rotation (det = +1).
    """

    sample_size = 3
    param_shape = (4, 4)
    data_dim = 6
    #: coordinates per point of a data row (the significance test's background, ransac.significance)
    point_dim = 3

    def __init__(self, with_scale: bool = False):
        self.with_scale = bool(with_scale)

    def _solve(self, data, samples):
        p = data[samples]                                   # (B, 3, 6)
        return kabsch(p[..., 0:3], p[..., 3:6], with_scale=self.with_scale)

    def valid_samples(self, data: np.ndarray, samples: np.ndarray) -> np.ndarray:
        """False for samples whose source (or, with scale, destination) points are collinear."""
        p = data[samples]
        ok = _non_collinear(p[..., 0:3])
        if self.with_scale:
            ok &= _non_collinear(p[..., 3:6])
        return ok

    def minimal_fit(self, data: np.ndarray, samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        R, t, s, ok = self._solve(data, samples)
        idx = np.flatnonzero(ok)
        return to_matrix(R[idx], t[idx], s[idx]), idx

    def fit(self, data: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray | None:
        data = np.asarray(data, dtype=np.float64)
        if weights is not None:
            weights = np.asarray(weights, dtype=np.float64)
            if (weights > 0).sum() < 3:
                return None
        elif len(data) < 3:
            return None
        R, t, s, ok = kabsch(data[:, 0:3], data[:, 3:6], weights, with_scale=self.with_scale)
        if not ok:
            return None
        return to_matrix(R, t, s)

    def residuals(self, models: np.ndarray, data: np.ndarray) -> np.ndarray:
        T = np.asarray(models, dtype=np.float64).reshape(-1, 4, 4)
        src = data[:, 0:3]
        dst = data[:, 3:6]
        out = np.zeros((len(T), len(data)))
        for k in range(3):
            # k-th coordinate of every transformed point for every model: (M, N)
            e = T[:, k, :3] @ src.T
            e += T[:, k, 3:4]
            e -= dst[:, k]
            out += e * e
        return np.sqrt(out, out=out)

    def score(self, models: np.ndarray, data: np.ndarray, threshold: float, scoring: str):
        """Fused scoring ``(cost (M,), num_inliers (M,))`` without the (M, N) residual matrix.

        MSAC cost is ``sum(min(r^2, t^2))``, RANSAC cost is ``-num_inliers`` (inlier: r <= threshold).
        """
        T = np.ascontiguousarray(np.asarray(models, dtype=np.float64).reshape(-1, 4, 4))
        X = kernel_layout(data, 6)
        cost = np.empty(len(T))
        count = np.empty(len(T), dtype=np.int64)
        _score_kernel(T, X, float(threshold) ** 2, scoring == "msac", np.inf, cost, count)
        return cost, count


def _non_collinear(p: np.ndarray) -> np.ndarray:
    """(B,) True where the 3 points of each (B, 3, 3) sample span a triangle."""
    a = p[:, 1] - p[:, 0]
    b = p[:, 2] - p[:, 0]
    n = np.cross(a, b)
    nn = np.sqrt((n * n).sum(axis=1))
    return nn > 1e-9 * np.sqrt((a * a).sum(axis=1) * (b * b).sum(axis=1))
