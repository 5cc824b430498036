"""Sliding-window bundle adjustment of the keyframe map.

The window is the newest ``BundleOptions.window`` keyframes of the newest segment (:meth:`vo.map.Map.window`).
Poses and points are free except the oldest ``fixed`` keyframes of the window, whose poses are held
constant: they fix the gauge, the monocular scale included. Intrinsics are constant (undistorted pixels,
pinhole ``K``). The loss is Cauchy with scale ``loss_px``; after the solve, observations whose
reprojection error exceeds ``outlier_px`` (or that land behind their camera) are removed from the map and
the problem is solved once more. Points seen by fewer than two window keyframes stay as they are.

The solve is :mod:`vo.bundle_lm` (our Schur-complement LM in numba; ``BundleOptions.solver = "numba"``)
or pycolmap's Ceres bundle adjuster (:mod:`vo.bundle_ceres`, ``"ceres"``), both without the GIL. It works
on a :class:`BundleJob`, a snapshot of the window as arrays, so it can run on another thread while the
loop goes on; :meth:`LocalBundleAdjuster.apply` writes its
:class:`BundleResult` back, and moves the keyframes and points made since the snapshot by the change of the
window's newest keyframe. :meth:`LocalBundleAdjuster.run` does all three at once.
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

from vo.map import Keyframe, Map

log = logging.getLogger("vo.backend")
log.addHandler(logging.NullHandler())


@dataclass
class BundleOptions:
    """Settings of the local bundle adjustment (documented defaults).

    ``window``: keyframes optimised; ``every``: keyframes between two solves (1: after every keyframe);
    ``fixed``: oldest window keyframes held constant (the gauge; more than two, so that the scale rests on a
    longer baseline than one keyframe step; while the window still starts at its segment's first keyframe,
    only the first pair is held, since it alone defines the unit, see :func:`gauge_size`); ``loss_px``: Cauchy
    scale; ``outlier_px``: reprojection error above which an observation is removed after a solve;
    ``max_iterations``: Levenberg-Marquardt iterations per solve (the second solve after removing outliers
    gets half, and only when more than ``resolve_share`` of the observations were removed); ``min_track``:
    window observations a point needs to take part; ``asynchronous``: the loop solves beside the front
    end and merges each result when a frame looks like the next keyframe, before deciding (waiting for it
    if needed, so results do not depend on timing)."""

    window: int = 35
    every: int = 3
    fixed: int = 10
    loss_px: float = 1.0
    outlier_px: float = 1.0
    max_iterations: int = 5
    function_tolerance: float = 1e-6
    num_threads: int = 1  # Ceres threads (solver "ceres"; more than one is not bit-deterministic)
    asynchronous: bool = True  # solve on a worker thread, merged before the next keyframe (vo.tracking)
    min_track: int = 2  # window observations a point needs to take part
    resolve_share: float = 0.0  # solve again only when more than this share of observations was removed
    solver: str = "numba"  # "numba": vo.bundle_lm (no Python per point, GIL released); "ceres": pycolmap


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


def _errors(K, T_world_cam, X, ki, uv) -> tuple[np.ndarray, np.ndarray]:
    """(pixel error, depth) of observations ``uv`` of points ``X`` (rows match) by keyframes ``ki``."""
    from vo.bundle_lm import reprojection

    T = np.asarray(T_world_cam, dtype=np.float64).reshape(-1, 4, 4)
    R = np.ascontiguousarray(np.transpose(T[:, :3, :3], (0, 2, 1)))  # cam_from_world
    t = -np.einsum("nij,nj->ni", R, T[:, :3, 3])
    return reprojection(R, t, np.ascontiguousarray(X, dtype=np.float64), np.ascontiguousarray(ki, dtype=np.int64),
                        np.ascontiguousarray(uv, dtype=np.float64), K[0, 0], K[1, 1], K[0, 2], K[1, 2])


def reprojection_errors(K, kfs: list[Keyframe], mp: Map, ki, fi, pi) -> tuple[np.ndarray, np.ndarray]:
    """(pixel error, depth in the camera) of observations (keyframe position ``ki``, feature ``fi``, point
    ``pi``) under the map's current poses and points (inf / -1 where the point does not exist)."""
    X, ok = mp.point_positions(pi)
    err = np.full(len(pi), np.inf)
    z = np.full(len(pi), -1.0)
    if ok.any():
        uv = _gather_uv(kfs, ki[ok], fi[ok])
        err[ok], z[ok] = _errors(K, [kf.T_world_cam for kf in kfs], X, ki[ok], uv)
    return err, z


def _gather_uv(kfs, k, f) -> np.ndarray:
    out = np.empty((len(k), 2))
    for a in np.unique(k):
        sel = k == a
        out[sel] = kfs[a].uv[f[sel]]
    return out


def _rms(err) -> float:
    return float(np.sqrt(np.mean(np.minimum(err, 1e3) ** 2))) if len(err) else float("nan")


def gauge_size(window: list[Keyframe], fixed: int) -> int:
    """Keyframes held constant at the start of ``window``: the segment's first pair while the window starts
    at the segment's first keyframe (later keyframes there were never adjusted), else ``fixed``."""
    if window and window[0].segment_start:
        return min(2, len(window))
    return min(int(fixed), len(window))


@dataclass
class BundleJob:
    """A window as arrays: keyframe ids and poses (the first ``nfix`` held), observations (keyframe position
    ``ki``, feature index ``fi``, point id ``pi``, pixel ``uv``), the points (``pids`` sorted, ``X``)."""

    kf_ids: np.ndarray
    T_world_cam: np.ndarray
    segment: int
    nfix: int
    ki: np.ndarray
    fi: np.ndarray
    pi: np.ndarray
    uv: np.ndarray
    pids: np.ndarray
    X: np.ndarray
    next_pid: int  # points with ids from here on were made after the snapshot


@dataclass
class BundleResult:
    job: BundleJob
    T_world_cam: np.ndarray
    X: np.ndarray
    removed: np.ndarray  # (R, 2): keyframe id, feature index of the observations removed
    report: BundleReport


def _numba_solve():
    from vo.bundle_lm import NumbaWindowSolve

    return NumbaWindowSolve


def _ceres_solve():
    from vo.bundle_ceres import CeresWindowSolve

    return CeresWindowSolve


_SOLVERS = {"numba": _numba_solve, "ceres": _ceres_solve}  # name -> the solve class, imported when used


class LocalBundleAdjuster:
    """Runs :class:`BundleOptions`-configured local BA on a :class:`vo.map.Map` (see module docstring)."""

    def __init__(self, K: np.ndarray, image_size: tuple[int, int], options: BundleOptions | None = None):
        self.opt = options or BundleOptions()
        if self.opt.solver not in _SOLVERS:
            raise ValueError(f"bundle.solver must be one of {sorted(_SOLVERS)}, got {self.opt.solver!r}")
        self.K = np.asarray(K, dtype=np.float64)
        self.image_size = (int(image_size[0]), int(image_size[1]))
        self.reports: list[BundleReport] = []  # the last 1000 (memory stays flat)
        self.totals = {"calls": 0, "solved": 0, "time_s": 0.0, "removed": 0}  # over the whole run

    # -- snapshot, solve, apply ----------------------------------------------------------------------
    def snapshot(self, mp: Map) -> BundleJob | None:
        """The newest window of ``mp`` as a job, or None when it has nothing to adjust (reported)."""
        kfs = mp.window(self.opt.window)
        nfix = gauge_size(kfs, self.opt.fixed)
        why = None
        if len(kfs) <= nfix:
            why = f"window of {len(kfs)} keyframes: nothing free"
        else:
            ki, fi, pi = mp.observations(kfs)
            u, c = np.unique(pi, return_counts=True)  # points seen by at least min_track window keyframes
            keep = np.isin(pi, u[c >= max(2, int(self.opt.min_track))])
            ki, fi, pi = ki[keep], fi[keep], pi[keep]
            if pi.size == 0:
                why = "no point seen often enough in the window"
        if why is not None:
            self._done(BundleReport(message=why), time.perf_counter())
            return None
        pids = np.unique(pi)
        X, _ = mp.point_positions(pids)
        return BundleJob(np.array([kf.id for kf in kfs]), np.stack([kf.T_world_cam for kf in kfs]),
                         kfs[-1].segment, nfix, ki, fi, pi, _gather_uv(kfs, ki, fi), pids, X.copy(),
                         int(mp._next_pid))

    def solve_job(self, job: BundleJob) -> BundleResult:
        """Solve, remove outlier observations, solve again; touches nothing but its own arrays."""
        t0 = time.perf_counter()
        rep = BundleReport(keyframes=len(job.kf_ids))
        row = np.searchsorted(job.pids, job.pi)
        err, _ = _errors(self.K, job.T_world_cam, job.X[row], job.ki, job.uv)
        rep.initial_rms_px = _rms(err)
        solver = _SOLVERS[self.opt.solver]()(self.K, self.image_size, self.opt, job, row)
        T, X = solver.solve(None, self.opt.max_iterations)
        err, z = _errors(self.K, T, X[row], job.ki, job.uv)
        bad = (err > self.opt.outlier_px) | (z <= 0)
        use = ~bad
        if bad.any():
            u, c = np.unique(job.pi[use], return_counts=True)
            use &= np.isin(job.pi, u[c >= 2])
            if use.any() and bad.sum() > self.opt.resolve_share * bad.size:
                # the same problem without them (a point left with one observation keeps its position)
                T, X = solver.solve(bad, max(1, self.opt.max_iterations // 2))
                err, _ = _errors(self.K, T, X[row], job.ki, job.uv)
        rep.removed = int(bad.sum())
        rep.final_rms_px = _rms(err[use])
        rep.points, rep.observations = int(np.unique(job.pi[use]).size), int(use.sum())
        rep.solved = True
        rep.message = (f"{rep.keyframes} keyframes, {rep.points} points, {rep.observations} observations, "
                       f"rms {rep.initial_rms_px:.2f} -> {rep.final_rms_px:.2f} px, {rep.removed} removed")
        removed = np.c_[job.kf_ids[job.ki[bad]], job.fi[bad]] if bad.any() else np.zeros((0, 2), dtype=np.int64)
        return BundleResult(job, T, X, removed, self._done(rep, t0))

    def apply(self, mp: Map, res: BundleResult) -> None:
        """Write a solved job back into ``mp``: the window's keyframes still in its segment take their solved
        poses; keyframes of its segment made since the snapshot, and the points made since that its segment's
        keyframes observe, move with the window's newest keyframe; its removed observations go. A newer
        segment (also one begun at a window keyframe since) stays as it is."""
        job = res.job
        pos = {int(i): k for k, i in enumerate(job.kf_ids)}
        newest = int(job.kf_ids[-1])
        corr = res.T_world_cam[-1] @ np.linalg.inv(job.T_world_cam[-1])
        for kf in mp.keyframes:
            k = pos.get(kf.id) if kf.segment == job.segment else None
            if k is not None:
                if k >= job.nfix:
                    kf.T_world_cam = res.T_world_cam[k].copy()
            elif kf.id > newest and kf.segment == job.segment:
                kf.T_world_cam = corr @ kf.T_world_cam
        mp.set_points(job.pids, res.X)
        fresh = mp.point_ids >= job.next_pid
        if fresh.any():
            seen = [kf.pid[kf.pid >= 0] for kf in mp.keyframes if kf.segment == job.segment]
            fresh &= np.isin(mp.point_ids, np.concatenate(seen) if seen else np.zeros(0, dtype=np.int64))
        if fresh.any():
            mp.points[fresh] = mp.points[fresh] @ corr[:3, :3].T + corr[:3, 3]
        segment = {kf.id: kf.segment for kf in mp.keyframes}
        for kf_id in np.unique(res.removed[:, 0]) if res.removed.size else []:
            if segment.get(int(kf_id)) == job.segment:  # else its features observe another segment's points now
                mp.remove_observations(int(kf_id), res.removed[res.removed[:, 0] == kf_id, 1])

    def run(self, mp: Map) -> BundleReport:
        """Adjust the newest window of ``mp`` in place (synchronously); the report says what was done."""
        job = self.snapshot(mp)
        if job is None:
            return self.reports[-1]
        res = self.solve_job(job)
        self.apply(mp, res)
        return res.report

    def stats(self, keyframes: int) -> dict:
        """The run's cost so far, for metrics.json: settings, calls, ms per call (median, p95, max over the
        last 1000 calls) and per keyframe (total / ``keyframes``), observations removed, median final RMS."""
        t = np.array([r.time_s for r in self.reports]) * 1e3
        solved = [r for r in self.reports if r.solved]
        q = (lambda p: round(float(np.percentile(t, p)), 2)) if t.size else (lambda p: None)
        tot = self.totals
        return {"window": int(self.opt.window), "every": int(self.opt.every), "fixed": int(self.opt.fixed),
                "calls": int(tot["calls"]), "solved": int(tot["solved"]), "keyframes": int(keyframes),
                "ba_ms_median": q(50), "ba_ms_p95": q(95), "ba_ms_max": round(float(t.max()), 2) if t.size else None,
                "ba_ms_per_keyframe": round(1e3 * float(tot["time_s"]) / max(keyframes, 1), 2),
                "observations_removed": int(tot["removed"]), "asynchronous": bool(self.opt.asynchronous),
                "final_rms_px_median": round(float(np.median([r.final_rms_px for r in solved])), 3) if solved else None}

    def _done(self, rep: BundleReport, t0: float) -> BundleReport:
        rep.time_s = time.perf_counter() - t0
        for k, v in (("calls", 1), ("solved", int(rep.solved)), ("time_s", rep.time_s), ("removed", rep.removed)):
            self.totals[k] += v
        self.reports.append(rep)
        del self.reports[:-1000]
        return rep


class BundleScheduler:
    """When the window loop's solves run: :meth:`start` merges the solve in flight, then solves the window
    now, or with ``BundleOptions.asynchronous`` on a worker thread; the loop merges that result
    (:meth:`merge`, waiting for it if needed, so results do not depend on timing) as soon as a frame
    looks like the next keyframe, and decides again on the merged map, so no keyframe or point is made
    on poses the solve is about to change."""

    def __init__(self, adjuster: LocalBundleAdjuster):
        self.adjuster = adjuster
        self.opt = adjuster.opt
        self.wait_s: list[float] = []  # time the loop waited for a solve in flight
        self._job = None  # Future of the solve in flight
        self._first_free = 0
        self._frame = -1
        self._pool = None

    @property
    def first_free(self) -> int | None:
        """Smallest keyframe id the solve in flight may still move, or None when none is in flight."""
        return self._first_free if self._job is not None else None

    @property
    def in_flight(self) -> bool:
        return self._job is not None

    def start(self, mp: Map, frame: int) -> None:
        self.merge(mp)
        job = self.adjuster.snapshot(mp)
        if job is None:
            return
        if not self.opt.asynchronous:
            res = self.adjuster.solve_job(job)
            self.adjuster.apply(mp, res)
            log.info("frame %d: bundle adjustment: %s", frame, res.report.message)
            return
        if self._pool is None:
            from concurrent.futures import ThreadPoolExecutor

            self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="vo-bundle")
        self._job = self._pool.submit(self.adjuster.solve_job, job)
        self._first_free, self._frame = int(job.kf_ids[job.nfix]), frame

    def merge(self, mp: Map) -> None:
        """Wait for the solve in flight (if any) and write it into ``mp``; a failed solve leaves it as it was."""
        if self._job is None:
            return
        t0 = time.perf_counter()
        try:
            res = self._job.result()
        except Exception as exc:
            log.warning("bundle adjustment started at frame %d failed: %s", self._frame, exc)
            res = None
        self._job = None
        self.wait_s.append(time.perf_counter() - t0)
        if res is not None:
            self.adjuster.apply(mp, res)
            log.info("frame %d: bundle adjustment: %s", self._frame, res.report.message)

    def close(self, mp: Map) -> None:
        """Merge what is in flight and stop the worker thread."""
        self.merge(mp)
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
