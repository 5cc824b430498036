"""Height correction of the frame-to-frame loop (:class:`vo.pipeline.VisualOdometry`, triangulation scale).

A keyframe pair that no tracked point links to the earlier ones (every track lost, e.g. in a turn in place)
gets its baseline from a prior (:class:`vo.scale.TrackMapScale`: the scene's median depth), and from there on
the loop holds its frames. Once the new map shows the ground plane, the segment is rescaled by ``lam`` about
``C``, the camera centre of the last keyframe before the break, so that the camera's height above the ground
equals the height measured on the maps before the break. Poses are T_world_cam; heights in map units
(:func:`vo.ground.height_along`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vo.height import spread


@dataclass
class Correction:
    """Rescale the segment's frames (``start`` .. the current one) by ``lam`` about the world point ``C``."""

    C: np.ndarray
    lam: float
    start: int


class HeightSegment:
    """Ground references before a break, the heights measured after it, and the correction when they agree.

    ``min_points``: map points needed to measure a height; ``min_inliers``: ground-plane points for one
    height; ``samples``: heights (keyframes) averaged (median) after the break; ``reference_maps``: maps
    remembered before a break; ``max_spread``: heights are used only when median |h - median| <= this x
    median.
    """

    def __init__(self, *, min_points: int = 200, min_inliers: int = 40, samples: int = 8,
                 reference_maps: int = 24, max_spread: float = 0.04):
        self.min_points = int(min_points)
        self.min_inliers = int(min_inliers)
        self.samples = int(samples)
        self.reference_maps = int(reference_maps)
        self.max_spread = float(max_spread)
        self._segment = None  # {"C", "h_ref", "h", "normal", "start"} while frames are held for a correction
        self._snapshots = []  # (points, parallax, T_world_kf) of the last maps before a break

    @classmethod
    def from_config(cls, cfg) -> HeightSegment:
        """From a :class:`vo.pipeline.VOConfig`'s ``height_*`` fields."""
        return cls(min_points=cfg.height_min_points, min_inliers=cfg.height_min_inliers,
                   samples=cfg.height_samples, reference_maps=cfg.height_reference_maps,
                   max_spread=cfg.height_max_spread)

    @property
    def active(self) -> bool:
        """A segment after a break waits for its correction (the loop holds its frames)."""
        return self._segment is not None

    def cancel(self) -> None:
        """Give up the segment's correction (its frames keep the prior's scale)."""
        self._segment = None

    def observe(self, track_map, T_world_kf, T_world_cur, index: int) -> Correction | None:
        """After the keyframe pair ``T_world_kf`` -> ``T_world_cur`` (frame ``index``) was scaled by
        ``track_map`` (a :class:`vo.scale.TrackMapScale`): remember its map, start a segment at a break, or
        measure the segment's height; the correction once ``samples`` heights agree (the segment ends)."""
        src = track_map.last_source
        n = self.samples
        if src in ("depth_prior", "last"):
            if self._segment is not None:
                # a second break inside the segment (e.g. the first pairs after a turn had too little
                # parallax to link the next): its frames are chained to the held ones by the prior, so one
                # correction still serves all of them; heights of the map before it are in other units
                self._segment["h"] = []
                return None
            ref = self._ground_reference(track_map.min_parallax_deg)
            if ref is not None and len(ref[1]) >= max(2, n // 2) and spread(ref[1]) <= self.max_spread:
                self._segment = {"C": T_world_kf[:3, 3].copy(), "h_ref": float(np.median(ref[1])), "h": [],
                                 "normal": ref[0], "start": index}
            return None
        if src != "map":
            return None
        P, b = track_map.map_points()
        if self._segment is None:  # remember the map; its height is computed only if a break comes
            if np.count_nonzero(b >= track_map.min_parallax_deg) >= self.min_points:
                self._snapshots.append((P, b, T_world_cur.copy()))
                del self._snapshots[:-max(1, self.reference_maps)]
            return None
        h = self._map_height(T_world_cur, P, b, track_map.min_parallax_deg, self._segment["normal"])
        if h is None:
            return None
        self._segment["h"].append(h)
        hs = self._segment["h"][-n:]  # the newest n, until they agree
        if len(hs) < n or spread(hs) > self.max_spread:
            return None
        out = Correction(self._segment["C"], self._segment["h_ref"] / float(np.median(hs)), self._segment["start"])
        self._segment = None
        self._snapshots = []
        return out

    def _points_in(self, T_world_kf, P, b, b_min) -> np.ndarray | None:
        """Map points ``P`` (world) of triangulation parallax ``b`` >= ``b_min`` (deg) in keyframe
        ``T_world_kf``'s camera frame, or None when fewer than ``min_points``."""
        ok = np.isfinite(P[:, 0]) & (b >= b_min) if P.shape[0] else np.zeros(0, bool)
        if ok.sum() < self.min_points:
            return None
        return (P[ok] - T_world_kf[:3, 3]) @ T_world_kf[:3, :3]

    def _ground_reference(self, b_min) -> tuple[np.ndarray, list[float]] | None:
        """World-frame ground normal and the camera heights above the ground of the maps remembered before
        a break, or None when fewer than two maps show the ground.

        Each map's own plane gives a normal; their mean is the floor's normal in the world, and every
        height (before and after the break) is then measured along it: a single map's plane is tilted by
        about a degree by its triangulation errors, which its height (extrapolated from floor points
        metres ahead) multiplies into several per cent.
        """
        from vo.ground import ground_plane, height_along

        maps = [(Pc, T) for Pc, T in ((self._points_in(T, P, b, b_min), T) for P, b, T in self._snapshots)
                if Pc is not None]
        normals = []
        for Pc, T in maps:
            plane = ground_plane(Pc, min_inliers=self.min_inliers)
            if plane is not None:
                normals.append(T[:3, :3] @ plane[0])
        if len(normals) < 2:
            return None
        n = np.mean(normals, axis=0)
        n /= np.linalg.norm(n)
        hs = [h for h in (height_along(Pc, T[:3, :3].T @ n, min_inliers=self.min_inliers)
                          for Pc, T in maps) if h is not None]
        return n, hs

    def _map_height(self, T_world_kf, P, b, b_min, normal_world) -> float | None:
        """Camera height of keyframe ``T_world_kf`` above the ground of normal ``normal_world`` among map
        points ``P`` (world, parallax ``b``), or None."""
        from vo.ground import height_along

        Pc = self._points_in(T_world_kf, P, b, b_min)
        if Pc is None:
            return None
        return height_along(Pc, T_world_kf[:3, :3].T @ normal_world, min_inliers=self.min_inliers)
