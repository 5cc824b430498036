"""A video file (.mp4 .avi .mov .mkv ..., whatever ``cv2.VideoCapture`` reads) as a Sequence, decoded as consumed.

Calibration: ``intrinsics=`` (``--intrinsics``), else a file beside the video: ``<stem>.txt`` /
``<stem>.yaml`` (e.g. ``clip.txt`` for ``clip.mp4``; any format :func:`vo.io.calib.read_calibration_file` reads), ``calib.txt``, ``intrinsics.txt`` or ``camera.yaml``,
in the formats a plain folder takes (see :mod:`vo.io.folder`).

Frames are decoded forward as they are asked for and only the last decoded one is kept: never all
frames in memory, nothing written to disk. A run asks for frames in increasing order (with
``--stride`` the frames between are skipped with ``grab()``, which does not convert them); asking for an
earlier frame reopens the file and decodes forward to it.

Timestamps are the container's (``CAP_PROP_POS_MSEC`` of each decoded frame). They are written into
the Sequence's ``timestamps`` array as the frames are decoded, so a run, which takes a frame's
timestamp after loading it, gets the container's; until then (and when the container gives none,
or not increasing ones) the entry is frame index / fps.

Length: the container's frame count (a full decoding pass when it gives none). When decoding stops
earlier (a truncated or damaged file), loading the next frame raises :class:`~vo.errors.InputEnded`:
``vo run`` stops there keeping the frames done (exit 2 when more than one frame is missing; a
single missing frame is the container's rounding of its frame count, and ends the run normally).
No ground truth or depth.
"""
from __future__ import annotations

import contextlib
import math
import os
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vo.errors import DatasetError, InputEnded
from vo.io.base import Sequence

VIDEO_EXTENSIONS = (".mp4", ".m4v", ".mov", ".avi", ".mkv", ".webm", ".mpg", ".mpeg", ".ts", ".mts", ".m2ts",
                    ".wmv", ".flv", ".3gp", ".ogv")
DEFAULT_FPS = 30.0  # when the container gives no frame rate


@dataclass(frozen=True)
class VideoFrame:
    """Frame ``index`` (0-based, in decoding order) of ``video``: the "image path" of a video frame."""

    video: Path
    index: int

    @property
    def name(self) -> str:
        return f"{self.video.name} frame {self.index}"

    def __str__(self) -> str:
        return f"{self.video} frame {self.index}"


def _quiet_ffmpeg() -> None:
    """Keep FFmpeg's own log lines (``[mjpeg @ 0x..] overread 8``) off stderr: a damaged file is reported
    in one line of ours. Read by OpenCV when its FFmpeg backend starts; a value set by the user is kept."""
    os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")  # AV_LOG_QUIET


class VideoReader:
    """Sequential decoding of one video file, keeping only the last decoded frame (grayscale uint8)."""

    def __init__(self, path):
        self.path = Path(path)
        self._lock = threading.Lock()
        self._cap = None
        self._next = 0  # index of the frame the next grab() returns
        self._cached: tuple[int, np.ndarray] | None = None
        self._t_prev: tuple[int, float] | None = None  # (index, seconds) of the last frame with a timestamp
        cap = self._open()
        import cv2

        fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
        self.fps_given = math.isfinite(fps) and fps > 0
        self.fps = fps if self.fps_given else DEFAULT_FPS
        count = float(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0.0)
        self.backend = _backend_name(cap)
        self.fourcc = _fourcc(cap)
        self.count_from = "container"
        if not (math.isfinite(count) and count >= 1):
            count = self._count_by_decoding()
            self.count_from = "decoding"
        self.frame_count = int(round(count))
        # entry i: frame i's timestamp (s), the container's once frame i is decoded, index / fps before
        self.times = np.arange(self.frame_count, dtype=np.float64) / self.fps
        try:
            first = self.frame(0)
        except InputEnded:
            raise DatasetError(f"{self.path}: no decodable video frame (empty, damaged, or a format this OpenCV "
                               f"cannot decode)") from None
        self.image_size = (int(first.shape[1]), int(first.shape[0]))

    def _open(self):
        import cv2

        _quiet_ffmpeg()
        self.close()
        cap = None
        with _opencv_log_errors_only():  # "[ WARN:0] ... can't be used to capture by name": we say it in one line
            for api in (getattr(cv2, "CAP_FFMPEG", None), cv2.CAP_ANY):
                if api is None:
                    continue
                try:
                    cap = cv2.VideoCapture(str(self.path), api)
                except cv2.error:
                    cap = None
                if cap is not None and cap.isOpened():
                    break
        if cap is None or not cap.isOpened():
            raise DatasetError(f"{self.path}: cannot open the video (not a video, damaged, or a format this "
                               f"OpenCV cannot decode)")
        self._cap, self._next = cap, 0
        return cap

    def close(self) -> None:
        if self._cap is not None:
            self._cap.release()
            self._cap = None

    def _count_by_decoding(self) -> int:
        n = 0
        try:
            while self._cap.grab():
                n += 1
        except Exception:
            pass
        self._open()
        if n == 0:
            raise DatasetError(f"{self.path}: no decodable video frame (empty, damaged, or a format this OpenCV "
                               f"cannot decode)")
        return n

    def _stamp(self, i: int) -> None:
        """Record frame ``i``'s container timestamp (just grabbed) when it is usable (finite, increasing)."""
        import cv2

        if i >= self.frame_count:
            return
        t = float(self._cap.get(cv2.CAP_PROP_POS_MSEC)) / 1e3
        prev = self._t_prev
        if math.isfinite(t) and t >= 0 and (prev is None or t > prev[1]):
            self.times[i] = t
        elif prev is not None:  # none or not increasing: step on from the last one at 1 / fps
            self.times[i] = prev[1] + (i - prev[0]) / self.fps
        self._t_prev = (i, float(self.times[i]))

    def _ended(self, i: int):
        done = self._next  # frames 0 .. done-1 were decoded
        missing = self.frame_count - done
        return InputEnded(f"{self.path}: the video stops after {done} of the {self.frame_count} frames its container "
                          f"announces (truncated or damaged file); frame {i} cannot be decoded",
                          truncated=missing > 1)

    def frame(self, i: int) -> np.ndarray:
        """Frame ``i`` as grayscale uint8; :class:`InputEnded` when decoding stops before it."""
        import cv2

        with self._lock:
            if self._cached is not None and self._cached[0] == i:
                return self._cached[1]
            if i < 0 or i >= self.frame_count:
                raise IndexError(f"{self.path}: frame {i} out of range (0..{self.frame_count - 1})")
            if self._cap is None or i < self._next:
                self._open()  # an earlier frame: decode forward from the start again
                self._t_prev = None
            try:
                while self._next < i:
                    if not self._cap.grab():
                        raise self._ended(i)
                    self._stamp(self._next)
                    self._next += 1
                ok = self._cap.grab()
                img = self._cap.retrieve()[1] if ok else None
            except cv2.error as exc:
                raise InputEnded(f"{self.path}: decoding failed at frame {i} ({str(exc).strip().splitlines()[-1]})",
                                 truncated=True) from None
            if img is None:
                raise self._ended(i)
            self._stamp(i)
            self._next = i + 1
            if img.ndim == 3:
                img = cv2.cvtColor(img, cv2.COLOR_BGRA2GRAY if img.shape[2] == 4 else cv2.COLOR_BGR2GRAY)
            if img.dtype != np.uint8:
                img = cv2.convertScaleAbs(img, alpha=255.0 / max(float(np.iinfo(img.dtype).max), 1.0)) \
                    if np.issubdtype(img.dtype, np.integer) else img.astype(np.uint8)
            self._cached = (i, img)
            return img


@contextlib.contextmanager
def _opencv_log_errors_only():
    """OpenCV's own log at level ERROR for the duration (its warnings go to stderr)."""
    try:
        from cv2.utils import logging as cvlog

        before = cvlog.getLogLevel()
        cvlog.setLogLevel(cvlog.LOG_LEVEL_ERROR)
    except Exception:  # an OpenCV without the logging API
        yield
        return
    try:
        yield
    finally:
        cvlog.setLogLevel(before)


def _backend_name(cap) -> str:
    try:
        return str(cap.getBackendName())
    except Exception:
        return "unknown"


def _fourcc(cap) -> str:
    import cv2

    try:
        v = int(cap.get(cv2.CAP_PROP_FOURCC))
    except Exception:
        return ""
    s = "".join(chr((v >> (8 * k)) & 0xFF) for k in range(4))
    return s if s.isprintable() and s.strip() else ""


@dataclass
class VideoSequence(Sequence):
    """A Sequence whose ``image_paths`` are :class:`VideoFrame` s of one video, decoded by ``reader``."""

    reader: VideoReader | None = None

    def load_image(self, i: int) -> np.ndarray:
        ref = self.image_paths[i]
        img = self.reader.frame(ref.index)
        h, w = img.shape[:2]
        if (w, h) != tuple(self.image_size):
            raise DatasetError(f"{ref}: frame is {w}x{h} but the video's frames are "
                               f"{self.image_size[0]}x{self.image_size[1]}")
        return img


def is_video_file(path) -> bool:
    return Path(path).suffix.lower() in VIDEO_EXTENSIONS


def open_video(path, intrinsics=None) -> VideoSequence:
    """The video file ``path`` with its calibration; see the module docstring."""
    from vo.io.folder import find_calibration

    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"{path}: video file does not exist")
    if path.stat().st_size == 0:
        raise DatasetError(f"{path}: the video file is empty (0 bytes)")
    meta: dict = {}
    stem = path.stem
    K, dist = find_calibration(path.parent, intrinsics, meta, first=(f"{stem}.txt", f"{stem}.yaml"),
                               where=str(path))
    reader = VideoReader(path)
    n = reader.frame_count
    meta["video"] = {"fps": reader.fps if reader.fps_given else None, "frames": n, "frame_count_from": reader.count_from,
                     "codec": reader.fourcc, "backend": reader.backend}
    meta["timestamps"] = ("from the container (CAP_PROP_POS_MSEC) as frames are decoded" if reader.fps_given else
                          f"from the container as frames are decoded; no frame rate given: index / {DEFAULT_FPS:g} Hz "
                          f"where it gives none")
    frames = [VideoFrame(path, i) for i in range(n)]
    return VideoSequence(name=stem, root=path, layout="video", image_paths=frames, K=K, timestamps=reader.times,
                         image_size=reader.image_size, dist=dist, meta=meta, reader=reader)
