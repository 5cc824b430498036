"""New map points: each track of the newest keyframe that has no point yet, triangulated from the oldest
window keyframe on it (the longest baseline the window holds) and the newest keyframe.

A point is kept when it lies in front of both cameras, its two rays meet at ``min_parallax_deg`` or more,
and it reprojects within ``max_error_px`` in both views; it then observes every feature of its track back
to that oldest keyframe (:meth:`vo.map.Map.attach_track`). Conventions as in :mod:`vo.map`: poses
``T_world_cam``, undistorted pixels, pinhole ``K``; two-view relative pose X_b = R X_a + t.
"""
from __future__ import annotations

import numpy as np

from vo.map import Map
from vo.pipeline import _normalise
from vo.scale import parallax_deg


def triangulate_pair(R, t, x1, x2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Midpoint triangulation (:func:`ransac.geometry.triangulate`) of normalised x1 <-> x2 for X2 = R X1 + t:
    (points in camera 1, depth in camera 1, depth in camera 2); empty arrays for no points."""
    from ransac.geometry import triangulate

    if len(x1) == 0:
        z = np.zeros(0)
        return np.zeros((0, 3)), z, z.copy()
    X, d1, d2 = triangulate(R, np.asarray(t, dtype=np.float64), x1, x2)
    return np.asarray(X), np.asarray(d1), np.asarray(d2)


def _reprojects(Xc: np.ndarray, xn: np.ndarray, f: float, max_error_px: float) -> np.ndarray:
    uv = Xc[:, :2] / np.maximum(Xc[:, 2:], 1e-12)
    return np.linalg.norm(uv - xn, axis=1) * f < max_error_px


def triangulate_tracks(mp: Map, K: np.ndarray, window_len: int, *, min_parallax_deg: float,
                       max_error_px: float) -> int:
    """Add the points of the newest keyframe's unmatched tracks (module docstring); how many were added."""
    kfs = mp.keyframes
    b = len(kfs) - 1
    oldest = b - (window_len - 1)
    new = kfs[b]
    cand = np.flatnonzero((new.pid < 0) & (new.prev >= 0))
    if cand.size == 0:
        return 0
    f = 0.5 * (K[0, 0] + K[1, 1])
    pos, idx = mp.track_origin(b, cand, oldest)
    T_b_world = np.linalg.inv(new.T_world_cam)
    added = 0
    for a in np.unique(pos):
        if a == b:
            continue
        sel = pos == a
        A = kfs[a]
        T_b_a = T_b_world @ A.T_world_cam
        R, t = T_b_a[:3, :3], T_b_a[:3, 3]
        xa, xb = _normalise(A.uv[idx[sel]], K), _normalise(new.uv[cand[sel]], K)
        X, da, db = triangulate_pair(R, t, xa, xb)
        ok = (da > 0) & (db > 0) & np.isfinite(X).all(axis=1)
        ok &= parallax_deg(X, R, t) >= min_parallax_deg
        ok &= _reprojects(X, xa, f, max_error_px) & _reprojects(X @ R.T + t, xb, f, max_error_px)
        if not ok.any():
            continue
        pids = mp.add_points(X[ok] @ A.T_world_cam[:3, :3].T + A.T_world_cam[:3, 3])
        mp.attach_track(b, cand[sel][ok], pids, a)
        added += int(ok.sum())
    return added
