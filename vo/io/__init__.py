"""Dataset readers: :func:`open_sequence` auto-detects KITTI / TUM RGB-D / EuRoC / synthetic / plain folder,
or opens a video file.

Every reader returns a :class:`vo.io.base.Sequence` (poses T_world_cam of the camera, K in pixels,
OpenCV distortion coefficients or None, timestamps in seconds) and raises
:class:`vo.errors.DatasetError` with one message naming the file and the problem.
"""
from __future__ import annotations

from pathlib import Path

from vo.io.base import Sequence
from vo.io.detect import LAYOUTS, detect_layout

__all__ = ["open_sequence", "detect_layout", "Sequence", "LAYOUTS"]


def open_sequence(path, *, intrinsics=None) -> Sequence:
    """Open the sequence folder ``path`` (layout auto-detected) or the video file ``path``.

    ``intrinsics`` overrides the calibration: a 3x3 K, numbers ``fx, fy, cx, cy[, k1, k2, p1, p2[, k3]]``
    (a sequence or a comma-separated string), a calibration file path, or ``{"K": ..., "dist": ...}``.
    """
    root = Path(path).expanduser()
    layout = detect_layout(root)
    if layout == "video":
        from vo.io.video import open_video
        return open_video(root, intrinsics)
    if layout in ("synthetic", "kitti"):
        from vo.io.kitti import open_kitti
        return open_kitti(root, intrinsics)
    if layout == "euroc":
        from vo.io.euroc import open_euroc
        return open_euroc(root, intrinsics)
    if layout == "tum":
        from vo.io.tum import open_tum
        return open_tum(root, intrinsics)
    from vo.io.folder import open_folder
    return open_folder(root, intrinsics)
