"""KITTI odometry layout (also what ``vo synth`` writes).

``image_0/`` (grayscale left; else ``image_2/``, colour left, loaded as grayscale), ``calib.txt``
(``P0: ...`` lines or the prefix-less variant: one line of 12 numbers per camera), ``times.txt``,
ground truth from ``poses.txt`` in the folder or ``../../poses/NN.txt`` when the folder is
``sequences/NN``. KITTI's poses are those of camera 0; for ``image_2`` they are moved to camera 2
with the rectified baseline in P2 (T_world_cam2 = T_world_cam0 @ [I | -K^-1 P2[:, 3]]).
Synthetic sequences add ``synthetic.json`` and optional TUM-style ``depth.txt`` + ``depth/``.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from vo.errors import DatasetError
from vo.io.base import Sequence
from vo.io.calib import parse_intrinsics, read_kitti_calib
from vo.io.folder import DEFAULT_RATE_HZ, list_images, probe_image, read_gt_kitti, read_times

IMAGE_DIRS = ("image_0", "image_2")


def image_dir(root: Path) -> Path | None:
    for name in IMAGE_DIRS:
        if (root / name).is_dir():
            return root / name
    return None


def gt_path(root: Path) -> Path | None:
    """poses.txt in the folder, else ../../poses/NN.txt for a folder sequences/NN."""
    if (root / "poses.txt").is_file():
        return root / "poses.txt"
    if root.parent.name == "sequences":
        p = root.parent.parent / "poses" / f"{root.name}.txt"
        if p.is_file():
            return p
    return None


def read_tum_style_list(path: Path) -> tuple[np.ndarray, list[str]]:
    """(timestamps, relative file names) from a TUM list file (``timestamp filename``; '#' comments)."""
    stamps, names = [], []
    try:
        lines = path.read_text(encoding="utf-8-sig").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise DatasetError(f"{path}: cannot read ({exc})") from None
    for lineno, line in enumerate(lines, start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        parts = s.split()
        if len(parts) < 2:
            raise DatasetError(f"{path}:{lineno}: expected 'timestamp filename', got {s[:80]!r}")
        try:
            t = float(parts[0])
        except ValueError:
            raise DatasetError(f"{path}:{lineno}: not a timestamp: {parts[0][:40]!r}") from None
        if not np.isfinite(t):
            raise DatasetError(f"{path}:{lineno}: timestamp is not finite")
        stamps.append(t)
        names.append(parts[1])
    if not stamps:
        raise DatasetError(f"{path}: no entries")
    return np.asarray(stamps, dtype=np.float64), names


def associate_depth(root: Path, timestamps: np.ndarray, max_dt: float = 0.02) -> list[Path | None]:
    """Depth image per frame from ``depth.txt`` (nearest stamp within ``max_dt``; None where none)."""
    from vo.trajectory import associate

    path = root / "depth.txt"
    d_ts, d_names = read_tum_style_list(path)
    ia, ib = associate(timestamps, d_ts, max_dt)
    if ia.size == 0:
        raise DatasetError(f"{path}: no depth timestamp within {max_dt} s of any image "
                           f"(images {timestamps[0]:.3f}..{timestamps[-1]:.3f} s, "
                           f"depth {d_ts.min():.3f}..{d_ts.max():.3f} s)")
    out: list[Path | None] = [None] * len(timestamps)
    for i, j in zip(ia, ib):
        p = root / d_names[j]
        if not p.is_file():
            raise DatasetError(f"{p}: depth image listed in {path.name} does not exist")
        out[int(i)] = p
    return out


def open_kitti(root: Path, intrinsics=None) -> Sequence:
    """A KITTI odometry sequence folder (see the module docstring)."""
    root = Path(root)
    meta: dict = {}
    imdir = image_dir(root)
    if imdir is None:
        raise DatasetError(f"{root}: no image_0/ or image_2/ folder (KITTI layout)")
    camera = int(imdir.name[-1])
    images = list_images(imdir)
    if not images:
        raise DatasetError(f"{imdir}: no images in the folder")
    n = len(images)
    synth = root / "synthetic.json"
    depth_factor = 5000.0
    if synth.is_file():
        try:
            info = json.loads(synth.read_text())
        except (OSError, ValueError) as exc:
            raise DatasetError(f"{synth}: cannot read synthetic sequence description ({exc})") from None
        if not info.get("complete", False):
            raise DatasetError(f"{synth}: the synthetic sequence was not completely written (re-render it)")
        meta["synthetic"] = info
        depth_factor = float(info.get("depth_factor", depth_factor))
    P = None
    if intrinsics is not None:
        K, dist = parse_intrinsics(intrinsics)
        meta["intrinsics_source"] = "override"
    else:
        calib = root / "calib.txt"
        if not calib.is_file():
            raise DatasetError(f"{calib}: calibration missing (KITTI calib.txt with 'P{camera}: ...' lines), "
                               "or pass --intrinsics")
        K, P = read_kitti_calib(calib, camera)
        dist = None
        meta["intrinsics_source"] = "calib.txt"
    size = probe_image(images[0])
    times = root / "times.txt"
    if times.is_file():
        ts = read_times(times, n)
    else:
        ts = np.arange(n, dtype=np.float64) / DEFAULT_RATE_HZ
        meta["timestamps"] = f"no times.txt: frame index / {DEFAULT_RATE_HZ:g} Hz"
    gt = None
    gpath = gt_path(root)
    if gpath is not None:
        gt = read_gt_kitti(gpath, n, ts, meta)
        meta["gt_source"] = str(gpath)
        if camera != 0:
            if P is None:
                meta.setdefault("warnings", []).append(
                    f"ground truth is camera 0's; no P{camera} to move it to camera {camera}")
            else:
                offset = np.linalg.solve(P[:, :3], P[:, 3])  # X_cam = X_cam0 + offset
                T = np.eye(4)
                T[:3, 3] = -offset
                gt = gt @ T
                meta["gt_camera_offset"] = (-offset).tolist()
    depth_paths = None
    if (root / "depth.txt").is_file():
        depth_paths = associate_depth(root, ts)
    if root.parent.name == "sequences":
        name = f"kitti-{root.name}"
    else:
        name = root.name
    return Sequence(name=name, root=root, layout="kitti", image_paths=images, K=K, timestamps=ts,
                    image_size=size, dist=dist, gt_poses=gt, depth_paths=depth_paths, depth_factor=depth_factor,
                    meta=meta)
