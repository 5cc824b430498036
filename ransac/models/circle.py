"""2-D circle: parameters ``(cx, cy, r)``; residual is the geometric distance ``| ||p - c|| - r |``."""
from __future__ import annotations

import numba
import numpy as np

from ransac.models._score import score_kernel
from ransac.models.homography import kernel_layout

#: points per block: a block of rows stays in L1 while every model is scored on it
_BLOCK = 1024


@numba.njit(inline="always")
def _residual2(p, X, i):
    """Squared distance (| ||x - c|| - r |)^2 of point row i to circle p = (cx, cy, r)."""
    dx = X[i, 0] - p[0]
    dy = X[i, 1] - p[1]
    r = np.sqrt(dx * dx + dy * dy) - p[2]
    return r * r


#: cost and inlier count of circles P (M, 3) on points X (N, 2) (ransac.models._score)
_score_kernel = score_kernel("circle_score", _residual2, _BLOCK, module=__name__)


# a sample whose doubled triangle area is below this fraction of the product of
# two side lengths (i.e. |sin(angle)| below it) is collinear
_COLLINEAR_SIN = 1e-9


class CircleModel:
    """Circle through 2-D points (data rows ``[x, y]``, any length unit).

    Minimal fit: the circumcircle of 3 points (collinear samples give none).
    Non-minimal fit: Kasa's algebraic fit on centred, scaled points as the
    start, then Gauss-Newton on the weighted geometric distances.
    """

    sample_size = 3
    param_shape = (3,)
    data_dim = 2
    #: coordinates per point of a data row (the significance test's background, ransac.significance)
    point_dim = 2

    def __init__(self, gn_iterations: int = 10):
        self.gn_iterations = int(gn_iterations)

    # -- minimal --------------------------------------------------------------
    @staticmethod
    def _triangle(data, samples):
        p = data[samples]                      # (B, 3, 2)
        a = p[:, 1] - p[:, 0]
        b = p[:, 2] - p[:, 0]
        cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
        la = (a * a).sum(axis=1)
        lb = (b * b).sum(axis=1)
        ok = np.abs(cross) > _COLLINEAR_SIN * np.sqrt(la * lb)
        ok &= (la > 0) & (lb > 0)
        return p, a, b, cross, la, lb, ok

    def valid_samples(self, data: np.ndarray, samples: np.ndarray) -> np.ndarray:
        """False for samples of three (nearly) collinear or coincident points."""
        return self._triangle(data, samples)[-1]

    def minimal_fit(self, data: np.ndarray, samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p, a, b, cross, la, lb, ok = self._triangle(data, samples)
        idx = np.flatnonzero(ok)
        a, b, cross, la, lb = a[idx], b[idx], cross[idx], la[idx], lb[idx]
        # circumcentre relative to p0 (coordinates relative to p0 avoid cancellation)
        inv = 0.5 / cross
        ux = (b[:, 1] * la - a[:, 1] * lb) * inv
        uy = (a[:, 0] * lb - b[:, 0] * la) * inv
        models = np.empty((len(idx), 3))
        models[:, 0] = p[idx, 0, 0] + ux
        models[:, 1] = p[idx, 0, 1] + uy
        models[:, 2] = np.hypot(ux, uy)
        return models, idx

    # -- non-minimal ---------------------------------------------------------
    def fit(self, data: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray | None:
        x = np.asarray(data, dtype=np.float64)[:, :2]
        if weights is None:
            w = np.ones(len(x))
        else:
            w = np.asarray(weights, dtype=np.float64)
            keep = w > 0
            x, w = x[keep], w[keep]
        if len(x) < 3:
            return None
        ws = w.sum()
        c0 = (w[:, None] * x).sum(axis=0) / ws
        y = x - c0
        scale = np.sqrt((w * (y * y).sum(axis=1)).sum() / ws)
        if not scale > 0:
            return None
        y = y / scale
        # Kasa: x^2 + y^2 + D x + E y + F = 0, weighted linear least squares
        sw = np.sqrt(w)
        A = np.column_stack([y, np.ones(len(y))]) * sw[:, None]
        rhs = -(y * y).sum(axis=1) * sw
        sol, _, rank, sv = np.linalg.lstsq(A, rhs, rcond=None)
        if rank < 3 or sv[-1] < 1e-12 * sv[0]:
            return None
        cx, cy = -sol[0] / 2, -sol[1] / 2
        r2 = cx * cx + cy * cy - sol[2]
        if not (r2 > 0 and np.isfinite(r2)):
            return None
        theta = np.array([cx, cy, np.sqrt(r2)])
        theta = self._gauss_newton(y, w, theta)
        if theta is None:
            return None
        return np.array([c0[0] + scale * theta[0], c0[1] + scale * theta[1], scale * abs(theta[2])])

    def _gauss_newton(self, y, w, theta):
        """Weighted Gauss-Newton on r_i = ||y_i - c|| - R (normalised coordinates)."""
        sw = np.sqrt(w)
        cost = None
        for _ in range(self.gn_iterations):
            d = y - theta[:2]
            dist = np.hypot(d[:, 0], d[:, 1])
            dist_safe = np.where(dist > 0, dist, 1.0)
            res = dist - theta[2]
            new_cost = float((w * res * res).sum())
            if cost is not None and new_cost > cost:
                # step increased the cost: undo it and stop
                theta = theta_prev
                break
            if cost is not None and cost - new_cost <= 1e-14 * max(cost, 1e-300):
                break
            cost = new_cost
            J = np.column_stack([-d[:, 0] / dist_safe, -d[:, 1] / dist_safe, -np.ones(len(y))])
            try:
                step, *_ = np.linalg.lstsq(J * sw[:, None], -res * sw, rcond=None)
            except np.linalg.LinAlgError:
                break
            theta_prev = theta
            theta = theta + step
            if not np.isfinite(theta).all():
                return theta_prev if np.isfinite(theta_prev).all() else None
        return theta

    # -- residuals -----------------------------------------------------------
    def residuals(self, models: np.ndarray, data: np.ndarray) -> np.ndarray:
        m = np.asarray(models, dtype=np.float64).reshape(-1, 3)
        dx = data[None, :, 0] - m[:, 0, None]
        dy = data[None, :, 1] - m[:, 1, None]
        return np.abs(np.hypot(dx, dy) - m[:, 2, None])

    def score(self, models: np.ndarray, data: np.ndarray, threshold: float, scoring: str):
        """Fused scoring ``(cost (M,), num_inliers (M,))`` without the (M, N) residual matrix.

        MSAC cost is ``sum(min(r^2, t^2))``, RANSAC cost is ``-num_inliers`` (inlier: r <= threshold).
        """
        P = np.ascontiguousarray(np.asarray(models, dtype=np.float64).reshape(-1, 3))
        X = kernel_layout(data, 2)
        cost = np.empty(len(P))
        count = np.empty(len(P), dtype=np.int64)
        _score_kernel(P, X, float(threshold) ** 2, scoring == "msac", np.inf, cost, count)
        return cost, count
