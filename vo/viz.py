"""Rerun recordings of VO runs: one ``.rrd`` file per run, written as the run goes.

Frames and units: poses are 4x4 ``T_world_cam`` (camera-to-world, metres or the run's scale);
the camera frame is RDF (x right, y down, z forward), so ``world`` is logged with RDF view
coordinates (the world frame is the first camera's frame in the usual VO set-up). Image points in
pixels. Timelines: ``frame`` (sequence: the input frame index) and ``time`` (the frame's timestamp
in seconds: a duration, or an absolute timestamp when the stamps look like Unix epoch seconds).

Entity layout (read back by :mod:`vo.review`)::

    world                               ViewCoordinates RDF (static)
    world/camera                        Transform3D (per frame, parent-from-child = world-from-camera)
                                        + Pinhole (K, resolution, image plane distance)
    world/camera/image                  EncodedImage (JPEG) per frame
    world/camera/image/keypoints        Points2D per frame, green = RANSAC inlier, red = outlier
    world/points                        Points3D: the points triangulated at this frame
    world/trajectory/estimate/bNNNN     LineStrips3D: the estimated trajectory so far, in blocks
    world/trajectory/ground_truth       LineStrips3D (static) when ground truth is given
    stats/<name>                        Scalars per frame (inliers, inlier ratio, iterations, error ...)
    log/status                          TextLog per frame (``ok`` or why a frame degraded)

The estimated trajectory avoids O(N^2) data: poses are grouped in blocks of ``TRAJECTORY_BLOCK``
frames; at frame i only the strip of the current block (at most ``TRAJECTORY_BLOCK + 1`` points,
starting at the last point of the previous block) is re-logged on its own entity. Finished blocks
are never overwritten, so the viewer's ordinary latest-at query at any time cursor shows the whole
trajectory up to that frame, with no time-range settings needed.

Writing cost: frames are buffered and sent every ``flush_every`` frames as one column chunk per
entity (``send_columns``), so the SDK is called a few times per flush rather than ~12 times per
frame; JPEG encoding runs on a worker thread. A blueprint (3-D world view, camera image with
keypoints, time-series panels, status log) is sent once, when the file is opened; the viewer opens
on the ``frame`` timeline at the latest frame.
"""
from __future__ import annotations

import atexit
import math
import threading
import weakref
from pathlib import Path

import numpy as np

_STUCK: list = []  # recording streams whose file writer hangs (full disk); never finalised


def writer_stuck() -> bool:
    """True when a recording's file writer hung (full disk): the process must then end with ``os._exit``,
    as the SDK's exit hook and the stream's finaliser would wait for that writer forever."""
    return bool(_STUCK)


__all__ = ["RecordingLogger", "TRAJECTORY_BLOCK", "ENTITY", "STAT_PANELS", "OTHER_PANEL", "classify_stat",
           "writer_stuck"]

#: poses per trajectory block entity (see the module docstring)
TRAJECTORY_BLOCK = 64

ENTITY = {
    "world": "world",
    "camera": "world/camera",
    "image": "world/camera/image",
    "keypoints": "world/camera/image/keypoints",
    "points": "world/points",
    "estimate": "world/trajectory/estimate",
    "ground_truth": "world/trajectory/ground_truth",
    "stats": "stats",
    "status": "log/status",
}

_GREEN = np.array([40, 220, 60, 255], dtype=np.uint8)
_RED = np.array([235, 50, 40, 255], dtype=np.uint8)
_YELLOW = np.array([240, 210, 40, 255], dtype=np.uint8)
_EST_COLOR = [255, 140, 0]
_GT_COLOR = [60, 140, 255]
_POINT_COLOR = [200, 200, 200]

# Time-series panels of the blueprint: (title, stat names). The blueprint is sent once, when the file
# is opened, so it cannot depend on the names a run uses: known names go to their panel and every
# other ``stats/<name>`` lands in the catch-all "Other stats" panel.
STAT_PANELS = (
    ("Inliers and matches", ("num_inliers", "num_matches", "num_tracks", "num_features", "inliers")),
    ("Inlier ratio", ("inlier_ratio",)),
    ("RANSAC iterations", ("ransac_iterations", "iterations", "num_iterations")),
    ("Per-frame error", ("ate_m", "ate", "error", "position_err_m", "ate_error", "trans_err_m")),
    ("Per-step angular error (deg)", ("step_rot_err_deg", "step_tdir_err_deg", "rot_err_deg")),
)
OTHER_PANEL = "Other stats"


def classify_stat(name: str) -> str:
    """Title of the blueprint time-series panel that shows ``stats/<name>``."""
    for title, names in STAT_PANELS:
        if name in names:
            return title
    return OTHER_PANEL


_OPEN_LOGGERS: "weakref.WeakSet[RecordingLogger]" = weakref.WeakSet()
_ATEXIT_REGISTERED = False


def _close_open_loggers() -> None:
    # runs before rerun's own shutdown hook (registered later, atexit is LIFO), so loggers that were
    # never closed still send their buffered frames and get a footer
    for logger in list(_OPEN_LOGGERS):
        try:
            logger.close()
        except Exception:
            pass


def _epoch_like(t: float) -> bool:
    # Unix-epoch seconds (TUM, EuRoC) rather than seconds since the start (KITTI, synthetic)
    return t > 1e8



def _time_panel(rrb):
    """The time panel on the frame timeline, collapsed; "following" the latest frame where this rerun-sdk
    has a play state (rerun-sdk 0.46 has no such argument)."""
    import inspect

    kw = dict(timeline="frame", state="collapsed")
    if "play_state" in inspect.signature(rrb.TimePanel.__init__).parameters:
        kw["play_state"] = "following"
    return rrb.TimePanel(**kw)

class RecordingLogger:
    """Writes a Rerun recording of a VO run to ``path`` (headless: no viewer is spawned).

    ``K`` is the 3x3 pinhole matrix in pixels, ``image_size`` (width, height) in pixels,
    ``gt_poses`` (N, 4, 4) ground-truth ``T_world_cam`` (NaN rows allowed); ``gt_poses[k]`` belongs to
    frame ``k + gt_frame_offset``, and by default (None) ``gt_poses[0]`` is the first frame logged.
    With ``align_gt`` (default) the ground truth is rigidly re-based at the first logged frame so
    that it starts at the estimated pose of that frame (a no-op when the estimate already starts at
    the ground-truth pose); its scale is left as is. Frames are sent and flushed to disk every
    ``flush_every`` frames, so a killed run keeps what was flushed; :meth:`close` (also run by the
    context manager, on garbage collection and at interpreter exit) sends the rest and writes the
    file footer. Construction raises ValueError for bad arguments and OSError when ``path`` cannot
    be written.
    """

    def __init__(self, path, *, K, image_size, sequence_name: str, gt_poses=None,
                 jpeg_quality: int = 75, flush_every: int = 20, align_gt: bool = True,
                 image_plane_distance: float | None = None, gt_frame_offset: int | None = None,
                 encode_in_thread: bool = True):
        global _ATEXIT_REGISTERED
        import rerun as rr

        if not _ATEXIT_REGISTERED:
            atexit.register(_close_open_loggers)
            _ATEXIT_REGISTERED = True
        self._rr = rr
        self._closed = True  # until the file is open
        self.path = Path(path)
        K = np.asarray(K, dtype=np.float64)
        if K.shape != (3, 3) or not np.all(np.isfinite(K)):
            raise ValueError(f"K: expected a finite 3x3 camera matrix, got shape {K.shape}")
        self.K = K
        try:
            w, h = (int(v) for v in image_size)
        except (TypeError, ValueError):
            raise ValueError(f"image_size: expected (width, height), got {image_size!r}") from None
        if w <= 0 or h <= 0:
            raise ValueError(f"image_size: width and height must be positive, got {image_size!r}")
        self.image_size = (w, h)
        if not isinstance(jpeg_quality, (int, np.integer)) or not 1 <= jpeg_quality <= 100:
            raise ValueError(f"jpeg_quality: expected an integer in [1, 100], got {jpeg_quality!r}")
        if not isinstance(flush_every, (int, np.integer)) or flush_every < 1:
            raise ValueError(f"flush_every: expected a positive integer, got {flush_every!r}")
        self.jpeg_quality = int(jpeg_quality)
        self.flush_every = int(flush_every)
        self.flush_timeout_s = 30.0  # longest wait for the file writer (a full disk would block forever)
        self._broken = None  # why the recording can no longer be written (str), or None
        self.sequence_name = str(sequence_name)
        self._gt = None
        if gt_poses is not None:
            gt = np.asarray(gt_poses, dtype=np.float64)
            if gt.ndim != 3 or gt.shape[1:] != (4, 4):
                raise ValueError(f"gt_poses: expected shape (N, 4, 4), got {gt.shape}")
            self._gt = gt
        self._align_gt = bool(align_gt)
        self._gt_offset = None if gt_frame_offset is None else int(gt_frame_offset)
        self._fixed_plane = None if image_plane_distance is None else float(image_plane_distance)

        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.rec = rr.RecordingStream("vo", recording_id=None)
        self.frames_logged = 0
        self._block_pts: list[np.ndarray] = []  # positions of the current trajectory block
        self._block_id = -1
        self._last_pos: np.ndarray | None = None
        self._plane = None
        self._extent_lo = self._extent_hi = None
        self._time_as_timestamp = None
        self._gt_logged = False
        self._pending: dict[str, list] = {}
        self._encode_in_thread = bool(encode_in_thread)
        self._pool = None
        self._pinhole_key = ENTITY["camera"] + "#pinhole"  # same entity, separate buffer
        self._kinds = {ENTITY["camera"]: "pose", ENTITY["image"]: "image", ENTITY["keypoints"]: "keypoints",
                       ENTITY["points"]: "points", ENTITY["status"]: "text", self._pinhole_key: "pinhole"}

        try:
            self.rec.save(self.path, default_blueprint=self._blueprint())
        except Exception as exc:  # rerun raises its own error types for unwritable paths
            raise OSError(f"{self.path}: cannot write the recording ({exc})") from None
        self._closed = False
        _OPEN_LOGGERS.add(self)
        self.rec.send_recording_name(self.sequence_name)
        self.rec.send_property("vo", rr.AnyValues(
            sequence=self.sequence_name,
            has_ground_truth=self._gt is not None,
            image_width=w, image_height=h,
            K=K.ravel().tolist(),
        ))
        self.rec.log(ENTITY["world"], rr.ViewCoordinates.RDF, static=True)
        # per-entity styling that never changes: logged once, statically
        self.rec.log(ENTITY["keypoints"], rr.Points2D.from_fields(radii=[2.0]), static=True)
        self.rec.log(ENTITY["points"], rr.Points3D.from_fields(colors=[_POINT_COLOR], radii=[-1.5]), static=True)
        if self._gt is not None and not self._align_gt:
            self._log_gt(np.eye(4))

    # ------------------------------------------------------------------------------ blueprint
    def _blueprint(self):
        import rerun.blueprint as rrb

        st = ENTITY["stats"]
        series = [rrb.TimeSeriesView(name=title, origin=st, contents=[f"+ {st}/{n}" for n in names])
                  for title, names in STAT_PANELS]
        known = [n for _, names in STAT_PANELS for n in names]
        series.append(rrb.TimeSeriesView(name=OTHER_PANEL, origin=st,
                                         contents=[f"+ {st}/**"] + [f"- {st}/{n}" for n in known]))
        return rrb.Blueprint(
            rrb.Horizontal(
                rrb.Spatial3DView(name="World: camera, trajectories, points", origin=ENTITY["world"]),
                rrb.Vertical(
                    rrb.Spatial2DView(name="Camera image and keypoints", origin=ENTITY["image"]),
                    rrb.Grid(*series),
                    rrb.TextLogView(name="Status", origin="log"),
                    row_shares=[3, 3, 1],
                ),
                column_shares=[3, 2],
            ),
            # open on the frame timeline at the latest frame: the whole trajectory is in view at once
            _time_panel(rrb),
            collapse_panels=True,
        )

    # ------------------------------------------------------------------------------ pieces
    def _log_gt(self, T_fix: np.ndarray) -> None:
        rr = self._rr
        pos = (T_fix @ self._gt)[:, :3, 3]
        ok = np.all(np.isfinite(pos), axis=1)
        # split the polyline where ground truth is missing
        strips = []
        idx = np.flatnonzero(ok)
        if idx.size:
            breaks = np.flatnonzero(np.diff(idx) > 1) + 1
            for run in np.split(idx, breaks):
                strips.append(pos[run])
        self.rec.log(ENTITY["ground_truth"], rr.LineStrips3D(strips, colors=_GT_COLOR, radii=-1.0),
                     static=True)
        self._gt_logged = True

    def _plane_distance(self, pos: np.ndarray) -> float:
        """Image-plane distance for the Pinhole: ~4 % of the trajectory extent, in powers of two."""
        if self._extent_lo is None:
            self._extent_lo = pos.copy()
            self._extent_hi = pos.copy()
        else:
            np.minimum(self._extent_lo, pos, out=self._extent_lo)
            np.maximum(self._extent_hi, pos, out=self._extent_hi)
        if self._fixed_plane is not None:
            return self._fixed_plane
        extent = float(np.max(self._extent_hi - self._extent_lo))
        want = max(0.5, 0.04 * extent) if math.isfinite(extent) else 0.5
        # quantised so the Pinhole is re-logged only O(log extent) times
        return 2.0 ** math.ceil(math.log2(want))

    def _trajectory_row(self, pos: np.ndarray) -> tuple[str, np.ndarray]:
        block = self.frames_logged // TRAJECTORY_BLOCK
        if block != self._block_id:
            # a new block starts at the previous block's last point so the polyline stays connected
            self._block_pts = [] if self._last_pos is None else [self._last_pos]
            self._block_id = block
            self.rec.log(f"{ENTITY['estimate']}/b{block:04d}",
                         self._rr.LineStrips3D.from_fields(colors=[_EST_COLOR], radii=[-3.0]), static=True)
        self._block_pts.append(pos)
        self._last_pos = pos
        return f"{ENTITY['estimate']}/b{block:04d}", np.asarray(self._block_pts, dtype=np.float32)

    def _encode(self, image: np.ndarray) -> bytes:
        import cv2

        img = np.asarray(image)
        if img.dtype != np.uint8:
            raise ValueError(f"image: expected uint8 (gray or BGR), got dtype {img.dtype}")
        if not (img.ndim == 2 or (img.ndim == 3 and img.shape[2] in (1, 3))):
            raise ValueError(f"image: expected shape (H, W) or (H, W, 3), got {img.shape}")
        ok, buf = cv2.imencode(".jpg", img, [int(cv2.IMWRITE_JPEG_QUALITY), self.jpeg_quality])
        if not ok:
            raise ValueError("image: JPEG encoding failed")
        return buf.tobytes()

    def _encode_async(self, image):
        """JPEG-encode on a worker thread (OpenCV releases the GIL); the future is resolved at emit."""
        img = np.asarray(image)
        if img.dtype != np.uint8:
            raise ValueError(f"image: expected uint8 (gray or BGR), got dtype {img.dtype}")
        if not (img.ndim == 2 or (img.ndim == 3 and img.shape[2] in (1, 3))):
            raise ValueError(f"image: expected shape (H, W) or (H, W, 3), got {img.shape}")
        if not self._encode_in_thread:
            return self._encode(img)
        if self._pool is None:
            from concurrent.futures import ThreadPoolExecutor

            self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="vo-jpeg")
        return self._pool.submit(self._encode, img.copy())  # copy: the caller may reuse its buffer

    def _buf(self, entity: str) -> list:
        return self._pending.setdefault(entity, [])

    def _indexes(self, rows: list):
        rr = self._rr
        frames = np.fromiter((r[0] for r in rows), dtype=np.int64, count=len(rows))
        times = np.fromiter((r[1] for r in rows), dtype=np.float64, count=len(rows))
        time_col = (rr.TimeColumn("time", timestamp=times) if self._time_as_timestamp
                    else rr.TimeColumn("time", duration=times))
        return [rr.TimeColumn("frame", sequence=frames), time_col]

    def _emit(self) -> None:
        """Send the buffered frames as one column chunk per entity (few SDK calls per flush)."""
        rr = self._rr
        pending, self._pending = self._pending, {}
        for entity, rows in pending.items():
            if not rows:
                continue
            kind = self._kinds[entity]
            idx = self._indexes(rows)
            if kind == "pose":
                cols = rr.Transform3D.columns(translation=np.stack([r[2] for r in rows]),
                                              mat3x3=np.stack([r[3] for r in rows]))
            elif kind == "pinhole":
                n = len(rows)
                cols = rr.Pinhole.columns(image_from_camera=np.repeat(self.K[None], n, axis=0),
                                          resolution=np.tile(np.asarray(self.image_size, float), (n, 1)),
                                          camera_xyz=[rr.ViewCoordinates.RDF] * n,
                                          image_plane_distance=[r[2] for r in rows])
            elif kind == "image":
                blobs = [r[2] if isinstance(r[2], bytes) else r[2].result() for r in rows]
                cols = rr.EncodedImage.columns(blob=blobs, media_type=["image/jpeg"] * len(rows))
            elif kind == "keypoints":
                lengths = [len(r[2]) for r in rows]
                cols = rr.Points2D.columns(positions=np.concatenate([r[2] for r in rows]).reshape(-1, 2),
                                           colors=np.concatenate([r[3] for r in rows]).reshape(-1, 4)
                                           ).partition(lengths)
            elif kind == "points":
                lengths = [len(r[2]) for r in rows]
                cols = rr.Points3D.columns(positions=np.concatenate([r[2] for r in rows]).reshape(-1, 3)
                                           ).partition(lengths)
            elif kind == "strip":
                cols = rr.LineStrips3D.columns(strips=[r[2] for r in rows])
            elif kind == "scalar":
                cols = rr.Scalars.columns(scalars=np.array([r[2] for r in rows], dtype=np.float64))
            elif kind == "text":
                cols = rr.TextLog.columns(text=[r[2] for r in rows], level=[r[3] for r in rows])
            else:  # pragma: no cover - all kinds are listed above
                raise AssertionError(kind)
            self.rec.send_columns(entity.split("#")[0], indexes=idx, columns=cols)

    # ------------------------------------------------------------------------------ public
    def log_frame(self, i: int, *, timestamp: float, image=None, T_world_cam, keypoints=None,
                  inlier_mask=None, points_world=None, stats=None, status: str = "ok") -> None:
        """Log frame ``i``: image, camera pose, keypoints (px), triangulated points, stats, status.

        ``T_world_cam`` is the 4x4 camera-to-world pose; ``keypoints`` (M, 2) pixels with
        ``inlier_mask`` (M,) bool (green inliers, red outliers; all yellow without a mask);
        ``points_world`` (P, 3) in the world frame; ``stats`` maps names to floats, each logged as
        ``stats/<name>``; ``status`` is "ok" or a short reason the frame degraded. Frames are
        buffered and sent every ``flush_every`` frames (and by :meth:`flush` / :meth:`close`).
        """
        if self._closed:
            raise ValueError("RecordingLogger.log_frame: the logger is closed")
        T = np.asarray(T_world_cam, dtype=np.float64)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise ValueError(f"T_world_cam: expected a finite 4x4 pose, got shape {T.shape}")
        ts = float(timestamp)
        if not math.isfinite(ts):
            raise ValueError(f"timestamp: expected a finite number of seconds, got {timestamp!r}")
        i = int(i)
        # validate and convert everything before buffering anything, so a bad frame leaves no trace
        blob = self._encode_async(image) if image is not None else None
        kp_row = None
        if keypoints is not None:
            kp = np.asarray(keypoints, dtype=np.float32)
            if kp.size and (kp.ndim != 2 or kp.shape[1] != 2):
                raise ValueError(f"keypoints: expected shape (M, 2) in pixels, got {kp.shape}")
            kp = kp.reshape(-1, 2)
            if inlier_mask is None:
                colors = np.broadcast_to(_YELLOW, (kp.shape[0], 4))
            else:
                m = np.asarray(inlier_mask, dtype=bool).ravel()
                if m.shape[0] != kp.shape[0]:
                    raise ValueError(f"inlier_mask: {m.shape[0]} entries for {kp.shape[0]} keypoints")
                colors = np.where(m[:, None], _GREEN, _RED)
            kp_row = (kp, colors)
        pts = None
        if points_world is not None:
            P = np.asarray(points_world, dtype=np.float32)
            if P.size and (P.ndim != 2 or P.shape[1] != 3):
                raise ValueError(f"points_world: expected shape (P, 3), got {P.shape}")
            P = P.reshape(-1, 3)
            pts = P[np.all(np.isfinite(P), axis=1)]
        stat_rows = []
        if stats:
            for name, value in stats.items():
                try:
                    v = float("nan") if value is None else float(value)
                except (TypeError, ValueError):
                    raise ValueError(f"stats[{name!r}]: expected a number, got {value!r}") from None
                stat_rows.append((str(name), v))

        if self._time_as_timestamp is None:
            self._time_as_timestamp = _epoch_like(ts)
        if self._gt is not None and not self._gt_logged:
            T_fix = np.eye(4)
            k = 0 if self._gt_offset is None else i - self._gt_offset
            if self._align_gt and 0 <= k < len(self._gt) and np.all(np.isfinite(self._gt[k])):
                T_fix = T @ np.linalg.inv(self._gt[k])
            self._log_gt(T_fix)

        pos = T[:3, 3].copy()
        self._buf(ENTITY["camera"]).append((i, ts, pos, T[:3, :3].copy()))
        plane = self._plane_distance(pos)
        if plane != self._plane:
            self._plane = plane
            self._buf(self._pinhole_key).append((i, ts, plane))
        ent, strip = self._trajectory_row(pos)
        if ent not in self._kinds:
            self._kinds[ent] = "strip"
        self._buf(ent).append((i, ts, strip))
        if blob is not None:
            self._buf(ENTITY["image"]).append((i, ts, blob))
        if kp_row is not None:
            self._buf(ENTITY["keypoints"]).append((i, ts, kp_row[0], kp_row[1]))
        if pts is not None:
            self._buf(ENTITY["points"]).append((i, ts, pts))
        for name, v in stat_rows:
            ent = f"{ENTITY['stats']}/{name}"
            if ent not in self._kinds:
                self._kinds[ent] = "scalar"
            self._buf(ent).append((i, ts, v))
        level = "INFO" if status.split(":")[0] in ("ok", "first") else "WARN"  # the first frame is not degraded
        self._buf(ENTITY["status"]).append((i, ts, f"frame {i}: {status}", level))

        self.frames_logged += 1
        if self.frames_logged % self.flush_every == 0:
            self.flush()

    def log_series(self, name: str, frames, values, timestamps=None) -> None:
        """Log a whole series ``stats/<name>`` at once (e.g. per-frame ATE known after alignment)."""
        rr = self._rr
        f = np.asarray(frames, dtype=np.int64).ravel()
        v = np.asarray(values, dtype=np.float64).ravel()
        if f.shape != v.shape:
            raise ValueError(f"log_series: {f.size} frames but {v.size} values")
        indexes = [rr.TimeColumn("frame", sequence=f)]
        if timestamps is not None:
            t = np.asarray(timestamps, dtype=np.float64).ravel()
            if t.shape != f.shape:
                raise ValueError(f"log_series: {f.size} frames but {t.size} timestamps")
            if self._time_as_timestamp:
                indexes.append(rr.TimeColumn("time", timestamp=t))
            else:
                indexes.append(rr.TimeColumn("time", duration=t))
        self.rec.send_columns(f"{ENTITY['stats']}/{name}", indexes=indexes,
                              columns=rr.Scalars.columns(scalars=v))

    def flush(self) -> None:
        """Send the buffered frames and push everything to the file (OSError when that fails)."""
        self._emit()
        self._flush_file()

    def _flush_file(self) -> None:
        """Wait for the SDK's file writer, at most ``flush_timeout_s``; its failures become OSError.

        On a full disk the SDK's flush can block forever (seen with rerun-sdk 0.46, its own timeout
        notwithstanding), so it runs in a daemon thread that is given up on after the limit; the recording is
        then marked broken and not flushed again.
        """
        if self._broken is not None:
            raise OSError(f"{self.path}: writing the recording failed earlier ({self._broken})")
        err = []

        def flush():
            try:
                self.rec.flush(timeout_sec=self.flush_timeout_s)
            except Exception as exc:  # rerun raises RuntimeError (writer thread gone) or on its timeout
                err.append(exc)

        th = threading.Thread(target=flush, name="rerun-flush", daemon=True)
        th.start()
        th.join(self.flush_timeout_s)
        if th.is_alive():
            err.append(f"no progress for {self.flush_timeout_s:g} s; disk full?")
        if err:
            self._broken = str(err[0])
            if th.is_alive():  # rerun's exit hook and the stream's finaliser would wait for the stuck writer
                self._rr.unregister_shutdown()
                _STUCK.append(self.rec)  # kept alive: see writer_stuck()
            raise OSError(f"{self.path}: writing the recording failed ({err[0]})")

    def close(self) -> None:
        """Flush, write the footer and close the file (idempotent)."""
        if self._closed:
            return
        self._closed = True
        _OPEN_LOGGERS.discard(self)
        try:
            self._emit()
        finally:
            if self._pool is not None:
                self._pool.shutdown(wait=True)
            try:
                if self._broken is None:
                    self._flush_file()
            finally:
                if self._broken is None:  # a stuck writer would block the disconnect as well
                    self.rec.disconnect()

    def __del__(self):
        # a logger dropped without close() still sends what it buffered (best effort)
        try:
            self.close()
        except Exception:
            pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
