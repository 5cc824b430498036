"""The camera's track: its pose per frame (``world/camera``, world-from-camera) and the Pinhole, whose
image-plane distance follows the trajectory's extent (in the estimate's units)."""
from __future__ import annotations

import math

import numpy as np

from vo.viz import ENTITY

_PINHOLE_KEY = ENTITY["camera"] + "#pinhole"  # same entity, a separate buffer


class CameraTrack:
    """``fixed_plane``: a constant image-plane distance instead of the extent-based one."""

    def __init__(self, buffer, fixed_plane: float | None = None):
        self._buffer = buffer
        self._fixed_plane = fixed_plane
        self.plane = None  # the image-plane distance last logged
        self.extent_lo = self.extent_hi = None  # bounding box of the camera centres so far

    def add(self, i: int, ts: float, T: np.ndarray) -> np.ndarray:
        """Buffer frame ``i``'s pose ``T`` (4x4 camera-to-world) and, when it changed, the Pinhole; returns
        the camera centre."""
        pos = T[:3, 3].copy()
        self._buffer.add(ENTITY["camera"], "pose", (i, ts, pos, T[:3, :3].copy()))
        plane = self._plane_distance(pos)
        if plane != self.plane:
            self.plane = plane
            self._buffer.add(_PINHOLE_KEY, "pinhole", (i, ts, plane))
        return pos

    def _plane_distance(self, pos: np.ndarray) -> float:
        """Image-plane distance for the Pinhole: ~4 % of the trajectory extent, in powers of two."""
        if self.extent_lo is None:
            self.extent_lo = pos.copy()
            self.extent_hi = pos.copy()
        else:
            np.minimum(self.extent_lo, pos, out=self.extent_lo)
            np.maximum(self.extent_hi, pos, out=self.extent_hi)
        if self._fixed_plane is not None:
            return self._fixed_plane
        extent = float(np.max(self.extent_hi - self.extent_lo))
        want = max(0.5, 0.04 * extent) if math.isfinite(extent) else 0.5
        # quantised so the Pinhole is re-logged only O(log extent) times
        return 2.0 ** math.ceil(math.log2(want))
