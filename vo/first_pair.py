"""A segment's first pair (keyframe, frame): the two-view points that found its map, and its baseline length.

Conventions: X_cur = R X_kf + t from :class:`vo.pipeline.PoseEstimate`; points in the keyframe's camera frame
for a unit baseline; undistorted pixels, pinhole ``K``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vo.frontend import Matches
from vo.pipeline import PoseEstimate, _normalise
from vo.scale import depth_scale, parallax_deg
from vo.triangulation import triangulate_pair


@dataclass
class FirstPair:
    """E's inliers (indices into the matches), the unit translation, their points (keyframe frame) and
    ``good``: the points in front of both cameras, finite, with at least the parallax asked for."""

    inl: np.ndarray
    t: np.ndarray
    X: np.ndarray
    good: np.ndarray


def triangulate_first_pair(est: PoseEstimate, m: Matches, K: np.ndarray, min_parallax_deg: float) -> FirstPair:
    """The inliers of ``est`` triangulated for a unit baseline (midpoint, :func:`triangulate_pair`)."""
    inl = np.flatnonzero(est.inliers)
    t = est.t / max(np.linalg.norm(est.t), 1e-300)
    X, d1, d2 = triangulate_pair(est.R, t, _normalise(m.ref[inl], K), _normalise(m.cur[inl], K))
    good = (d1 > 0) & (d2 > 0) & np.isfinite(X).all(axis=1)
    good &= parallax_deg(X, est.R, t) >= min_parallax_deg
    return FirstPair(inl, t, X, good)


def first_pair_scale(pair: FirstPair, m: Matches, scale: str, segment: int, kf_depth, median_depth: float | None,
                     last_baseline: float) -> tuple[float, bool]:
    """(baseline length, measured?) of a first pair. Scale "depth": the keyframe depth image's
    (:func:`vo.scale.depth_scale`), else the last baseline, not measured. The sequence's first segment:
    1, the unit of the map. After a break: the length that keeps the scene's median depth (of the last
    keyframe before it), else the last baseline; neither is measured."""
    X = pair.X[pair.good]
    if scale == "depth":
        sd = depth_scale(kf_depth, m.ref[pair.inl][pair.good], X)
        return (sd, True) if sd is not None else (last_baseline, False)
    if segment == 0:
        return 1.0, True
    med = float(np.median(X[:, 2])) if len(X) >= 10 else None
    if median_depth is not None and med:
        return median_depth / med, False
    return last_baseline, False
