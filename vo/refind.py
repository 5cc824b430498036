"""Search by projection: a new keyframe observes again the window's map points its matches missed.

A front end that matches descriptors keyframe to keyframe (ORB) links only a fraction of a keyframe's
features to the next keyframe, so without this a map point would lose its track, and the map its points,
within a few keyframes. At each keyframe, every point of the window that the keyframe does not observe yet
and whose descriptor is known is projected with the keyframe's pose; among the keyframe's features that
observe no point and lie within ``radius_px`` of the projection, the one nearest in Hamming distance to the
point's descriptor becomes its observation (:meth:`vo.map.Map.observe`) when that distance is at most
``max_distance`` and below ``ratio`` times the second nearest's; a feature claimed by several points goes
to the nearest. A point's descriptor is that of its newest observation (recorded after each keyframe).
Outlier observations are left to the bundle adjustment, which removes them: the features the keyframe step
rejected are searched too, no reprojection bound gates a pair, and the window loop searches after the
keyframe's new points are triangulated (each alternative measured worse: docs/defaults.md).

Conventions as in :mod:`vo.map`: poses 4x4 ``T_world_cam``, undistorted pixels, pinhole ``K``; descriptors
are rows of ``uint8`` (binary, compared bitwise).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vo.map import Keyframe, Map

_POPCOUNT = np.unpackbits(np.arange(256, dtype=np.uint8)[:, None], axis=1).sum(axis=1).astype(np.int32)


def hamming(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Bitwise distance of binary descriptors ``a`` (..., B) and ``b`` (..., B) (uint8, broadcast)."""
    return _POPCOUNT[np.bitwise_xor(a, b)].sum(axis=-1)


@dataclass
class RefindOptions:
    """Search by projection (module docstring): window ``radius_px`` around the projection, descriptor
    ``max_distance`` (bits) and ``ratio`` to the second candidate; ``neighbours``: candidates looked at per
    point (nearest in the image first)."""

    radius_px: float = 10.0
    max_distance: int = 50
    ratio: float = 0.95
    neighbours: int = 8


class Refinder:
    """The points' descriptors and the search (module docstring)."""

    def __init__(self, K: np.ndarray, image_size: tuple[int, int], options: RefindOptions | None = None):
        self.K = np.asarray(K, dtype=np.float64)
        self.image_size = (int(image_size[0]), int(image_size[1]))
        self.opt = options or RefindOptions()
        self.pids = np.zeros(0, dtype=np.int64)  # sorted
        self.desc = np.zeros((0, 0), dtype=np.uint8)  # rows of pids

    def update(self, mp: Map, window: list[Keyframe], feats) -> int:
        """At the newest keyframe of ``mp`` (in ``window``): search its features ``feats`` = (front-end
        ids, pixels, descriptors) that observe no point for the window's points it does not observe, then
        record the descriptors of the points it observes; returns how many points it observes again."""
        ids, uv, desc = (np.asarray(feats[0], dtype=np.int64), np.asarray(feats[1], dtype=np.float64),
                         np.asarray(feats[2], dtype=np.uint8))
        kf = mp.last
        j = kf.index_of(ids)
        free = j < 0
        free[~free] = kf.pid[j[~free]] < 0
        f, p = self.search(mp, window[:-1], kf.T_world_cam, uv, desc, free, kf.pid[kf.pid >= 0])
        done = int(mp.observe(kf, ids[f], uv[f], p).sum()) if f.size else 0
        self._remember(mp, kf, ids, desc)
        return done

    def search(self, mp: Map, window: list[Keyframe], T_world_cam: np.ndarray, uv: np.ndarray,
               desc: np.ndarray, free: np.ndarray, skip: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(feature index, point id) pairs: the points ``window`` observes, but not those in ``skip``,
        projected with ``T_world_cam`` and matched to the features (pixels ``uv``, descriptors ``desc``)
        where ``free`` (module docstring); each feature and each point at most once."""
        from scipy.spatial import cKDTree

        none = (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))
        if self.pids.size == 0 or not window or desc.shape[0] == 0 or desc.shape[1] != self.desc.shape[1]:
            return none
        seen = np.concatenate([k.pid[k.pid >= 0] for k in window])
        pids = np.setdiff1d(seen, skip)  # unique, sorted
        r = np.minimum(np.searchsorted(self.pids, pids), self.pids.size - 1)
        known = self.pids[r] == pids
        pids, r = pids[known], r[known]
        X, ok = mp.point_positions(pids)
        pids, r = pids[ok], r[ok]
        free = np.flatnonzero(free)
        if pids.size == 0 or free.size == 0:
            return none
        T_cw = np.linalg.inv(T_world_cam)
        Xc = X @ T_cw[:3, :3].T + T_cw[:3, 3]
        z = Xc[:, 2]
        front = z > 1e-9
        proj = (Xc[:, :2] / np.where(front, z, 1.0)[:, None]) * np.diag(self.K)[:2] + self.K[:2, 2]
        w, h = self.image_size
        inside = front & (proj[:, 0] >= 0) & (proj[:, 1] >= 0) & (proj[:, 0] < w) & (proj[:, 1] < h)
        pids, r, proj = pids[inside], r[inside], proj[inside]
        if pids.size == 0:
            return none
        k = min(int(self.opt.neighbours), free.size)
        d_px, nn = cKDTree(uv[free]).query(proj, k=k, distance_upper_bound=float(self.opt.radius_px))
        d_px, nn = d_px.reshape(-1, k), nn.reshape(-1, k)
        cand = free[np.minimum(nn, free.size - 1)]
        d = np.where(np.isfinite(d_px), hamming(self.desc[r][:, None, :], desc[cand]), np.iinfo(np.int32).max)
        order = np.argsort(d, axis=1, kind="stable")
        best = np.take_along_axis(d, order[:, :1], axis=1)[:, 0]
        second = (np.take_along_axis(d, order[:, 1:2], axis=1)[:, 0] if k > 1
                  else np.full(best.shape, np.iinfo(np.int32).max))
        feat = np.take_along_axis(cand, order[:, :1], axis=1)[:, 0]
        good = (best <= self.opt.max_distance) & (best < self.opt.ratio * second.astype(np.float64))
        pids, feat, best = pids[good], feat[good], best[good]
        by = np.argsort(best, kind="stable")  # a feature claimed twice goes to the nearer point
        _, first = np.unique(feat[by], return_index=True)
        pick = np.sort(by[first])
        return feat[pick], pids[pick]

    def _remember(self, mp: Map, kf: Keyframe, ids, desc) -> None:
        """The descriptors of the points ``kf`` observes become theirs; points gone from the map are forgotten."""
        have = np.flatnonzero(kf.pid >= 0)
        j = _index(ids, kf.feat_ids[have])
        have, j = have[j >= 0], j[j >= 0]
        new_p, u = np.unique(kf.pid[have], return_index=True)
        new_d = desc[j[u]]
        if self.desc.shape[1] != desc.shape[1]:
            self.pids, self.desc = np.zeros(0, dtype=np.int64), np.zeros((0, desc.shape[1]), dtype=np.uint8)
        keep = np.isin(self.pids, mp.point_ids) & ~np.isin(self.pids, new_p)
        pids = np.concatenate([self.pids[keep], new_p])
        d = np.concatenate([self.desc[keep], new_d])
        o = np.argsort(pids, kind="stable")
        self.pids, self.desc = pids[o], d[o]


def _index(ids: np.ndarray, query: np.ndarray) -> np.ndarray:
    """Positions of ``query`` values in ``ids`` (-1 where absent)."""
    if ids.size == 0:
        return np.full(query.shape, -1, dtype=np.int64)
    order = np.argsort(ids, kind="stable")
    pos = np.minimum(np.searchsorted(ids, query, sorter=order), ids.size - 1)
    j = order[pos]
    return np.where(ids[j] == query, j, -1)
