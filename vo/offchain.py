"""Poses of frames that stay off the keyframe chain of the frame-to-frame loop (:class:`vo.pipeline.VisualOdometry`).

A low-parallax or purely rotating frame keeps its keyframe; its own pose is estimated against it like a
keyframe pair (on a random stream of its own, so the chain's draws stay unchanged) and scaled by the scale
mode, or moved along the last keyframe pair's direction of motion. Conventions as in :mod:`vo.pipeline`:
X_cur = R X_kf + t, poses ``T_world_cam``; the keyframe is a :class:`vo.pipeline.KeyframeState`.
"""
from __future__ import annotations

import numpy as np

from vo.frontend import Matches
from vo.pipeline import FrameResult, KeyframeState, PoseEstimate, _inv, _orthonormalise, _pose


class OffchainPoses:
    """Off-chain poses for the loop with ``cfg`` (its thresholds), ``estimate(m, rng)`` and ``scale_mode``."""

    def __init__(self, cfg, estimate, scale_mode, rng: np.random.Generator):
        self.cfg, self.estimate, self.scale_mode, self.rng = cfg, estimate, scale_mode, rng

    def rotation_translation(self, est: PoseEstimate):
        """(R, unit t) of a "pure rotation" estimate from its essential matrix, or None. The rotation-only
        model explains such matches within the threshold, but a slow translation still shows in E (mostly
        through the few near points, which the rotation's inlier set leaves out: so E's own Sampson inliers
        vote the cheirality, <= 256 of them, in the library); its length comes from the scale mode (~0 for
        a static camera)."""
        if est.essential_pose is None or est.essential_inliers < self.cfg.min_inliers:
            return None
        if est.essential_front < self.cfg.min_cheirality_ratio * min(est.essential_inliers, 256):
            return None
        return est.essential_pose

    def rotation_pose(self, kf: KeyframeState, est: PoseEstimate, m: Matches, gt_pose, res: FrameResult) -> np.ndarray:
        """Pose of a "pure rotation" frame (a rotation explains the matches as well as E: little parallax,
        not necessarily no translation): the rotation, plus E's translation direction scaled by the scale
        mode, so a slow translation is kept (~0 for a static camera); without a length, the rotation only."""
        rt = self.rotation_translation(est)
        if rt is not None:
            s = self.scale_mode.offchain(kf, est, m, rt[0], rt[1], gt_pose)
            if s is not None:
                res.scale, res.scale_measured = s, True
                return kf.T @ _inv(_pose(rt[0], s * rt[1]))
        return kf.T @ _inv(_pose(est.R, np.zeros(3)))

    def along_motion(self, kf: KeyframeState, motion_dir, m: Matches, gt_pose, res: FrameResult) -> np.ndarray | None:
        """Pose of a low-parallax frame with no usable estimate (too little motion for one): the keyframe's
        rotation, moved along the last keyframe pair's direction of motion ``motion_dir`` (keyframe camera
        frame) by the scale mode's length (ground-truth step / map resection, ~0 when static)."""
        if motion_dir is None:
            return None
        s = self.scale_mode.along(kf, m, motion_dir, gt_pose)
        if s is None:
            return None
        res.scale, res.scale_measured = s, True
        return kf.T @ _inv(_pose(np.eye(3), -s * motion_dir))

    def estimated(self, kf: KeyframeState, m: Matches, gt_pose, res: FrameResult) -> np.ndarray | None:
        """kf -> cur estimated like a keyframe pair and scaled by the scale mode, without touching the
        keyframe, map or scale chain; None when it cannot be estimated reliably."""
        try:
            est = self.estimate(m, self.rng)
        except Exception:
            return None
        if not est.success or est.degenerate == "no_motion":
            return None
        need = max(self.cfg.min_inliers, int(np.ceil(self.cfg.min_inlier_ratio * len(m))))
        if est.num_inliers < need:
            return None
        res.iterations, res.num_inliers = est.num_iterations, est.num_inliers
        res.inlier_ratio = est.num_inliers / max(len(m), 1)
        res.inlier_mask = est.inliers if est.inliers.shape[0] == len(m) else None
        if est.degenerate == "pure_rotation":
            return self.rotation_pose(kf, est, m, gt_pose, res)
        if est.cheirality_count < self.cfg.min_cheirality_ratio * est.num_inliers:
            return None
        t = est.t / max(np.linalg.norm(est.t), 1e-300)
        s = self.scale_mode.offchain(kf, est, m, est.R, t, gt_pose)
        if s is None:  # "none", or no measurement: rotation only
            return kf.T @ _inv(_pose(est.R, np.zeros(3)))
        res.scale, res.scale_measured = s, True
        return kf.T @ _inv(_pose(est.R, s * t))

    def pose(self, kf: KeyframeState, motion_dir, m: Matches, gt_pose, res: FrameResult) -> np.ndarray | None:
        """A held frame's pose against the keyframe: estimated, or along the last motion; None: neither."""
        T = self.estimated(kf, m, gt_pose, res)
        if T is None:
            T = self.along_motion(kf, motion_dir, m, gt_pose, res)
        return None if T is None else _orthonormalise(T)
