"""Plain folder of images + calibration (calib.txt with P0 or a 3x3 K, intrinsics.txt), and overrides."""
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from vo.errors import DatasetError
from vo.io import detect_layout, open_sequence
from vo.io.calib import parse_intrinsics

FIX = Path(__file__).parent / "fixtures" / "io" / "folder"


def _folder(root: Path, n=4, names=None):
    root.mkdir(parents=True)
    rng = np.random.default_rng(3)
    for name in names or [f"frame_{i:03d}.jpg" for i in range(n)]:
        cv2.imwrite(str(root / name), rng.integers(0, 255, (30, 40), dtype=np.uint8))
    return root


def test_images_with_intrinsics_txt_and_distortion(tmp_path):
    root = _folder(tmp_path / "walk")
    shutil.copy(FIX / "intrinsics.txt", root / "intrinsics.txt")
    assert detect_layout(root) == "folder"
    seq = open_sequence(root)
    assert seq.layout == "folder" and len(seq) == 4 and seq.image_size == (40, 30)
    assert [p.name for p in seq.image_paths] == [f"frame_{i:03d}.jpg" for i in range(4)]
    np.testing.assert_allclose(seq.K, [[517.3, 0, 318.6], [0, 516.5, 255.3], [0, 0, 1]])
    np.testing.assert_allclose(seq.dist, [0.2624, -0.9531, -0.0054, 0.0026, 1.1633])
    np.testing.assert_allclose(seq.timestamps, [0.0, 0.1, 0.2, 0.3])  # index / 10 when none given
    assert seq.gt_poses is None


def test_calib_txt_with_a_3x3_K(tmp_path):
    root = _folder(tmp_path / "walk")
    shutil.copy(FIX / "calib_K.txt", root / "calib.txt")
    seq = open_sequence(root)
    np.testing.assert_allclose(seq.K, [[500, 0, 20], [0, 510, 15], [0, 0, 1]])
    assert seq.dist is None


def test_calib_txt_with_a_kitti_P0_line_and_given_timestamps(tmp_path):
    root = _folder(tmp_path / "walk")
    (root / "calib.txt").write_text("P0: 700 0 20 0 0 700 15 0 0 0 1 0\n")
    (root / "times.txt").write_text("0.0\n0.05\n0.1\n0.15\n")
    seq = open_sequence(root)
    assert seq.K[0, 0] == 700 and seq.K[1, 2] == 15
    np.testing.assert_allclose(seq.timestamps, [0, 0.05, 0.1, 0.15])


def test_numeric_file_names_sort_by_number(tmp_path):
    root = _folder(tmp_path / "walk", names=["10.png", "9.png", "100.png", "1.png"])
    shutil.copy(FIX / "calib_K.txt", root / "calib.txt")
    assert [p.name for p in open_sequence(root).image_paths] == ["1.png", "9.png", "10.png", "100.png"]


def test_folder_without_calibration_is_rejected_unless_intrinsics_are_given(tmp_path):
    root = _folder(tmp_path / "walk")
    with pytest.raises(DatasetError, match=r"walk: calibration missing: expected calib\.txt"):
        open_sequence(root)
    seq = open_sequence(root, intrinsics=np.array([[400.0, 0, 20], [0, 400, 15], [0, 0, 1]]))
    assert seq.K[0, 0] == 400


@pytest.mark.parametrize("value,fx,dist", [
    ("500,501,20,15", 500, None),
    ("500 501 20 15 0.1 0.01 0 0 0.001", 500, [0.1, 0.01, 0, 0, 0.001]),
    ([450, 451, 20, 15], 450, None),
    ({"K": [[300, 0, 20], [0, 300, 15], [0, 0, 1]], "dist": [0.1, 0, 0, 0]}, 300, [0.1, 0, 0, 0]),
    ("300 0 20 0 300 15 0 0 1", 300, None),
])
def test_intrinsics_override_forms(value, fx, dist):
    K, d = parse_intrinsics(value)
    assert K[0, 0] == fx
    assert (d is None) if dist is None else np.allclose(d, dist)


def test_intrinsics_override_from_a_file(tmp_path):
    K, d = parse_intrinsics(FIX / "intrinsics.txt")
    assert K[0, 0] == 517.3 and len(d) == 5


@pytest.mark.parametrize("value,message", [
    ("500,501,20", "expected 'fx fy cx cy"),
    ("fx=500", "neither a calibration file nor"),
    ([500, 500, 20, 15, 0.1], "expected 4 or 5 distortion coefficients"),
    ([[1, 2], [3, 4]], "expected a 3x3 K or 4..9 numbers"),
    ([-500, 500, 20, 15], "focal lengths must be positive"),
])
def test_bad_intrinsics_override_is_rejected(value, message):
    with pytest.raises(DatasetError, match=message):
        parse_intrinsics(value)


def test_natural_order_compares_digit_runs_as_numbers():
    from vo.io.folder import natural_key

    names = [f"frame{i}.png" for i in range(21)]
    assert sorted(reversed(names), key=natural_key) == names  # frame2 < frame10 (plain sort: frame10 < frame2)
    assert sorted(["img_0010.png", "img_0009.png", "img_0100.png"], key=natural_key) == \
        ["img_0009.png", "img_0010.png", "img_0100.png"]


def test_natural_order_is_total_and_stable_for_mixed_names():
    from vo.io.folder import natural_key

    names = ["b.png", "10.png", "a2.png", "a10.png", "img_9.png", "img_09.png", "Img_10.png", "2.png", "a.png"]
    once = sorted(names, key=natural_key)
    assert once == ["2.png", "10.png", "a.png", "a2.png", "a10.png", "b.png", "img_09.png", "img_9.png", "Img_10.png"]
    assert sorted(reversed(names), key=natural_key) == once  # no ties left to the input order


def test_a_folder_of_ffmpeg_numbered_frames_is_read_in_frame_order(tmp_path):
    root = _folder(tmp_path / "clip", names=[f"frame{i}.png" for i in range(21)])
    shutil.copy(FIX / "calib_K.txt", root / "calib.txt")
    seq = open_sequence(root)
    assert [p.name for p in seq.image_paths] == [f"frame{i}.png" for i in range(21)]
    assert "warnings" not in seq.meta  # one pattern: nothing to warn about


def test_a_folder_mixing_name_patterns_warns_which_order_was_used(tmp_path):
    root = _folder(tmp_path / "mix", names=["frame1.png", "frame2.png", "frame10.png", "img_0001.png"])
    shutil.copy(FIX / "calib_K.txt", root / "calib.txt")
    seq = open_sequence(root)
    assert [p.name for p in seq.image_paths] == ["frame1.png", "frame2.png", "frame10.png", "img_0001.png"]
    (warning,) = seq.meta["warnings"]
    assert "2 patterns" in warning and "frame#.png x3" in warning and "img_#.png x1" in warning
    assert "natural order" in warning and "first frame1.png, last img_0001.png" in warning
