"""2-D line model: a x + b y + c = 0 with unit normal (a, b); residual = orthogonal distance.

Data rows are points [x, y] (any consistent unit; residuals are in that unit).
Parameters are float64 (3,) = (a, b, c) with a^2 + b^2 = 1, signed so that the
larger-magnitude component of the normal is positive (a canonical form).
"""
from __future__ import annotations

import numba
import numpy as np

from ransac.models._score import score_kernel

#: points per block: a block of rows stays in L1 while every model is scored on it
_BLOCK = 1024


@numba.njit(inline="always")
def _residual2(p, X, i):
    """Squared distance (a x + b y + c)^2 of point row i to line p = (a, b, c)."""
    r = p[0] * X[i, 0] + p[1] * X[i, 1] + p[2]
    return r * r


#: cost and inlier count of lines L (M, 3) on points X (N, 2), with the early exit on ``bound``
#: (ransac.models._score)
_score_kernel = score_kernel("line_score", _residual2, _BLOCK, module=__name__)


@numba.njit(cache=True, error_model="numpy")
def _minimal_kernel(x, samples, eps, out, idx):
    """Lines through the point pairs of ``samples`` (B, 2) into out/idx; returns how many.

    Pairs closer than eps * max(1, largest |coordinate|) give no line; each line has a unit
    normal, signed so that its larger-magnitude component is positive.
    """
    m = 0
    for j in range(samples.shape[0]):
        i0 = samples[j, 0]
        i1 = samples[j, 1]
        px = x[i0, 0]
        py = x[i0, 1]
        qx = x[i1, 0]
        qy = x[i1, 1]
        dx = qx - px
        dy = qy - py
        length = np.hypot(dx, dy)
        scale = max(1.0, max(max(abs(px), abs(py)), max(abs(qx), abs(qy))))
        if not length > eps * scale:
            continue
        a = -dy / length
        b = dx / length
        c = -(a * px + b * py)
        lead = a if abs(a) >= abs(b) else b
        if lead < 0:
            a, b, c = -a, -b, -c
        out[m, 0] = a
        out[m, 1] = b
        out[m, 2] = c
        idx[m] = j
        m += 1
    return m


@numba.njit(cache=True, error_model="numpy")
def _fit_kernel(x, w, eps, out):
    """Weighted TLS line of rows x (N, 2) into out (3,); ``w`` empty = unit weights, w <= 0 rows ignored.

    Two passes (weighted centroid, then centred second moments, normalised by the weight sum)
    keep the scatter accurate far from the origin. Returns False for fewer than 2 rows with
    positive weight or a scatter whose main eigenvalue is below (eps * scale)^2.
    """
    n = x.shape[0]
    unit = w.shape[0] == 0
    sw = 0.0
    sx = 0.0
    sy = 0.0
    used = 0
    for i in range(n):
        wi = 1.0 if unit else w[i]
        if wi > 0.0:
            sw += wi
            sx += wi * x[i, 0]
            sy += wi * x[i, 1]
            used += 1
    if used < 2:
        return False
    mx = sx / sw
    my = sy / sw
    sxx = 0.0
    sxy = 0.0
    syy = 0.0
    for i in range(n):
        wi = 1.0 if unit else w[i]
        if wi > 0.0:
            dx = x[i, 0] - mx
            dy = x[i, 1] - my
            sxx += wi * dx * dx
            sxy += wi * dx * dy
            syy += wi * dy * dy
    sxx /= sw
    sxy /= sw
    syy /= sw
    # eigen-decomposition of the 2x2 scatter in closed form: main axis at angle theta
    half = 0.5 * (sxx - syy)
    radius = np.hypot(half, sxy)
    lam_max = 0.5 * (sxx + syy) + radius
    scale = max(1.0, max(abs(mx), abs(my)))
    if not np.isfinite(lam_max) or lam_max <= (eps * scale) ** 2:
        return False
    theta = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)
    a = -np.sin(theta)                   # normal = main axis rotated by 90 degrees
    b = np.cos(theta)
    c = -(a * mx + b * my)
    if (abs(a) >= abs(b) and a < 0) or (abs(a) < abs(b) and b < 0):
        a, b, c = -a, -b, -c
    out[0] = a
    out[1] = b
    out[2] = c
    return True


class LineModel:
    """2 points define a line; orthogonal-distance residuals; weighted total-least-squares refit.

    Minimal samples with (numerically) coincident points give no candidate.
    """

    sample_size = 2
    param_shape = (3,)
    data_dim = 2
    #: coordinates per point of a data row (the significance test's background, ransac.significance)
    point_dim = 2

    #: two points closer than this (relative to their magnitude, min 1) are coincident
    eps = 1e-10

    def minimal_fit(self, data: np.ndarray, samples: np.ndarray):
        x = np.asarray(data, dtype=np.float64)
        if x.shape[1] != 2:
            x = x[:, :2]
        x = np.ascontiguousarray(x)
        smp = np.ascontiguousarray(np.asarray(samples, dtype=np.int64))
        out = np.empty((len(smp), 3))
        idx = np.empty(len(smp), dtype=np.int64)
        m = _minimal_kernel(x, smp, self.eps, out, idx)
        return out[:m], idx[:m]

    def fit(self, data: np.ndarray, weights: np.ndarray | None = None):
        """Weighted total least squares: the line through the weighted centroid along the main axis.

        Returns None for fewer than 2 rows with positive weight or (numerically) coincident points.
        """
        x = np.asarray(data, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] < 2:
            raise ValueError(f"data must have shape (N, 2), got {x.shape}")
        if x.shape[1] != 2:
            x = x[:, :2]
        x = np.ascontiguousarray(x)
        if weights is None:
            w = np.empty(0)
        else:
            w = np.ascontiguousarray(np.asarray(weights, dtype=np.float64).reshape(-1))
            if len(w) != len(x):
                raise ValueError(f"weights must have {len(x)} entries, got {len(w)}")
        out = np.empty(3)
        return out if _fit_kernel(x, w, self.eps, out) else None

    def residuals(self, models: np.ndarray, data: np.ndarray) -> np.ndarray:
        models = np.asarray(models, dtype=np.float64).reshape(-1, 3)
        # homogeneous points (3, N): one matrix product a x + b y + c for all models at once
        xh = np.empty((3, len(data)))
        xh[:2] = data.T
        xh[2] = 1.0
        r = models @ xh
        return np.abs(r, out=r)

    #: :meth:`score` takes ``bound`` (see :func:`ransac.scoring.score_models`)
    score_bound = True

    def score(self, models: np.ndarray, data: np.ndarray, threshold: float, scoring: str,
              bound: float = np.inf):
        """Fused scoring ``(cost (M,), num_inliers (M,))`` without the (M, N) residual matrix.

        MSAC cost is ``sum(min(r^2, t^2))``, RANSAC cost is ``-num_inliers`` (inlier: r <= threshold).
        With a finite ``bound`` (MSAC), a line is no longer scored once its partial cost exceeds
        it: its cost is then a value > bound (a lower bound) and its count partial.
        """
        L = np.ascontiguousarray(np.asarray(models, dtype=np.float64).reshape(-1, 3))
        X = np.asarray(data, dtype=np.float64)
        if X.shape[1] != 2:
            X = X[:, :2]
        X = np.ascontiguousarray(X)
        cost = np.empty(len(L))
        count = np.empty(len(L), dtype=np.int64)
        _score_kernel(L, X, float(threshold) ** 2, scoring == "msac", float(bound), cost, count)
        return cost, count


def line_errors(estimate: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    """(angle between the lines in degrees, |c| difference after aligning normal signs).

    Both are (3,) unit-normal lines; the offset error is the distance between the lines
    measured at the origin along the true normal's direction.
    """
    e = np.asarray(estimate, dtype=np.float64)
    t = np.asarray(truth, dtype=np.float64)
    e = e / np.hypot(e[0], e[1])
    t = t / np.hypot(t[0], t[1])
    if e[:2] @ t[:2] < 0:
        e = -e
    cosang = np.clip(abs(float(e[:2] @ t[:2])), -1.0, 1.0)
    angle = float(np.degrees(np.arccos(cosang)))
    return angle, float(abs(e[2] - t[2]))
