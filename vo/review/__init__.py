"""Headless review of a VO run's Rerun recording: what a person opening it would see, checked.

:func:`review_recording` reads the ``.rrd`` back with Rerun's own reader (``rerun.chunk.RrdReader``) at
the entity paths :data:`vo.viz.ENTITY` declares and runs the checks of :data:`CHECKS`, in order: the
file and its layout (``checks_layout``), one camera pose per frame equal to the written TUM trajectory
(camera-to-world; translation to 1e-6 relative to max(1, |t|), rotation entries to 1e-6: Rerun stores
float32) and the estimate's polyline through those camera centres (``checks_motion``); the raw ground
truth and the aligned one, whose drawn positions at the last frame give the recorded (and
metrics.json's) ATE (``checks_ground_truth``); a JPEG image (3 channels for colour input) and
class-labelled keypoints per frame, flow arrows and keyframe frustums where logged, the pinhole
(``checks_camera``); the time series (``checks_series``); what the final blueprint's views show and
that every entity it names exists; ``rerun rrd verify`` (``verify``). :func:`screenshot` renders the
last frame with the headless viewer (``viewer``).
"""
from __future__ import annotations

import warnings
from pathlib import Path

from vo.review import (checks_camera, checks_ground_truth, checks_layout, checks_motion, checks_series,
                       verify as _verify)
from vo.review.readback import collect
from vo.review.context import Poses, Review
from vo.review.report import Check, RecordingReviewError, ReviewReport
from vo.review.verify import run_rrd_verify
from vo.review.viewer import (ScreenshotUnavailable, screenshot, screenshot_lines, screenshot_unavailable,
                              vulkan_drivers)
from vo.review.views import latest_blueprint, read_blueprint

__all__ = ["ReviewReport", "Check", "review_recording", "run_rrd_verify", "RecordingReviewError", "screenshot",
           "resolve_run_paths", "ScreenshotUnavailable", "screenshot_unavailable", "vulkan_drivers",
           "screenshot_lines", "CHECKS"]

#: the checks in report order; each takes a :class:`~vo.review.context.Review` and yields Checks
CHECKS = (
    checks_layout.recording_store, checks_layout.footer, checks_layout.blueprint,
    checks_motion.camera_poses, checks_motion.poses_match_trajectory, checks_motion.estimated_trajectory,
    checks_motion.live_path,
    checks_ground_truth.ground_truth_trajectory, checks_ground_truth.aligned_ground_truth,
    checks_camera.images, checks_camera.keypoints, checks_camera.flow_and_keyframes, checks_camera.pinhole,
    checks_series.time_series, checks_series.status_log,
    checks_layout.world_view_coordinates, checks_layout.blueprint_shows_data,
    _verify.rrd_verify,
)


def _open(path: Path, rep: ReviewReport):
    """(reader, recordings, blueprints) of ``path``; ``rep.footer`` from the reader's warnings."""
    from rerun.chunk import RrdReader

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            reader = RrdReader(path)
            recordings = reader.recordings()
            blueprints = reader.blueprints()
        except Exception as exc:  # rerun raises its own (Rust-side) error types
            raise RecordingReviewError(f"{path}: not a readable Rerun recording ({exc})") from None
    rep.footer = not any(k in str(w.message).lower() for w in caught for k in ("footer", "manifest"))
    if not recordings:
        raise RecordingReviewError(f"{path}: contains no recording (only {len(blueprints)} blueprints)")
    return reader, recordings, blueprints


def _views(reader, blueprints) -> tuple[list[dict], str | None]:
    """The views of the blueprint written last, and why it could not be read (or None)."""
    if not blueprints:
        return [], None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return read_blueprint(reader, latest_blueprint(reader, blueprints)), None
    except Exception as exc:
        return [], str(exc)


def review_recording(rrd_path, trajectory_tum_path=None, *, expect_ground_truth: bool | None = None,
                     allow_missing_footer: bool = False, verify: bool = True,
                     pose_tol: float = 1e-6, metrics_path=None) -> ReviewReport:
    """Open ``rrd_path`` headlessly and check what a reviewer would see; see the module docstring.

    ``trajectory_tum_path``: the run's TUM file (camera-to-world, one line per frame) to compare the
    camera poses with. ``expect_ground_truth``: require (True) or forbid (False) the ground-truth
    trajectory; by default it is required when the recording says the run had ground truth.
    ``allow_missing_footer``: accept a recording whose writer never closed (an interrupted run).
    ``metrics_path``: the run's metrics.json, whose ATE the aligned ground truth must reproduce.
    Raises :class:`RecordingReviewError` when the file cannot be read as a recording at all;
    every other problem is a failed :class:`Check` in the report (``report.ok`` is False).
    """
    path = Path(rrd_path)
    if not path.is_file():
        raise RecordingReviewError(f"{path}: recording file does not exist")
    rep = ReviewReport(path=str(path))
    reader, recordings, blueprints = _open(path, rep)
    views, bp_error = _views(reader, blueprints)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            col = collect(reader)
    except Exception as exc:
        raise RecordingReviewError(f"{path}: reading the recording failed ({exc})") from None
    rep.entities = {k: sorted(v) for k, v in sorted(col.entities.items())}
    rep.sequence = col.props.get("sequence")
    gt_flag = col.props.get("has_ground_truth")
    rep.has_ground_truth = None if gt_flag is None else bool(gt_flag)
    r = Review(rep, path, col, Poses.of(col), recordings, blueprints, views, bp_error, trajectory_tum_path,
               expect_ground_truth, allow_missing_footer, verify, pose_tol, metrics_path)
    for check in CHECKS:
        rep.checks.extend(check(r))
    return rep


def resolve_run_paths(target) -> tuple[Path, Path | None]:
    """(recording, trajectory_tum or None) for a run folder (``recording.rrd`` and ``trajectory_tum.txt``
    in it) or a ``.rrd`` path (the TUM file next to it, if any); RecordingReviewError naming what is missing."""
    p = Path(target)
    if not p.exists():
        raise RecordingReviewError(f"{p}: does not exist (expected a run folder or a .rrd recording)")
    if p.is_dir():
        rrd = p / "recording.rrd"
        if not rrd.is_file():
            raise RecordingReviewError(f"{p}: no recording.rrd in this run folder (was it run with --no-rerun?)")
    else:
        rrd = p
    tum = rrd.parent / "trajectory_tum.txt"
    return rrd, (tum if tum.is_file() else None)
