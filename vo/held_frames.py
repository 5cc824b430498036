"""Frames the frame-to-frame loop (:class:`vo.pipeline.VisualOdometry`) holds back while their poses may
still change, and those released (final), both in input order.

A held frame is a ``FrameResult`` with ``provisional=True``, and, when it is to be posed again on the next
keyframe pair's map, its matches (pixels) against the keyframe it was held on, and its ground-truth pose.
"""
from __future__ import annotations

from vo.frontend import Matches


class HeldFrames:
    """At most ``cap`` held frames (0: none are held); the oldest is released when a new one would exceed it."""

    def __init__(self, cap: int):
        self.cap = int(cap)
        self._held = []  # (FrameResult, Matches or None, keyframe index, gt pose or None)
        self._released = []

    def __len__(self) -> int:
        return len(self._held)

    def results(self) -> list:
        """The held FrameResults, oldest first."""
        return [res for res, *_ in self._held]

    def full(self) -> bool:
        return len(self._held) >= self.cap

    def hold(self, res, m: Matches | None, kf_index: int, gt_pose=None) -> None:
        """Hold ``res`` (with its matches ``m`` against keyframe ``kf_index`` to be posed again, or None to
        keep only its place in the order)."""
        if self.cap <= 0:
            return
        if self.full():  # waited too long: the oldest keeps its pose
            old, *_ = self._held.pop(0)
            old.provisional = False
            self._released.append(old)
        res.provisional = True
        self._held.append((res, None if m is None else Matches(m.ref.copy(), m.cur.copy(), m.scores.copy(),
                                                               m.ref_ids.copy(), m.cur_ids.copy(),
                                                               m.num_features), kf_index, gt_pose))

    def revise(self, kf_index: int, pose_of, note: str) -> None:
        """Pose again each held frame matched to keyframe ``kf_index``: ``pose_of(m, gt_pose, res)`` gives
        its T_world_cam or None (it keeps its pose); ``note`` is added to the message of a revised one. The
        matches are dropped (a frame is revised once)."""
        for i, (res, m, kf, gt) in enumerate(self._held):
            if m is None or kf != kf_index:
                continue
            T = pose_of(m, gt, res)
            if T is not None:
                res.T_world_cam = T
                res.message += note
            self._held[i] = (res, None, kf, None)

    def release_all(self) -> None:
        """Every held frame becomes final, as it is."""
        for res, *_ in self._held:
            res.provisional = False
            self._released.append(res)
        self._held = []

    def take_released(self) -> list:
        """The released FrameResults not yet taken, oldest first."""
        out, self._released = self._released, []
        return out
