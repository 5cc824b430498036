"""What the front end saw in a frame: keypoints (``world/camera/image/keypoints``, pixels, class ids of
:data:`vo.viz.KEYPOINT_CLASSES`: 1 inlier, 2 outlier, 0 keypoint without a mask), the inliers' flow
(``.../flow``: arrows from the keyframe pixel to the current one) and the points triangulated at the
frame (``world/points``, world frame, non-finite rows dropped), checked and converted by
:func:`frame_observations`."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Observations:
    keypoints: tuple[np.ndarray, np.ndarray] | None  # ((M, 2) float32 px, (M,) uint16 class ids)
    flow: tuple[np.ndarray, np.ndarray] | None  # ((K, 2) origins, (K, 2) vectors) float32 px
    points: np.ndarray | None  # (P, 3) float32, finite


def _keypoints(keypoints, inlier_mask, flow_from):
    kp = np.asarray(keypoints, dtype=np.float32)
    if kp.size and (kp.ndim != 2 or kp.shape[1] != 2):
        raise ValueError(f"keypoints: expected shape (M, 2) in pixels, got {kp.shape}")
    kp = kp.reshape(-1, 2)
    if inlier_mask is None:
        classes = np.zeros(kp.shape[0], np.uint16)
        m = None
    else:
        m = np.asarray(inlier_mask, dtype=bool).ravel()
        if m.shape[0] != kp.shape[0]:
            raise ValueError(f"inlier_mask: {m.shape[0]} entries for {kp.shape[0]} keypoints")
        classes = np.where(m, 1, 2).astype(np.uint16)
    flow = None
    if flow_from is not None and m is not None:
        ref = np.asarray(flow_from, dtype=np.float32).reshape(-1, 2)
        if ref.shape != kp.shape:
            raise ValueError(f"flow_from: {ref.shape[0]} points for {kp.shape[0]} keypoints")
        flow = (ref[m], kp[m] - ref[m])
    return (kp, classes), flow


def frame_observations(keypoints=None, inlier_mask=None, flow_from=None, points_world=None) -> Observations:
    """Checked and converted (ValueError naming the argument); see :meth:`vo.viz.RecordingLogger.log_frame`."""
    kp_row = flow_row = None
    if keypoints is not None:
        kp_row, flow_row = _keypoints(keypoints, inlier_mask, flow_from)
    pts = None
    if points_world is not None:
        P = np.asarray(points_world, dtype=np.float32)
        if P.size and (P.ndim != 2 or P.shape[1] != 3):
            raise ValueError(f"points_world: expected shape (P, 3), got {P.shape}")
        P = P.reshape(-1, 3)
        pts = P[np.all(np.isfinite(P), axis=1)]
    return Observations(kp_row, flow_row, pts)
