"""Checks of :class:`vo.viz.RecordingLogger`'s arguments: each returns the value in the form the logger
keeps (float64 arrays, ints, seconds) or raises ValueError naming the argument."""
from __future__ import annotations

import math

import numpy as np


def camera_matrix(K) -> np.ndarray:
    """The 3x3 pinhole matrix in pixels, finite."""
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3) or not np.all(np.isfinite(K)):
        raise ValueError(f"K: expected a finite 3x3 camera matrix, got shape {K.shape}")
    return K


def image_size(size) -> tuple[int, int]:
    """(width, height) in pixels, both positive."""
    try:
        w, h = (int(v) for v in size)
    except (TypeError, ValueError):
        raise ValueError(f"image_size: expected (width, height), got {size!r}") from None
    if w <= 0 or h <= 0:
        raise ValueError(f"image_size: width and height must be positive, got {size!r}")
    return w, h


def options(jpeg_quality, flush_every, alignment) -> tuple[int, int, str]:
    """JPEG quality in [1, 100], a positive flush period in frames, and "sim3" or "se3"."""
    if not isinstance(jpeg_quality, (int, np.integer)) or not 1 <= jpeg_quality <= 100:
        raise ValueError(f"jpeg_quality: expected an integer in [1, 100], got {jpeg_quality!r}")
    if not isinstance(flush_every, (int, np.integer)) or flush_every < 1:
        raise ValueError(f"flush_every: expected a positive integer, got {flush_every!r}")
    if alignment not in ("sim3", "se3"):
        raise ValueError(f"alignment: expected 'sim3' or 'se3', got {alignment!r}")
    return int(jpeg_quality), int(flush_every), alignment


def gt_poses(poses) -> np.ndarray | None:
    """(N, 4, 4) ground-truth ``T_world_cam`` as float64 (NaN rows allowed), or None."""
    if poses is None:
        return None
    gt = np.asarray(poses, dtype=np.float64)
    if gt.ndim != 3 or gt.shape[1:] != (4, 4):
        raise ValueError(f"gt_poses: expected shape (N, 4, 4), got {gt.shape}")
    return gt


def pose_and_time(T_world_cam, timestamp) -> tuple[np.ndarray, float]:
    """The pose as a finite 4x4 float64 array and the timestamp as finite seconds."""
    T = np.asarray(T_world_cam, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise ValueError(f"T_world_cam: expected a finite 4x4 pose, got shape {T.shape}")
    ts = float(timestamp)
    if not math.isfinite(ts):
        raise ValueError(f"timestamp: expected a finite number of seconds, got {timestamp!r}")
    return T, ts


def stat_values(stats) -> list[tuple[str, float]]:
    """``stats`` {name: number or None} as [(name, float)], None as NaN."""
    rows = []
    for name, value in (stats or {}).items():
        try:
            v = float("nan") if value is None else float(value)
        except (TypeError, ValueError):
            raise ValueError(f"stats[{name!r}]: expected a number, got {value!r}") from None
        rows.append((str(name), v))
    return rows
