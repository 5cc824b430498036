"""Recordings of VO runs (vo.viz.RecordingLogger) read back headlessly by vo.review.

A short fake run (synthetic images, a circular trajectory, random keypoints) is written through
RecordingLogger and a TrajectoryWriter exactly as the pipeline does, then reviewed.
"""
from __future__ import annotations

import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import load_script
from vo.review import RecordingReviewError, review_recording
from vo.trajectory import TrajectoryWriter, read_tum, write_tum
from vo.viz import TRAJECTORY_BLOCK, RecordingLogger

ROOT = Path(__file__).resolve().parents[1]
K = np.array([[450.0, 0.0, 160.0], [0.0, 450.0, 120.0], [0.0, 0.0, 1.0]])
SIZE = (320, 240)


def circle_pose(i: int, radius: float = 5.0) -> np.ndarray:
    """Camera-to-world pose on a circle in the x-z plane, looking along the tangent."""
    a = 0.08 * i
    R = np.array([[np.cos(a), 0.0, np.sin(a)], [0.0, 1.0, 0.0], [-np.sin(a), 0.0, np.cos(a)]])
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = [radius * (np.cos(a) - 1.0), 0.1 * np.sin(3 * a), radius * np.sin(a)]
    return T


def fake_run(out: Path, frames: int = 15, *, gt: bool = True, seed: int = 0, flush_every: int = 20,
             skip_image_at=(), close: bool = True) -> tuple[Path, Path]:
    """Write recording.rrd and trajectory_tum.txt of a synthetic run into ``out``."""
    rng = np.random.default_rng(seed)
    gt_poses = np.stack([circle_pose(i, 6.0) for i in range(frames)]) if gt else None
    rrd, tum = out / "recording.rrd", out / "trajectory_tum.txt"
    logger = RecordingLogger(rrd, K=K, image_size=SIZE, sequence_name="fake_circle", gt_poses=gt_poses,
                             flush_every=flush_every)
    with TrajectoryWriter(tum, None) as writer:
        for i in range(frames):
            T = circle_pose(i)
            img = np.full((SIZE[1], SIZE[0]), 40, np.uint8)
            img[:, (8 * i) % SIZE[0]:] = 200  # a moving edge
            kp = rng.uniform([0, 0], SIZE, size=(120, 2))
            inl = rng.random(120) < 0.75
            logger.log_frame(
                i, timestamp=0.1 * i, image=None if i in skip_image_at else img, T_world_cam=T,
                keypoints=kp, inlier_mask=inl, points_world=rng.normal(size=(40, 3)) + [0, 0, 8],
                stats={"num_inliers": int(inl.sum()), "inlier_ratio": float(inl.mean()),
                       "ransac_iterations": 20 + i, "error": 0.01 * i, "custom_thing": float(i % 3)},
                status="first" if i == 0 else "ok" if i != 7 else "degraded: too few inliers, kept the previous motion")
            writer.append(0.1 * i, T)
    if close:
        logger.close()
    return rrd, tum


@pytest.fixture(scope="module")
def good_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    rrd, tum = fake_run(out)
    return rrd, tum, review_recording(rrd, tum)


def test_a_complete_run_passes_every_check(good_run):
    _, _, rep = good_run
    assert rep.ok, rep.summary()
    assert rep.frames == 15 and (rep.first_frame, rep.last_frame) == (0, 14)
    assert rep.sequence == "fake_circle" and rep.has_ground_truth is True and rep.footer is True
    for name in ("camera poses", "poses match trajectory", "timestamps match trajectory",
                 "estimated trajectory", "ground-truth trajectory", "aligned ground truth", "images", "keypoints",
                 "keypoint labels", "pinhole", "time series", "blueprint", "blueprint shows the data",
                 "blueprint entities exist", "raw ground truth hidden", "rrd verify"):
        assert rep.check(name) is not None and rep.check(name).ok is True, rep.summary()


def test_camera_poses_equal_the_written_tum_trajectory_to_1e6(good_run):
    _, _, rep = good_run
    assert rep.pose_max_translation_error < 1e-6
    assert rep.pose_max_rotation_error < 1e-6
    assert rep.time_max_error_s < 1e-6
    assert rep.trajectory_max_error < 1e-6


def test_report_lists_the_contract_entities(good_run):
    _, _, rep = good_run
    ents = rep.entities
    assert {"Transform3D:translation", "Transform3D:mat3x3", "Pinhole:image_from_camera"} <= set(ents["world/camera"])
    assert "EncodedImage:blob" in ents["world/camera/image"]
    assert "Points2D:class_ids" in ents["world/camera/image/keypoints"]
    assert "AnnotationContext:context" in ents["world/camera/image"]
    assert "Points3D:positions" in ents["world/points"]
    assert "LineStrips3D:strips" in ents["world/trajectory/ground_truth_raw"]
    assert {"Transform3D:mat3x3", "Transform3D:translation"} <= set(ents["world/trajectory/ground_truth_aligned"])
    assert "LineStrips3D:strips" in ents["world/trajectory/ground_truth_aligned/b0000"]
    assert any(e.startswith("world/trajectory/estimate/") for e in ents)
    assert set(rep.stats) == {"num_inliers", "inlier_ratio", "ransac_iterations", "error", "custom_thing"}
    assert all(n == 15 for n in rep.stats.values())
    assert rep.degraded_frames == 1


def test_the_blueprint_puts_each_series_in_its_panel(good_run):
    _, _, rep = good_run
    detail = rep.check("blueprint shows the data").detail
    for part in ("num_inliers -> Inliers and matches", "inlier_ratio -> Inlier ratio",
                 "ransac_iterations -> RANSAC samples", "error -> Position error (m)",
                 "custom_thing -> Other"):
        assert part in detail, detail
    assert "num_inliers -> Inliers and matches;" in detail  # and not also in the catch-all panel
    views = rep.check("blueprint").detail
    assert "3D '3D: estimate (orange) and ground truth (blue, aligned)'" in views and "2D 'Camera" in views


def test_keypoint_classes_separate_inliers_from_outliers_with_labels(good_run):
    _, _, rep = good_run
    detail = rep.check("keypoints").detail
    # 120 keypoints, ~75 % inliers: the counts come from the logged class ids
    assert "median 120 keypoints" in detail and "by class" in detail
    inliers = int(detail.split("(")[1].split(" inliers")[0])
    assert 70 <= inliers <= 110
    assert "1 'inlier', 2 'outlier'" in rep.check("keypoint labels").detail


def test_a_run_without_ransac_series_fails_the_introspection_check(tmp_path):
    rrd = tmp_path / "bare.rrd"
    with RecordingLogger(rrd, K=K, image_size=SIZE, sequence_name="bare") as logger:
        for i in range(3):
            logger.log_frame(i, timestamp=float(i), T_world_cam=circle_pose(i), stats={"scale": 1.0})
    chk = review_recording(rrd, verify=False).check("RANSAC time series")
    assert chk.ok is False and "Inlier ratio" in chk.detail and "RANSAC samples" in chk.detail


def test_a_tampered_trajectory_fails_the_pose_check(good_run, tmp_path):
    rrd, tum, _ = good_run
    traj = read_tum(tum)
    traj.poses[9, 0, 3] += 1e-3  # one pose moved by a millimetre
    bad = tmp_path / "tampered_tum.txt"
    write_tum(bad, traj)
    rep = review_recording(rrd, bad, verify=False)
    assert not rep.ok
    chk = rep.check("poses match trajectory")
    assert chk.ok is False and "frames 9" in chk.detail
    assert rep.pose_max_translation_error == pytest.approx(1e-3, rel=1e-3)


def test_a_trajectory_with_a_missing_pose_fails(good_run, tmp_path):
    rrd, tum, _ = good_run
    traj = read_tum(tum)
    short = tmp_path / "short_tum.txt"
    write_tum(short, traj.subset(slice(0, 14)))
    rep = review_recording(rrd, short, verify=False)
    assert rep.check("poses match trajectory").ok is False


_WRITER = """
import sys, time
sys.path.insert(0, {root!r})
import numpy as np
from vo.trajectory import TrajectoryWriter
from vo.viz import RecordingLogger
K, SIZE = np.array({K!r}), {size!r}
def pose(i):
    T = np.eye(4)
    T[:3, 3] = [np.cos(0.1 * i), 0.01 * i, np.sin(0.1 * i)]
    return T
logger = RecordingLogger({path!r}, K=K, image_size=SIZE, sequence_name="child", flush_every=5,
                         gt_poses=np.stack([pose(i) for i in range(13)]))
writer = TrajectoryWriter({tum!r}, None)
for i in range(13):
    T = pose(i)
    writer.append(0.1 * i, T)
    logger.log_frame(i, timestamp=0.1 * i, T_world_cam=T, image=np.zeros((SIZE[1], SIZE[0]), np.uint8),
                     keypoints=np.zeros((3, 2)), stats={{"num_inliers": 3, "inlier_ratio": 1.0,
                                                         "ransac_iterations": 5, "ate_m": 0.0}})
if {mode!r} != "unclosed":  # wait to be killed or interrupted, inside the logger's `with` block
    with logger:
        print("READY", flush=True)
        time.sleep(60)
# mode "unclosed": exit normally without close(); the buffered frames 10..12 must still be written
"""


@pytest.fixture(scope="module")
def child_writers(tmp_path_factory):
    """Child processes that each log 13 frames (flush_every=5), started together to save time."""
    procs = {}
    for mode in ("killed", "interrupted", "unclosed"):
        out = tmp_path_factory.mktemp(mode) / "recording.rrd"
        code = _WRITER.format(root=str(ROOT), K=K.tolist(), size=SIZE, path=str(out), mode=mode,
                              tum=str(out.parent / "trajectory_tum.txt"))
        # SIGINT at its default in the child: a shell's background job (CI, `cmd &`) starts with it ignored
        procs[mode] = (subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True,
                                        preexec_fn=_ctrl_c_default), out)
    yield procs
    for proc, _ in procs.values():
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=30)


def _ctrl_c_default():
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _when_ready(proc):
    assert proc.stdout.readline().strip() == "READY"
    return proc


def test_a_killed_writer_leaves_a_readable_file_with_the_flushed_frames(child_writers):
    # SIGKILL: no exception handler, no atexit, no close(); only what was flushed survives
    proc, rrd = child_writers["killed"]
    _when_ready(proc).kill()
    proc.wait(timeout=30)
    rep = review_recording(rrd, rrd.parent / "trajectory_tum.txt", allow_missing_footer=True)
    assert rep.footer is False
    assert rep.check("poses match trajectory").ok is True  # the 10 recorded of the 13 written poses
    assert rep.frames == 10 and rep.first_frame == 0  # frames 0..9 were flushed (every 5 frames)
    assert rep.check("footer").ok is None
    assert rep.verify_ok is True, rep.verify_output  # the data verifies without the footer check
    assert rep.check("aligned ground truth").ok is None  # fitted up to the flushed frames, no final fit
    assert "at frame 9" in rep.check("aligned ground truth").detail
    assert rep.ok, rep.summary()
    strict = review_recording(rrd, verify=False)
    assert strict.check("footer").ok is False and not strict.ok


def test_ctrl_c_closes_the_recording_cleanly_with_every_frame(child_writers):
    import signal

    proc, rrd = child_writers["interrupted"]
    _when_ready(proc).send_signal(signal.SIGINT)  # KeyboardInterrupt inside `with RecordingLogger`
    proc.wait(timeout=30)
    rep = review_recording(rrd, rrd.parent / "trajectory_tum.txt", verify=False)
    assert rep.footer is True and rep.frames == 13, rep.summary()
    assert rep.check("camera poses").ok is True


def test_a_logger_never_closed_is_completed_at_interpreter_exit(child_writers):
    proc, rrd = child_writers["unclosed"]
    assert proc.wait(timeout=120) == 0
    rep = review_recording(rrd, verify=False)
    assert rep.footer is True and rep.frames == 13, rep.summary()


def test_rrd_verify_runs_the_rerun_cli(good_run):
    _, _, rep = good_run
    assert rep.verify_ok is True
    assert "verified" in rep.verify_output


def test_a_run_without_ground_truth_needs_none_and_can_require_it(tmp_path):
    rrd, tum = fake_run(tmp_path, frames=6, gt=False)
    rep = review_recording(rrd, tum, verify=False)
    assert rep.ok, rep.summary()
    assert rep.has_ground_truth is False and rep.check("ground-truth trajectory").ok is None
    rep2 = review_recording(rrd, tum, expect_ground_truth=True, verify=False)
    assert rep2.check("ground-truth trajectory").ok is False and not rep2.ok


def test_a_frame_without_image_fails_the_image_check(tmp_path):
    rrd, tum = fake_run(tmp_path, frames=6, skip_image_at={3})
    rep = review_recording(rrd, tum, verify=False)
    chk = rep.check("images")
    assert chk.ok is False and "frames without an image: 3" in chk.detail


def test_estimated_trajectory_data_grows_linearly_with_the_run(tmp_path):
    from rerun.chunk import RrdReader

    n = 3 * TRAJECTORY_BLOCK + 5
    rrd = tmp_path / "long.rrd"
    with RecordingLogger(rrd, K=K, image_size=SIZE, sequence_name="long") as logger:
        for i in range(n):
            logger.log_frame(i, timestamp=0.1 * i, T_world_cam=circle_pose(i))
    total = 0
    for chunk in RrdReader(rrd).stream():
        rb = chunk.to_record_batch()
        if chunk.entity_path.startswith("/world/trajectory/estimate") and "LineStrips3D:strips" in rb.schema.names:
            for strips in rb.column("LineStrips3D:strips").to_pylist():
                total += sum(len(s) for s in strips or [])
    # each frame re-logs at most one block: total vertices <= n * (block + 1), far below n^2 / 2
    assert total <= n * (TRAJECTORY_BLOCK + 1)
    assert total < n * n / 4
    rep = review_recording(rrd, verify=False)
    assert rep.check("estimated trajectory").ok is True and rep.frames == n


def test_ground_truth_gaps_split_the_polyline(tmp_path):
    gt = np.stack([circle_pose(i) for i in range(10)])
    gt[4:6] = np.nan
    rrd = tmp_path / "gaps.rrd"
    with RecordingLogger(rrd, K=K, image_size=SIZE, sequence_name="gaps", gt_poses=gt) as logger:
        for i in range(3):
            logger.log_frame(i, timestamp=float(i), T_world_cam=circle_pose(i))
    rep = review_recording(rrd, verify=False)
    assert rep.check("ground-truth trajectory").detail.startswith("2 strip(s), 8 points")


def test_missing_or_non_rrd_files_raise_a_clear_error(tmp_path):
    with pytest.raises(RecordingReviewError, match="does not exist"):
        review_recording(tmp_path / "nope.rrd")
    junk = tmp_path / "junk.rrd"
    junk.write_bytes(b"this is not a rerun file" * 10)
    with pytest.raises(RecordingReviewError, match="junk.rrd"):
        review_recording(junk)


@pytest.mark.parametrize("kwargs, match", [
    ({"T_world_cam": np.eye(3)}, "T_world_cam"),
    ({"T_world_cam": np.full((4, 4), np.nan)}, "T_world_cam"),
    ({"T_world_cam": np.eye(4), "image": np.zeros((4, 4), np.float32)}, "image"),
    ({"T_world_cam": np.eye(4), "keypoints": np.zeros((5, 2)), "inlier_mask": np.ones(4, bool)}, "inlier_mask"),
])
def test_logger_rejects_bad_frames_naming_the_argument(tmp_path, kwargs, match):
    with RecordingLogger(tmp_path / "bad.rrd", K=K, image_size=SIZE, sequence_name="bad") as logger:
        with pytest.raises(ValueError, match=match):
            logger.log_frame(0, timestamp=0.0, **kwargs)


def test_logger_rejects_bad_construction_arguments(tmp_path):
    with pytest.raises(ValueError, match="K"):
        RecordingLogger(tmp_path / "a.rrd", K=np.eye(2), image_size=SIZE, sequence_name="x")
    with pytest.raises(ValueError, match="image_size"):
        RecordingLogger(tmp_path / "a.rrd", K=K, image_size=(0, 10), sequence_name="x")
    with pytest.raises(ValueError, match="flush_every"):
        RecordingLogger(tmp_path / "a.rrd", K=K, image_size=SIZE, sequence_name="x", flush_every=0)


def _review_script():
    return load_script("review")


def test_review_script_exit_codes(good_run, tmp_path, capsys):
    rrd, tum, _ = good_run
    script = _review_script()
    assert script.main([str(rrd), str(tum), "--no-verify"]) == 0
    assert "RESULT: OK" in capsys.readouterr().out
    traj = read_tum(tum)
    traj.poses[3, :3, :3] = traj.poses[4, :3, :3]
    bad = tmp_path / "bad_tum.txt"
    write_tum(bad, traj)
    assert script.main([str(rrd), str(bad), "--no-verify"]) == 1
    assert "[FAIL] poses match trajectory" in capsys.readouterr().out
    assert script.main([str(tmp_path / "none.rrd")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_review_script_runs_as_a_command(good_run):
    rrd, tum, _ = good_run
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "review.py"), str(rrd), str(tum), "--json",
                           "--no-verify"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    import json

    report = json.loads(proc.stdout)
    assert report["ok"] is True and report["frames"] == 15


def test_an_unwritable_recording_path_is_an_os_error_naming_it(tmp_path):
    blocker = tmp_path / "not_a_dir"
    blocker.write_text("a file where the output folder should be")
    with pytest.raises(OSError):
        RecordingLogger(blocker / "recording.rrd", K=K, image_size=SIZE, sequence_name="x")
    with pytest.raises(OSError, match="recording"):
        RecordingLogger(tmp_path, K=K, image_size=SIZE, sequence_name="x")  # a directory, not a file


def _vo_review(argv, capsys):
    from vo.cli import main as vo_main

    code = vo_main(["review", *argv])
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def test_vo_review_of_a_good_run_folder_is_exit_0_with_a_one_line_verdict(good_run, capsys):
    rrd, _, _ = good_run
    code, out, _ = _vo_review([str(rrd.parent), "--no-verify"], capsys)
    assert code == 0
    assert out.strip().splitlines()[-1].startswith("review OK: ")
    assert "[PASS] poses match trajectory" in out  # trajectory_tum.txt of the folder was compared
    code, out, _ = _vo_review([str(rrd), "--no-verify", "-q"], capsys)  # a .rrd path, verdict only
    assert code == 0 and len(out.strip().splitlines()) == 1


def test_vo_review_with_a_failing_check_is_exit_1_naming_it(good_run, tmp_path, capsys):
    rrd, tum, _ = good_run
    run = tmp_path / "run"
    run.mkdir()
    shutil.copy(rrd, run / "recording.rrd")
    traj = read_tum(tum)
    traj.poses[3, :3, 3] += 0.5  # the written trajectory no longer says what the recording shows
    write_tum(run / "trajectory_tum.txt", traj)
    code, out, _ = _vo_review([str(run), "--no-verify"], capsys)
    assert code == 1
    last = out.strip().splitlines()[-1]
    assert last.startswith("review FAILED: ") and "poses match trajectory" in last


@pytest.mark.parametrize("case", ["no such path", "folder without recording", "not a recording"])
def test_vo_review_of_bad_input_is_exit_2_with_one_line(tmp_path, capsys, case):
    target = tmp_path / "run"
    if case != "no such path":
        target.mkdir()
    if case == "not a recording":
        (target / "recording.rrd").write_bytes(b"this is not a rerun file\n" * 10)
    code, out, err = _vo_review([str(target), "--no-verify"], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in err
    assert str(target) in lines[0]


# ------------------------------------------------------------------------------ real runs read back
def _colour_drive(root: Path) -> Path:
    """A 40-frame rendered drive at 310x94 whose frames are written as colour PNGs (channels differ)."""
    import cv2

    from vo.synthetic import render_sequence

    seq = root / "drive"
    render_sequence(seq, "drive", frames=40, seed=1, width=310, height=94)
    for f in sorted((seq / "image_0").glob("*.png")):
        g = cv2.imread(str(f), cv2.IMREAD_GRAYSCALE)
        cv2.imwrite(str(f), np.dstack([g, (0.8 * g).astype(np.uint8), np.full_like(g, 90)]))
    return seq


def _run(seq: Path, out: Path, **cfg):
    from vo.io import open_sequence
    from vo.pipeline import VOConfig
    from vo.runner import run_sequence

    run_sequence(open_sequence(seq), VOConfig(**cfg), out, start=20, write_plot=False)
    return out


@pytest.fixture(scope="module")
def real_runs(tmp_path_factory):
    """`vo run`'s code path on frames 20..39 of the colour drive: window backend with triangulation scale
    (Sim(3)-aligned ground truth) and the frame-to-frame loop with gt scale (SE(3))."""
    root = tmp_path_factory.mktemp("real")
    seq = _colour_drive(root)
    return seq, _run(seq, root / "tri"), _run(seq, root / "gt", scale="gt")


def _review_run(out: Path):
    return review_recording(out / "recording.rrd", out / "trajectory_tum.txt", verify=False,
                            metrics_path=out / "metrics.json")


def test_the_drawn_ground_truth_reproduces_the_runs_ate(real_runs):
    import json

    _, out, _ = real_runs
    rep = _review_run(out)
    assert rep.ok, rep.summary()
    ev = json.loads((out / "metrics.json").read_text())["evaluation"]
    assert ev["alignment"]["mode"] == "sim3" and rep.aligned_gt_mode == "sim3"
    # s x RMSE(logged estimate positions, logged aligned GT) at the last frame == metrics.json's ATE
    assert rep.aligned_gt_ate_m == pytest.approx(ev["ate"]["rmse"], rel=1e-6)
    assert rep.aligned_gt_scale == pytest.approx(ev["alignment"]["scale"], rel=1e-6)
    assert "metrics.json ATE (sim3)" in rep.check("aligned ground truth").detail


def test_metric_scale_draws_the_ground_truth_through_se3(real_runs):
    from vo.eval.metrics import evaluate
    from vo.trajectory import Trajectory

    seq, _, out = real_runs
    rep = _review_run(out)
    assert rep.ok, rep.summary()
    assert rep.aligned_gt_mode == "se3" and rep.aligned_gt_scale == pytest.approx(1.0, abs=1e-6)
    # an independent SE(3) ATE of the written trajectory against the sequence's ground truth
    est = read_tum(out / "trajectory_tum.txt")
    kitti = np.loadtxt(seq / "poses.txt")[20:40].reshape(-1, 3, 4)
    gt = np.tile(np.eye(4), (len(kitti), 1, 1))
    gt[:, :3] = kitti
    ate = evaluate(Trajectory(est.timestamps, gt), est, align="se3", match="index")["ate"]["rmse"]
    assert rep.aligned_gt_ate_m == pytest.approx(ate, rel=1e-6)
    assert "not compared" in rep.check("aligned ground truth").detail  # metrics.json's ATE is sim3


def test_a_metrics_ate_the_recording_does_not_show_fails_the_check(real_runs, tmp_path):
    import json

    _, out, _ = real_runs
    m = json.loads((out / "metrics.json").read_text())
    m["evaluation"]["ate"]["rmse"] *= 1.01
    bad = tmp_path / "metrics.json"
    bad.write_text(json.dumps(m))
    rep = review_recording(out / "recording.rrd", verify=False, metrics_path=bad)
    assert rep.check("aligned ground truth").ok is False and not rep.ok


def test_colour_input_is_recorded_in_colour(real_runs):
    _, out, _ = real_runs
    rep = _review_run(out)
    assert rep.image_channels and set(rep.image_channels.values()) == {3}, rep.check("images").detail
    assert "(colour input)" in rep.check("images").detail


def test_gray_input_stays_gray(good_run):
    _, _, rep = good_run
    assert set(rep.image_channels.values()) == {1}


def test_a_real_run_has_labelled_keypoints_flow_arrows_and_window_frustums(real_runs):
    _, tri, gt = real_runs
    rep = _review_run(tri)
    for name in ("keypoint labels", "inlier flow", "window keyframes", "live path", "blueprint entities exist",
                 "raw ground truth hidden"):
        assert rep.check(name).ok is True, rep.summary()
    assert "ransac_required" in rep.stats and "ransac_iterations" in rep.stats
    for name in ("window keyframes", "live path"):
        assert _review_run(gt).check(name).ok is None  # the frame-to-frame loop has no window


def test_every_entity_the_blueprint_names_is_in_the_recording(real_runs):
    from vo.viz import blueprint_entities

    _, out, _ = real_runs
    rep = _review_run(out)
    for path in blueprint_entities(True):
        assert any(e == path or e.startswith(path + "/") for e in rep.entities), path


def _blueprint_rows(rrd):
    """[{entity: [record batch dicts]}] of every blueprint in the file, oldest first (by log time)."""
    from rerun.chunk import RrdReader

    reader = RrdReader(rrd)
    out = []
    for bp in reader.blueprints():
        rows = {}
        for chunk in reader.stream(store=bp):
            rows.setdefault(chunk.entity_path.strip("/"), []).append(chunk.to_record_batch().to_pydict())
        out.append(rows)
    return sorted(out, key=lambda rows: max(t for d in rows["viewport"] for t in d["log_time"]))


def test_the_final_blueprint_starts_counts_and_errors_at_zero(real_runs):
    _, out, _ = real_runs
    blueprints = _blueprint_rows(out / "recording.rrd")
    assert len(blueprints) == 2  # the one sent when the file opened, the final one at close
    ranges = [r for ent, rows in blueprints[-1].items() if ent.endswith("/ScalarAxis")
              for d in rows for r in d.get("ScalarAxis:range", []) if r]
    assert len(ranges) >= 5
    assert all(r[0][0] == 0.0 and r[0][1] > 0.0 for r in ranges)


def test_the_alignment_is_refitted_as_the_run_goes_and_ends_at_the_last_frame(tmp_path):
    from rerun.chunk import RrdReader

    rrd, _ = fake_run(tmp_path, frames=15, flush_every=5)
    frames = []
    for chunk in RrdReader(rrd).stream():
        rb = chunk.to_record_batch()
        if chunk.entity_path.strip("/") == "world/trajectory/ground_truth_aligned" \
                and "Transform3D:mat3x3" in rb.schema.names:
            frames += rb.column("frame").to_pylist()
    assert sorted(set(frames)) == [0, 4, 9, 14]  # the first frame, every flush, the end
    rep = review_recording(rrd, verify=False)
    assert rep.check("aligned ground truth").ok is True and rep.aligned_gt_mode == "sim3"
    # the fake estimate is the GT circle of radius 5 against 6 (the small height wave is not scaled): ~1.2
    assert rep.aligned_gt_scale == pytest.approx(1.2, rel=1e-3)


def test_vo_review_screenshot_without_a_vulkan_driver_is_exit_2_with_one_line(good_run, tmp_path, capsys,
                                                                               monkeypatch):
    import vo.review.viewer

    from tests.conftest import cli_error_line

    rrd, _, _ = good_run
    monkeypatch.setattr(vo.review.viewer, "vulkan_drivers", lambda: [])
    line = cli_error_line(capsys, ["review", str(rrd), "--no-verify", "--screenshot", str(tmp_path / "x.png")])
    assert "no Vulkan driver" in line and "mesa-vulkan-drivers" in line
    assert not (tmp_path / "x.png").exists()
    assert _review_script().main([str(rrd), "--no-verify", "--screenshot", str(tmp_path / "x.png")]) == 2


@pytest.mark.slow
def test_vo_review_screenshot_renders_the_last_frame_at_1280x800(real_runs, tmp_path, capsys):
    from vo.review import screenshot_unavailable

    why = screenshot_unavailable()
    if why is not None:
        pytest.skip(why)
    import cv2

    _, out, _ = real_runs
    png = tmp_path / "shot.png"
    code, stdout, _ = _vo_review([str(out), "--no-verify", "--screenshot", str(png)], capsys)
    assert code == 0, stdout
    assert "viewer: no view reports an error" in stdout
    img = cv2.imread(str(png))
    assert img is not None and img.shape[:2] == (800, 1280)


def _latest_strip_points(rrd, prefix: str) -> np.ndarray:
    """The vertices of the path under ``prefix`` as the viewer shows it at the last frame: each block's
    last logged strip, blocks in order, joints counted once."""
    from rerun.chunk import RrdReader

    last = {}
    for chunk in RrdReader(rrd).stream():
        rb = chunk.to_record_batch()
        if not chunk.entity_path.strip("/").startswith(prefix) or "LineStrips3D:strips" not in rb.schema.names:
            continue
        frames = rb.column("frame").to_pylist() if "frame" in rb.schema.names else [None] * rb.num_rows
        for f, strips in zip(frames, rb.column("LineStrips3D:strips").to_pylist()):
            if f is not None and strips:
                key = chunk.entity_path
                if key not in last or f >= last[key][0]:
                    last[key] = (f, np.asarray(strips[0], dtype=np.float64))
    blocks = [last[k][1] for k in sorted(last)]
    return np.concatenate([b if j == 0 else b[1:] for j, b in enumerate(blocks)]) if blocks else np.zeros((0, 3))


def test_the_window_run_records_the_live_path_beside_the_final_one(real_runs):
    import json

    _, out, gt = real_runs
    rrd = out / "recording.rrd"
    live = _latest_strip_points(rrd, "world/trajectory/live")
    final = _latest_strip_points(rrd, "world/trajectory/estimate")
    frames = json.loads((out / "metrics.json").read_text())["frames"]
    assert len(live) == len(final) == frames  # one live and one final pose per frame
    gap = np.linalg.norm(live - final, axis=1)
    assert gap.max() > 1e-4 * np.linalg.norm(final[-1] - final[0])  # the backend revised some frames
    assert len(_latest_strip_points(gt / "recording.rrd", "world/trajectory/live")) == 0  # frame to frame: none


def test_a_window_recording_whose_live_path_misses_frames_fails_its_check(tmp_path):
    logger = RecordingLogger(tmp_path / "r.rrd", K=K, image_size=SIZE, sequence_name="live")
    for i in range(6):
        T = circle_pose(i)
        logger.log_frame(i, timestamp=0.1 * i, T_world_cam=T)
        logger.log_window(i, timestamp=0.1 * i, keyframes=[(0, circle_pose(0))])
        if i != 3:  # frame 3's live pose never logged
            logger.log_live(i, timestamp=0.1 * i, T_world_cam=T)
    logger.close()
    chk = review_recording(tmp_path / "r.rrd", verify=False).check("live path")
    assert chk.ok is False and "5 vertices" in chk.detail and "6 frames" in chk.detail
