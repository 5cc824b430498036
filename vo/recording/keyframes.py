"""The backend window's keyframes as small frustums ``world/keyframes/kNN`` (Transform3D world-from-camera
+ Pinhole at a quarter of the camera's image-plane distance), logged at the frame being processed; slots
the window no longer fills are cleared, an unchanged window is not logged again."""
from __future__ import annotations

import numpy as np

from vo.viz import ENTITY


class KeyframeWindow:
    def __init__(self, buffer):
        self._buffer = buffer
        self._last = None  # (frames, poses) of the keyframes last logged
        self._slots = 0  # slots ever filled

    def log(self, i: int, ts: float, keyframes, camera_plane: float | None) -> None:
        """``keyframes`` [(frame index, 4x4 T_world_cam)] at frame ``i``."""
        frames = [int(f) for f, _ in keyframes]
        poses = np.asarray([np.asarray(T, dtype=np.float64) for _, T in keyframes]).reshape(-1, 4, 4)
        if self._last is not None and frames == self._last[0] and np.allclose(poses, self._last[1],
                                                                                rtol=0, atol=1e-9):
            return
        self._last = (frames, poses)
        self._buffer.note_time(ts)
        plane = 0.25 * (camera_plane or 1.0)
        for j, T in enumerate(poses):
            self._buffer.add(f"{ENTITY['keyframes']}/k{j:02d}", "keyframe",
                             (int(i), ts, T[:3, 3].copy(), T[:3, :3].copy(), plane))
        for j in range(len(poses), self._slots):
            self._buffer.add(f"{ENTITY['keyframes']}/k{j:02d}#clear", "clear", (int(i), ts))
        self._slots = max(self._slots, len(poses))
