"""TUM RGB-D layout: ``rgb.txt`` + ``rgb/``, ``groundtruth.txt``, optional ``depth.txt`` + ``depth/``.

Ground truth (``timestamp tx ty tz qx qy qz qw``, '#' comments) and depth are associated with the
images by nearest timestamp within 0.02 s (one-to-one, as TUM's associate.py); images without a
ground-truth pose get a NaN pose. Intrinsics: ``intrinsics=`` override, else ``intrinsics.txt`` or
``camera.yaml`` in the folder, else TUM's published fr1/fr2/fr3 calibration (with distortion)
chosen from the folder name (e.g. ``rgbd_dataset_freiburg1_xyz``).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from vo.errors import DatasetError
from vo.io.base import Sequence
from vo.io.calib import parse_intrinsics, read_intrinsics_txt, read_yaml_calib, tum_intrinsics_for
from vo.io.folder import probe_image
from vo.io.kitti import associate_depth, read_tum_style_list

MAX_DT = 0.02


def tum_calibration(root: Path, intrinsics, meta: dict):
    if intrinsics is not None:
        meta["intrinsics_source"] = "override"
        return parse_intrinsics(intrinsics)
    if (root / "intrinsics.txt").is_file():
        meta["intrinsics_source"] = "intrinsics.txt"
        return read_intrinsics_txt(root / "intrinsics.txt")
    for name in ("camera.yaml", "camera.yml"):
        if (root / name).is_file():
            meta["intrinsics_source"] = name
            K, dist, _ = read_yaml_calib(root / name)
            return K, dist
    found = tum_intrinsics_for(root.resolve().name)
    if found is not None:
        K, dist, which = found
        meta["intrinsics_source"] = f"TUM published calibration ({which}, from the folder name)"
        return K, dist
    raise DatasetError(f"{root}: calibration missing: no intrinsics.txt or camera.yaml, and the folder name "
                       f"does not say freiburg1/2/3 (fr1/fr2/fr3); pass --intrinsics")


def open_tum(root: Path, intrinsics=None) -> Sequence:
    """A TUM RGB-D sequence folder (see the module docstring)."""
    from vo.trajectory import associate, read_tum

    root = Path(root)
    meta: dict = {}
    rgb_list = root / "rgb.txt"
    ts, names = read_tum_style_list(rgb_list)
    order = np.argsort(ts, kind="stable")
    ts = ts[order]
    names = [names[i] for i in order]
    images = [root / n for n in names]
    for p in images:
        if not p.is_file():
            raise DatasetError(f"{p}: image listed in rgb.txt does not exist")
    K, dist = tum_calibration(root, intrinsics, meta)
    size = probe_image(images[0])
    gt = None
    gpath = root / "groundtruth.txt"
    if gpath.is_file():
        traj = read_tum(gpath)
        ia, ib = associate(ts, traj.timestamps, MAX_DT)
        if ia.size == 0:
            raise DatasetError(f"{gpath}: no ground-truth timestamp within {MAX_DT} s of any image in rgb.txt "
                               f"(images {ts[0]:.3f}..{ts[-1]:.3f} s, ground truth "
                               f"{traj.timestamps.min():.3f}..{traj.timestamps.max():.3f} s)")
        gt = np.full((len(ts), 4, 4), np.nan)
        gt[ia] = traj.poses[ib]
        meta["gt_associated"] = int(ia.size)
        if ia.size < len(ts):
            meta.setdefault("warnings", []).append(
                f"{len(ts) - ia.size} of {len(ts)} images have no ground truth within {MAX_DT} s (NaN poses)")
    depth_paths = associate_depth(root, ts, MAX_DT) if (root / "depth.txt").is_file() else None
    return Sequence(name=root.resolve().name, root=root, layout="tum", image_paths=images, K=K, timestamps=ts,
                    image_size=size, dist=dist, gt_poses=gt, depth_paths=depth_paths, depth_factor=5000.0,
                    meta=meta)
