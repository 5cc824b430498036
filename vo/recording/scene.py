"""What a recording draws, composed from its parts: the camera track, the estimate's and the live
path, the ground truth and its alignment, the window's keyframes, the time series, the status log and
the layout. Rows are buffered in one :class:`~vo.recording.columns.FrameBuffer` and sent per flush."""
from __future__ import annotations

import numpy as np

from vo.recording.blueprint import blueprint
from vo.recording.camera import CameraTrack
from vo.recording.columns import FrameBuffer
from vo.recording.ground_truth import GroundTruth
from vo.recording.keyframes import KeyframeWindow
from vo.recording.paths import TrajectoryPath
from vo.recording.series import TimeSeries
from vo.recording.style import EST_COLOR, LIVE_COLOR
from vo.viz import ENTITY


class Scene:
    """``camera`` (K 3x3 px, (width, height) px); ``gt`` (N, 4, 4) or None, ``gt_offset`` and ``mode``
    as :class:`~vo.recording.ground_truth.GroundTruth`; ``fixed_plane``: a constant image-plane distance."""

    def __init__(self, rr, rec, camera, gt, gt_offset: int | None, mode: str, fixed_plane: float | None):
        self._rr, self._rec = rr, rec
        self.buffer = FrameBuffer(rr, rec, camera)
        self.camera = CameraTrack(self.buffer, fixed_plane)
        self._estimate = TrajectoryPath(rr, rec, self.buffer, ENTITY["estimate"], EST_COLOR, -3.0)
        self.live = TrajectoryPath(rr, rec, self.buffer, ENTITY["live"], LIVE_COLOR, -1.5)
        self.truth = GroundTruth(rr, rec, self.buffer, gt, gt_offset, mode)
        self.window = KeyframeWindow(self.buffer)
        self.series = TimeSeries(rr, rec, self.buffer)
        self.last_row = None  # (frame, timestamp) of the last logged frame

    @property
    def has_ground_truth(self) -> bool:
        return self.truth.poses is not None

    def add_frame(self, i: int, ts: float, T: np.ndarray, g, blob, obs, stat_rows, status: str, first: bool):
        """Buffer a checked frame: pose ``T`` (4x4 camera-to-world), ground truth ``g`` or None, the JPEG
        ``blob`` or None, ``obs`` (:class:`~vo.recording.observations.Observations`), ``stat_rows`` [(name,
        value)], ``status``; ``first``: the recording's first frame (it labels the estimate's start)."""
        buf = self.buffer
        buf.note_time(ts)
        pos = self.camera.add(i, ts, T)
        self._estimate.add(i, ts, pos)
        if first:
            buf.add(ENTITY["estimate"] + "/start", "head", (i, ts, pos))
        self.truth.add(i, ts, T, pos, g)
        if blob is not None:
            buf.add(ENTITY["image"], "image", (i, ts, blob))
        if obs.keypoints is not None:
            buf.add(ENTITY["keypoints"], "keypoints", (i, ts, *obs.keypoints))
        if obs.flow is not None:
            buf.add(ENTITY["flow"], "arrows", (i, ts, *obs.flow))
        if obs.points is not None:
            buf.add(ENTITY["points"], "points", (i, ts, obs.points))
        for name, v in stat_rows:
            self.series.add(i, ts, name, v)
        level = "INFO" if status.split(":")[0] in ("ok", "first") else "WARN"  # the first frame is not degraded
        buf.add(ENTITY["status"], "text", (i, ts, f"frame {i}: {status}", level))
        self.last_row = (i, ts)

    def layout(self, final: bool = False):
        """The blueprint; the final one with the series' y ranges and the eye on the whole trajectory."""
        if not final:
            return blueprint(self.has_ground_truth)
        cam = self.camera
        extent = None if cam.extent_lo is None else (cam.extent_lo, cam.extent_hi)
        return blueprint(self.has_ground_truth, maxima=self.series.maxima, extent=extent)

    def finish(self, colour: bool) -> None:
        """The final alignment (also the ``alignment`` property), the ``image`` property (colour input or
        not) and the final blueprint."""
        self.truth.log_alignment(self.last_row)
        self.truth.send_property()
        self._rec.send_property("image", self._rr.AnyValues(colour=colour))
        self._rec.send_blueprint(self.layout(final=True), make_active=True, make_default=True)
