"""Trajectories (timestamps + camera-to-world poses) and their file formats.

A :class:`Trajectory` holds ``timestamps`` (N,) in seconds and ``poses`` (N, 4, 4) float64
``T_world_cam`` (camera-to-world). File formats, exactly as evo and the KITTI devkit read them:

- TUM: one line per pose ``timestamp tx ty tz qx qy qz qw`` (single spaces, quaternion xyzw),
  lines starting with ``#`` are comments;
- KITTI: one line per pose, the 12 numbers of the top 3x4 rows of ``T_world_cam`` row by row,
  no timestamps, no comments;
- EuRoC csv (read only): ``timestamp[ns], p_RS_R_x, p_RS_R_y, p_RS_R_z, q_RS_w, q_RS_x, q_RS_y,
  q_RS_z, ...`` (nanoseconds, quaternion w first), ``#`` header line.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vo.errors import DatasetError
from vo.transforms import GeometryInputError, make_pose, matrix_from_quat_xyzw, quat_xyzw_from_matrix

__all__ = [
    "Trajectory", "read_tum", "write_tum", "read_kitti", "write_kitti", "read_euroc_csv",
    "read_trajectory", "TrajectoryWriter", "associate", "quat_xyzw_from_matrix",
    "matrix_from_quat_xyzw", "tum_line", "kitti_line",
]

TUM_HEADER = "# timestamp tx ty tz qx qy qz qw"


@dataclass(eq=False)
class Trajectory:
    """Timestamped camera poses: ``timestamps`` (N,) seconds, ``poses`` (N, 4, 4) ``T_world_cam``."""

    timestamps: np.ndarray
    poses: np.ndarray

    def __post_init__(self):
        try:
            ts = np.asarray(self.timestamps, dtype=np.float64)
            poses = np.asarray(self.poses, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise GeometryInputError(f"Trajectory: timestamps and poses must be numeric ({exc})") from None
        if ts.ndim != 1:
            raise GeometryInputError(f"Trajectory: timestamps must have shape (N,), got {ts.shape}")
        if poses.ndim != 3 or poses.shape[1:] != (4, 4):
            raise GeometryInputError(f"Trajectory: poses must have shape (N, 4, 4), got {poses.shape}")
        if poses.shape[0] != ts.shape[0]:
            raise GeometryInputError(f"Trajectory: {ts.shape[0]} timestamps but {poses.shape[0]} poses")
        if not np.all(np.isfinite(ts)):
            raise GeometryInputError("Trajectory: timestamps must be finite")
        if not np.all(np.isfinite(poses)):
            raise GeometryInputError("Trajectory: poses must be finite")
        self.timestamps = ts
        self.poses = poses

    def __len__(self) -> int:
        return int(self.timestamps.shape[0])

    @property
    def positions(self) -> np.ndarray:
        """Camera centres in the world frame, (N, 3)."""
        return self.poses[:, :3, 3]

    @property
    def rotations(self) -> np.ndarray:
        """Camera-to-world rotations, (N, 3, 3)."""
        return self.poses[:, :3, :3]

    def subset(self, index) -> "Trajectory":
        """The poses at ``index`` (integer array, boolean mask or slice)."""
        return Trajectory(self.timestamps[index], self.poses[index])

    def path_length(self) -> float:
        """Total length of the camera-centre polyline (same units as the positions)."""
        if len(self) < 2:
            return 0.0
        return float(np.linalg.norm(np.diff(self.positions, axis=0), axis=1).sum())

    def transformed(self, T: np.ndarray) -> "Trajectory":
        """Poses left-multiplied by a 4x4 similarity ``T`` (rotation part re-normalised by its scale)."""
        T = np.asarray(T, dtype=np.float64)
        s = np.cbrt(np.linalg.det(T[:3, :3]))
        R = T[:3, :3] / s
        poses = self.poses.copy()
        poses[:, :3, :3] = R @ self.poses[:, :3, :3]
        poses[:, :3, 3] = s * (self.poses[:, :3, 3] @ R.T) + T[:3, 3]
        return Trajectory(self.timestamps.copy(), poses)


# ----------------------------------------------------------------------------------- helpers
def _fmt(x: float) -> str:
    # shortest string that round-trips exactly; fscanf("%lf") and float() both read it
    return repr(float(x))


def tum_line(timestamp: float, T: np.ndarray) -> str:
    """One TUM line ``timestamp tx ty tz qx qy qz qw`` (no newline) for a 4x4 pose."""
    T = np.asarray(T, dtype=np.float64)
    q = quat_xyzw_from_matrix(T[:3, :3])
    vals = [timestamp, T[0, 3], T[1, 3], T[2, 3], q[0], q[1], q[2], q[3]]
    return " ".join(_fmt(v) for v in vals)


def kitti_line(T: np.ndarray) -> str:
    """One KITTI line (top 3x4 rows of a 4x4 pose, row-major, no newline)."""
    T = np.asarray(T, dtype=np.float64)
    return " ".join(_fmt(v) for v in T[:3, :4].ravel())


def _check_pose_shape(T, where: str) -> np.ndarray:
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4):
        raise GeometryInputError(f"{where}: pose must be a 4x4 matrix, got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        raise GeometryInputError(f"{where}: pose must be finite")
    return T


def _read_numeric_rows(path, ncols: int | None, min_cols: int | None, delim: str | None,
                       what: str) -> tuple[np.ndarray, list[int]]:
    """Rows of floats from a text file, skipping '#' comments and blank lines.

    Returns (values (N, C), source line numbers). Raises DatasetError naming file and line.
    """
    path = Path(path)
    try:
        with open(path, encoding="utf-8-sig") as f:
            lines = f.read().splitlines()
    except FileNotFoundError:
        raise DatasetError(f"{path}: {what} file does not exist") from None
    except IsADirectoryError:
        raise DatasetError(f"{path}: expected a {what} file, got a directory") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DatasetError(f"{path}: cannot read {what} file ({exc})") from None
    rows, numbers = [], []
    width = None
    for lineno, line in enumerate(lines, start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        parts = s.split(delim) if delim else s.replace(",", " ").split()
        parts = [p.strip() for p in parts]
        if delim and parts and parts[-1] == "":
            parts = parts[:-1]
        try:
            vals = [float(p) for p in parts]
        except ValueError:
            raise DatasetError(f"{path}:{lineno}: not a number in {what} line: {s[:80]!r}") from None
        n = len(vals)
        if ncols is not None and n != ncols:
            raise DatasetError(f"{path}:{lineno}: expected {ncols} numbers per {what} line, got {n}")
        if min_cols is not None and n < min_cols:
            raise DatasetError(f"{path}:{lineno}: expected at least {min_cols} numbers per {what} line, "
                               f"got {n}")
        if width is None:
            width = n
        elif n != width:
            raise DatasetError(f"{path}:{lineno}: {n} numbers but earlier lines have {width}")
        if not all(np.isfinite(vals)):
            raise DatasetError(f"{path}:{lineno}: non-finite value in {what} line")
        rows.append(vals)
        numbers.append(lineno)
    if not rows:
        raise DatasetError(f"{path}: no poses in {what} file")
    return np.asarray(rows, dtype=np.float64), numbers


def _poses_from_xyz_quat(path, xyz, q_xyzw, linenos, what) -> np.ndarray:
    norms = np.linalg.norm(q_xyzw, axis=1)
    bad = np.flatnonzero(norms < 1e-9)
    if bad.size:
        raise DatasetError(f"{path}:{linenos[bad[0]]}: zero quaternion in {what} line")
    return make_pose(matrix_from_quat_xyzw(q_xyzw), xyz)


# ------------------------------------------------------------------------------------- TUM
def read_tum(path) -> Trajectory:
    """Read a TUM trajectory file (``timestamp tx ty tz qx qy qz qw``; ``#`` comments)."""
    data, linenos = _read_numeric_rows(path, 8, None, None, "TUM trajectory")
    poses = _poses_from_xyz_quat(path, data[:, 1:4], data[:, 4:8], linenos, "TUM trajectory")
    return Trajectory(data[:, 0], poses)


def write_tum(path, traj: Trajectory, header: bool = True) -> None:
    """Write ``traj`` as a TUM file (evo's ``read_tum_trajectory_file`` reads it back exactly)."""
    lines = [TUM_HEADER] if header else []
    lines += [tum_line(t, T) for t, T in zip(traj.timestamps, traj.poses)]
    Path(path).write_text("\n".join(lines) + "\n")


# ----------------------------------------------------------------------------------- KITTI
def read_kitti(path, timestamps=None) -> Trajectory:
    """Read a KITTI pose file (12 numbers per line: top 3x4 rows of ``T_world_cam``).

    KITTI files have no timestamps: ``timestamps`` (N,) may be given (e.g. from ``times.txt``),
    else the frame index 0, 1, 2, ... is used.
    """
    data, linenos = _read_numeric_rows(path, 12, None, None, "KITTI pose")
    n = data.shape[0]
    poses = np.zeros((n, 4, 4))
    poses[:, :3, :4] = data.reshape(n, 3, 4)
    poses[:, 3, 3] = 1.0
    # KITTI GT is printed with ~7 digits; anything far from a rotation is not a pose file
    # (e.g. a calib.txt with prefix-less 3x4 projection matrices)
    R = poses[:, :3, :3]
    ortho = np.abs(np.swapaxes(R, 1, 2) @ R - np.eye(3)).max(axis=(1, 2))
    det = np.linalg.det(R)
    bad = np.flatnonzero((ortho > 1e-2) | (np.abs(det - 1.0) > 1e-2))
    if bad.size:
        k = bad[0]
        raise DatasetError(f"{path}:{linenos[k]}: the 3x3 part is not a rotation (|R^T R - I| = {ortho[k]:.3g}, "
                           f"det = {det[k]:.3g}); not a KITTI pose file?")
    if timestamps is None:
        ts = np.arange(n, dtype=np.float64)
    else:
        ts = np.asarray(timestamps, dtype=np.float64).ravel()
        if ts.shape[0] != n:
            raise DatasetError(f"{path}: {n} poses but {ts.shape[0]} timestamps were given")
    return Trajectory(ts, poses)


def write_kitti(path, traj: Trajectory) -> None:
    """Write ``traj`` as a KITTI pose file (evo and the KITTI devkit read it)."""
    lines = [kitti_line(T) for T in traj.poses]
    Path(path).write_text("\n".join(lines) + "\n" if lines else "")


# ----------------------------------------------------------------------------------- EuRoC
def read_euroc_csv(path) -> Trajectory:
    """Read a EuRoC ground-truth csv (``timestamp[ns], p_x, p_y, p_z, q_w, q_x, q_y, q_z, ...``).

    Stamps are converted from nanoseconds to seconds; poses are T_world_body as stored
    (convert to the camera with the sensor's T_BS yourself).
    """
    path = Path(path)
    data, linenos = _read_numeric_rows(path, None, 8, ",", "EuRoC csv")
    # re-parse stamps as integers to keep nanosecond precision where possible
    ts = data[:, 0] * 1e-9
    try:
        with open(path, encoding="utf-8-sig") as f:
            lines = f.read().splitlines()
        ns = np.array([int(lines[i - 1].split(",")[0].strip()) for i in linenos], dtype=np.int64)
        ts = (ns // 1_000_000_000).astype(np.float64) + (ns % 1_000_000_000).astype(np.float64) * 1e-9
    except (ValueError, OverflowError):
        pass  # stamps written as floats: keep the float conversion
    q_xyzw = data[:, [5, 6, 7, 4]]
    poses = _poses_from_xyz_quat(path, data[:, 1:4], q_xyzw, linenos, "EuRoC csv")
    return Trajectory(ts, poses)


def detect_format(path) -> str:
    """'tum', 'kitti' or 'euroc' from the first data line of a trajectory file."""
    path = Path(path)
    try:
        with open(path, encoding="utf-8-sig") as f:
            for line in f:
                s = line.strip()
                if not s or s.startswith("#"):
                    continue
                if "," in s:
                    fields = s.split(",")
                    # EuRoC: integer nanosecond stamps; a comma-separated TUM line has float seconds
                    return "tum" if len(fields) == 8 and "." in fields[0] else "euroc"
                n = len(s.split())
                if n == 8:
                    return "tum"
                if n == 12:
                    return "kitti"
                raise DatasetError(f"{path}: cannot tell the trajectory format: first data line has {n} "
                                   f"fields (TUM has 8 numbers, KITTI 12)")
    except FileNotFoundError:
        raise DatasetError(f"{path}: trajectory file does not exist") from None
    except IsADirectoryError:
        raise DatasetError(f"{path}: expected a trajectory file, got a directory") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DatasetError(f"{path}: cannot read trajectory file ({exc})") from None
    raise DatasetError(f"{path}: no poses in trajectory file")


def read_trajectory(path, fmt: str = "auto", timestamps=None) -> Trajectory:
    """Read a trajectory in ``fmt`` = 'tum' | 'kitti' | 'euroc' | 'auto' (detected from the content)."""
    if fmt == "auto":
        fmt = detect_format(path)
    if fmt == "tum":
        return read_tum(path)
    if fmt == "kitti":
        return read_kitti(path, timestamps)
    if fmt == "euroc":
        return read_euroc_csv(path)
    raise GeometryInputError(f"fmt: expected 'tum', 'kitti', 'euroc' or 'auto', got {fmt!r}")


# ---------------------------------------------------------------------------------- writer
class TrajectoryWriter:
    """Appends poses to a TUM and/or a KITTI file, one flushed line each per pose.

    An interrupted run keeps every pose written so far. Either path may be None.
    Use as a context manager or call :meth:`close`.
    """

    def __init__(self, tum_path=None, kitti_path=None, header: bool = True):
        self._tum = self._kitti = None
        self.count = 0
        try:
            if tum_path is not None:
                Path(tum_path).parent.mkdir(parents=True, exist_ok=True)
                self._tum = open(tum_path, "w")
                if header:
                    self._tum.write(TUM_HEADER + "\n")
                    self._tum.flush()
            if kitti_path is not None:
                Path(kitti_path).parent.mkdir(parents=True, exist_ok=True)
                self._kitti = open(kitti_path, "w")
        except OSError as exc:
            self.close()
            raise DatasetError(f"cannot open trajectory output ({exc})") from None

    def append(self, timestamp: float, T) -> None:
        """Write one pose ``T`` (4x4 T_world_cam) at ``timestamp`` seconds to each file and flush."""
        T = _check_pose_shape(T, "TrajectoryWriter.append")
        if self._tum is not None:
            self._tum.write(tum_line(float(timestamp), T) + "\n")
            self._tum.flush()
        if self._kitti is not None:
            self._kitti.write(kitti_line(T) + "\n")
            self._kitti.flush()
        self.count += 1

    def close(self) -> None:
        """Close both files; the first OSError (e.g. a full disk on the last flush) is raised after both."""
        err = None
        for f in (self._tum, self._kitti):
            if f is not None and not f.closed:
                try:
                    f.close()
                except OSError as exc:
                    err = err or exc
        if err is not None:
            raise err

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


# ----------------------------------------------------------------------------- association
def associate(ts_a, ts_b, max_dt: float) -> tuple[np.ndarray, np.ndarray]:
    """One-to-one nearest-timestamp matches between two stamp arrays.

    Returns index arrays (ia, ib), sorted by ``ts_a``, such that ``|ts_a[ia] - ts_b[ib]| <= max_dt``;
    each index is used at most once (when two stamps of ``a`` pick the same ``b``, the closer wins).
    """
    a = np.asarray(ts_a, dtype=np.float64).ravel()
    b = np.asarray(ts_b, dtype=np.float64).ravel()
    if not (np.isfinite(max_dt) and max_dt >= 0):
        raise GeometryInputError(f"max_dt: expected a non-negative number, got {max_dt!r}")
    if a.size == 0 or b.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    order_b = np.argsort(b, kind="stable")
    bs = b[order_b]
    pos = np.searchsorted(bs, a)
    lo = np.clip(pos - 1, 0, bs.size - 1)
    hi = np.clip(pos, 0, bs.size - 1)
    pick = np.where(np.abs(bs[hi] - a) < np.abs(bs[lo] - a), hi, lo)
    dt = np.abs(bs[pick] - a)
    ok = dt <= max_dt
    ia = np.flatnonzero(ok)
    ib = order_b[pick[ok]]
    dt = dt[ok]
    # resolve duplicates in b: keep the closest a (ties -> earliest a)
    order = np.lexsort((ia, dt, ib))
    ib_sorted = ib[order]
    first = np.ones(order.size, dtype=bool)
    first[1:] = ib_sorted[1:] != ib_sorted[:-1]
    keep = order[first]
    keep = keep[np.argsort(a[ia[keep]], kind="stable")]
    return ia[keep].astype(np.int64), ib[keep].astype(np.int64)
