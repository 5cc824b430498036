"""The windowed loop's fixed lag: frames whose poses may still move, held in input order.

A held frame's pose is kept relative to its keyframe (``T_kf_cur``) and, once the next keyframe exists,
relative to that one too (``T_next_cur``), with its place ``w`` in [0, 1] between the two (by position
along the span, by frame index when the span does not move). Its pose is always computed from the
keyframes' current poses, so a bundle adjustment that moves or stretches the span moves the frame along;
it is handed out (:meth:`FixedLag.release`) once both keyframes are below the lowest id the backend may
still move. Poses are 4x4 ``T_world_cam``.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from vo.frontend import Matches
from vo.map import Keyframe, Map
from vo.pipeline import FrameResult, _inv, _orthonormalise
from vo.transforms import so3_exp, so3_log


@dataclass
class Held:
    """One held frame (module docstring); ``matches`` and ``stale`` keep what it needs to be posed again."""

    res: FrameResult
    kf_id: int
    T_kf_cur: np.ndarray
    matches: Matches | None = None  # waits for a map still to come (a segment's first pair)
    stale: Matches | None = None  # posed while a solve was in flight: posed again when it is merged
    next_id: int | None = None
    T_next_cur: np.ndarray | None = None
    w: float = 0.0

    @property
    def last_id(self) -> int:
        """The newest keyframe the pose depends on."""
        return self.kf_id if self.next_id is None else self.next_id

    def pose(self, m: Map) -> np.ndarray:
        """``T_world_cam`` from the keyframes' current poses: the two relative poses blended by ``w``
        (positions linearly, rotations along the geodesic)."""
        kf = m.keyframe(self.kf_id)
        if kf is None:
            return self.res.T_world_cam
        T = kf.T_world_cam @ self.T_kf_cur
        nxt = m.keyframe(self.next_id) if self.next_id is not None else None
        if nxt is None or self.w <= 0.0:
            return T
        T2 = nxt.T_world_cam @ self.T_next_cur
        out = np.eye(4)
        out[:3, 3] = (1.0 - self.w) * T[:3, 3] + self.w * T2[:3, 3]
        out[:3, :3] = T[:3, :3] @ so3_exp(self.w * so3_log(T[:3, :3].T @ T2[:3, :3]))
        return out


class FixedLag:
    """The frames not final yet, oldest first (module docstring)."""

    def __init__(self):
        self._q: deque[Held] = deque()

    def __iter__(self):
        return iter(self._q)

    def __len__(self) -> int:
        return len(self._q)

    @property
    def oldest_kf_id(self) -> int | None:
        return self._q[0].kf_id if self._q else None

    def add(self, res: FrameResult, kf: Keyframe, wait: Matches | None = None, stale: Matches | None = None) -> None:
        """Hold ``res`` on keyframe ``kf``; ``wait`` / ``stale``: matches to pose it again later."""
        res.provisional = True
        self._q.append(Held(res, kf.id, _inv(kf.T_world_cam) @ res.T_world_cam,
                            None if wait is None else copy_matches(wait), None if stale is None else copy_matches(stale)))

    def link_next(self, kf: Keyframe, new: Keyframe) -> None:
        """Frames held on ``kf`` also get their pose relative to the next keyframe ``new`` and their place
        between the two."""
        a, b = kf.T_world_cam[:3, 3], new.T_world_cam[:3, 3]
        ab = b - a
        span = max(new.frame - kf.frame, 1)
        for h in self._q:
            if h.kf_id != kf.id or h.next_id is not None:
                continue
            T = kf.T_world_cam @ h.T_kf_cur
            w = float(ab @ (T[:3, 3] - a) / (ab @ ab)) if ab @ ab > 1e-12 else (h.res.index - kf.frame) / span
            h.next_id, h.T_next_cur, h.w = new.id, _inv(new.T_world_cam) @ T, float(np.clip(w, 0.0, 1.0))

    def repose(self, kf: Keyframe, field: str, pose_fn) -> list[Held]:
        """Frames on ``kf`` that kept matches in ``field`` ("matches" or "stale"): ``pose_fn(held)`` gives
        a new ``T_world_cam`` or None (the frame keeps its pose); ``field`` is cleared on those frames
        ("matches") or on all ("stale": no solve is in flight any more). Returns the frames posed again."""
        done = []
        for h in self._q:
            if getattr(h, field) is not None and h.kf_id == kf.id:
                T = pose_fn(h)
                if T is not None:
                    h.T_kf_cur = _inv(kf.T_world_cam) @ T
                    done.append(h)
                setattr(h, field, None)
            elif field == "stale":
                h.stale = None
        return done

    def forget_matches(self) -> None:
        """No frame waits for a map any more (a keyframe came: their matches are to an older one)."""
        for h in self._q:
            h.matches = None

    def wait_limit(self, max_pending: int) -> float:
        """The keyframe id before which frames may go while the oldest frame waiting for a map waits (inf
        when none waits); one that waited for more than ``max_pending`` frames keeps its pose."""
        for k, h in enumerate(self._q):
            if h.matches is not None:
                if len(self._q) - k > max_pending:
                    h.matches = None
                    return float("inf")
                return h.kf_id
        return float("inf")

    def count_from(self, kf_id: int) -> int:
        """Frames held on keyframes from ``kf_id`` on."""
        return sum(h.kf_id >= kf_id for h in self._q)

    def rescale(self, lam: float, from_kf_id: int) -> None:
        """The relative translations of frames on keyframes from ``from_kf_id`` on, times ``lam`` (their
        segment was rescaled about its first keyframe)."""
        for h in self._q:
            if h.kf_id >= from_kf_id:
                h.T_kf_cur = h.T_kf_cur.copy()
                h.T_kf_cur[:3, 3] *= lam
                if h.T_next_cur is not None:
                    h.T_next_cur = h.T_next_cur.copy()
                    h.T_next_cur[:3, 3] *= lam

    def release(self, mp: Map, limit: float) -> list[FrameResult]:
        """The frames whose keyframes are all below ``limit``, oldest first, with their final poses."""
        out = []
        while self._q and self._q[0].last_id < limit:
            h = self._q.popleft()
            h.res.T_world_cam = _orthonormalise(h.pose(mp))
            h.res.provisional = False
            out.append(h.res)
        return out


def copy_matches(m: Matches) -> Matches:
    return Matches(m.ref.copy(), m.cur.copy(), m.scores.copy(), m.ref_ids.copy(), m.cur_ids.copy(), m.num_features)
