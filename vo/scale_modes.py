"""Scale strategies of the frame-to-frame loop (:class:`vo.pipeline.VisualOdometry`), one per ``--scale`` mode.

A two-view estimate gives the keyframe -> current motion X_cur = R X_kf + t with |t| = 1; a strategy gives
the length of t in the trajectory's units (metres for gt and depth, the first pair's baseline for
triangulation, one per keyframe pair for none). ``kf`` is the loop's keyframe (``T`` its T_world_cam, ``gt``
its ground-truth pose, ``depth`` its depth image, each may be None); ``m`` the frame's matches (pixels);
``gt_pose`` the current frame's ground-truth pose or None.
"""
from __future__ import annotations

import numpy as np

from vo.pipeline import _normalise, pair_points
from vo.scale import TrackMapScale, depth_scale, gt_step_scale


class ScaleMode:
    """The operations the loop needs, with the defaults of a mode that measures nothing off the chain."""

    name = ""
    # the first pair fixes the unit and the first map: it needs VOConfig.init_parallax_px
    first_pair_fixes_unit = False
    # frames before the first pair are held and posed once it gives a direction (and map)
    holds_start = False
    # the tracks' map the scale is chained through (vo.scale.TrackMapScale), or None
    track_map: TrackMapScale | None = None

    def __init__(self, K: np.ndarray):
        self.K = K
        self.f = 0.5 * (K[0, 0] + K[1, 1])  # focal length (px) of the residual tests

    def pair(self, kf, est, m, X, idx, gt_pose, last: float) -> tuple[float, bool]:
        """(length, measured) of the keyframe pair kf -> cur (it becomes the next keyframe); ``X``, ``idx``: its
        triangulated inlier points (keyframe frame, |t| = 1) and their match indices; ``last``: the last
        length, returned unmeasured when none can be measured."""
        raise NotImplementedError

    def offchain(self, kf, est, m, R, t, gt_pose) -> float | None:
        """Length of kf -> cur (unit ``t``) for a frame that stays off the keyframe chain; no state changes."""
        return None

    def along(self, kf, m, d, gt_pose) -> float | None:
        """Length of a step along ``d`` (unit direction of motion in the keyframe's camera frame) for a
        frame without an estimate of its own; no state changes."""
        return None

    def waits(self, initialised: bool, measured: bool) -> bool:
        """Whether an off-chain frame is held for the next pair (``measured``: its length was measured)."""
        return False

    def break_chain(self) -> None:
        """The track chain restarts (a failed frame): the next pair is not linked to the earlier ones."""

    def rotation_keyframe(self) -> None:
        """A pure-rotation frame became the keyframe: its tracks keep their points, pairs do not link."""


class UnitScale(ScaleMode):
    """Unit steps per keyframe pair (off-chain frames: rotation only)."""

    name = "none"

    def pair(self, kf, est, m, X, idx, gt_pose, last):
        return 1.0, True


class GtStepScale(ScaleMode):
    """Ground-truth step length between the two camera centres."""

    name = "gt"
    holds_start = True

    def pair(self, kf, est, m, X, idx, gt_pose, last):
        s = gt_step_scale(kf.gt, gt_pose)
        return (s, True) if s is not None else (last, False)

    def offchain(self, kf, est, m, R, t, gt_pose):
        return gt_step_scale(kf.gt, gt_pose)

    def along(self, kf, m, d, gt_pose):
        return gt_step_scale(kf.gt, gt_pose)

    def waits(self, initialised, measured):
        return not initialised


class DepthImageScale(ScaleMode):
    """Metric, from the keyframe's depth image at the triangulated inliers (:func:`vo.scale.depth_scale`)."""

    name = "depth"

    def pair(self, kf, est, m, X, idx, gt_pose, last):
        s = depth_scale(kf.depth, m.ref[idx], X)
        return (s, True) if s is not None else (last, False)

    def offchain(self, kf, est, m, R, t, gt_pose):
        if est.degenerate == "pure_rotation":
            return None
        X, idx = pair_points(est, m, self.K)
        return depth_scale(kf.depth, m.ref[idx], X)


class TrackChainScale(ScaleMode):
    """Chained through the tracks' triangulated points (:class:`vo.scale.TrackMapScale`); the first pair is
    the unit."""

    name = "triangulation"
    first_pair_fixes_unit = True
    holds_start = True

    def __init__(self, K):
        super().__init__(K)
        self.track_map = TrackMapScale()

    def pair(self, kf, est, m, X, idx, gt_pose, last):
        inl = np.flatnonzero(est.inliers)
        lookup = np.full(len(m), -1, dtype=np.int64)
        lookup[inl] = np.arange(inl.size)
        pidx = lookup[idx]
        keep = pidx >= 0
        return self.track_map.update(T_world_kf=kf.T, R=est.R, t=est.t, xn_ref=_normalise(m.ref[inl], self.K),
                                     xn_cur=_normalise(m.cur[inl], self.K), ids=m.cur_ids[inl], f=self.f,
                                     points=X[keep], points_index=pidx[keep])

    def offchain(self, kf, est, m, R, t, gt_pose):
        inl = np.flatnonzero(est.inliers)
        return self.track_map.measure(T_world_kf=kf.T, R=R, t=t, xn_cur=_normalise(m.cur[inl], self.K),
                                      ids=m.cur_ids[inl], f=self.f)

    def along(self, kf, m, d, gt_pose):
        if not len(m):
            return None
        return self.track_map.measure(T_world_kf=kf.T, R=np.eye(3), t=-d, xn_cur=_normalise(m.cur, self.K),
                                      ids=m.cur_ids, f=self.f)

    def waits(self, initialised, measured):
        # before the first pair nothing can be scaled; later, a frame whose tracks have no points yet
        return not initialised or not measured

    def break_chain(self):
        self.track_map.break_chain()

    def rotation_keyframe(self):
        self.track_map.pairwise.break_chain()


MODES = {c.name: c for c in (TrackChainScale, GtStepScale, DepthImageScale, UnitScale)}


def make_scale_mode(name: str, K: np.ndarray) -> ScaleMode:
    """The strategy of ``--scale name`` (one of :data:`vo.scale.SCALE_MODES`) for intrinsics ``K``."""
    return MODES[name](np.asarray(K, dtype=np.float64))
