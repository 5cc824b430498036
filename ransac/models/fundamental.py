"""Fundamental matrix between two uncalibrated views: parameters F (3, 3), x2^T F x1 = 0 in pixels.

Data rows are correspondences ``[x1, y1, x2, y2]`` in pixels. F is scaled to unit Frobenius norm.
Residuals are Sampson distances in pixels.
"""
from __future__ import annotations

import numpy as np

from ransac.geometry import sampson_score_kernel
from ransac.models.essential import sampson_residuals_kernel
from ransac.models._pairs import PointPairRows

_SOLVERS = ("7pt", "8pt")


class FundamentalModel(PointPairRows):
    """Fundamental matrix from 7 (``solver="7pt"``: 1 or 3 solutions) or 8 (``"8pt"``) correspondences.

    Solvers normalise coordinates (Hartley) inside. Non-minimal fit: weighted, normalised eight-point
    least squares with the rank-2 constraint enforced. Residual: Sampson distance (pixels); ``score`` is
    the engine's fused numba fast path.
    """

    param_shape = (3, 3)
    #: coordinates per point of a data row (the significance test's background, ransac.significance)
    point_dim = 2

    def __init__(self, solver: str = "7pt", nonlinear: bool = False, nonlinear_iterations: int = 10,
                 lo_factors: tuple | None = None, lo_final_iterations: int | None = None,
                 lo_near_best: float | None = None, nonlinear_scale: float | None = None,
                 oriented_threshold: float | None = None, oriented_radius: float = 0.0):
        if solver not in _SOLVERS:
            raise ValueError(f"solver must be one of {', '.join(map(repr, _SOLVERS))}; got {solver!r}")
        self.solver = solver
        self.sample_size = 7 if solver == "7pt" else 8
        # fit(): the linear eight-point F, then (nonlinear=True) LM on the Sampson error of the given rows
        self.nonlinear = bool(nonlinear)
        self.nonlinear_iterations = int(nonlinear_iterations)
        # ... with a Cauchy loss of this scale (pixels) instead of least squares, when given
        self.nonlinear_scale = None if nonlinear_scale is None else float(nonlinear_scale)
        if lo_factors is not None:
            self.lo_factors = tuple(lo_factors)
        if lo_final_iterations is not None:
            self.lo_final_iterations = int(lo_final_iterations)
        # the engine also locally optimises a batch's best candidate within (1 + this) of the best cost
        # (ransac.engine.LO_NEAR_MAX_RUNS)
        self.lo_near_best = None if lo_near_best is None else float(lo_near_best)
        # the oriented epipolar constraint (ransac.models._oriented), when oriented_threshold (pixels: the
        # engine threshold, for the side choice of residuals()) is given: minimal-sample F that split their
        # sample are dropped, and a point on the other side than the F's is an outlier (residual +inf);
        # points within oriented_radius pixels of an epipole count on either side
        self.oriented_threshold = None if oriented_threshold is None else float(oriented_threshold)
        self.oriented_radius = float(oriented_radius)

    def minimal_fit(self, data: np.ndarray, samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x1, x2 = self._xy(data)
        samples = np.ascontiguousarray(samples, dtype=np.int64)
        if self.solver == "7pt":
            from ransac.solvers.seven_point import seven_point_batch

            Fs, owner = seven_point_batch(x1, x2, samples)
        else:
            from ransac.solvers.eight_point import eight_point_fundamental_batch

            Fs, owner = eight_point_fundamental_batch(x1, x2, samples)
        if self.oriented_threshold is not None and len(Fs):
            from ransac.models._oriented import oriented_sample_mask

            keep = oriented_sample_mask(x1, x2, samples, Fs, owner, self.oriented_radius)
            if not keep.all():
                Fs, owner = Fs[keep], owner[keep]
        return Fs, owner

    def fit(self, data: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray | None:
        from ransac.solvers.eight_point import eight_point_fundamental

        data = np.asarray(data, dtype=np.float64)
        if len(data) < 8:
            return None
        if not self.nonlinear:
            return eight_point_fundamental(data[:, 0:2], data[:, 2:4], weights)
        from ransac.solvers.fundamental_lm import fit_fundamental

        return fit_fundamental(data[:, 0:2], data[:, 2:4], weights, self.nonlinear_iterations,
                               self.nonlinear_scale)

    def residuals(self, models: np.ndarray, data: np.ndarray) -> np.ndarray:
        x1, x2 = self._xy(data)
        models = np.ascontiguousarray(np.asarray(models, dtype=np.float64).reshape(-1, 3, 3))
        if self.oriented_threshold is not None:
            from ransac.models._oriented import oriented_residuals_kernel

            return oriented_residuals_kernel(models, x1, x2, self.oriented_threshold, self.oriented_radius)
        return sampson_residuals_kernel(models, x1, x2)

    def score(self, models: np.ndarray, data: np.ndarray, threshold: float, scoring: str):
        x1, x2 = self._xy(data)
        models = np.ascontiguousarray(np.asarray(models, dtype=np.float64).reshape(-1, 3, 3))
        if self.oriented_threshold is not None:
            from ransac.models._oriented import oriented_score_kernel

            return oriented_score_kernel(models, x1, x2, float(threshold), scoring == "msac", self.oriented_radius)
        return sampson_score_kernel(models, x1, x2, float(threshold), scoring == "msac")

    #: MAGSAC++ (scoring="magsac", ransac.magsac): the Sampson distance is a residual in R^4
    magsac_dof = 4

    def magsac_score(self, models: np.ndarray, data: np.ndarray, threshold: float):
        from ransac.magsac import SIGMA_QUANTILE, sampson_magsac_kernel

        x1, x2 = self._xy(data)
        models = np.ascontiguousarray(np.asarray(models, dtype=np.float64).reshape(-1, 3, 3))
        return sampson_magsac_kernel(models, x1, x2, float(threshold), 4, SIGMA_QUANTILE[4])
