"""Camera height above the ground plane, from triangulated map points (a scale prior).

Points are in a camera frame (x right, y down, z forward) in any units; the height comes back in the same
units, so the ratio of two heights relates the units of two maps. Used by the VO loops
(:class:`vo.height_segment.HeightSegment`, :mod:`vo.height`) only when no tracked point links a pair to the
earlier ones (e.g. after a turn in place lost every track): a camera carried or driven over a floor keeps its
height, which fixes the new segment's scale far better than the assumption that the scene's median depth
stays the same.
"""
from __future__ import annotations

import numpy as np

from ransac.engine import ransac
from ransac.models.plane import PlaneModel


class GroundPlaneModel(PlaneModel):
    """A plane below the camera, roughly level (normal within ``max_tilt_deg`` of the camera's y axis).

    Residual: point-to-plane distance divided by the point's depth (triangulation error grows with depth,
    so a relative threshold treats near and far floor points alike). Data rows are (x, y, z) points.
    """

    def __init__(self, max_tilt_deg: float = 25.0, min_height: float = 0.0):
        self.cos_tilt = float(np.cos(np.radians(max_tilt_deg)))
        self.min_height = float(min_height)

    def _level(self, models: np.ndarray) -> np.ndarray:
        m = models.reshape(-1, 4)
        # n . X + d = 0 with the camera (origin) above the plane: orient n downwards (n_y > 0) and need d < 0
        sign = np.where(m[:, 1] < 0, -1.0, 1.0)
        m = m * sign[:, None]
        return (m[:, 1] >= self.cos_tilt) & (m[:, 3] < -self.min_height), m

    def minimal_fit(self, data, samples):
        models, idx = super().minimal_fit(data, samples)
        ok, oriented = self._level(models)
        return oriented[ok], idx[ok]

    def fit(self, data, weights=None):
        plane = super().fit(data, weights)
        if plane is None:
            return None
        ok, oriented = self._level(plane)
        return oriented[0] if ok[0] else None

    def residuals(self, models, data):
        return super().residuals(models, data) / np.maximum(data[:, 2], 1e-12)

    # no fused kernel for the relative residual: the engine scores from ``residuals`` (PlaneModel's hook
    # would use the absolute distance)
    score = None


def _candidates(points: np.ndarray, min_elevation_deg: float) -> np.ndarray:
    """Finite points in front of the camera seen at least ``min_elevation_deg`` below the optical axis."""
    P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    P = P[np.isfinite(P).all(axis=1) & (P[:, 2] > 0)]
    below = P[:, 1] > np.tan(np.radians(min_elevation_deg)) * P[:, 2]
    return np.ascontiguousarray(P[below])


def ground_plane(points: np.ndarray, *, rel_threshold: float = 0.02, min_elevation_deg: float = 8.0,
                 min_inliers: int = 30, min_support: float = 0.25, min_height_ratio: float = 0.05,
                 seed=0) -> tuple[np.ndarray, float] | None:
    """The dominant level plane below the camera as (unit normal pointing down, camera height), or None.

    ``points`` (N, 3) in the camera frame; only points seen at least ``min_elevation_deg`` below the
    optical axis are candidates. The plane must hold ``min_inliers`` points and ``min_support`` of the
    candidates within ``rel_threshold`` x depth; it is refitted on them (weights 1 / depth^2).
    """
    C = _candidates(points, min_elevation_deg)
    if C.shape[0] < min_inliers:
        return None
    # a plane through (nearly) the camera fits every far point near the horizon within a relative
    # threshold: the floor must lie at least min_height_ratio x the candidates' median depth below
    model = GroundPlaneModel(min_height=min_height_ratio * float(np.median(C[:, 2])))
    r = ransac(C, model, rel_threshold, max_iterations=200, local_optimization=False, refinement=None,
               seed=seed)
    if not r.success or r.model is None:
        return None
    inl = np.asarray(r.inliers, dtype=bool)
    if inl.sum() < max(min_inliers, min_support * C.shape[0]):
        return None
    plane = model.fit(C[inl], 1.0 / C[inl, 2] ** 2)
    if plane is None:
        plane = np.asarray(r.model, dtype=np.float64)
    norm = max(float(np.linalg.norm(plane[:3])), 1e-300)
    h = -float(plane[3]) / norm
    if not (np.isfinite(h) and h > 0):
        return None
    return np.asarray(plane[:3], dtype=np.float64) / norm, h


def height_along(points: np.ndarray, normal: np.ndarray, *, rel_threshold: float = 0.02,
                 min_elevation_deg: float = 8.0, min_inliers: int = 30, min_support: float = 0.25,
                 min_height_ratio: float = 0.05, max_hypotheses: int = 512) -> float | None:
    """Camera height above the plane of known unit ``normal`` (camera frame, pointing down) through the
    most points below the camera, or None.

    Only the offset is fitted: every candidate's distance along the normal is a hypothesis, the one that
    most candidates agree with (within ``rel_threshold`` x depth) wins and is refitted on them (weights
    1 / depth^2). Far less sensitive than a free plane, whose tilt error is multiplied by the distance to
    the floor points it extrapolates from (1 deg at 5 m is 9 cm of height).
    """
    n = np.asarray(normal, dtype=np.float64).ravel()
    n = n / max(float(np.linalg.norm(n)), 1e-300)
    C = _candidates(points, min_elevation_deg)
    if C.shape[0] < min_inliers:
        return None
    d = C @ n
    tol = rel_threshold * C[:, 2]
    hyp = np.flatnonzero(d > min_height_ratio * float(np.median(C[:, 2])))
    if hyp.size == 0:
        return None
    if hyp.size > max_hypotheses:  # evenly spread subset: the floor holds many of them
        hyp = hyp[np.linspace(0, hyp.size - 1, max_hypotheses).astype(np.int64)]
    support = (np.abs(d[None, :] - d[hyp, None]) < tol[None, :]).sum(axis=1)  # (hypotheses, points)
    h = float(d[hyp[int(np.argmax(support))]])
    for _ in range(2):
        inl = np.abs(d - h) < tol
        if inl.sum() < max(min_inliers, min_support * C.shape[0]):
            return None
        w = 1.0 / C[inl, 2] ** 2
        h = float(np.sum(w * d[inl]) / np.sum(w))
    return h if np.isfinite(h) and h > 0 else None


def camera_height(points: np.ndarray, *, rel_threshold: float = 0.02, min_elevation_deg: float = 8.0,
                  min_inliers: int = 30, min_support: float = 0.25, min_height_ratio: float = 0.05,
                  seed=0) -> float | None:
    """Distance of the camera centre (origin) to the dominant level plane below it, or None
    (:func:`ground_plane`'s height)."""
    plane = ground_plane(points, rel_threshold=rel_threshold, min_elevation_deg=min_elevation_deg,
                         min_inliers=min_inliers, min_support=min_support, min_height_ratio=min_height_ratio,
                         seed=seed)
    return None if plane is None else plane[1]
