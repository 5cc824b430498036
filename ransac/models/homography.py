"""2-D homography between two images: parameters H (3, 3), ``x2 ~ H @ [x1, y1, 1]``.

Data rows are correspondences ``[x1, y1, x2, y2]`` in pixels (image 1, image 2),
as for ``cv2.findHomography(pts1, pts2)``. Parameters are scaled to unit
Frobenius norm with ``H[2, 2] >= 0``.

Residuals (pixels), chosen with ``residual=``:

- ``"transfer"`` (the model's default): symmetric transfer error
  ``sqrt((||x2 - H x1||^2 + ||x1 - H^-1 x2||^2) / 2)``, the RMS of the forward and
  backward transfer distances (so it equals the one-sided distance when both agree);
- ``"sampson"`` (:func:`ransac.find_homography`'s default): the Sampson (first-order
  geometric) distance of the 4-D point ``(x1, y1, x2, y2)`` to the homography's
  variety, ``sqrt(e^T (J J^T)^-1 e)``: the distance to the nearest correspondence H
  maps exactly, both points allowed to move (about 1/sqrt(2) of the transfer error
  when both images are equally noisy).
"""
from __future__ import annotations

import numba
import numpy as np

from ransac.models._score import score_kernel
from ransac.solvers.dlt import four_point_rows_ok, homography_4pt_rows, homography_dlt_rows, inverse_flat

_RESIDUALS = ("transfer", "sampson")


# reassociation lets the reductions vectorise; no nnan/ninf so an overflow still counts as an outlier
_FM = {"reassoc", "contract", "arcp", "nsz"}
# points per block: a block of rows stays in L1 while every model is scored on it
_BLOCK = 512


@numba.njit(cache=True, fastmath=_FM, error_model="numpy", inline="always", no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _res2(h, g, x1, y1, x2, y2, mode):
    """Squared residual of one correspondence; h, g: H and H^-1 flattened (see the module docstring)."""
    if mode == 0:
        # ||p/w - q||^2 = ||p - q w||^2 / w^2: both directions over one common denominator
        w = h[6] * x1 + h[7] * y1 + h[8]
        u = h[0] * x1 + h[1] * y1 + h[2] - x2 * w
        v = h[3] * x1 + h[4] * y1 + h[5] - y2 * w
        wb = g[6] * x2 + g[7] * y2 + g[8]
        ub = g[0] * x2 + g[1] * y2 + g[2] - x1 * wb
        vb = g[3] * x2 + g[4] * y2 + g[5] - y1 * wb
        ww = w * w
        wwb = wb * wb
        return 0.5 * ((u * u + v * v) * wwb + (ub * ub + vb * vb) * ww) / (ww * wwb)
    # Sampson: algebraic errors e = (y2 w - hy, hx - x2 w) and their Jacobian J (2 x 4)
    hx = h[0] * x1 + h[1] * y1 + h[2]
    hy = h[3] * x1 + h[4] * y1 + h[5]
    hw = h[6] * x1 + h[7] * y1 + h[8]
    ea = y2 * hw - hy
    eb = hx - x2 * hw
    ja1 = y2 * h[6] - h[3]
    ja2 = y2 * h[7] - h[4]
    jb1 = h[0] - x2 * h[6]
    jb2 = h[1] - x2 * h[7]
    w2 = hw * hw
    a11 = ja1 * ja1 + ja2 * ja2 + w2
    a22 = jb1 * jb1 + jb2 * jb2 + w2
    a12 = ja1 * jb1 + ja2 * jb2
    return (a22 * ea * ea - 2.0 * a12 * ea * eb + a11 * eb * eb) / (a11 * a22 - a12 * a12)


@numba.njit(cache=True, fastmath=_FM, error_model="numpy")
def _residuals_kernel(Hf, Gf, X, mode, out):
    M = Hf.shape[0]
    N = X.shape[0]
    for m in range(M):
        h = Hf[m]
        g = Gf[m]
        for i in range(N):
            r2 = _res2(h, g, X[i, 0], X[i, 1], X[i, 2], X[i, 3], mode)
            # NaN (0/0) or a negative Sampson denominator: no finite distance
            out[m, i] = np.sqrt(r2) if r2 >= 0.0 else np.inf


@numba.njit(inline="always")
def _pair(P, m):
    return P[0][m], P[1][m]


@numba.njit(inline="always")
def _transfer2(p, X, i):
    """Squared transfer error of row i; p = (H, H^-1) flattened."""
    return _res2(p[0], p[1], X[i, 0], X[i, 1], X[i, 2], X[i, 3], 0)


@numba.njit(inline="always")
def _sampson2(h, X, i):
    """Squared Sampson distance of row i; h = H flattened."""
    return _res2(h, h, X[i, 0], X[i, 1], X[i, 2], X[i, 3], 1)


#: cost and inlier count of homographies on correspondences X (N, 4), per residual (ransac.models._score):
#: transfer takes P = (H (M, 9), H^-1 (M, 9)), Sampson P = H (M, 9)
_score_kernels = (score_kernel("homography_transfer_score", _transfer2, _BLOCK, params=_pair, module=__name__),
                  score_kernel("homography_sampson_score", _sampson2, _BLOCK, module=__name__))


def kernel_layout(data, d: int) -> np.ndarray:
    """The first d columns of ``data`` as a C-contiguous float64 (N, d) array for the numba kernels.

    (A column-major copy measured no faster here: the blocked kernels keep each block in L1.)
    """
    x = np.asarray(data, dtype=np.float64)
    if x.shape[1] != d:
        x = x[:, :d]
    return np.ascontiguousarray(x)


class HomographyModel:
    """Planar homography from >= 4 correspondences (rows ``[x1, y1, x2, y2]``, pixels).

    Minimal fit: the exact homography of 4 correspondences, each sample
    Hartley-normalised; samples with three collinear points in either image
    or an orientation flip between triangles are rejected. Non-minimal fit:
    weighted, Hartley-normalised DLT. ``residual`` is ``"transfer"`` (default) or
    ``"sampson"`` (see the module docstring).
    """

    sample_size = 4
    data_dim = 4
    #: coordinates per point of a data row (the significance test's background, ransac.significance)
    point_dim = 2
    param_shape = (3, 3)

    def __init__(self, residual: str = "transfer"):
        if residual not in _RESIDUALS:
            raise ValueError(f"residual must be one of {', '.join(map(repr, _RESIDUALS))}; got {residual!r}")
        self.residual = residual
        self._mode = _RESIDUALS.index(residual)

    def valid_samples(self, data: np.ndarray, samples: np.ndarray) -> np.ndarray:
        """False for samples with three collinear points in either image or inconsistent orientation."""
        return four_point_rows_ok(data, samples)

    def minimal_fit(self, data: np.ndarray, samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        H, ok = homography_4pt_rows(data, samples)
        idx = np.flatnonzero(ok)
        return H[idx], idx

    def fit(self, data: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray | None:
        return homography_dlt_rows(data, weights)

    def _prepare(self, models, data):
        H = np.ascontiguousarray(np.asarray(models, dtype=np.float64).reshape(-1, 9))
        Hi = inverse_flat(H) if self._mode == 0 else H
        return H, Hi, kernel_layout(data, 4)

    def residuals(self, models: np.ndarray, data: np.ndarray) -> np.ndarray:
        H, Hi, X = self._prepare(models, data)
        out = np.empty((len(H), X.shape[0]))
        _residuals_kernel(H, Hi, X, self._mode, out)
        return out

    def score(self, models: np.ndarray, data: np.ndarray, threshold: float, scoring: str):
        """Fused scoring: ``(cost (M,), num_inliers (M,))`` without the (M, N) residual matrix.

        MSAC cost is ``sum(min(r^2, t^2))``, RANSAC cost is ``-num_inliers``
        (inlier: r <= threshold).
        """
        H, Hi, X = self._prepare(models, data)
        cost = np.empty(len(H))
        count = np.empty(len(H), dtype=np.int64)
        P = (H, Hi) if self._mode == 0 else H
        _score_kernels[self._mode](P, X, float(threshold) ** 2, scoring == "msac", np.inf, cost, count)
        return cost, count
