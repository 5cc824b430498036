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
trajectory (the viewer activates the last one).
"""
from __future__ import annotations

import atexit
import math
import re
import threading
import weakref
from pathlib import Path

import numpy as np

_STUCK: list = []  # recording streams whose file writer hangs (full disk); never finalised


def writer_stuck() -> bool:
    """True when a recording's file writer hung (full disk): the process must then end with ``os._exit``,
    as the SDK's exit hook and the stream's finaliser would wait for that writer forever."""
    return bool(_STUCK)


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
_EST_COLOR = [255, 140, 0]
_LIVE_COLOR = [220, 60, 200]
_LIVE_LEGEND = (f"**magenta** (window backend): the live estimate, each frame's pose when it was processed "
                f"(`{ENTITY['live']}`); orange is the final path after bundle adjustment")
_GT_COLOR = [60, 140, 255]
_GT_RAW_COLOR = [150, 150, 170]
_KF_COLOR = [255, 200, 120]
_POINT_COLOR = [200, 200, 200]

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
# legend name and colour of the series (the entity name and the viewer's colour otherwise)
_SERIES_STYLE = {
    "num_inliers": ("inliers", (40, 220, 60)), "num_matches": ("matches", (170, 170, 170)),
    "num_features": ("features", (120, 160, 255)), "inlier_ratio": ("inlier ratio", (40, 220, 60)),
    "ransac_iterations": ("samples drawn", (255, 140, 0)),
    "ransac_required": ("adaptive N at the final inlier ratio", (60, 140, 255)),
    "ate_m": ("ATE per frame (sim3-aligned)", (235, 80, 80)),
    "position_err_m": ("position error (unaligned)", (255, 140, 0)),
    "step_rot_err_deg": ("rotation", (200, 90, 255)), "step_tdir_err_deg": ("translation direction", (255, 200, 60)),
    "scale": ("scale (step length / unit)", (60, 200, 200)), "median_flow_px": ("median flow vs keyframe", (120, 160, 255)),
}
_IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".ppm", ".pgm", ".webp")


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


class _Blocks:
    """A polyline grown one point at a time, as LineStrips3D blocks ``<prefix>/bNNNN`` of at most
    TRAJECTORY_BLOCK + 1 points (a block starts at the previous block's last point unless ``connect`` is
    False, e.g. after a gap in the ground truth)."""

    def __init__(self, prefix: str):
        self.prefix = prefix
        self.block = -1
        self.count = 0  # points in the current block that are its own (not the connecting one)
        self.pts: list[np.ndarray] = []

    def add(self, pos: np.ndarray, connect: bool = True) -> tuple[str, np.ndarray, bool]:
        new = self.block < 0 or self.count >= TRAJECTORY_BLOCK or not connect
        if new:
            self.pts = [self.pts[-1]] if (connect and self.pts) else []
            self.block += 1
            self.count = 0
        self.pts.append(pos)
        self.count += 1
        return f"{self.prefix}/b{self.block:04d}", np.asarray(self.pts, dtype=np.float32), new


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
        if alignment not in ("sim3", "se3"):
            raise ValueError(f"alignment: expected 'sim3' or 'se3', got {alignment!r}")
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
        self.alignment_mode = alignment
        self._gt_offset = None if gt_frame_offset is None else int(gt_frame_offset)
        self._fixed_plane = None if image_plane_distance is None else float(image_plane_distance)

        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.rec = rr.RecordingStream("vo", recording_id=None)
        self.frames_logged = 0
        self._est = _Blocks(ENTITY["estimate"])
        self._live = _Blocks(ENTITY["live"])
        self.live_logged = 0
        self._gt_blocks = _Blocks(ENTITY["gt_aligned"])
        self._gt_prev_frame = False  # whether the previous logged frame had ground truth
        self._pairs_est: list[np.ndarray] = []  # positions with ground truth, for the alignment
        self._pairs_gt: list[np.ndarray] = []
        self._first_pair = None  # (T_est, T_gt) of the first frame with ground truth
        self._pairs_aligned = 0  # pairs the logged alignment was fitted on
        self.alignment = None  # the latest fit: dict(mode, scale, R, t, ate_rmse_m, frames)
        self._last_row = None  # (frame, timestamp) of the last logged frame
        self._plane = None
        self._extent_lo = self._extent_hi = None
        self._time_as_timestamp = None
        self._pending: dict[str, list] = {}
        self._encode_in_thread = bool(encode_in_thread)
        self._pool = None
        self._colour = None  # whether the input files are colour (probed on the first image_file)
        self._window = None  # (frames, poses) of the keyframes last logged
        self._window_slots = 0
        self._stat_max: dict[str, float] = {}
        self._series_styled: set[str] = set()
        self._pinhole_key = ENTITY["camera"] + "#pinhole"  # same entity, separate buffer
        self._kinds = {ENTITY["camera"]: "pose", ENTITY["image"]: "image", ENTITY["keypoints"]: "keypoints",
                       ENTITY["flow"]: "arrows", ENTITY["points"]: "points", ENTITY["status"]: "text",
                       self._pinhole_key: "pinhole", ENTITY["estimate"] + "/start": "head",
                       ENTITY["gt_aligned"] + "/head": "head"}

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
            alignment=self.alignment_mode if self._gt is not None else "none",
        ))
        self.rec.log(ENTITY["world"], rr.ViewCoordinates.RDF, static=True)
        # per-entity styling that never changes: logged once, statically
        self.rec.log(ENTITY["image"], rr.AnnotationContext(
            [rr.AnnotationInfo(id=i, label=lab, color=c) for i, lab, c in KEYPOINT_CLASSES]), static=True)
        self.rec.log(ENTITY["keypoints"], rr.Points2D.from_fields(radii=[2.5]), static=True)
        self.rec.log(ENTITY["flow"], rr.Arrows2D.from_fields(radii=[0.75]), static=True)
        self.rec.log(ENTITY["points"], rr.Points3D.from_fields(colors=[_POINT_COLOR], radii=[-1.5]), static=True)
        self.rec.log(ENTITY["estimate"] + "/start", rr.Points3D.from_fields(
            labels=["estimate"], colors=[_EST_COLOR], radii=[-4.0], show_labels=True), static=True)
        if self._gt is None:  # nothing to align: the legend never changes
            unit = "m" if self.alignment_mode == "se3" else "relative scale, no ground truth to fix it"
            self.rec.log(ENTITY["legend"], rr.TextDocument(f"**orange**: estimate (`{ENTITY['estimate']}`, {unit})"
                                                           f"  \n{_LIVE_LEGEND}", media_type="text/markdown"),
                         static=True)
        else:
            self._log_gt_raw()
            self.rec.log(ENTITY["gt_aligned"] + "/head", rr.Points3D.from_fields(
                colors=[_GT_COLOR], radii=[-4.0], show_labels=True), static=True)

    # ------------------------------------------------------------------------------ blueprint
    def _blueprint(self, final: bool = False):
        """The layout (3-D view and image large, time series in two tab groups, legend and status log as tabs);
        ``final``: with y ranges from the data (0 to the maximum where the quantity starts at 0) and the 3-D
        eye on the whole trajectory."""
        import rerun.blueprint as rrb

        st = ENTITY["stats"]

        def series(title, names, axis):
            kw = {}
            top = max((self._stat_max.get(n, -math.inf) for n in names), default=-math.inf)
            if axis == "unit":
                kw["axis_y"] = rrb.ScalarAxis(range=(0.0, 1.05))
            elif axis == "zero" and final and math.isfinite(top) and top > 0:
                kw["axis_y"] = rrb.ScalarAxis(range=(0.0, 1.08 * top))
            return rrb.TimeSeriesView(name=title, origin=st, contents=[f"+ {st}/{n}" for n in names],
                                      plot_legend=rrb.PlotLegend(corner="LeftTop"), **kw)

        panels = [series(*p) for p in STAT_PANELS]
        known = [n for _, names, _ in STAT_PANELS for n in names]
        other = rrb.TimeSeriesView(name=OTHER_PANEL, origin=st,
                                   contents=[f"+ {st}/**"] + [f"- {st}/{n}" for n in known])
        overrides = {}
        if self._gt is not None:
            overrides[ENTITY["gt_raw"]] = rrb.EntityBehavior(visible=False)
        title = ("3D: estimate (orange) and ground truth (blue, aligned)" if self._gt is not None
                 else "3D: estimate (orange)")
        view3d = {}
        if final and self._extent_lo is not None:
            # the whole trajectory in view: from above (-y in RDF) and a little behind (-z), looking at its centre
            centre = 0.5 * (self._extent_lo + self._extent_hi)
            extent = max(float(np.max(self._extent_hi - self._extent_lo)), 1.0)
            d = np.array([0.0, -1.0, -0.35]) / np.linalg.norm([0.0, -1.0, -0.35])
            view3d["eye_controls"] = rrb.EyeControls3D(position=centre + 1.5 * extent * d, look_target=centre,
                                                       eye_up=[0.0, -1.0, 0.0])
        return rrb.Blueprint(
            rrb.Horizontal(
                rrb.Vertical(
                    rrb.Spatial3DView(name=title, origin=ENTITY["world"], overrides=overrides, **view3d),
                    rrb.Tabs(rrb.TextDocumentView(name="Legend", origin=ENTITY["legend"]),
                             rrb.TextLogView(name="Status", origin=ENTITY["status"]), name="Legend and status"),
                    row_shares=[6, 1],
                ),
                rrb.Vertical(
                    rrb.Spatial2DView(name="Camera: keypoints (inlier, outlier) and inlier flow",
                                      origin=ENTITY["image"]),
                    rrb.Tabs(*panels[:3], name="RANSAC"),
                    rrb.Tabs(*panels[3:], other, name="Accuracy and motion"),
                    row_shares=[2, 2, 2],
                ),
                column_shares=[11, 10],
            ),
            # open on the frame timeline at the latest frame: the whole trajectory is in view at once
            _time_panel(rrb),
            collapse_panels=True,
        )

    # ------------------------------------------------------------------------------ pieces
    def _log_gt_raw(self) -> None:
        rr = self._rr
        pos = self._gt[:, :3, 3]
        ok = np.all(np.isfinite(pos), axis=1)
        strips = []  # split the polyline where ground truth is missing
        idx = np.flatnonzero(ok)
        if idx.size:
            breaks = np.flatnonzero(np.diff(idx) > 1) + 1
            strips = [pos[run] for run in np.split(idx, breaks)]
        self.rec.log(ENTITY["gt_raw"], rr.LineStrips3D(strips, colors=_GT_RAW_COLOR, radii=-1.0,
                                                       labels=["ground truth (raw, unaligned)"] * len(strips)),
                     static=True)

    def _gt_of(self, i: int, gt_pose) -> np.ndarray | None:
        if gt_pose is not None:
            g = np.asarray(gt_pose, dtype=np.float64)
            if g.shape != (4, 4):
                raise ValueError(f"gt_pose: expected a 4x4 pose, got shape {g.shape}")
        elif self._gt is None:
            return None
        else:
            k = self.frames_logged if self._gt_offset is None else i - self._gt_offset
            if not 0 <= k < len(self._gt):
                return None
            g = self._gt[k]
        return g if np.all(np.isfinite(g)) else None

    def _fit(self) -> dict | None:
        """The alignment of the pairs so far (module docstring); the first pair's rigid offset while a
        Sim(3)/SE(3) fit is not possible yet."""
        from vo.errors import VOError
        from vo.eval.align import umeyama

        n = len(self._pairs_est)
        if n == 0:
            return None
        est = np.asarray(self._pairs_est)
        gt = np.asarray(self._pairs_gt)
        mode = self.alignment_mode
        try:
            if n < 3:
                raise VOError("too few pairs")
            s, R, t = umeyama(est, gt, with_scale=mode == "sim3")
        except VOError:
            Te, Tg = self._first_pair  # gt ~ T_gt T_est^-1 est
            M = Tg @ np.linalg.inv(Te)
            mode, s, R, t = "origin", 1.0, M[:3, :3], M[:3, 3]
        res = gt - (s * est @ R.T + t)
        rmse = float(np.sqrt(np.mean(np.einsum("ij,ij->i", res, res))))
        return {"mode": mode, "scale": float(s), "R": R, "t": t, "ate_rmse_m": rmse, "frames": n}

    def _alignment_text(self, a: dict) -> str:
        if a["mode"] == "origin":
            return "ground truth (aligned: first pose)"
        if a["mode"] == "se3":
            return "ground truth (aligned: se3)"
        return f"ground truth (aligned: sim3, scale {a['scale']:.4g})"

    def _log_alignment(self) -> None:
        """Re-fit the alignment on the pairs so far and log it at the last logged frame."""
        rr = self._rr
        if self._last_row is None or len(self._pairs_est) == self._pairs_aligned:
            return
        a = self._fit()
        if a is None:
            return
        self.alignment = a
        self._pairs_aligned = a["frames"]
        s, R, t = a["scale"], a["R"], a["t"]
        M = R.T / s  # estimate frame from ground truth frame: R^T (p_g - t) / s
        idx = self._indexes([self._last_row])
        self.rec.send_columns(ENTITY["gt_aligned"], indexes=idx, columns=rr.Transform3D.columns(
            translation=[-(R.T @ t) / s], mat3x3=[M]))
        label = self._alignment_text(a)
        self.rec.send_columns(ENTITY["gt_aligned"] + "/head", indexes=idx,
                              columns=rr.Points3D.columns(labels=[label]))
        unit = "m" if self.alignment_mode == "se3" else "estimate units"
        md = (f"**orange**: estimate (`{ENTITY['estimate']}`, {unit})  \n"
              f"**blue**: {label}, fitted on the {a['frames']} frames so far, ATE {a['ate_rmse_m']:.4g} m "
              f"(`{ENTITY['gt_aligned']}`)  \n"
              f"**grey** (hidden, toggle it in the 3D view): ground truth as given (`{ENTITY['gt_raw']}`)  \n"
              f"{_LIVE_LEGEND}")
        self.rec.send_columns(ENTITY["legend"], indexes=idx,
                              columns=rr.TextDocument.columns(text=[md], media_type=["text/markdown"]))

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

    def _strip_row(self, blocks: _Blocks, pos: np.ndarray, color, radius: float, connect: bool = True):
        ent, strip, new = blocks.add(pos, connect)
        if new:
            self.rec.log(ent, self._rr.LineStrips3D.from_fields(colors=[color], radii=[radius]), static=True)
            self._kinds[ent] = "strip"
        return ent, strip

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

    def _encode_file(self, path: Path, fallback) -> bytes:
        """The colour image of ``path`` as JPEG (a JPEG file as it is); ``fallback`` (the gray frame) when
        the file cannot be read or has another size."""
        import cv2

        try:
            if path.suffix.lower() in (".jpg", ".jpeg"):
                data = path.read_bytes()
                img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_REDUCED_COLOR_8)
                if img is not None:  # a cheap size check on the 1/8 decode
                    w, h = self.image_size
                    if (img.shape[1], img.shape[0]) == ((w + 7) // 8, (h + 7) // 8):
                        return data
            else:
                img = cv2.imread(str(path), cv2.IMREAD_COLOR)
                if img is not None and (img.shape[1], img.shape[0]) == self.image_size:
                    return self._encode(img)
        except OSError:
            pass
        if fallback is None:
            raise ValueError(f"image_file: {path} cannot be read")
        return self._encode(fallback)

    def _is_colour(self, path: Path) -> bool:
        import cv2

        if path.suffix.lower() not in _IMAGE_SUFFIXES or not path.is_file():
            return False
        img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if img is None or img.ndim != 3 or img.shape[2] < 3 or img.dtype != np.uint8:
            return False
        c = img[..., :3]
        return not (np.array_equal(c[..., 0], c[..., 1]) and np.array_equal(c[..., 1], c[..., 2]))

    def _check_image(self, img) -> np.ndarray:
        img = np.asarray(img)
        if img.dtype != np.uint8:
            raise ValueError(f"image: expected uint8 (gray or BGR), got dtype {img.dtype}")
        if not (img.ndim == 2 or (img.ndim == 3 and img.shape[2] in (1, 3))):
            raise ValueError(f"image: expected shape (H, W) or (H, W, 3), got {img.shape}")
        return img

    def _encode_async(self, image, image_file=None):
        """JPEG-encode on a worker thread (OpenCV releases the GIL); the future is resolved at emit."""
        img = None if image is None else self._check_image(image)
        path = None
        if image_file is not None:
            path = Path(image_file)
            if self._colour is None:
                self._colour = self._is_colour(path)
            if not self._colour:
                path = None
        if path is None and img is None:
            return None
        if path is not None:
            job, args = self._encode_file, (path, None if img is None else img.copy())
        else:
            job, args = self._encode, (img.copy(),)  # copy: the caller may reuse its buffer
        if not self._encode_in_thread:
            return job(*args)
        if self._pool is None:
            from concurrent.futures import ThreadPoolExecutor

            self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="vo-jpeg")
        return self._pool.submit(job, *args)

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
            elif kind == "keyframe":
                n = len(rows)
                cols = list(rr.Transform3D.columns(translation=np.stack([r[2] for r in rows]),
                                                   mat3x3=np.stack([r[3] for r in rows])))
                cols += list(rr.Pinhole.columns(image_from_camera=np.repeat(self.K[None], n, axis=0),
                                                resolution=np.tile(np.asarray(self.image_size, float), (n, 1)),
                                                camera_xyz=[rr.ViewCoordinates.RDF] * n,
                                                image_plane_distance=[r[4] for r in rows],
                                                color=[_KF_COLOR] * n))
            elif kind == "clear":
                cols = rr.Clear.columns(is_recursive=[False] * len(rows))
            elif kind == "image":
                blobs = [r[2] if isinstance(r[2], bytes) else r[2].result() for r in rows]
                cols = rr.EncodedImage.columns(blob=blobs, media_type=["image/jpeg"] * len(rows))
            elif kind == "keypoints":
                lengths = [len(r[2]) for r in rows]
                cols = rr.Points2D.columns(positions=np.concatenate([r[2] for r in rows]).reshape(-1, 2),
                                           class_ids=np.concatenate([r[3] for r in rows])).partition(lengths)
            elif kind == "arrows":
                lengths = [len(r[2]) for r in rows]
                cols = rr.Arrows2D.columns(origins=np.concatenate([r[2] for r in rows]).reshape(-1, 2),
                                           vectors=np.concatenate([r[3] for r in rows]).reshape(-1, 2),
                                           class_ids=np.ones(sum(lengths), np.uint16)).partition(lengths)
            elif kind == "points":
                lengths = [len(r[2]) for r in rows]
                cols = rr.Points3D.columns(positions=np.concatenate([r[2] for r in rows]).reshape(-1, 3)
                                           ).partition(lengths)
            elif kind == "head":
                cols = rr.Points3D.columns(positions=np.stack([r[2] for r in rows]).astype(np.float32))
            elif kind == "strip":
                cols = rr.LineStrips3D.columns(strips=[r[2] for r in rows])
            elif kind == "scalar":
                cols = rr.Scalars.columns(scalars=np.array([r[2] for r in rows], dtype=np.float64))
            elif kind == "text":
                cols = rr.TextLog.columns(text=[r[2] for r in rows], level=[r[3] for r in rows])
            else:  # pragma: no cover - all kinds are listed above
                raise AssertionError(kind)
            self.rec.send_columns(entity.split("#")[0], indexes=idx, columns=cols)

    def _style_series(self, name: str) -> None:
        if name in self._series_styled:
            return
        self._series_styled.add(name)
        label, colour = _SERIES_STYLE.get(name, (name, None))
        self.rec.log(f"{ENTITY['stats']}/{name}", self._rr.SeriesLines(
            names=[label], colors=None if colour is None else [colour], widths=[1.5]), static=True)

    def _note_max(self, name: str, values) -> None:
        v = np.asarray(values, dtype=np.float64)
        v = v[np.isfinite(v)]
        if v.size:
            self._stat_max[name] = max(self._stat_max.get(name, -math.inf), float(v.max()))

    # ------------------------------------------------------------------------------ public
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
        g = self._gt_of(i, gt_pose)
        if image is not None:
            self._check_image(image)
        kp_row = flow_row = None
        if keypoints is not None:
            kp = np.asarray(keypoints, dtype=np.float32)
            if kp.size and (kp.ndim != 2 or kp.shape[1] != 2):
                raise ValueError(f"keypoints: expected shape (M, 2) in pixels, got {kp.shape}")
            kp = kp.reshape(-1, 2)
            if inlier_mask is None:
                classes = np.zeros(kp.shape[0], np.uint16)
                m = None
            else:
                m = np.asarray(inlier_mask, dtype=bool).ravel()
                if m.shape[0] != kp.shape[0]:
                    raise ValueError(f"inlier_mask: {m.shape[0]} entries for {kp.shape[0]} keypoints")
                classes = np.where(m, 1, 2).astype(np.uint16)
            kp_row = (kp, classes)
            if flow_from is not None and m is not None:
                ref = np.asarray(flow_from, dtype=np.float32).reshape(-1, 2)
                if ref.shape != kp.shape:
                    raise ValueError(f"flow_from: {ref.shape[0]} points for {kp.shape[0]} keypoints")
                flow_row = (ref[m], kp[m] - ref[m])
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
        blob = self._encode_async(image, image_file)

        if self._time_as_timestamp is None:
            self._time_as_timestamp = _epoch_like(ts)
        pos = T[:3, 3].copy()
        self._buf(ENTITY["camera"]).append((i, ts, pos, T[:3, :3].copy()))
        plane = self._plane_distance(pos)
        if plane != self._plane:
            self._plane = plane
            self._buf(self._pinhole_key).append((i, ts, plane))
        ent, strip = self._strip_row(self._est, pos, _EST_COLOR, -3.0)
        self._buf(ent).append((i, ts, strip))
        if self.frames_logged == 0:
            self._buf(ENTITY["estimate"] + "/start").append((i, ts, pos))
        if g is not None:
            if self._first_pair is None:
                self._first_pair = (T.copy(), g.copy())
            self._pairs_est.append(pos)
            self._pairs_gt.append(g[:3, 3].copy())
            ent, strip = self._strip_row(self._gt_blocks, g[:3, 3].copy(), _GT_COLOR, -2.0,
                                         connect=self._gt_prev_frame)
            self._buf(ent).append((i, ts, strip))
            self._buf(ENTITY["gt_aligned"] + "/head").append((i, ts, g[:3, 3].copy()))
        self._gt_prev_frame = g is not None
        if blob is not None:
            self._buf(ENTITY["image"]).append((i, ts, blob))
        if kp_row is not None:
            self._buf(ENTITY["keypoints"]).append((i, ts, kp_row[0], kp_row[1]))
        if flow_row is not None:
            self._buf(ENTITY["flow"]).append((i, ts, flow_row[0], flow_row[1]))
        if pts is not None:
            self._buf(ENTITY["points"]).append((i, ts, pts))
        for name, v in stat_rows:
            ent = f"{ENTITY['stats']}/{name}"
            if ent not in self._kinds:
                self._kinds[ent] = "scalar"
                self._style_series(name)
            self._note_max(name, [v])
            self._buf(ent).append((i, ts, v))
        level = "INFO" if status.split(":")[0] in ("ok", "first") else "WARN"  # the first frame is not degraded
        self._buf(ENTITY["status"]).append((i, ts, f"frame {i}: {status}", level))

        self._last_row = (i, ts)
        self.frames_logged += 1
        if self.frames_logged == 1 or self.frames_logged % self.flush_every == 0:
            if self._pairs_est:
                self._log_alignment()
            self.flush()

    def _pose_and_time(self, method: str, T_world_cam, timestamp) -> tuple[np.ndarray, float]:
        """The pose as a finite 4x4 float array and the timestamp as finite seconds, or ValueError."""
        if self._closed:
            raise ValueError(f"RecordingLogger.{method}: the logger is closed")
        T = np.asarray(T_world_cam, dtype=np.float64)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise ValueError(f"T_world_cam: expected a finite 4x4 pose, got shape {T.shape}")
        ts = float(timestamp)
        if not math.isfinite(ts):
            raise ValueError(f"timestamp: expected a finite number of seconds, got {timestamp!r}")
        return T, ts

    def log_live(self, i: int, *, timestamp: float, T_world_cam) -> None:
        """Log frame ``i``'s pose as it is now, when it is processed (``world/trajectory/live``); the final
        pose comes later with :meth:`log_frame`. Where the two paths differ, the backend revised it."""
        T, ts = self._pose_and_time("log_live", T_world_cam, timestamp)
        if self._time_as_timestamp is None:
            self._time_as_timestamp = _epoch_like(ts)
        ent, strip = self._strip_row(self._live, T[:3, 3].copy(), _LIVE_COLOR, -1.5)
        self._buf(ent).append((int(i), ts, strip))
        self.live_logged += 1

    def log_window(self, i: int, *, timestamp: float, keyframes) -> None:
        """Log the backend window's keyframes, ``keyframes`` [(frame index, 4x4 T_world_cam)], at frame
        ``i`` (the frame being processed) as small frustums ``world/keyframes/kNN``; an unchanged window is
        not logged again."""
        if self._closed:
            raise ValueError("RecordingLogger.log_window: the logger is closed")
        ts = float(timestamp)
        frames = [int(f) for f, _ in keyframes]
        poses = np.asarray([np.asarray(T, dtype=np.float64) for _, T in keyframes]).reshape(-1, 4, 4)
        if self._window is not None and frames == self._window[0] and np.allclose(poses, self._window[1],
                                                                                    rtol=0, atol=1e-9):
            return
        self._window = (frames, poses)
        if self._time_as_timestamp is None:
            self._time_as_timestamp = _epoch_like(ts)
        plane = 0.25 * (self._plane or 1.0)
        for j, T in enumerate(poses):
            ent = f"{ENTITY['keyframes']}/k{j:02d}"
            self._kinds.setdefault(ent, "keyframe")
            self._buf(ent).append((int(i), ts, T[:3, 3].copy(), T[:3, :3].copy(), plane))
        for j in range(len(poses), self._window_slots):
            key = f"{ENTITY['keyframes']}/k{j:02d}#clear"
            self._kinds.setdefault(key, "clear")
            self._buf(key).append((int(i), ts))
        self._window_slots = max(self._window_slots, len(poses))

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
        self._style_series(name)
        self._note_max(name, v)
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

    def _finish(self) -> None:
        """The final alignment (on every frame's pair, at the last frame; also the ``alignment`` property)
        and the blueprint with the data's y ranges."""
        self._log_alignment()
        a = self.alignment
        if a is not None:
            T = np.eye(4)
            T[:3, :3] = a["scale"] * a["R"]
            T[:3, 3] = a["t"]
            self.rec.send_property("alignment", self._rr.AnyValues(
                mode=a["mode"], scale=a["scale"], ate_rmse_m=a["ate_rmse_m"], frames=a["frames"],
                transform=T.ravel().tolist()))
        self.rec.send_property("image", self._rr.AnyValues(colour=bool(self._colour)))
        self.rec.send_blueprint(self._blueprint(final=True), make_active=True, make_default=True)

    def close(self) -> None:
        """Send the rest, the final alignment and blueprint; write the footer and close the file (idempotent)."""
        if self._closed:
            return
        self._closed = True
        _OPEN_LOGGERS.discard(self)
        try:
            self._emit()
            if self._broken is None:
                self._finish()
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
