"""Sliding-window bundle adjustment of the keyframe map (pycolmap's Ceres bundle adjuster).

The window is the newest ``BundleOptions.window`` keyframes of the newest segment (:meth:`vo.map.Map.window`).
Poses and points are free except the oldest ``fixed`` keyframes of the window, whose poses are held
constant: they fix the gauge, the monocular scale included. Intrinsics are constant (undistorted pixels,
pinhole ``K``). The loss is Cauchy with scale ``loss_px``; after the solve, observations whose
reprojection error exceeds ``outlier_px`` (or that land behind their camera) are removed from the map and
the problem is solved once more. Points seen by fewer than two window keyframes stay as they are.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from vo.map import Keyframe, Map


@dataclass
class BundleOptions:
    """Settings of the local bundle adjustment (documented defaults).

    ``window``: keyframes optimised; ``every``: keyframes between two solves (1: after every keyframe);
    ``fixed``: oldest window keyframes held constant (the gauge; more than two, so that the scale rests on a
    longer baseline than one keyframe step; while the window still starts at its segment's first keyframe,
    only the first pair is held, since it alone defines the unit, see :func:`gauge_size`); ``loss_px``: Cauchy
    scale; ``outlier_px``: reprojection error above which an observation is removed after a solve;
    ``max_iterations``: Levenberg-Marquardt iterations per solve (the second solve after removing outliers
    gets half)."""

    window: int = 25
    every: int = 5
    fixed: int = 5
    loss_px: float = 1.0
    outlier_px: float = 1.0
    max_iterations: int = 10
    function_tolerance: float = 1e-6
    num_threads: int = 1


@dataclass
class BundleReport:
    """What one :meth:`LocalBundleAdjuster.run` did."""

    keyframes: int = 0
    points: int = 0
    observations: int = 0
    removed: int = 0
    initial_rms_px: float = float("nan")
    final_rms_px: float = float("nan")
    time_s: float = 0.0
    solved: bool = False
    message: str = ""
    moved_kf_ids: list = field(default_factory=list)


def _T_cam_world(T_world_cam: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = T_world_cam[:3, :3].T
    T[:3, 3] = -T_world_cam[:3, :3].T @ T_world_cam[:3, 3]
    return T


def reprojection_errors(K, kfs: list[Keyframe], mp: Map, ki, fi, pi) -> tuple[np.ndarray, np.ndarray]:
    """(pixel error, depth in the camera) of observations (keyframe position ``ki``, feature ``fi``, point
    ``pi``) under the current poses and points."""
    X, ok = mp.point_positions(pi)
    err = np.full(len(pi), np.inf)
    z = np.full(len(pi), -1.0)
    if not ok.any():
        return err, z
    Tcw = np.stack([_T_cam_world(kf.T_world_cam) for kf in kfs])
    k = ki[ok]
    Xc = np.einsum("nij,nj->ni", Tcw[k, :3, :3], X) + Tcw[k, :3, 3]
    zz = Xc[:, 2]
    uv = Xc[:, :2] / np.where(np.abs(zz) > 1e-12, zz, 1e-12)[:, None]
    px = uv * np.array([K[0, 0], K[1, 1]]) + K[:2, 2]
    obs = _gather_uv(kfs, k, fi[ok])
    err[ok] = np.linalg.norm(px - obs, axis=1)
    z[ok] = zz
    return err, z


def _gather_uv(kfs, k, f) -> np.ndarray:
    out = np.empty((len(k), 2))
    for a in np.unique(k):
        sel = k == a
        out[sel] = kfs[a].uv[f[sel]]
    return out


def gauge_size(window: list[Keyframe], fixed: int) -> int:
    """Keyframes held constant at the start of ``window``: the segment's first pair while the window starts
    at the segment's first keyframe (later keyframes there were never adjusted), else ``fixed``."""
    if window and window[0].segment_start:
        return min(2, len(window))
    return min(int(fixed), len(window))


class LocalBundleAdjuster:
    """Runs :class:`BundleOptions`-configured local BA on a :class:`vo.map.Map` (see module docstring)."""

    def __init__(self, K: np.ndarray, image_size: tuple[int, int], options: BundleOptions | None = None):
        import pycolmap

        self.opt = options or BundleOptions()
        self.K = np.asarray(K, dtype=np.float64)
        self.image_size = (int(image_size[0]), int(image_size[1]))
        self._pc = pycolmap
        self.reports: list[BundleReport] = []

    def _options(self, iterations: int):
        pc = self._pc
        o = pc.BundleAdjustmentOptions(refine_focal_length=False, refine_principal_point=False,
                                       refine_extra_params=False, refine_sensor_from_rig=False,
                                       print_summary=False)
        o.ceres.loss_function_type = pc.LossFunctionType.CAUCHY
        o.ceres.loss_function_scale = float(self.opt.loss_px)
        so = o.ceres.solver_options
        so.max_num_iterations = int(iterations)
        so.function_tolerance = float(self.opt.function_tolerance)
        so.num_threads = int(self.opt.num_threads)
        return o

    def _solve(self, kfs: list[Keyframe], mp: Map, ki, fi, pi, iterations: int) -> None:
        """One Ceres solve over observations (ki, fi, pi); writes poses and points back into ``mp``."""
        pc = self._pc
        rec = pc.Reconstruction()
        K = self.K
        cam = pc.Camera(model="PINHOLE", width=self.image_size[0], height=self.image_size[1],
                        params=[K[0, 0], K[1, 1], K[0, 2], K[1, 2]], camera_id=1)
        rec.add_camera_with_trivial_rig(cam)
        local = {}  # (kf position) -> its observation rows, in Point2D order
        for k, kf in enumerate(kfs):
            rows = np.flatnonzero(ki == k)
            local[k] = rows
            pts = pc.Point2DList([pc.Point2D(u) for u in kf.uv[fi[rows]]])
            im = pc.Image(name=str(kf.id), points2D=pts, camera_id=1, image_id=k + 1)
            T = _T_cam_world(kf.T_world_cam)
            rec.add_image_with_trivial_frame(im, pc.Rigid3d(pc.Rotation3d(T[:3, :3]), T[:3, 3]))
        pos_in_image = np.empty(len(pi), dtype=np.int64)
        for k, rows in local.items():
            pos_in_image[rows] = np.arange(rows.size)
        order = np.argsort(pi, kind="stable")
        upid, start = np.unique(pi[order], return_index=True)
        ends = np.r_[start[1:], order.size]
        X, _ = mp.point_positions(upid)
        colmap_ids = np.empty(upid.size, dtype=np.int64)
        TE = pc.TrackElement
        for j in range(upid.size):
            rr = order[start[j]:ends[j]]
            colmap_ids[j] = rec.add_point3D(X[j], pc.Track([TE(int(ki[r]) + 1, int(pos_in_image[r])) for r in rr]))
        cfg = pc.BundleAdjustmentConfig()
        for k in range(len(kfs)):
            cfg.add_image(k + 1)
        nfix = gauge_size(kfs, self.opt.fixed)
        for k in range(nfix):
            cfg.set_constant_rig_from_world_pose(rec.image(k + 1).frame_id)
        cfg.set_constant_cam_intrinsics(1)
        pc.create_default_bundle_adjuster(self._options(iterations), cfg, rec).solve()
        for k, kf in enumerate(kfs):
            if k < nfix:
                continue
            M = rec.image(k + 1).cam_from_world().matrix()
            T = np.eye(4)
            T[:3, :4] = M
            kf.T_world_cam = _T_cam_world(T)
        Xn = np.stack([rec.point3D(int(c)).xyz for c in colmap_ids]) if upid.size else np.zeros((0, 3))
        mp.set_points(upid, Xn)

    def run(self, mp: Map) -> BundleReport:
        """Adjust the newest window of ``mp`` in place; the report says what was done."""
        t0 = time.perf_counter()
        rep = BundleReport()
        kfs = mp.window(self.opt.window)
        nfix = gauge_size(kfs, self.opt.fixed)
        if len(kfs) <= nfix:
            rep.message = f"window of {len(kfs)} keyframes: nothing free"
            return self._done(rep, t0)
        ki, fi, pi = mp.observations(kfs)
        # points seen by at least two window keyframes
        u, c = np.unique(pi, return_counts=True)
        keep = np.isin(pi, u[c >= 2])
        ki, fi, pi = ki[keep], fi[keep], pi[keep]
        if pi.size == 0:
            rep.message = "no point seen twice in the window"
            return self._done(rep, t0)
        err, _ = reprojection_errors(self.K, kfs, mp, ki, fi, pi)
        rep.initial_rms_px = float(np.sqrt(np.mean(np.minimum(err, 1e3) ** 2)))
        self._solve(kfs, mp, ki, fi, pi, self.opt.max_iterations)
        err, z = reprojection_errors(self.K, kfs, mp, ki, fi, pi)
        bad = (err > self.opt.outlier_px) | (z <= 0)
        if bad.any():
            for k in np.unique(ki[bad]):
                sel = bad & (ki == k)
                mp.remove_observations(kfs[k].id, fi[sel])
            rep.removed = int(bad.sum())
            ki, fi, pi = mp.observations(kfs)
            u, c = np.unique(pi, return_counts=True)
            keep = np.isin(pi, u[c >= 2])
            ki, fi, pi = ki[keep], fi[keep], pi[keep]
            if pi.size:
                self._solve(kfs, mp, ki, fi, pi, max(1, self.opt.max_iterations // 2))
                err, _ = reprojection_errors(self.K, kfs, mp, ki, fi, pi)
        rep.final_rms_px = float(np.sqrt(np.mean(np.minimum(err, 1e3) ** 2))) if err.size else float("nan")
        rep.keyframes, rep.points, rep.observations = len(kfs), int(np.unique(pi).size), int(pi.size)
        rep.solved = True
        rep.moved_kf_ids = [kf.id for kf in kfs[nfix:]]
        rep.message = (f"{rep.keyframes} keyframes, {rep.points} points, {rep.observations} observations, "
                       f"rms {rep.initial_rms_px:.2f} -> {rep.final_rms_px:.2f} px, {rep.removed} removed")
        return self._done(rep, t0)

    def _done(self, rep: BundleReport, t0: float) -> BundleReport:
        rep.time_s = time.perf_counter() - t0
        self.reports.append(rep)
        del self.reports[:-1000]
        return rep
