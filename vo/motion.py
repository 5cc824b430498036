"""What the windowed loop carries from one frame to the next (:class:`MotionState`).

Poses are 4x4 ``T_world_cam``; ``velocity`` is the last frame-to-frame motion ``T_prev_cur``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from vo.pipeline import _inv


@dataclass
class MotionState:
    """The last frame's pose, the motion into it (the constant-velocity guess of the next), the baseline
    length of the newest segment's first pair (the step a failed frame reports, and a break's fallback
    scale), and the scene's median depth at the newest keyframe (the scale prior after a break)."""

    T_prev: np.ndarray | None = None
    velocity: np.ndarray = field(default_factory=lambda: np.eye(4))
    baseline: float = 1.0
    median_depth: float | None = None

    def advance(self, T_world_cam: np.ndarray) -> None:
        """The frame posed at ``T_world_cam`` is the new last one."""
        if self.T_prev is not None:
            self.velocity = _inv(self.T_prev) @ T_world_cam
        self.T_prev = T_world_cam

    def guess(self) -> np.ndarray:
        """The next frame's pose at constant velocity."""
        return self.T_prev @ self.velocity

    def rescale(self, lam: float, centre: np.ndarray) -> None:
        """Lengths times ``lam``, positions scaled about ``centre`` (a segment rescaled in place)."""
        if self.T_prev is not None:
            self.T_prev = self.T_prev.copy()
            self.T_prev[:3, 3] = centre + lam * (self.T_prev[:3, 3] - centre)
        self.velocity = self.velocity.copy()
        self.velocity[:3, 3] *= lam
        self.baseline *= lam
        if self.median_depth is not None:
            self.median_depth *= lam
