"""Trajectories as growing polylines without O(N^2) data: LineStrips3D blocks ``<prefix>/bNNNN`` of at
most ``TRAJECTORY_BLOCK`` own points; at each frame only the current block's strip is re-logged, so the
viewer's latest-at query shows the whole path. A block starts at the previous block's last point unless
the caller breaks the line (a gap in the ground truth). Each block gets its colour and radius statically."""
from __future__ import annotations

import numpy as np

from vo.viz import TRAJECTORY_BLOCK


class Blocks:
    """The block bookkeeping of one polyline grown one point at a time."""

    def __init__(self, prefix: str):
        self.prefix = prefix
        self.block = -1
        self.count = 0  # points in the current block that are its own (not the connecting one)
        self.pts: list[np.ndarray] = []

    def add(self, pos: np.ndarray, connect: bool = True) -> tuple[str, np.ndarray, bool]:
        """(entity of the current block, its strip (n, 3) float32, whether the block is new)."""
        new = self.block < 0 or self.count >= TRAJECTORY_BLOCK or not connect
        if new:
            self.pts = [self.pts[-1]] if (connect and self.pts) else []
            self.block += 1
            self.count = 0
        self.pts.append(pos)
        self.count += 1
        return f"{self.prefix}/b{self.block:04d}", np.asarray(self.pts, dtype=np.float32), new


class TrajectoryPath:
    """A polyline under ``prefix`` drawn in ``color`` (RGB) with ``radius`` (negative: UI points)."""

    def __init__(self, rr, rec, buffer, prefix: str, color, radius: float):
        self._rr, self._rec, self._buffer = rr, rec, buffer
        self._blocks = Blocks(prefix)
        self._color, self._radius = color, radius

    def add(self, i: int, ts: float, pos: np.ndarray, connect: bool = True) -> None:
        """Append ``pos`` (3,) at frame ``i``."""
        ent, strip, new = self._blocks.add(pos, connect)
        if new:
            self._rec.log(ent, self._rr.LineStrips3D.from_fields(colors=[self._color], radii=[self._radius]),
                          static=True)
        self._buffer.add(ent, "strip", (i, ts, strip))
