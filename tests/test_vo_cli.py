"""`python -m vo run`: arguments, outputs and bad input (one line on stderr, exit code 2, no traceback)."""
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import cli_error_line
from vo.cli import main

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> Path:
    """A 40-frame rendered drive at 310x94 (tiny: the CLI tests are about behaviour, not accuracy)."""
    from vo.synthetic import render_sequence

    out = tmp_path_factory.mktemp("cli") / "small"
    render_sequence(out, "drive", frames=40, seed=1, width=310, height=94)
    return out


def _kitti_like(root: Path, n=3, calib=True, size=(64, 48)) -> Path:
    import cv2

    (root / "image_0").mkdir(parents=True)
    rng = np.random.default_rng(0)
    for i in range(n):
        cv2.imwrite(str(root / "image_0" / f"{i:06d}.png"), rng.integers(0, 255, (size[1], size[0]), np.uint8))
    (root / "times.txt").write_text("".join(f"{0.1 * i:.6f}\n" for i in range(n)))
    if calib:
        (root / "calib.txt").write_text("P0: 50 0 32 0 0 50 24 0 0 0 1 0\n")
    return root


_bad = cli_error_line


def test_empty_folder_is_exit_2(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    _bad(capsys, ["run", str(tmp_path / "empty"), "--out", str(tmp_path / "o"), "-q"])


def test_unknown_layout_is_exit_2(tmp_path, capsys):
    d = tmp_path / "odd"
    d.mkdir()
    (d / "notes.txt").write_text("nothing to see")
    _bad(capsys, ["run", str(d), "--out", str(tmp_path / "o"), "-q"])


def test_missing_folder_is_exit_2(tmp_path, capsys):
    line = _bad(capsys, ["run", str(tmp_path / "nope"), "-q"])
    assert "nope" in line


def test_missing_calibration_is_exit_2(tmp_path, capsys):
    seq = _kitti_like(tmp_path / "seq", calib=False)
    _bad(capsys, ["run", str(seq), "--out", str(tmp_path / "o"), "-q"])


def test_corrupt_first_image_is_exit_2(tmp_path, capsys):
    seq = _kitti_like(tmp_path / "seq")
    (seq / "image_0" / "000000.png").write_bytes(b"\x89PNG truncated")
    line = _bad(capsys, ["run", str(seq), "--out", str(tmp_path / "o"), "-q", "--no-rerun"])
    assert "000000.png" in line


def test_differently_sized_images_are_exit_2(tmp_path, capsys):
    import cv2

    seq = _kitti_like(tmp_path / "seq")
    cv2.imwrite(str(seq / "image_0" / "000002.png"), np.zeros((20, 30), np.uint8))
    line = _bad(capsys, ["run", str(seq), "--out", str(tmp_path / "o"), "-q", "--no-rerun"])
    assert "000002.png" in line and "30x20" in line


def test_unwritable_out_is_exit_2(small, tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    line = _bad(capsys, ["run", str(small), "--out", str(blocker / "sub"), "-q"])
    assert "--out" in line


def test_scale_gt_without_ground_truth_is_exit_2(tmp_path, capsys):
    seq = _kitti_like(tmp_path / "seq")
    line = _bad(capsys, ["run", str(seq), "--out", str(tmp_path / "o"), "-q", "--scale", "gt"])
    assert "ground-truth" in line


def test_run_writes_every_output(small, tmp_path, capsys):
    out = tmp_path / "out"
    # frames 25..34: the car is moving (the preset starts near-static)
    assert main(["run", str(small), "--out", str(out), "--start", "25", "--max-frames", "10", "--seed", "3"]) == 0
    captured = capsys.readouterr()
    for name in ("trajectory_tum.txt", "trajectory_kitti.txt", "metrics.json", "trajectory.png", "recording.rrd"):
        assert (out / name).stat().st_size > 0, name
        assert str(out / name) in captured.out
    assert "fps" in captured.out and "ATE" in captured.out
    assert "10/10" in captured.err  # the progress bar
    # the recording shows what the trajectory files say: one camera pose per frame, both trajectories
    from vo.review import review_recording

    report = review_recording(out / "recording.rrd", out / "trajectory_tum.txt", verify=False)
    assert report.ok, report.summary()


@pytest.mark.parametrize("flag, align", [([], True), (["--align-tracks"], True), (["--no-align-tracks"], False)])
def test_aligned_tracks_are_the_default_and_recorded_in_the_metrics(small, tmp_path, flag, align):
    import json

    out = tmp_path / "o"
    assert main(["run", str(small), "--out", str(out), "-q", "--no-rerun", "--start", "25", "--max-frames", "10",
                 *flag]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["config"]["frontend_options"] == {"align": align}
    assert m["counts"]["failed"] == 0 and m["frames"] == 10


def test_align_tracks_with_orb_is_exit_2(small, tmp_path, capsys):
    line = _bad(capsys, ["run", str(small), "--out", str(tmp_path / "o"), "-q", "--frontend", "orb", "--align-tracks"])
    assert "--align-tracks" in line


def test_threshold_reaches_ransac_and_is_recorded_in_the_metrics(small, tmp_path, capsys):
    import json

    out = tmp_path / "o"
    assert main(["run", str(small), "--out", str(out), "-q", "--no-rerun", "--max-frames", "6",
                 "--threshold", "2.5"]) == 0
    assert json.loads((out / "metrics.json").read_text())["config"]["threshold_px"] == 2.5


@pytest.mark.parametrize("value", ["0", "-1", "nan"])
def test_a_non_positive_threshold_is_exit_2(small, tmp_path, capsys, value):
    line = _bad(capsys, ["run", str(small), "--out", str(tmp_path / "o"), "-q", "--threshold", value])
    assert "--threshold" in line


def test_quiet_run_prints_nothing(small, tmp_path, capsys):
    assert main(["run", str(small), "--out", str(tmp_path / "o"), "-q", "--no-rerun", "--max-frames", "4"]) == 0
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err == ""
    assert not (tmp_path / "o" / "recording.rrd").exists()


def test_help_and_a_bad_input_through_a_real_process(tmp_path):
    env_py = sys.executable
    h = subprocess.run([env_py, "-m", "vo", "run", "--help"], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert h.returncode == 0
    for flag in ("--out", "--frontend", "--solver", "--scale", "--max-frames", "--start", "--seed", "--no-rerun", "-q"):
        assert flag in h.stdout
    assert "T_world_cam" in h.stdout
    (tmp_path / "empty").mkdir()
    r = subprocess.run([env_py, "-m", "vo", "run", str(tmp_path / "empty"), "-q"], cwd=tmp_path,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr


def test_progress_without_a_tty_prints_plain_lines_about_every_ten_percent():
    import io

    from vo.runner import _Progress

    buf = io.StringIO()  # not a TTY, like a log file or CI output
    bar = _Progress(37, True, buf)
    for i in range(1, 38):
        bar.update(i, 0)
    bar.close()
    out = buf.getvalue()
    assert "\r" not in out
    lines = out.splitlines()
    assert 9 <= len(lines) <= 11
    assert lines[-1].startswith("37/37 frames (100%)")


def test_a_failed_frame_mid_run_is_reported_on_the_console(small, tmp_path, capsys):
    import shutil

    seq = tmp_path / "seq"
    shutil.copytree(small, seq)
    (seq / "image_0" / "000030.png").write_bytes(b"not a png at all")
    assert main(["run", str(seq), "--out", str(tmp_path / "o"), "--no-rerun", "--start", "25",
                 "--max-frames", "10"]) == 0
    err = capsys.readouterr().err
    assert "frame 30: failed: " in err and "cannot read image" in err
    assert "Traceback" not in err


def test_a_full_disk_mid_run_is_exit_2_and_keeps_the_frames_written(small, tmp_path, capsys, monkeypatch):
    import errno

    import vo.trajectory

    append = vo.trajectory.TrajectoryWriter.append

    def filling(self, timestamp, T):  # the disk fills after five poses
        if self.count >= 5:
            raise OSError(errno.ENOSPC, "No space left on device")
        append(self, timestamp, T)

    monkeypatch.setattr(vo.trajectory.TrajectoryWriter, "append", filling)
    out = tmp_path / "o"
    line = _bad(capsys, ["run", str(small), "--out", str(out), "-q", "--no-rerun", "--start", "25",
                         "--max-frames", "10"])
    assert "No space left on device" in line and "after 5 frames" in line
    assert np.loadtxt(out / "trajectory_kitti.txt").shape == (5, 12)
    assert "No space left on device" in (out / "metrics.json").read_text()


def test_a_recording_on_a_nearly_full_disk_stops_the_run_cleanly(small, tmp_path, capsys, monkeypatch):
    import vo.runner

    monkeypatch.setattr(vo.runner, "MIN_FREE_MIB", 2 ** 40)  # any disk is now nearly full
    line = _bad(capsys, ["run", str(small), "--out", str(tmp_path / "o"), "-q", "--start", "25", "--max-frames", "10"])
    assert "less than" in line and "MiB free" in line and "after 0 frames" in line


def test_a_hanging_recording_writer_becomes_an_error_instead_of_a_hang(tmp_path, monkeypatch):
    import atexit
    import threading

    import rerun as rr

    from vo import viz

    K = np.array([[50.0, 0, 32], [0, 50, 24], [0, 0, 1]])
    log = viz.RecordingLogger(tmp_path / "r.rrd", K=K, image_size=(64, 48), sequence_name="stuck")
    release = threading.Event()
    monkeypatch.setattr(log.rec, "flush", lambda timeout_sec=None: release.wait(30))  # a full disk's writer
    log.flush_timeout_s = 0.2
    try:
        with pytest.raises(OSError, match="no progress"):
            log.flush()
        assert viz.writer_stuck()
        with pytest.raises(OSError, match="earlier"):
            log.flush()
        log.close()  # returns: does not wait for the stuck writer again
    finally:
        release.set()
        viz._STUCK.clear()
        atexit.register(rr.rerun_shutdown)  # the logger took rerun's exit hook away
        monkeypatch.undo()
        log.rec.disconnect()


def test_intrinsics_flag_calibrates_a_folder_without_calibration(tmp_path, capsys):
    seq = _kitti_like(tmp_path / "seq", n=4, calib=False)
    line = _bad(capsys, ["run", str(seq), "--out", str(tmp_path / "o"), "-q"])
    assert "calibration missing" in line and "--intrinsics" in line
    assert main(["run", str(seq), "--out", str(tmp_path / "o"), "-q", "--no-rerun", "--intrinsics", "50,50,32,24"]) == 0
    assert np.loadtxt(tmp_path / "o" / "trajectory_kitti.txt").shape == (4, 12)


def test_a_malformed_intrinsics_flag_is_exit_2(tmp_path, capsys):
    seq = _kitti_like(tmp_path / "seq", n=4, calib=False)
    line = _bad(capsys, ["run", str(seq), "--out", str(tmp_path / "o"), "-q", "--intrinsics", "50,fifty,32,24"])
    assert "intrinsics" in line


def test_failed_frame_notes_stop_after_twenty_with_one_line_saying_so():
    import io

    from vo.runner import _Progress

    buf = io.StringIO()
    bar = _Progress(100, True, buf)
    for i in range(30):
        bar.note(f"frame {i}: failed: too few inliers")
    lines = buf.getvalue().splitlines()
    assert len(lines) == 21 and lines[19] == "frame 19: failed: too few inliers"
    assert "metrics.json" in lines[20]


def test_summary_gives_no_kitti_rate_on_a_path_shorter_than_100_m(small, tmp_path, capsys):
    """The devkit's segments are 100..800 m: a short run says n/a (with its path length) instead of a
    per-100-m rate from a few metres; the short-segment variant stays in metrics.json under 'kitti'."""
    import json

    out = tmp_path / "out"
    assert main(["run", str(small), "--out", str(out), "--start", "25", "--max-frames", "10", "--seed", "3",
                 "--no-rerun"]) == 0
    text = capsys.readouterr().out
    kitti_line = next(ln for ln in text.splitlines() if ln.startswith("KITTI"))
    m = json.loads((out / "metrics.json").read_text())
    path = m["evaluation"]["gt_path_length"]
    assert path < 100
    assert f"n/a (path {path:.3g} m < 100 m)" in kitti_line
    assert "deg/100m" not in kitti_line
    kd = m["evaluation"]["kitti_devkit"]
    assert kd["t_err_pct"] is None and kd["r_err_deg_per_100m"] is None and kd["n_segments"] == 0
    assert m["evaluation"]["kitti"]["lengths"] == "scaled_to_path"  # today's figure, kept and labelled


def test_summary_speed_gives_processing_rate_and_whole_command_wall_time(small, tmp_path, capsys):
    import json

    out = tmp_path / "out"
    assert main(["run", str(small), "--out", str(out), "--start", "25", "--max-frames", "5", "--seed", "3"]) == 0
    text = capsys.readouterr().out
    m = json.loads((out / "metrics.json").read_text())
    speed = next(ln for ln in text.splitlines() if ln.startswith("speed"))
    assert "processing" in speed and "; wall " in speed and "(start-up " in speed
    # wall covers the start-up, the frame loop, the recording's close and the plot
    assert m["wall_s"] >= m["startup_s"] + m["elapsed_s"]
    assert m["startup_s"] >= m["warmup_s"] >= 0
    assert "r_err" not in next(ln for ln in text.splitlines() if ln.startswith("KITTI"))
