"""The keyframe map of the windowed VO: keyframes, their features, 3-D points and who observes what.

Conventions: keyframe poses are 4x4 ``T_world_cam``; points are ``X_world`` (3,); observations are
undistorted pixels. A keyframe keeps the features that were matched from it to the next keyframe (or into
it from the previous one): their front-end ids, pixels, the index of the same feature in the previous
keyframe (``prev``, -1 when it starts there) and the point it observes (``pid``, -1 when none yet). So a
track is the chain ``prev`` links, and the observations of a point are the (keyframe, feature) pairs whose
``pid`` is that point; there is no second copy to keep in sync.

Bounded: :meth:`Map.drop_before` forgets keyframes that left the window and the points nobody left sees,
so memory is flat in sequence length. Ids of keyframes and points only grow.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Keyframe:
    """One keyframe: ``id`` (map-wide, increasing), ``frame`` (input frame index), pose ``T_world_cam``."""

    id: int
    frame: int
    T_world_cam: np.ndarray
    feat_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))  # front-end ids
    uv: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # pixels (undistorted)
    prev: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))  # index in previous kf, -1
    pid: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))  # point id, -1
    segment: int = 0  # keyframes of one segment are linked by tracks (a break starts a new one)
    segment_start: bool = False  # the first keyframe of its segment

    def index_of(self, ids: np.ndarray) -> np.ndarray:
        """Indices of front-end feature ``ids`` in this keyframe (-1 where absent)."""
        ids = np.asarray(ids, dtype=np.int64)
        if self.feat_ids.size == 0:
            return np.full(ids.shape, -1, dtype=np.int64)
        order = np.argsort(self.feat_ids, kind="stable")
        pos = np.searchsorted(self.feat_ids, ids, sorter=order)
        pos = np.minimum(pos, self.feat_ids.size - 1)
        j = order[pos]
        return np.where(self.feat_ids[j] == ids, j, -1)

    def _append(self, ids, uv) -> np.ndarray:
        n0 = self.feat_ids.size
        self.feat_ids = np.concatenate([self.feat_ids, np.asarray(ids, dtype=np.int64)])
        self.uv = np.concatenate([self.uv, np.asarray(uv, dtype=np.float64).reshape(-1, 2)])
        self.prev = np.concatenate([self.prev, np.full(len(ids), -1, dtype=np.int64)])
        self.pid = np.concatenate([self.pid, np.full(len(ids), -1, dtype=np.int64)])
        return np.arange(n0, self.feat_ids.size)


class Map:
    """Keyframes (oldest first) and points; see the module docstring for the data model."""

    def __init__(self):
        self.keyframes: list[Keyframe] = []
        self._next_kf = 0
        self._next_pid = 0
        self.point_ids = np.zeros(0, dtype=np.int64)  # sorted (ids only grow)
        self.points = np.zeros((0, 3))  # X_world per row of point_ids

    # -- keyframes -----------------------------------------------------------------------------------
    @property
    def last(self) -> Keyframe | None:
        return self.keyframes[-1] if self.keyframes else None

    def keyframe(self, kf_id: int) -> Keyframe | None:
        for kf in reversed(self.keyframes):
            if kf.id == kf_id:
                return kf
        return None

    def add_keyframe(self, frame: int, T_world_cam, *, ref_ids=None, ref_uv=None, cur_ids=None, cur_uv=None,
                     new_segment: bool = False) -> Keyframe:
        """Append a keyframe. With matches from the previous keyframe (``ref_*`` there, ``cur_*`` here, rows
        corresponding), the new keyframe holds the matched features linked to the previous one's (added there
        when it did not have them yet), and they observe the points the previous features observed."""
        prev_kf = self.last
        seg = (prev_kf.segment + (1 if new_segment else 0)) if prev_kf is not None else 0
        kf = Keyframe(self._next_kf, int(frame), np.asarray(T_world_cam, dtype=np.float64).copy(), segment=seg,
                      segment_start=prev_kf is None or new_segment)
        self._next_kf += 1
        if cur_ids is not None and len(cur_ids):
            kf._append(cur_ids, cur_uv)
            if prev_kf is not None and ref_ids is not None and not new_segment:
                j = prev_kf.index_of(ref_ids)
                miss = j < 0
                if miss.any():
                    j[miss] = prev_kf._append(np.asarray(ref_ids)[miss], np.asarray(ref_uv)[miss])
                kf.prev = j
                kf.pid = prev_kf.pid[j].copy()
        self.keyframes.append(kf)
        return kf

    def window(self, size: int) -> list[Keyframe]:
        """The newest ``size`` keyframes of the newest segment (oldest first)."""
        if not self.keyframes:
            return []
        seg = self.keyframes[-1].segment
        out = [kf for kf in self.keyframes[-int(size):] if kf.segment == seg]
        return out

    def window_points(self, size: int) -> np.ndarray:
        """World positions of the points the keyframes of :meth:`window` observe (the newest segment's
        only: another segment's points are in its own scale)."""
        seen = [kf.pid[kf.pid >= 0] for kf in self.window(size)]
        rows = self.rows_of(np.concatenate(seen)) if seen else np.zeros(0, dtype=np.int64)
        mark = np.zeros(self.point_ids.size, dtype=bool)
        mark[rows[rows >= 0]] = True
        return self.points[mark]  # in id order, as point_positions of the sorted ids

    def drop_before(self, kf_id: int) -> None:
        """Forget keyframes older than ``kf_id`` and the points that no remaining keyframe observes."""
        keep = [kf for kf in self.keyframes if kf.id >= kf_id]
        if len(keep) == len(self.keyframes):
            return
        if keep:
            keep[0].prev = np.full(keep[0].feat_ids.size, -1, dtype=np.int64)
        self.keyframes = keep
        seen = np.unique(np.concatenate([kf.pid[kf.pid >= 0] for kf in keep])) if keep else np.zeros(0, np.int64)
        rows = np.isin(self.point_ids, seen)
        self.point_ids, self.points = self.point_ids[rows], self.points[rows]

    # -- points --------------------------------------------------------------------------------------
    def rows_of(self, pids: np.ndarray) -> np.ndarray:
        """Rows of point ids in :attr:`points` (-1 where the point does not exist)."""
        pids = np.asarray(pids, dtype=np.int64)
        if self.point_ids.size == 0:
            return np.full(pids.shape, -1, dtype=np.int64)
        r = np.minimum(np.searchsorted(self.point_ids, pids), self.point_ids.size - 1)
        return np.where((self.point_ids[r] == pids) & (pids >= 0), r, -1)

    def point_positions(self, pids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(X_world of the existing points among ``pids``, mask over ``pids`` of those that exist)."""
        r = self.rows_of(pids)
        ok = r >= 0
        return self.points[r[ok]], ok

    def add_points(self, X_world: np.ndarray) -> np.ndarray:
        """New points; their ids."""
        X_world = np.asarray(X_world, dtype=np.float64).reshape(-1, 3)
        ids = np.arange(self._next_pid, self._next_pid + X_world.shape[0], dtype=np.int64)
        self._next_pid += X_world.shape[0]
        self.point_ids = np.concatenate([self.point_ids, ids])
        self.points = np.concatenate([self.points, X_world])
        return ids

    def set_points(self, pids: np.ndarray, X_world: np.ndarray) -> None:
        r = self.rows_of(pids)
        ok = r >= 0
        self.points[r[ok]] = np.asarray(X_world, dtype=np.float64).reshape(-1, 3)[ok]

    def remove_points(self, pids: np.ndarray) -> None:
        """Delete points and every observation of them."""
        pids = np.unique(np.asarray(pids, dtype=np.int64))
        if pids.size == 0:
            return
        for kf in self.keyframes:
            kf.pid[np.isin(kf.pid, pids)] = -1
        rows = ~np.isin(self.point_ids, pids)
        self.point_ids, self.points = self.point_ids[rows], self.points[rows]

    def remove_observations(self, kf_id: int, feat_idx: np.ndarray) -> None:
        """Detach features ``feat_idx`` of keyframe ``kf_id`` from their points (outlier observations);
        points left with fewer than two observations are deleted."""
        kf = self.keyframe(kf_id)
        if kf is None or len(feat_idx) == 0:
            return
        feat_idx = np.asarray(feat_idx, dtype=np.int64)
        touched = kf.pid[feat_idx]
        kf.pid[feat_idx] = -1
        touched = np.unique(touched[touched >= 0])
        counts = self.observation_counts(touched)
        self.remove_points(touched[counts < 2])

    def observe(self, kf: Keyframe, feat_ids: np.ndarray, uv: np.ndarray, pids: np.ndarray) -> np.ndarray:
        """Make the features ``feat_ids`` (front-end ids, pixels ``uv``) of keyframe ``kf`` observe points
        ``pids`` (rows corresponding): a feature ``kf`` holds without a point gets it, one it does not hold
        is added (a track starting there). A pair is skipped when its point does not exist or ``kf`` already
        observes it, or its feature already observes a point; of the pairs left, where points or features
        repeat the first counts. Returns the mask of the pairs applied."""
        feat_ids = np.asarray(feat_ids, dtype=np.int64)
        pids = np.asarray(pids, dtype=np.int64)
        uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
        j = kf.index_of(feat_ids)
        ok = (self.rows_of(pids) >= 0) & ~np.isin(pids, kf.pid[kf.pid >= 0])
        held = j >= 0
        ok[held] &= kf.pid[j[held]] < 0
        for key in (pids, feat_ids):
            left = np.flatnonzero(ok)
            ok[:] = False
            ok[left[np.unique(key[left], return_index=True)[1]]] = True
        add = ok & (j < 0)
        if add.any():
            j[add] = kf._append(feat_ids[add], uv[add])
        kf.pid[j[ok]] = pids[ok]
        return ok

    def observation_counts(self, pids: np.ndarray) -> np.ndarray:
        pids = np.asarray(pids, dtype=np.int64)
        if pids.size == 0:
            return np.zeros(0, dtype=np.int64)
        allp = np.concatenate([kf.pid[kf.pid >= 0] for kf in self.keyframes]) if self.keyframes else np.zeros(0, np.int64)
        u, c = np.unique(allp, return_counts=True)
        pos = np.minimum(np.searchsorted(u, pids), max(u.size - 1, 0))
        return np.where((u.size > 0) & (u[pos] == pids), c[pos] if u.size else 0, 0)

    def observations(self, keyframes: list[Keyframe] | None = None):
        """(keyframe position in ``keyframes``, feature index, point id) of every observation, as arrays."""
        kfs = self.keyframes if keyframes is None else keyframes
        ki, fi, pi = [], [], []
        for k, kf in enumerate(kfs):
            j = np.flatnonzero(kf.pid >= 0)
            ki.append(np.full(j.size, k, dtype=np.int64))
            fi.append(j)
            pi.append(kf.pid[j])
        if not ki:
            z = np.zeros(0, dtype=np.int64)
            return z, z.copy(), z.copy()
        return np.concatenate(ki), np.concatenate(fi), np.concatenate(pi)

    def track_origin(self, kf_pos: int, feat_idx: np.ndarray, oldest_pos: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """For features ``feat_idx`` of ``keyframes[kf_pos]``: the position of the oldest keyframe (not before
        ``oldest_pos``) on each one's track and the feature's index there (the feature itself if none)."""
        pos = np.full(len(feat_idx), kf_pos, dtype=np.int64)
        idx = np.asarray(feat_idx, dtype=np.int64).copy()
        cur = idx.copy()
        alive = np.ones(len(idx), dtype=bool)
        for k in range(kf_pos, oldest_pos, -1):
            p = np.full(len(cur), -1, dtype=np.int64)
            p[alive] = self.keyframes[k].prev[cur[alive]]
            alive &= p >= 0
            cur = np.where(alive, p, cur)
            pos[alive] = k - 1
            idx[alive] = cur[alive]
            if not alive.any():
                break
        return pos, idx

    def attach_track(self, kf_pos: int, feat_idx: np.ndarray, pids: np.ndarray, oldest_pos: int = 0) -> None:
        """Make features ``feat_idx`` of ``keyframes[kf_pos]`` and every earlier feature of their tracks (back to
        ``oldest_pos``) observe points ``pids``."""
        cur = np.asarray(feat_idx, dtype=np.int64).copy()
        pids = np.asarray(pids, dtype=np.int64)
        alive = np.ones(len(cur), dtype=bool)
        for k in range(kf_pos, oldest_pos - 1, -1):
            kf = self.keyframes[k]
            kf.pid[cur[alive]] = pids[alive]
            if k == oldest_pos:
                break
            p = np.full(len(cur), -1, dtype=np.int64)
            p[alive] = kf.prev[cur[alive]]
            alive &= p >= 0
            cur = np.where(alive, p, cur)
            if not alive.any():
                break

    # -- similarity ----------------------------------------------------------------------------------
    def apply_sim3(self, s: float, R: np.ndarray, t: np.ndarray, keyframes: list[Keyframe] | None = None) -> None:
        """x -> s R x + t on every point and keyframe pose (camera rotation R @ R_world_cam); with
        ``keyframes``, only those and the points they observe."""
        R = np.asarray(R, dtype=np.float64)
        t = np.asarray(t, dtype=np.float64).ravel()
        kfs = self.keyframes if keyframes is None else keyframes
        for kf in kfs:
            T = kf.T_world_cam.copy()
            T[:3, :3] = R @ T[:3, :3]
            T[:3, 3] = s * (R @ T[:3, 3]) + t
            kf.T_world_cam = T
        if keyframes is None:
            self.points = s * self.points @ R.T + t
        else:
            _, _, pi = self.observations(kfs)
            r = self.rows_of(np.unique(pi))
            r = r[r >= 0]
            self.points[r] = s * self.points[r] @ R.T + t

    def segment_start(self) -> Keyframe:
        """The first keyframe of the newest segment."""
        return next(kf for kf in reversed(self.keyframes) if kf.segment_start)

    def rescale_segment(self, lam: float) -> Keyframe:
        """Scale the newest segment by ``lam`` about its first keyframe's centre (its keyframes and the
        points they observe); returns that first keyframe."""
        start = self.segment_start()
        C = start.T_world_cam[:3, 3].copy()
        seg = [kf for kf in self.keyframes if kf.segment == start.segment]
        self.apply_sim3(lam, np.eye(3), C - lam * C, keyframes=seg)
        return start

    # -- views for the loop and its sinks ------------------------------------------------------------
    def median_depth(self, kf: Keyframe, min_points: int = 10) -> float | None:
        """Median depth of the points ``kf`` observes in front of it, or None below ``min_points``."""
        have = kf.pid >= 0
        if not have.any():
            return None
        Xw, _ = self.point_positions(kf.pid[have])
        Rt, c = kf.T_world_cam[:3, :3].T, kf.T_world_cam[:3, 3]
        z = Xw @ Rt[2] + (-Rt @ c)[2]
        return float(np.median(z[z > 0])) if (z > 0).sum() >= min_points else None

    def sample_points(self, kf: Keyframe, cap: int) -> np.ndarray | None:
        """World positions of about ``cap`` of the points ``kf`` observes (every k-th), for display."""
        have = kf.pid[kf.pid >= 0]
        if have.size == 0:
            return None
        X, _ = self.point_positions(have[:: max(1, have.size // cap)])
        return X

    def memory_rows(self) -> tuple[int, int, int]:
        """(keyframes, points, features) held: what :meth:`drop_before` keeps bounded."""
        return len(self.keyframes), int(self.point_ids.size), int(sum(kf.feat_ids.size for kf in self.keyframes))
