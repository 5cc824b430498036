"""A frame's pose on the keyframe map: the map points its matches see, a 1-D resection of E's translation
length on them, then a pose-only refinement (:func:`vo.bundle_lm.refine_pose`, Cauchy loss).

Conventions as in :mod:`vo.map`: poses 4x4 ``T_world_cam``; undistorted pixels, pinhole ``K``; the two-view
estimate relates keyframe and frame as X_cur = R X_kf + t (``t`` of unit length).
"""
from __future__ import annotations

import numpy as np

from vo.bundle_lm import refine_pose, reprojection
from vo.frontend import Matches
from vo.map import Keyframe, Map
from vo.pipeline import PoseEstimate, _inv, _normalise, _pose


def resect_scale(X_kf, R, t, xn) -> float | None:
    """Median over points of the s with X_cur = R X_kf + s t on the normalised rays ``xn`` (1-D resection)."""
    a = X_kf @ R.T
    u, v = xn[:, 0], xn[:, 1]
    c = np.stack([a[:, 0] - u * a[:, 2], a[:, 1] - v * a[:, 2]], 1)
    e = np.stack([t[0] - u * t[2], t[1] - v * t[2]], 1)
    ee = np.einsum("ij,ij->i", e, e)
    ok = (ee > 1e-10) & (a[:, 2] > 0)
    if ok.sum() < 5:
        return None
    s = -np.einsum("ij,ij->i", c[ok], e[ok]) / ee[ok]
    s = float(np.median(s))
    return s if np.isfinite(s) and s > 0 else None


class MapPose:
    """Poses frames on the map points they see; a frame needs ``min_points`` of them, within ``outlier_px``
    after the refinement (module docstring)."""

    def __init__(self, K, image_size, *, min_points: int, outlier_px: float, loss_px: float = 1.0,
                 max_iterations: int = 20):
        self.K = np.asarray(K, dtype=np.float64)
        self._intr = (float(self.K[0, 0]), float(self.K[1, 1]), float(self.K[0, 2]), float(self.K[1, 2]))
        self.min_points, self.outlier_px = int(min_points), float(outlier_px)
        self.loss_px, self.max_iterations = float(loss_px), int(max_iterations)

    def pose(self, mp: Map, kf: Keyframe, m: Matches, est: PoseEstimate | None, T_guess: np.ndarray):
        """(T_world_cur, map points used, bool over matches: map inliers) for matches ``m`` from keyframe
        ``kf``, or None when fewer than ``min_points``. Starts from ``est``'s rotation with the resected
        length (E's inliers only), else from ``T_guess``."""
        use = est.inliers.copy() if est is not None and est.inliers.shape[0] == len(m) else np.ones(len(m), bool)
        j = kf.index_of(m.ref_ids)
        pid = np.where(j >= 0, kf.pid[np.maximum(j, 0)], -1)
        pid[~use] = -1
        X, ok = mp.point_positions(pid)
        if ok.sum() < self.min_points:
            return None
        uv = m.cur[ok]
        T_kf_world = _inv(kf.T_world_cam)
        T_cw = _inv(T_guess)
        if est is not None and est.degenerate != "no_motion":
            t = est.t / max(np.linalg.norm(est.t), 1e-300)
            X_kf = X @ T_kf_world[:3, :3].T + T_kf_world[:3, 3]
            s = resect_scale(X_kf, est.R, t, _normalise(uv, self.K)) if est.degenerate is None else 0.0
            if s is not None:
                T_cw = _pose(est.R, s * t) @ T_kf_world
        R, t = np.ascontiguousarray(T_cw[:3, :3]), np.ascontiguousarray(T_cw[:3, 3])
        Xa, uva = np.ascontiguousarray(X, dtype=np.float64), np.ascontiguousarray(uv, dtype=np.float64)
        refine_pose(R, t, Xa, uva, *self._intr, self.loss_px, self.max_iterations, 1e-6)
        if not (np.isfinite(R).all() and np.isfinite(t).all()):
            return None
        T_cw = np.eye(4)
        T_cw[:3, :3], T_cw[:3, 3] = R, t
        err, z = reprojection(R[None], t[None], Xa, np.zeros(len(uv), dtype=np.int64), uva, *self._intr)
        err[z <= 0] = np.inf
        inl = err < self.outlier_px
        if inl.sum() < self.min_points:
            return None
        mask = np.zeros(len(m), dtype=bool)
        mask[np.flatnonzero(ok)[inl]] = True
        return _inv(T_cw), int(inl.sum()), mask
