"""A plain folder of images + a calibration file; also the image/timestamp helpers other readers share.

Calibration: ``calib.txt`` (KITTI ``P0:`` line, 12 numbers, or a 3x3 K [+ a line of distortion
coefficients]), ``intrinsics.txt`` (``fx fy cx cy [k1 k2 p1 p2 [k3]]``) or ``camera.yaml``, unless
``intrinsics=`` is given. Timestamps: ``times.txt`` (one per image, seconds) or index / 10.
Optional ground truth: ``poses.txt`` (KITTI format, one per image). Images are taken in natural
order of their names (``frame2`` before ``frame10``); a folder whose names mix several patterns gets
a warning (``meta["warnings"]``) saying which order was used.
"""
from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from vo.errors import DatasetError
from vo.io.base import Sequence
from vo.io.calib import parse_intrinsics, read_calib_any, read_intrinsics_txt, read_yaml_calib

IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm")
DEFAULT_RATE_HZ = 10.0


def natural_key(name: str) -> tuple:
    """Sort key of a file name in natural order: digit runs compare as numbers (frame2 < frame10,
    img_0009 < img_0010), text case-insensitively; ties (img_9 / img_09, Frame1 / frame1) by the name itself.

    Text always sits at the even positions of the key and numbers at the odd ones, so any two names
    compare (never a number against a text) and the order is total and stable for mixed names.
    """
    stem, ext = os.path.splitext(name)  # the stem first: a.png before a2.png
    parts = re.split(r"([0-9]+)", stem)
    return tuple(int(x) if k % 2 else x.casefold() for k, x in enumerate(parts)), ext.casefold(), name


def list_images(folder: Path) -> list[Path]:
    """Image files directly in ``folder`` in natural order of their names (see :func:`natural_key`)."""
    files = [p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_EXTENSIONS]
    return sorted(files, key=lambda p: natural_key(p.name))


def name_patterns(names: list[str]) -> dict[str, int]:
    """How many names follow each pattern (digit runs as ``#``: ``frame#.png``; names without a digit
    count as one pattern), most common first."""
    counts: dict[str, int] = {}
    for name in names:
        pat = re.sub(r"[0-9]+", "#", name) if re.search(r"[0-9]", name) else "(names without a number)"
        counts[pat] = counts.get(pat, 0) + 1
    return dict(sorted(counts.items(), key=lambda kv: (-kv[1], kv[0])))


def order_warning(where: str, files: list[Path]) -> str | None:
    """A warning line when the names mix several patterns, saying which order was used; else None."""
    pats = name_patterns([p.name for p in files])
    if len(pats) < 2:
        return None
    shown = ", ".join(f"{pat} x{c}" for pat, c in list(pats.items())[:4]) + (", ..." if len(pats) > 4 else "")
    return (f"{where}: image names follow {len(pats)} patterns ({shown}); the frames are read in natural "
            f"order (digit runs compared as numbers, then text): first {files[0].name}, last {files[-1].name}")


def probe_image(path: Path) -> tuple[int, int]:
    """(width, height) of an image; DatasetError naming it when it cannot be decoded."""
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise DatasetError(f"{path}: cannot read image (missing, truncated or not an image)")
    return int(img.shape[1]), int(img.shape[0])


def read_times(path: Path, count: int) -> np.ndarray:
    """``count`` timestamps (seconds) from a times.txt (one number per line; '#' comments)."""
    vals = []
    try:
        lines = path.read_text(encoding="utf-8-sig").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise DatasetError(f"{path}: cannot read timestamps ({exc})") from None
    for lineno, line in enumerate(lines, start=1):
        s = line.split("#", 1)[0].strip()
        if not s:
            continue
        parts = s.split()
        try:
            vals.append(float(parts[0]))
        except ValueError:
            raise DatasetError(f"{path}:{lineno}: not a timestamp: {s[:80]!r}") from None
    t = np.asarray(vals, dtype=np.float64)
    if t.size < count:
        raise DatasetError(f"{path}: {t.size} timestamps for {count} images (need one per image)")
    t = t[:count]
    if not np.all(np.isfinite(t)):
        raise DatasetError(f"{path}: timestamps contain NaN or inf")
    if t.size > 1 and np.any(np.diff(t) <= 0):
        bad = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
        raise DatasetError(f"{path}: timestamps must increase (entry {bad + 1} is not after entry {bad})")
    return t


def read_gt_kitti(path: Path, count: int, timestamps: np.ndarray, meta: dict) -> np.ndarray:
    """(count, 4, 4) T_world_cam from a KITTI pose file with at least ``count`` lines."""
    from vo.trajectory import read_kitti

    traj = read_kitti(path)
    if len(traj) < count:
        raise DatasetError(f"{path}: ground truth has {len(traj)} poses but there are {count} images")
    if len(traj) > count:
        meta.setdefault("warnings", []).append(f"{path.name}: {len(traj)} poses for {count} images; "
                                               f"using the first {count}")
    return traj.poses[:count].copy()


CALIBRATION_FILES = ("calib.txt", "intrinsics.txt", "camera.yaml", "camera.yml", "sensor.yaml", "calib.yaml")


def find_calibration(root: Path, intrinsics, meta: dict, *, first: tuple[str, ...] = (),
                     where: str | None = None) -> tuple[np.ndarray, np.ndarray | None]:
    """(K, dist) from the override or a calibration file in ``root``; DatasetError if none.

    ``first``: file names tried before :data:`CALIBRATION_FILES` (a video's ``<stem>.txt``); ``where``:
    what the error names instead of the folder (e.g. the video file).
    """
    from vo.io.calib import read_calibration_file

    if intrinsics is not None:
        meta["intrinsics_source"] = "override"
        return parse_intrinsics(intrinsics)
    for name in first:
        p = root / name
        if p.is_file():
            meta["intrinsics_source"] = name
            return read_calibration_file(p)
    for name in CALIBRATION_FILES:
        p = root / name
        if not p.is_file():
            continue
        meta["intrinsics_source"] = name
        if name == "calib.txt":
            return read_calib_any(p)
        if name == "intrinsics.txt":
            return read_intrinsics_txt(p)
        K, dist, _ = read_yaml_calib(p)
        return K, dist
    expected = "".join(f"{n}, " for n in first)
    place = "in the folder" if where is None else "beside it"
    raise DatasetError(f"{where or root}: calibration missing: expected {expected}calib.txt (P0: ... or a 3x3 K), "
                       f"intrinsics.txt (fx fy cx cy [k1 k2 p1 p2 [k3]]) or camera.yaml {place}, "
                       f"or pass --intrinsics fx,fy,cx,cy")


def open_folder(root: Path, intrinsics=None) -> Sequence:
    """A plain folder of images (in natural order of their names) + calibration; see the module docstring."""
    root = Path(root)
    images = list_images(root)
    if not images:
        raise DatasetError(f"{root}: no images in the folder (looked for {', '.join(IMAGE_EXTENSIONS)})")
    meta: dict = {"order": "natural (digit runs compared as numbers)"}
    warning = order_warning(root.name, images)
    if warning:
        meta["warnings"] = [warning]
    K, dist = find_calibration(root, intrinsics, meta)
    size = probe_image(images[0])
    n = len(images)
    times = root / "times.txt"
    if times.is_file():
        ts = read_times(times, n)
    else:
        ts = np.arange(n, dtype=np.float64) / DEFAULT_RATE_HZ
        meta["timestamps"] = f"none given: frame index / {DEFAULT_RATE_HZ:g} Hz"
    gt = None
    if (root / "poses.txt").is_file():
        gt = read_gt_kitti(root / "poses.txt", n, ts, meta)
    return Sequence(name=root.name, root=root, layout="folder", image_paths=images, K=K, timestamps=ts,
                    image_size=size, dist=dist, gt_poses=gt, meta=meta)
