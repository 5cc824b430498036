"""Video files as input (vo.io.video, `vo run clip.avi`), --stride, and plain folders in natural order.

Videos are written in the tests from a small rendered drive (FFV1: lossless, so a video run must give the
PNG run's trajectory exactly; MJPG: OpenCV's own encoder, always available). Bad input: exit 2, one line.
"""
import json
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.conftest import cli_error_line
from vo.cli import main
from vo.errors import DatasetError

ROOT = Path(__file__).resolve().parents[1]
FPS = 25.0


@pytest.fixture(scope="module")
def drive(tmp_path_factory) -> Path:
    """A rendered drive, 40 frames at 310x94 (the car moves from about frame 20 on)."""
    from vo.synthetic import render_sequence

    out = tmp_path_factory.mktemp("video") / "drive"
    render_sequence(out, "drive", frames=40, seed=1, width=310, height=94)
    return out


def _frames(drive: Path, first=20, n=20) -> list[np.ndarray]:
    return [cv2.imread(str(drive / "image_0" / f"{i:06d}.png"), cv2.IMREAD_GRAYSCALE) for i in range(first, first + n)]


def _intrinsics(drive: Path) -> str:
    P = [float(x) for x in (drive / "calib.txt").read_text().split()[1:]]
    return f"{P[0]},{P[5]},{P[2]},{P[6]}"


def _write_video(path: Path, frames, fourcc="FFV1", calib: str | None = None) -> Path:
    h, w = frames[0].shape
    api = cv2.CAP_OPENCV_MJPEG if fourcc == "MJPG" else cv2.CAP_FFMPEG
    wr = cv2.VideoWriter(str(path), api, cv2.VideoWriter_fourcc(*fourcc), FPS, (w, h), True)
    assert wr.isOpened(), f"this OpenCV cannot write {fourcc}"
    wr.set(cv2.VIDEOWRITER_PROP_QUALITY, 100)
    for f in frames:
        wr.write(cv2.cvtColor(f, cv2.COLOR_GRAY2BGR))
    wr.release()
    if calib is not None:
        path.with_suffix(".txt").write_text(calib.replace(",", " ") + "\n")
    return path


@pytest.fixture(scope="module")
def clip(drive, tmp_path_factory) -> Path:
    """Frames 20..39 of the drive as a lossless FFV1 .avi with clip.txt (fx fy cx cy) beside it."""
    return _write_video(tmp_path_factory.mktemp("clip") / "clip.avi", _frames(drive), "FFV1", _intrinsics(drive))


def _png_folder(root: Path, frames, name, calib: str) -> Path:
    root.mkdir(parents=True)
    for i, f in enumerate(frames):
        cv2.imwrite(str(root / name(i)), f)
    (root / "intrinsics.txt").write_text(calib.replace(",", " ") + "\n")
    return root


_bad = cli_error_line


def _run(argv) -> None:
    assert main(["run", *argv, "-q", "--no-rerun"]) == 0


# ----------------------------------------------------------------------------------- the reader
def test_reader_decodes_forward_and_goes_back_when_asked(clip, drive):
    from vo.io import open_sequence

    seq = open_sequence(clip)
    frames = _frames(drive)
    assert seq.layout == "video" and len(seq) == 20 and seq.image_size == (310, 94)
    assert seq.meta["intrinsics_source"] == "clip.txt"
    for i in (0, 1, 5, 19, 3):  # forward with skips, then back (reopens and decodes forward)
        np.testing.assert_array_equal(seq.load_image(i), frames[i])  # FFV1 is lossless
    assert seq.reader._cached[0] == 3  # one decoded frame kept, nothing else


def test_timestamps_are_the_containers_and_fill_in_as_frames_are_decoded(clip):
    from vo.runner import slice_sequence
    from vo.io import open_sequence

    seq = open_sequence(clip)
    seq.reader.times[:] = -1.0  # forget the index / fps estimates: what follows comes from the decoder
    part = slice_sequence(seq, 2, 3, stride=4)  # frames 2, 6, 10
    for i in range(len(part)):
        part.load_image(i)
    np.testing.assert_allclose(part.timestamps, np.array([2, 6, 10]) / FPS, atol=1e-3)


def test_a_video_with_no_decodable_frame_is_one_error(tmp_path):
    from vo.io import open_sequence

    wr = cv2.VideoWriter(str(tmp_path / "none.avi"), cv2.CAP_OPENCV_MJPEG, cv2.VideoWriter_fourcc(*"MJPG"), FPS,
                         (64, 48), True)
    wr.release()  # a container without a single frame
    with pytest.raises(DatasetError, match=r"none\.avi: (no decodable video frame|cannot open the video)"):
        open_sequence(tmp_path / "none.avi", intrinsics="50,50,32,24")


# -------------------------------------------------------------------------------------- vo run
def test_a_video_runs_end_to_end_and_gives_the_png_folders_trajectory(clip, drive, tmp_path, capsys):
    frames = _frames(drive)
    png = _png_folder(tmp_path / "png", frames, lambda i: f"{i:06d}.png", _intrinsics(drive))
    assert main(["run", str(clip), "--out", str(tmp_path / "v"), "--no-rerun"]) == 0
    out = capsys.readouterr().out
    assert "clip.avi frame 0 .. clip.avi frame 19 (20 frames)" in out  # the summary names what was read
    _run([str(png), "--out", str(tmp_path / "p")])
    est_v = np.loadtxt(tmp_path / "v" / "trajectory_kitti.txt")
    assert est_v.shape == (20, 12)
    np.testing.assert_array_equal(est_v, np.loadtxt(tmp_path / "p" / "trajectory_kitti.txt"))
    assert np.linalg.norm(est_v[-1, [3, 7, 11]]) > 0.5  # it moved: not a trivially equal pair of failures
    tum = np.loadtxt(tmp_path / "v" / "trajectory_tum.txt")
    np.testing.assert_allclose(tum[:, 0], np.arange(20) / FPS, atol=1e-3)  # the container's timestamps
    m = json.loads((tmp_path / "v" / "metrics.json").read_text())
    assert m["layout"] == "video" and m["input"]["first"] == "clip.avi frame 0" and m["input"]["count"] == 20


def test_an_mjpg_video_runs_with_intrinsics_given(drive, tmp_path):
    clip = _write_video(tmp_path / "cam.avi", _frames(drive), "MJPG")
    _run([str(clip), "--out", str(tmp_path / "o"), "--intrinsics", _intrinsics(drive), "--start", "2",
          "--max-frames", "15"])
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert m["frames"] == 15 and m["counts"]["failed"] == 0
    assert (m["input"]["first"], m["input"]["last"]) == ("cam.avi frame 2", "cam.avi frame 16")


def test_stride_on_a_video_takes_every_nth_frame(clip, tmp_path):
    _run([str(clip), "--out", str(tmp_path / "o"), "--stride", "3", "--start", "1", "--max-frames", "5"])
    tum = np.loadtxt(tmp_path / "o" / "trajectory_tum.txt")
    np.testing.assert_allclose(tum[:, 0], np.array([1, 4, 7, 10, 13]) / FPS, atol=1e-3)
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert m["config"]["stride"] == 3 and m["input"]["last"] == "clip.avi frame 13"


def test_stride_subsamples_images_ground_truth_and_timestamps_alike(drive, tmp_path):
    """--stride 2 on a sequence with ground truth == the run on a copy holding every second frame."""
    sub = tmp_path / "every2"
    (sub / "image_0").mkdir(parents=True)
    keep = list(range(20, 40, 2))
    for k, i in enumerate(keep):
        shutil.copy(drive / "image_0" / f"{i:06d}.png", sub / "image_0" / f"{k:06d}.png")
    for name in ("poses.txt", "times.txt"):
        lines = (drive / name).read_text().splitlines()
        (sub / name).write_text("".join(lines[i] + "\n" for i in keep))
    shutil.copy(drive / "calib.txt", sub / "calib.txt")
    _run([str(drive), "--out", str(tmp_path / "s"), "--start", "20", "--stride", "2", "--scale", "gt"])
    _run([str(sub), "--out", str(tmp_path / "c"), "--scale", "gt"])
    a, b = (json.loads((tmp_path / d / "metrics.json").read_text()) for d in ("s", "c"))
    assert a["frames"] == b["frames"] == 10
    np.testing.assert_array_equal(np.loadtxt(tmp_path / "s" / "trajectory_tum.txt"),
                                  np.loadtxt(tmp_path / "c" / "trajectory_tum.txt"))
    assert a["evaluation"]["ate"]["rmse"] == b["evaluation"]["ate"]["rmse"]


def test_a_bad_stride_is_exit_2(clip, tmp_path, capsys):
    assert "--stride" in _bad(capsys, ["run", str(clip), "--out", str(tmp_path / "o"), "-q", "--stride", "0"])


def test_a_truncated_video_keeps_the_frames_decoded_and_is_exit_2(clip, tmp_path, capsys):
    cut = tmp_path / "cut.avi"
    data = clip.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    shutil.copy(clip.with_suffix(".txt"), tmp_path / "cut.txt")
    line = _bad(capsys, ["run", str(cut), "--out", str(tmp_path / "o"), "-q", "--no-rerun"])
    assert "cut.avi" in line and "truncated" in line
    done = np.loadtxt(tmp_path / "o" / "trajectory_kitti.txt")
    assert 5 <= len(done) < 20
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert m["frames"] == len(done) and "truncated" in m["input_ended"] and m["counts"]["failed"] == 0


def test_the_first_frames_of_a_truncated_video_run_normally(clip, tmp_path):
    cut = tmp_path / "cut.avi"
    data = clip.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    _run([str(cut), "--out", str(tmp_path / "o"), "--intrinsics", "200,200,155,47", "--max-frames", "4"])
    assert np.loadtxt(tmp_path / "o" / "trajectory_kitti.txt").shape == (4, 12)


@pytest.mark.parametrize("content", [b"", b"not a video at all\n" * 50])
def test_an_empty_or_garbage_video_file_is_exit_2(tmp_path, capsys, content):
    (tmp_path / "bad.mp4").write_bytes(content)
    line = _bad(capsys, ["run", str(tmp_path / "bad.mp4"), "--out", str(tmp_path / "o"), "-q",
                         "--intrinsics", "50,50,32,24"])
    assert "bad.mp4" in line


def test_a_video_without_calibration_says_pass_intrinsics(drive, tmp_path, capsys):
    clip = _write_video(tmp_path / "raw.avi", _frames(drive, n=3), "MJPG")
    line = _bad(capsys, ["run", str(clip), "--out", str(tmp_path / "o"), "-q"])
    assert "raw.avi: calibration missing" in line and "raw.txt" in line and "pass --intrinsics" in line


def test_a_folder_holding_only_a_video_points_at_the_file(drive, tmp_path, capsys):
    (tmp_path / "d").mkdir()
    _write_video(tmp_path / "d" / "raw.avi", _frames(drive, n=3), "MJPG")
    line = _bad(capsys, ["run", str(tmp_path / "d"), "--out", str(tmp_path / "o"), "-q"])
    assert "raw.avi" in line and "give the video file" in line


def test_a_damaged_video_is_one_line_on_stderr_from_a_real_process(clip, tmp_path):
    """FFmpeg's and OpenCV's own log lines must not reach the terminal either (they bypass sys.stderr)."""
    cut = tmp_path / "cut.avi"
    data = clip.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    (tmp_path / "junk.mp4").write_bytes(b"junk" * 100)
    for path in (cut, tmp_path / "junk.mp4"):
        r = subprocess.run([sys.executable, "-m", "vo", "run", str(path), "--out", str(tmp_path / "o"), "-q",
                            "--no-rerun", "--intrinsics", "200,200,155,47"], cwd=ROOT, capture_output=True,
                           text=True, timeout=120)
        assert r.returncode == 2, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1 and r.stderr.startswith("error: "), r.stderr


# ------------------------------------------------------------------------------ natural order
def test_frame0_to_frame20_gives_the_trajectory_of_the_same_images_named_000000(drive, tmp_path, capsys):
    frames = _frames(drive, first=19, n=21)
    a = _png_folder(tmp_path / "ffmpeg", frames, lambda i: f"frame{i}.png", _intrinsics(drive))
    b = _png_folder(tmp_path / "kitti", frames, lambda i: f"{i:06d}.png", _intrinsics(drive))
    assert main(["run", str(a), "--out", str(tmp_path / "a"), "--no-rerun"]) == 0
    assert "frame0.png .. frame20.png (21 frames)" in capsys.readouterr().out
    _run([str(b), "--out", str(tmp_path / "b")])
    ta, tb = (np.loadtxt(tmp_path / d / "trajectory_kitti.txt") for d in ("a", "b"))
    np.testing.assert_array_equal(ta, tb)
    m = json.loads((tmp_path / "a" / "metrics.json").read_text())
    assert (m["input"]["first"], m["input"]["last"], m["input"]["count"]) == ("frame0.png", "frame20.png", 21)
    # a wrong order fails many frames; here the tiny 310x94 drive loses its map once (frame 18, reported
    # failed and moved at constant velocity), in both namings alike
    assert m["counts"]["failed"] <= 1


def test_a_mixed_folder_prints_the_order_warning(drive, tmp_path, capsys):
    root = _png_folder(tmp_path / "mix", _frames(drive, n=4), lambda i: f"frame{i}.png", _intrinsics(drive))
    shutil.copy(root / "frame3.png", root / "extra_1.png")
    assert main(["run", str(root), "--out", str(tmp_path / "o"), "-q", "--no-rerun"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("warning: mix: image names follow 2 patterns")
    assert "first extra_1.png, last frame3.png" in err[0]
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert m["input"]["warnings"] == [err[0][len("warning: "):]]

