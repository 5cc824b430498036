"""Scale across a break of the map: the camera's height above the ground plane (:mod:`vo.ground`).

When every track is lost (a turn in place, a failed frame) the new map segment's scale can only come from
a prior. The scene's median depth is a weak one; a camera carried or driven over a floor keeps its
height, which fixes the scale to about a per cent. :class:`HeightPrior` remembers the camera heights the
last segment's keyframes measured (and the floor's normal in the world), and after a break measures the
new segment's heights along that normal until ``samples`` of them agree; the ratio of the two medians is
the factor the new segment is rescaled by. Heights are in map units; frames as in :mod:`vo.map`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vo.ground import ground_plane, height_along


@dataclass
class HeightOptions:
    """``enabled``: correct breaks at all; ``min_points``: points of the newest segment's window (in front of
    the keyframe) needed to look for the floor; ``min_inliers``:
    floor points for one height; ``samples``: agreeing heights on each side of the break; ``max_spread``:
    agreement, median |h - median| / median; ``references``: heights remembered before a break;
    ``min_elevation_deg``: floor candidates are seen at least this far below the optical axis (far walls
    near the horizon, within the floor's relative tolerance, would otherwise outvote a floor seen far off)."""

    enabled: bool = True
    min_points: int = 200
    min_inliers: int = 40
    samples: int = 3
    max_spread: float = 0.04
    references: int = 24
    min_elevation_deg: float = 12.0


def spread(v) -> float:
    """Relative spread of positive samples: median absolute deviation / median (inf for a median <= 0)."""
    v = np.asarray(v, dtype=np.float64)
    med = float(np.median(v))
    return float(np.median(np.abs(v - med))) / med if med > 0 else float("inf")


def _in_camera(T_world_cam: np.ndarray, X_world: np.ndarray) -> np.ndarray:
    Xc = (X_world - T_world_cam[:3, 3]) @ T_world_cam[:3, :3]
    return Xc[Xc[:, 2] > 0]


class HeightPrior:
    """Reference heights of the current segment, and the correction of the next one (module docstring)."""

    def __init__(self, options: HeightOptions | None = None):
        self.opt = options or HeightOptions()
        self._ref: list[tuple[float, np.ndarray]] = []  # (height, world normal) of the current segment
        self._target: tuple[float, np.ndarray] | None = None  # reference across the break being corrected
        self._new: list[float] = []

    @property
    def pending(self) -> bool:
        """A break is waiting for its correction."""
        return self._target is not None

    def observe(self, T_world_kf: np.ndarray, X_world: np.ndarray) -> float | None:
        """A keyframe of an established segment: remember its height; during a correction, measure the new
        segment and return the scale factor once ``samples`` heights agree (else None)."""
        Xc = _in_camera(T_world_kf, X_world)
        if Xc.shape[0] < self.opt.min_points:
            return None
        if self._target is None:
            plane = ground_plane(Xc, min_inliers=self.opt.min_inliers, min_elevation_deg=self.opt.min_elevation_deg)
            if plane is not None:
                self._ref.append((float(plane[1]), T_world_kf[:3, :3] @ plane[0]))
                del self._ref[:-self.opt.references]
            return None
        h_ref, n_world = self._target
        h = height_along(Xc, T_world_kf[:3, :3].T @ n_world, min_inliers=self.opt.min_inliers,
                         min_elevation_deg=self.opt.min_elevation_deg)
        if h is None:
            return None
        self._new.append(h)
        hs = self._new[-self.opt.samples:]
        if len(hs) < self.opt.samples or spread(hs) > self.opt.max_spread:
            return None
        self._target, self._new, self._ref = None, [], []
        return h_ref / float(np.median(hs))

    def start_break(self) -> bool:
        """The map broke: use the remembered heights as the reference if they agree; True when a correction
        will be attempted."""
        self._new = []
        if not self.opt.enabled:
            return False
        ref = self._ref[-self.opt.references:]
        self._ref = []
        hs = [h for h, _ in ref]
        if len(hs) < self.opt.samples or spread(hs) > self.opt.max_spread:
            self._target = None
            return False
        n = np.mean([nw for _, nw in ref], axis=0)
        self._target = (float(np.median(hs)), n / np.linalg.norm(n))
        return True

    def give_up(self) -> None:
        self._target, self._new = None, []
