"""Where the runner's final frames go (:func:`vo.runner.run_sequence`).

Each sink gets every frame once its pose is final, in input order, as a :class:`FinalFrame`, and is closed
at the end: the trajectory files (:class:`TrajectorySink`), the per-frame lists and failures of
metrics.json (:class:`MetricsSink`), the Rerun recording (:class:`RecordingSink`). Poses are 4x4
``T_world_cam``; ``number`` is the input frame number (start + stride x position in the sliced sequence).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

PER_FRAME = ("status", "num_matches", "num_features", "num_inliers", "inlier_ratio", "ransac_iterations",
             "scale", "scale_measured", "median_flow_px", "time_ms", "keyframe")


@dataclass
class FinalFrame:
    """A frame whose pose is final: the loop's result and what the sinks need beside it."""

    result: object  # vo.pipeline.FrameResult
    image: np.ndarray | None
    number: int
    timestamp: float
    gt_pose: np.ndarray | None = None
    flow_from: np.ndarray | None = None  # keyframe pixels of the matches (rows of result.keypoints)
    image_file: Path | None = None


class TrajectorySink:
    """TUM and KITTI trajectory files, appended frame by frame; ``poses`` keeps them for the evaluation."""

    def __init__(self, tum_path, kitti_path):
        from vo.trajectory import TrajectoryWriter

        self.writer = TrajectoryWriter(tum_path, kitti_path)
        self.poses: list[np.ndarray] = []

    def frame(self, f: FinalFrame) -> None:
        self.writer.append(f.timestamp, f.result.T_world_cam)
        self.poses.append(f.result.T_world_cam)

    def close(self) -> None:
        self.writer.close()


class MetricsSink:
    """The per-frame lists of metrics.json (``per``, keys :data:`PER_FRAME`) and ``failures`` (failed and
    degraded frames); failed frames are also noted on ``progress`` (a :class:`vo.runner._Progress`)."""

    def __init__(self, progress=None):
        self.per = {k: [] for k in PER_FRAME}
        self.failures: list[dict] = []
        self.failed = 0
        self.progress = progress

    def frame(self, f: FinalFrame) -> None:
        r, per = f.result, self.per
        per["status"].append(r.status)
        per["num_matches"].append(r.num_matches)
        per["num_features"].append(r.num_features)
        per["num_inliers"].append(r.num_inliers)
        per["inlier_ratio"].append(round(float(r.inlier_ratio), 5))
        per["ransac_iterations"].append(r.iterations)
        per["scale"].append(None if not math.isfinite(r.scale) else round(float(r.scale), 6))
        per["scale_measured"].append(bool(r.scale_measured))
        per["median_flow_px"].append(round(float(r.median_flow), 3))
        per["time_ms"].append(round(1e3 * r.time_s, 3))
        per["keyframe"].append(bool(r.keyframe))
        if r.status == "failed":
            self.failed += 1
            self.failures.append({"frame": f.number, "message": r.message})
            if self.progress is not None:
                self.progress.note(f"frame {f.number}: failed: {r.message}")
        elif r.status in ("low_parallax", "pure_rotation"):
            self.failures.append({"frame": f.number, "message": r.message, "degraded": r.status})

    def close(self) -> None:
        pass


class RecordingSink:
    """The Rerun recording (:class:`vo.viz.RecordingLogger`): each frame's image, pose, keypoints, points
    and statistics (errors of the step against ground truth where it is known; the position error too
    when ``metric``, i.e. the scale is metric); with the window backend also the window's keyframes as they
    are now and each frame's live pose (:meth:`live`)."""

    def __init__(self, logger, cfg, *, metric: bool):
        self.rec, self.cfg, self.metric = logger, cfg, metric
        self._prev = None  # (T_world_cam, gt pose) of the frame before

    def frame(self, f: FinalFrame) -> None:
        r, T, g = f.result, f.result.T_world_cam, f.gt_pose
        stats = {"num_matches": r.num_matches, "num_inliers": r.num_inliers, "inlier_ratio": r.inlier_ratio,
                 "ransac_iterations": r.iterations, "ransac_required": required_samples(r, self.cfg),
                 "scale": r.scale, "median_flow_px": r.median_flow}
        prev, self._prev = self._prev, (T, g)
        if g is not None and prev is not None and prev[1] is not None and np.all(np.isfinite(g)) \
                and np.all(np.isfinite(prev[1])):
            stats["step_rot_err_deg"], stats["step_tdir_err_deg"] = step_errors(prev[0], T, prev[1], g)
            if self.metric:
                stats["position_err_m"] = float(np.linalg.norm(T[:3, 3] - g[:3, 3]))
        status = r.status if not r.message or r.status == "ok" else f"{r.status}: {r.message}"
        self.rec.log_frame(f.number, timestamp=f.timestamp, image=f.image, T_world_cam=T, keypoints=r.keypoints,
                           inlier_mask=r.inlier_mask, points_world=r.points_world, stats=stats, status=status,
                           gt_pose=g, flow_from=f.flow_from, image_file=f.image_file)

    def window(self, number: int, timestamp: float, keyframes) -> None:
        self.rec.log_window(number, timestamp=timestamp, keyframes=keyframes)

    def live(self, number: int, timestamp: float, T_world_cam) -> None:
        """A frame's pose when it was processed (before the backend revised it)."""
        self.rec.log_live(number, timestamp=timestamp, T_world_cam=T_world_cam)

    def series(self, name: str, numbers, values, timestamps) -> None:
        """A whole series at once (e.g. the per-frame ATE once the run is evaluated)."""
        self.rec.log_series(name, numbers, values, timestamps)

    def close(self) -> None:
        self.rec.close()


def required_samples(r, cfg) -> float:
    """The adaptive count N = log(1-p)/log(1-w^s) at the frame's final inlier ratio (NaN without an estimate)."""
    from ransac import required_iterations

    w = float(r.inlier_ratio)
    if r.iterations <= 0 or not 0 < w <= 1:
        return float("nan")
    return float(required_iterations(w, 8 if cfg.solver == "8pt" else 5, cfg.confidence, cfg.max_iterations))


def _rot_err_deg(A: np.ndarray, B: np.ndarray) -> float:
    c = (np.trace(A[:3, :3].T @ B[:3, :3]) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def step_errors(T_prev, T_cur, G_prev, G_cur) -> tuple[float, float]:
    """Rotation error (deg) and translation-direction error (deg) of one frame step against ground truth."""
    def inv(T):
        Ti = np.eye(4)
        Ti[:3, :3] = T[:3, :3].T
        Ti[:3, 3] = -T[:3, :3].T @ T[:3, 3]
        return Ti

    e = inv(T_prev) @ T_cur
    g = inv(G_prev) @ G_cur
    rot = _rot_err_deg(e, g)
    a, b = e[:3, 3], g[:3, 3]
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if na < 1e-12 or nb < 1e-12:
        return rot, float("nan")
    return rot, float(np.degrees(np.arccos(np.clip(a @ b / (na * nb), -1.0, 1.0))))
