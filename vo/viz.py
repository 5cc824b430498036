"""Rerun recordings of VO runs: one ``.rrd`` file per run, written as the run goes.

Frames and units: poses are 4x4 ``T_world_cam`` (camera-to-world, metres or the run's scale); the
camera frame is RDF (x right, y down, z forward), so ``world`` is logged with RDF view coordinates.
``world`` is the estimate's frame. Image points in pixels. Timelines: ``frame`` (sequence: the input
frame index) and ``time`` (the frame's timestamp in seconds: a duration, or an absolute timestamp when
the stamps look like Unix epoch seconds).

Entity layout (:data:`ENTITY`, read back by :mod:`vo.review`)::

    world                                   ViewCoordinates RDF (static)
    world/camera                            Transform3D per frame (world-from-camera) + Pinhole
    world/camera/image                      EncodedImage (JPEG; colour for colour input) + AnnotationContext
    world/camera/image/keypoints            Points2D, class ids 1 "inlier" / 2 "outlier" / 0 "keypoint"
    world/camera/image/flow                 Arrows2D: inlier flow, keyframe pixel -> current pixel
    world/points                            Points3D: the points triangulated at this frame
    world/keyframes/kNN                     Transform3D + Pinhole: the backend window's keyframes, logged at
                                            the frame being processed (ahead of the released camera pose)
    world/trajectory/estimate/bNNNN         LineStrips3D: the estimate so far, in blocks; .../start: its label
    world/trajectory/live/bNNNN             LineStrips3D: each frame's pose as it was when the frame was
                                            processed (the window backend: before its keyframes were
                                            bundle-adjusted; the estimate is the final path)
    world/trajectory/ground_truth_aligned   Transform3D: ground truth -> estimate frame (Sim(3) or SE(3)
                                            fit of the frames so far, re-fitted every flush and at close)
        .../bNNNN, .../head                 LineStrips3D of the ground truth so far (its own coordinates);
                                            its label at the current frame (apart from the estimate's)
    world/trajectory/ground_truth_raw       LineStrips3D (static): unaligned ground truth, hidden by default
    stats/<name>                            Scalars per frame (:data:`STAT_PANELS`)
    log/status                              TextLog per frame (``ok`` or why a frame degraded)
    log/legend                              TextDocument: what the colours are, the current alignment

Alignment: with pairs (estimate p_e, ground truth p_g) the fit is ``p_g ~ s R p_e + t`` (Umeyama, as
:func:`vo.eval.align.align`, the same pairs as ``metrics.json``); the ground truth is drawn at
``R^T (p_g - t) / s``, so distances in the 3-D view are in estimate units and ``s`` x the RMSE between
the estimate and the drawn ground truth is the ATE in metres. The final fit is also the ``alignment``
recording property (mode, scale, ate_rmse_m, frames).

Trajectories avoid O(N^2) data: points are grouped in blocks of ``TRAJECTORY_BLOCK``; at each frame
only the current block's strip is re-logged, so the viewer's latest-at query shows the whole path.
Frames are buffered and sent every ``flush_every`` frames as one column chunk per entity; JPEG encoding
runs on a worker thread. A blueprint is sent when the file is opened and again at close, then with
y ranges from 0 to the data's maximum for the quantities that start at 0 and the 3-D eye on the whole
trajectory (the viewer activates the last one). The parts live in :mod:`vo.recording`, one concept each.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from vo.recording import args as _args, writer as _writer
from vo.recording.images import ImageEncoder, check_image
from vo.recording.observations import frame_observations
from vo.recording.writer import _STUCK, writer_stuck  # noqa: F401 (_STUCK: tests clear it)

__all__ = ["RecordingLogger", "TRAJECTORY_BLOCK", "ENTITY", "STAT_PANELS", "OTHER_PANEL", "KEYPOINT_CLASSES",
           "classify_stat", "block_index", "blueprint_entities", "writer_stuck"]

#: points per trajectory block entity (see the module docstring)
TRAJECTORY_BLOCK = 64

ENTITY = {
    "world": "world",
    "camera": "world/camera",
    "image": "world/camera/image",
    "keypoints": "world/camera/image/keypoints",
    "flow": "world/camera/image/flow",
    "points": "world/points",
    "keyframes": "world/keyframes",
    "estimate": "world/trajectory/estimate",
    "live": "world/trajectory/live",
    "gt_aligned": "world/trajectory/ground_truth_aligned",
    "gt_raw": "world/trajectory/ground_truth_raw",
    "stats": "stats",
    "status": "log/status",
    "legend": "log/legend",
}

#: keypoint class ids of the AnnotationContext on ``world/camera/image``: (id, label, RGBA)
KEYPOINT_CLASSES = ((0, "keypoint", (240, 210, 40, 255)), (1, "inlier", (40, 220, 60, 255)),
                    (2, "outlier", (235, 50, 40, 255)))

# Time-series panels: (title, stat names, y axis: "zero" from 0 up, "unit" 0..1, None automatic). Known
# names go to their panel, every other ``stats/<name>`` to the catch-all OTHER_PANEL.
STAT_PANELS = (
    ("Inliers and matches", ("num_inliers", "num_matches", "num_tracks", "num_features", "inliers"), "zero"),
    ("Inlier ratio", ("inlier_ratio",), "unit"),
    ("RANSAC samples", ("ransac_iterations", "ransac_required", "iterations", "num_iterations"), "zero"),
    ("Position error (m)", ("ate_m", "ate", "error", "position_err_m", "ate_error", "trans_err_m"), "zero"),
    ("Step error (deg)", ("step_rot_err_deg", "step_tdir_err_deg", "rot_err_deg"), "zero"),
    ("Scale", ("scale",), None),
    ("Flow (px)", ("median_flow_px",), "zero"),
)
OTHER_PANEL = "Other"


def classify_stat(name: str) -> str:
    """Title of the blueprint time-series panel that shows ``stats/<name>``."""
    for title, names, _ in STAT_PANELS:
        if name in names:
            return title
    return OTHER_PANEL


def block_index(path: str, prefix: str) -> int | None:
    """Block number of a trajectory block entity ``<prefix>/bNNNN``, else None."""
    m = re.fullmatch(re.escape(prefix.strip("/")) + r"/b(\d+)", path.strip("/"))
    return int(m.group(1)) if m else None


def blueprint_entities(has_ground_truth: bool) -> list[str]:
    """Entity paths the blueprint names (view origins, contents and overrides), for :mod:`vo.review`."""
    names = [ENTITY[k] for k in ("world", "camera", "image", "keypoints", "points", "estimate", "status", "legend")]
    if has_ground_truth:
        names += [ENTITY["gt_aligned"], ENTITY["gt_raw"]]
    return names + [ENTITY["stats"]]


class RecordingLogger:
    """Writes a Rerun recording of a VO run to ``path`` (headless: no viewer is spawned).

    ``K`` is the 3x3 pinhole matrix in pixels, ``image_size`` (width, height) in pixels, ``gt_poses``
    (N, 4, 4) ground-truth ``T_world_cam`` (NaN rows allowed). A frame's ground truth is the ``gt_pose``
    given to :meth:`log_frame`, else ``gt_poses[i - gt_frame_offset]``, else (offset None) the n-th
    logged frame's is ``gt_poses[n]``. ``alignment`` ("sim3" for relative scale, "se3" for metric scale
    modes) is how the ground truth is brought into the estimate's frame (module docstring). Frames are
    sent and flushed to disk every ``flush_every`` frames, so a killed run keeps what was flushed;
    :meth:`close` (also run by the context manager, on garbage collection and at interpreter exit) sends
    the rest, the final alignment and blueprint, and writes the file footer. Construction raises
    ValueError for bad arguments and OSError when ``path`` cannot be written.
    """

    def __init__(self, path, *, K, image_size, sequence_name: str, gt_poses=None,
                 jpeg_quality: int = 75, flush_every: int = 20, alignment: str = "sim3",
                 image_plane_distance: float | None = None, gt_frame_offset: int | None = None,
                 encode_in_thread: bool = True):
        import rerun as rr

        from vo.recording import statics
        from vo.recording.scene import Scene

        _writer.register_exit_hook()  # after importing rerun: this hook runs before rerun's own
        self._rr = rr
        self._closed = True  # until the file is open
        self.path = Path(path)
        self.K = _args.camera_matrix(K)
        self.image_size = _args.image_size(image_size)
        self.jpeg_quality, self.flush_every, self.alignment_mode = _args.options(jpeg_quality, flush_every, alignment)
        self.flush_timeout_s = 30.0  # longest wait for the file writer (a full disk would block forever)
        self.sequence_name = str(sequence_name)
        gt = _args.gt_poses(gt_poses)
        gt_offset = None if gt_frame_offset is None else int(gt_frame_offset)
        fixed_plane = None if image_plane_distance is None else float(image_plane_distance)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.rec = rr.RecordingStream("vo", recording_id=None)
        self._file = _writer.RecordingFile(rr, self.rec, self.path)
        self._scene = Scene(rr, self.rec, (self.K, self.image_size), gt, gt_offset, self.alignment_mode, fixed_plane)
        self._images = ImageEncoder(self.jpeg_quality, self.image_size, bool(encode_in_thread))
        self.frames_logged = 0
        self.live_logged = 0
        self._file.open(self._scene.layout())
        self._closed = False
        _writer.opened(self)
        statics.log_statics(rr, self.rec, sequence=self.sequence_name, image_size=self.image_size, K=self.K,
                            alignment=self.alignment_mode, gt_poses=gt)

    @property
    def alignment(self) -> dict | None:
        """The latest ground-truth fit: dict(mode, scale, R, t, ate_rmse_m, frames), or None."""
        return self._scene.truth.alignment

    def log_frame(self, i: int, *, timestamp: float, image=None, T_world_cam, keypoints=None,
                  inlier_mask=None, points_world=None, stats=None, status: str = "ok", gt_pose=None,
                  flow_from=None, image_file=None) -> None:
        """Log frame ``i``: image, camera pose, keypoints (px), flow, triangulated points, stats, status.

        ``T_world_cam`` is the 4x4 camera-to-world pose; ``keypoints`` (M, 2) pixels with ``inlier_mask``
        (M,) bool (classes inlier / outlier; "keypoint" without a mask); ``flow_from`` (M, 2) the pixels
        the keypoints were matched from (the keyframe's): inliers are drawn as arrows from there;
        ``points_world`` (P, 3) in the world frame; ``stats`` maps names to floats (``stats/<name>``);
        ``status`` is "ok" or a short reason the frame degraded; ``gt_pose`` the frame's ground truth
        (see the class docstring); ``image_file`` the frame's file: shown in colour when the input is
        colour (``image``, gray, otherwise). Frames are sent every ``flush_every`` frames.
        """
        T, ts = self._pose_and_time("log_frame", T_world_cam, timestamp)
        i = int(i)
        # validate and convert everything before buffering anything, so a bad frame leaves no trace
        g = self._scene.truth.pose_of(i, gt_pose, self.frames_logged)
        if image is not None:
            check_image(image)
        obs = frame_observations(keypoints, inlier_mask, flow_from, points_world)
        stat_rows = _args.stat_values(stats)
        blob = self._images.submit(image, image_file)
        self._scene.add_frame(i, ts, T, g, blob, obs, stat_rows, status, first=self.frames_logged == 0)
        self.frames_logged += 1
        if self.frames_logged == 1 or self.frames_logged % self.flush_every == 0:
            if self._scene.truth.has_pairs:
                self._scene.truth.log_alignment(self._scene.last_row)
            self.flush()

    def _pose_and_time(self, method: str, T_world_cam, timestamp) -> tuple[np.ndarray, float]:
        """The pose as a finite 4x4 float array and the timestamp as finite seconds, or ValueError."""
        if self._closed:
            raise ValueError(f"RecordingLogger.{method}: the logger is closed")
        return _args.pose_and_time(T_world_cam, timestamp)

    def log_live(self, i: int, *, timestamp: float, T_world_cam) -> None:
        """Log frame ``i``'s pose as it is now, when it is processed (``world/trajectory/live``); the final
        pose comes later with :meth:`log_frame`. Where the two paths differ, the backend revised it."""
        T, ts = self._pose_and_time("log_live", T_world_cam, timestamp)
        self._scene.buffer.note_time(ts)
        self._scene.live.add(int(i), ts, T[:3, 3].copy())
        self.live_logged += 1

    def log_window(self, i: int, *, timestamp: float, keyframes) -> None:
        """Log the backend window's keyframes, ``keyframes`` [(frame index, 4x4 T_world_cam)], at frame
        ``i`` (the frame being processed) as small frustums ``world/keyframes/kNN``; an unchanged window is
        not logged again."""
        if self._closed:
            raise ValueError("RecordingLogger.log_window: the logger is closed")
        self._scene.window.log(i, float(timestamp), keyframes, self._scene.camera.plane)

    def log_series(self, name: str, frames, values, timestamps=None) -> None:
        """Log a whole series ``stats/<name>`` at once (e.g. per-frame ATE known after alignment)."""
        self._scene.series.send_whole(name, frames, values, timestamps)

    def flush(self) -> None:
        """Send the buffered frames and push everything to the file, waiting at most ``flush_timeout_s``
        for its writer (OSError when that fails; a recording that failed once is not flushed again)."""
        self._scene.buffer.emit()
        self._file.flush(self.flush_timeout_s)

    def close(self) -> None:
        """Send the rest, the final alignment and blueprint; write the footer and close the file (idempotent)."""
        if self._closed:
            return
        self._closed = True
        _writer.closed(self)

        def send_rest():
            self._scene.buffer.emit()
            if self._file.broken is None:
                self._scene.finish(colour=bool(self._images.colour))
        self._file.close(send_rest, self._images.shutdown, self.flush_timeout_s)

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
