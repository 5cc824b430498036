"""One window solve with pycolmap's Ceres bundle adjuster (``BundleOptions.solver = "ceres"``).

The reference for :mod:`vo.bundle_lm`: the same problem (pinhole ``K``, gauge poses and intrinsics
constant, Cauchy loss ``loss_px``), built as a pycolmap ``Reconstruction`` (image k + 1 = window keyframe
k). ``pyceres.solve`` on the adjuster's problem releases the GIL; pycolmap's own solve is the fallback.
"""
from __future__ import annotations

import numpy as np

from vo.transforms import invert_pose


class CeresWindowSolve:
    """``solve(removed, iterations) -> (T_world_cam, X)`` on one job; ``removed`` (mask over the job's
    observations, or None) deletes those observations first (a point left with one is deleted and keeps its
    position)."""

    def __init__(self, K, image_size, opt, job, row):
        import pycolmap

        try:
            import pyceres
        except ImportError:
            pyceres = None
        if not hasattr(pycolmap, "create_default_ceres_bundle_adjuster"):
            pyceres = None
        self._pc, self._ceres, self.opt, self.job, self.row = pycolmap, pyceres, opt, job, row
        self.rec, self.cfg, self.slot, self.colmap_ids = self._build(np.asarray(K, dtype=np.float64), image_size)
        self.X = job.X

    def solve(self, removed, iterations: int):
        job = self.job
        if removed is not None:
            for r in np.flatnonzero(removed):
                if self.rec.exists_point3D(int(self.colmap_ids[self.row[r]])):
                    self.rec.delete_observation(int(job.ki[r]) + 1, int(self.slot[r]))
        self._run(iterations)
        T_new = np.array(job.T_world_cam, dtype=np.float64, copy=True)
        for k in range(job.nfix, len(job.kf_ids)):
            M = np.eye(4)
            M[:3, :4] = self.rec.image(k + 1).cam_from_world().matrix()
            T_new[k] = invert_pose(M)
        X_new = np.array(self.X, dtype=np.float64, copy=True)
        pts = self.rec.points3D
        for j, c in enumerate(self.colmap_ids):
            if int(c) in pts:
                X_new[j] = pts[int(c)].xyz
        self.X = X_new
        return T_new, X_new

    def _build(self, K, image_size):
        pc, job = self._pc, self.job
        rec = pc.Reconstruction()
        cam = pc.Camera(model="PINHOLE", width=int(image_size[0]), height=int(image_size[1]),
                        params=[K[0, 0], K[1, 1], K[0, 2], K[1, 2]], camera_id=1)
        rec.add_camera_with_trivial_rig(cam)
        ki, pi, uv = job.ki, job.pi, job.uv
        slot = np.empty(len(pi), dtype=np.int64)
        for k in range(len(job.kf_ids)):
            rows = np.flatnonzero(ki == k)
            slot[rows] = np.arange(rows.size)
            im = pc.Image(name=str(int(job.kf_ids[k])), keypoints=np.ascontiguousarray(uv[rows]),
                          camera_id=1, image_id=k + 1)
            T = invert_pose(job.T_world_cam[k])
            rec.add_image_with_trivial_frame(im, pc.Rigid3d(pc.Rotation3d(T[:3, :3]), T[:3, 3]))
        order = np.argsort(pi, kind="stable")
        start = np.searchsorted(pi[order], job.pids)
        ends = np.r_[start[1:], order.size]
        colmap_ids = np.empty(job.pids.size, dtype=np.int64)
        TE, Track, add = pc.TrackElement, pc.Track, rec.add_point3D
        img, sl, st, en = (ki[order] + 1).tolist(), slot[order].tolist(), start.tolist(), ends.tolist()
        for j in range(job.pids.size):  # Python lists: ~2x faster than numpy scalars here
            colmap_ids[j] = add(job.X[j], Track([TE(img[r], sl[r]) for r in range(st[j], en[j])]))
        cfg = pc.BundleAdjustmentConfig()
        for k in range(len(job.kf_ids)):
            cfg.add_image(k + 1)
        for k in range(job.nfix):
            cfg.set_constant_rig_from_world_pose(rec.image(k + 1).frame_id)
        cfg.set_constant_cam_intrinsics(1)
        return rec, cfg, slot, colmap_ids

    def _run(self, iterations: int) -> None:
        pc, opt = self._pc, self.opt
        o = pc.BundleAdjustmentOptions(refine_focal_length=False, refine_principal_point=False,
                                       refine_extra_params=False, refine_sensor_from_rig=False,
                                       print_summary=False)
        o.ceres.loss_function_type = pc.LossFunctionType.CAUCHY
        o.ceres.loss_function_scale = float(opt.loss_px)
        so = o.ceres.solver_options
        so.max_num_iterations = int(iterations)
        so.function_tolerance = float(opt.function_tolerance)
        so.num_threads = int(opt.num_threads)
        if self._ceres is None:
            pc.create_default_bundle_adjuster(o, self.cfg, self.rec).solve()
            return
        ba = pc.create_default_ceres_bundle_adjuster(o, self.cfg, self.rec)
        so = self._ceres.SolverOptions()
        so.max_num_iterations = int(iterations)
        so.function_tolerance = float(opt.function_tolerance)
        so.num_threads = int(opt.num_threads)
        so.linear_solver_type = self._ceres.LinearSolverType.DENSE_SCHUR
        self._ceres.solve(so, ba.problem, self._ceres.SolverSummary())
