"""Ground truth in a recording: the raw path (static, hidden by default), the path drawn in its own
coordinates under ``world/trajectory/ground_truth_aligned`` and that entity's transform into the
estimate's frame, re-fitted on the (estimate, ground truth) position pairs so far.

The fit is ``p_g ~ s R p_e + t`` (Umeyama, Sim(3) for "sim3", SE(3) for "se3"; the first pair's rigid
offset, mode "origin", while fewer than 3 pairs); the transform logged is ``p -> R^T (p - t) / s``.
"""
from __future__ import annotations

import numpy as np

from vo.recording import legend
from vo.recording.paths import TrajectoryPath
from vo.recording.style import GT_COLOR, GT_RAW_COLOR
from vo.viz import ENTITY


class GroundTruth:
    """``poses`` (N, 4, 4) ``T_world_cam`` or None; ``offset``: frame i's pose is ``poses[i - offset]``
    (None: the n-th logged frame's is ``poses[n]``); ``mode`` "sim3" or "se3"."""

    def __init__(self, rr, rec, buffer, poses, offset: int | None, mode: str):
        self._rr, self._rec, self._buffer = rr, rec, buffer
        self.poses, self._offset, self.mode = poses, offset, mode
        self._path = TrajectoryPath(rr, rec, buffer, ENTITY["gt_aligned"], GT_COLOR, -2.0)
        self._prev_frame = False  # whether the previous logged frame had ground truth
        self._est: list[np.ndarray] = []  # positions with ground truth, for the alignment
        self._gt: list[np.ndarray] = []
        self._first_pair = None  # (T_est, T_gt) of the first frame with ground truth
        self._aligned = 0  # pairs the logged alignment was fitted on
        self.alignment = None  # the latest fit: dict(mode, scale, R, t, ate_rmse_m, frames)

    @property
    def has_pairs(self) -> bool:
        return bool(self._est)

    def pose_of(self, i: int, gt_pose, n_logged: int) -> np.ndarray | None:
        """Frame ``i``'s ground truth (``gt_pose`` if given, else from ``poses``), None where not finite."""
        if gt_pose is not None:
            g = np.asarray(gt_pose, dtype=np.float64)
            if g.shape != (4, 4):
                raise ValueError(f"gt_pose: expected a 4x4 pose, got shape {g.shape}")
        elif self.poses is None:
            return None
        else:
            k = n_logged if self._offset is None else i - self._offset
            if not 0 <= k < len(self.poses):
                return None
            g = self.poses[k]
        return g if np.all(np.isfinite(g)) else None

    def add(self, i: int, ts: float, T: np.ndarray, pos: np.ndarray, g: np.ndarray | None) -> None:
        """Frame ``i`` with estimate ``T`` (centre ``pos``) and ground truth ``g`` (None: none); a frame
        without ground truth breaks the drawn line."""
        if g is not None:
            if self._first_pair is None:
                self._first_pair = (T.copy(), g.copy())
            self._est.append(pos)
            self._gt.append(g[:3, 3].copy())
            self._path.add(i, ts, g[:3, 3].copy(), connect=self._prev_frame)
            self._buffer.add(ENTITY["gt_aligned"] + "/head", "head", (i, ts, g[:3, 3].copy()))
        self._prev_frame = g is not None

    def fit(self) -> dict | None:
        """The alignment of the pairs so far (module docstring), or None without pairs."""
        return fit_alignment(self._est, self._gt, self.mode, self._first_pair)

    def log_alignment(self, last_row) -> None:
        """Re-fit on the pairs so far and log the transform, label and legend at ``last_row`` (frame, time)."""
        rr = self._rr
        if last_row is None or len(self._est) == self._aligned:
            return
        a = self.fit()
        if a is None:
            return
        self.alignment = a
        self._aligned = a["frames"]
        s, R, t = a["scale"], a["R"], a["t"]
        idx = self._buffer.indexes([last_row])
        self._rec.send_columns(ENTITY["gt_aligned"], indexes=idx, columns=rr.Transform3D.columns(
            translation=[-(R.T @ t) / s], mat3x3=[R.T / s]))
        self._rec.send_columns(ENTITY["gt_aligned"] + "/head", indexes=idx,
                               columns=rr.Points3D.columns(labels=[legend.alignment_label(a)]))
        self._rec.send_columns(ENTITY["legend"], indexes=idx, columns=rr.TextDocument.columns(
            text=[legend.with_alignment(a, self.mode)], media_type=["text/markdown"]))

    def send_property(self) -> None:
        """The latest fit as the ``alignment`` recording property (transform: 4x4 row-major, sR | t)."""
        a = self.alignment
        if a is None:
            return
        T = np.eye(4)
        T[:3, :3] = a["scale"] * a["R"]
        T[:3, 3] = a["t"]
        self._rec.send_property("alignment", self._rr.AnyValues(
            mode=a["mode"], scale=a["scale"], ate_rmse_m=a["ate_rmse_m"], frames=a["frames"],
            transform=T.ravel().tolist()))


def fit_alignment(est: list, gt: list, mode: str, first_pair) -> dict | None:
    """dict(mode, scale, R, t, ate_rmse_m, frames) of ``gt ~ s R est + t`` over the position pairs (3,);
    with fewer than 3 pairs (or a degenerate fit) the rigid offset of ``first_pair`` (T_est, T_gt), mode
    "origin"."""
    from vo.errors import VOError
    from vo.eval.align import umeyama

    n = len(est)
    if n == 0:
        return None
    est = np.asarray(est)
    gt = np.asarray(gt)
    try:
        if n < 3:
            raise VOError("too few pairs")
        s, R, t = umeyama(est, gt, with_scale=mode == "sim3")
    except VOError:
        Te, Tg = first_pair  # gt ~ T_gt T_est^-1 est
        M = Tg @ np.linalg.inv(Te)
        mode, s, R, t = "origin", 1.0, M[:3, :3], M[:3, 3]
    res = gt - (s * est @ R.T + t)
    rmse = float(np.sqrt(np.mean(np.einsum("ij,ij->i", res, res))))
    return {"mode": mode, "scale": float(s), "R": R, "t": t, "ate_rmse_m": rmse, "frames": n}


def log_raw(rr, rec, poses: np.ndarray) -> None:
    """The ground truth as given, ``poses`` (N, 4, 4), static (split where poses are missing), and the
    style of the aligned path's head label."""
    pos = poses[:, :3, 3]
    idx = np.flatnonzero(np.all(np.isfinite(pos), axis=1))
    strips = []
    if idx.size:
        breaks = np.flatnonzero(np.diff(idx) > 1) + 1
        strips = [pos[run] for run in np.split(idx, breaks)]
    rec.log(ENTITY["gt_raw"], rr.LineStrips3D(strips, colors=GT_RAW_COLOR, radii=-1.0,
                                              labels=["ground truth (raw, unaligned)"] * len(strips)), static=True)
    rec.log(ENTITY["gt_aligned"] + "/head", rr.Points3D.from_fields(colors=[GT_COLOR], radii=[-4.0], show_labels=True),
            static=True)
