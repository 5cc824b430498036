"""EuRoC MAV layout (ASL format): ``mav0/cam0/data.csv`` + ``data/``, ``mav0/cam0/sensor.yaml``.

Image stamps are nanoseconds (converted to seconds). ``sensor.yaml`` gives the pinhole intrinsics,
radial-tangential distortion and ``T_BS`` (camera -> body). Ground truth
``mav0/state_groundtruth_estimate0/data.csv`` is the BODY pose (quaternion w first); it is moved to
the camera as T_world_cam = T_world_body @ T_BS and associated by nearest stamp within 0.02 s.
The folder given may be the sequence folder (holding ``mav0/``) or ``mav0/`` itself.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from vo.errors import DatasetError
from vo.io.base import Sequence
from vo.io.calib import parse_intrinsics, read_yaml_calib
from vo.io.folder import probe_image

MAX_DT = 0.02


def mav_root(root: Path) -> Path | None:
    if (root / "mav0" / "cam0").is_dir():
        return root / "mav0"
    if root.name == "mav0" and (root / "cam0").is_dir():
        return root
    return None


def read_cam_csv(path: Path) -> tuple[np.ndarray, list[str]]:
    """(stamps in ns as int64, file names) from a EuRoC camera data.csv (``#timestamp [ns],filename``)."""
    stamps, names = [], []
    try:
        lines = path.read_text(encoding="utf-8-sig").splitlines()
    except FileNotFoundError:
        raise DatasetError(f"{path}: camera list does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DatasetError(f"{path}: cannot read ({exc})") from None
    for lineno, line in enumerate(lines, start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        parts = [p.strip() for p in s.split(",")]
        if len(parts) < 2 or not parts[1]:
            raise DatasetError(f"{path}:{lineno}: expected 'timestamp [ns],filename', got {s[:80]!r}")
        try:
            stamps.append(int(parts[0]))
        except ValueError:
            raise DatasetError(f"{path}:{lineno}: not an integer nanosecond timestamp: {parts[0][:40]!r}") from None
        names.append(parts[1])
    if not stamps:
        raise DatasetError(f"{path}: no images listed")
    return np.asarray(stamps, dtype=np.int64), names


def ns_to_s(ns: np.ndarray) -> np.ndarray:
    ns = np.asarray(ns, dtype=np.int64)
    return (ns // 1_000_000_000).astype(np.float64) + (ns % 1_000_000_000).astype(np.float64) * 1e-9


def open_euroc(root: Path, intrinsics=None, camera: str = "cam0") -> Sequence:
    """A EuRoC MAV sequence (see the module docstring)."""
    from vo.trajectory import associate, read_euroc_csv

    root = Path(root)
    mav = mav_root(root)
    if mav is None:
        raise DatasetError(f"{root}: no mav0/cam0/ folder (EuRoC layout)")
    cam = mav / camera
    meta: dict = {}
    ns, names = read_cam_csv(cam / "data.csv")
    order = np.argsort(ns, kind="stable")
    ns = ns[order]
    names = [names[i] for i in order]
    images = [cam / "data" / n for n in names]
    for p in images:
        if not p.is_file():
            raise DatasetError(f"{p}: image listed in {cam / 'data.csv'} does not exist")
    sensor = cam / "sensor.yaml"
    T_BS = None
    if sensor.is_file():
        K, dist, info = read_yaml_calib(sensor)
        T_BS = info.get("T_BS")
        meta["intrinsics_source"] = str(sensor)
        if "resolution" in info:
            meta["resolution"] = info["resolution"]
    elif intrinsics is None:
        raise DatasetError(f"{sensor}: calibration missing (EuRoC sensor.yaml with intrinsics and T_BS), or pass --intrinsics")
    if intrinsics is not None:
        K, dist = parse_intrinsics(intrinsics)
        meta["intrinsics_source"] = "override"
    size = probe_image(images[0])
    if "resolution" in meta and tuple(meta["resolution"]) != size:
        raise DatasetError(f"{sensor}: resolution {meta['resolution'][0]}x{meta['resolution'][1]} does not match "
                           f"the images ({size[0]}x{size[1]}, {images[0].name})")
    ts = ns_to_s(ns)
    gt = None
    gpath = mav / "state_groundtruth_estimate0" / "data.csv"
    if gpath.is_file():
        if T_BS is None:
            raise DatasetError(f"{sensor}: T_BS missing: needed to move the body ground truth to the camera")
        traj = read_euroc_csv(gpath)
        ia, ib = associate(ts, traj.timestamps, MAX_DT)
        if ia.size == 0:
            raise DatasetError(f"{gpath}: no ground-truth timestamp within {MAX_DT} s of any image in "
                               f"{cam / 'data.csv'} (images {ts[0]:.3f}..{ts[-1]:.3f} s, ground truth "
                               f"{traj.timestamps.min():.3f}..{traj.timestamps.max():.3f} s)")
        gt = np.full((len(ts), 4, 4), np.nan)
        gt[ia] = traj.poses[ib] @ T_BS
        meta["gt_associated"] = int(ia.size)
        meta["T_BS"] = T_BS.tolist()
        if ia.size < len(ts):
            meta.setdefault("warnings", []).append(
                f"{len(ts) - ia.size} of {len(ts)} images have no ground truth within {MAX_DT} s (NaN poses)")
    name = root.resolve().name if root.name != "mav0" else root.resolve().parent.name
    return Sequence(name=name, root=root, layout="euroc", image_paths=images, K=K, timestamps=ts,
                    image_size=size, dist=dist, gt_poses=gt, meta=meta)
