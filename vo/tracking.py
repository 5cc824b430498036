"""Windowed monocular VO: E-RANSAC against the keyframe, pose on the map, keyframes, local bundle adjustment.

Per frame: the front end matches the current keyframe to the image; our RANSAC
(:func:`ransac.estimate_relative_pose`) gives the rotation, the translation direction and the inliers;
the map points those inliers observe fix the translation's length (a 1-D resection along E's direction)
and a pose-only refinement on them (Cauchy loss, :mod:`vo.map_pose`) gives ``T_world_cam``. A frame becomes a
keyframe (:class:`KeyframePolicy`) when the flow or the share of tracked map points says so; then tracks
long enough are triangulated from the oldest keyframe that saw them, and every ``BundleOptions.every``
keyframes the window is bundle-adjusted (:mod:`vo.backend`). The first pair of a segment (the start, or
after the tracks were lost) fixes the scale: unit baseline (triangulation), the depth images' (depth), or
after a break the baseline that keeps the scene's median depth.

Fixed lag: a frame's pose is stored relative to its keyframe (``T_kf_cur``) and becomes final when that
keyframe can no longer move (it is among the window's ``fixed`` oldest, or left the window); frames come
back from :meth:`WindowedVO.process` ``provisional`` and are handed out, in order, by
:meth:`WindowedVO.take_released` (``final=True`` at the end or on an interrupt: the current estimates).
Conventions as in :mod:`vo.pipeline`: X_cur = R X_kf + t, poses camera-to-world, undistorted pixels.
"""
from __future__ import annotations

import logging
import time

import numpy as np

from vo.backend import BundleScheduler, LocalBundleAdjuster, gauge_size
from vo.first_pair import first_pair_scale, triangulate_first_pair
from vo.fixed_lag import FixedLag
from vo.frontend import Frontend, Matches, make_frontend
from vo.height import HeightPrior
from vo.map import Map
from vo.map_pose import MapPose
from vo.motion import MotionState
from vo.pipeline import FrameResult, PoseEstimate, VOConfig, _inv, _orthonormalise, _pose, estimator_for
from vo.refind import Refinder
from vo.triangulation import triangulate_tracks
from vo.window_options import KeyframePolicy, WindowOptions

__all__ = ["KeyframePolicy", "WindowOptions", "WindowedVO"]

log = logging.getLogger("vo.tracking")
log.addHandler(logging.NullHandler())


class WindowedVO:
    """Keyframe-map VO with sliding-window BA; same interface as :class:`vo.pipeline.VisualOdometry`."""

    def __init__(self, K, image_size, dist=None, config: VOConfig | None = None, *, T_world_first=None,
                 frontend: Frontend | None = None, options: WindowOptions | None = None, estimator=None):
        self.cfg = config or VOConfig()
        self.cfg.validate()
        if self.cfg.scale not in ("triangulation", "depth"):
            raise ValueError(f"the window backend needs scale 'triangulation' or 'depth', got {self.cfg.scale!r}")
        w = options if options is not None else self.cfg.window
        self.opt = w if isinstance(w, WindowOptions) else WindowOptions.from_dict(w)
        self.estimator = estimator or estimator_for(self.cfg)
        self.K = np.asarray(K, dtype=np.float64)
        self.image_size = (int(image_size[0]), int(image_size[1]))
        self.frontend = frontend or make_frontend(self.cfg.frontend, self.K, self.image_size, dist,
                                                  **self.cfg.frontend_options)
        self.rng = np.random.default_rng(self.cfg.seed)
        self.T_first = np.eye(4) if T_world_first is None else np.asarray(T_world_first, dtype=np.float64)
        self.map = Map()
        self.backend = LocalBundleAdjuster(self.K, self.image_size, self.opt.bundle)
        self.height = HeightPrior(self.opt.height)
        self.refinder = Refinder(self.K, self.image_size, self.opt.refind)  # with a front end that has descriptors
        self.map_pose = MapPose(self.K, self.image_size, min_points=self.opt.min_map_points,
                                outlier_px=self.opt.pose_outlier_px * getattr(self.frontend, "pixel_noise", 1.0))
        self._started = False
        self._initialised = False  # the newest segment has its first pair (a map)
        self.motion = MotionState()
        self._kf_count = 0
        self._kf_tracked = 0  # map points tracked when the keyframe was made
        self._kf_features = 0  # front-end tracks alive at the keyframe
        self._wait_for_map = None  # matches of this frame, to pose it again on the next pair's map
        self.height_corrections: list[dict] = []  # breaks rescaled to the camera height (vo.height)
        self._kf_depth = None
        self._held = FixedLag()  # frames not yet final, in order (vo.fixed_lag)
        self.scheduler = BundleScheduler(self.backend)

    def backend_stats(self) -> dict:
        """Bundle-adjustment cost of the run (:meth:`vo.backend.LocalBundleAdjuster.stats`), map segments,
        breaks rescaled to the camera height and the loop's waits for solves; for metrics.json."""
        return {"kind": "window", **self.backend.stats(self._kf_count),
                "segments": int(self.map.last.segment + 1) if self.map.last is not None else 0,
                "height_corrections": list(self.height_corrections),
                "wait_ms_total": round(1e3 * float(sum(self.scheduler.wait_s)), 2)}

    def window_keyframes(self) -> list[tuple[int, np.ndarray]]:
        """(frame index, 4x4 ``T_world_cam``) of the keyframes in the backend's current window, oldest
        first; copies, for sinks (the recording draws them as frustums)."""
        return [(kf.frame, kf.T_world_cam.copy()) for kf in self.map.window(self.opt.bundle.window)]

    # -- fixed lag -----------------------------------------------------------------------------------
    def _movable_from(self) -> int:
        """Smallest keyframe id the backend may still move (ids below are final): the window's gauge
        keyframes (:func:`vo.backend.gauge_size`) stay so in every later solve, and older segments are never
        solved again."""
        win = self.map.window(self.opt.bundle.window)
        if not win:
            return 0
        f = gauge_size(win, self.opt.bundle.fixed)
        movable = win[f].id if len(win) > f else win[-1].id + 1
        if self.scheduler.first_free is not None:  # a solve in flight may still move its free keyframes
            movable = min(movable, self.scheduler.first_free)
        return movable

    def take_released(self, final: bool = False) -> list[FrameResult]:
        """Frames whose poses are final, oldest first; ``final``: all frames still held, as they are now."""
        if final:
            self.scheduler.close(self.map)
            if self._initialised and self._kf_count % max(1, int(self.opt.bundle.every)) != 0:
                self.backend.run(self.map)  # the newest keyframes get their solve
        limit = float("inf") if final else self._movable_from()
        win = self.map.window(self.opt.bundle.window)
        if not final and win and (not self._initialised or self.height.pending):
            # frames of a segment without its first pair, or waiting for its height correction, wait too
            start = self.map.segment_start()
            limit = min(limit, start.id)
        if not final:
            limit = min(limit, self._held.wait_limit(self.opt.max_pending_frames))
        out = self._held.release(self.map, limit)
        if not final and win:  # what neither the window nor a held frame needs
            old = self._held.oldest_kf_id
            self.map.drop_before(min([win[0].id] + ([old] if old is not None else [])))
        return out

    def _record(self, res: FrameResult, m: Matches | None = None, m_stale: Matches | None = None) -> None:
        stale = self.scheduler.in_flight and not res.keyframe and res.status != "failed"
        self._held.add(res, self.map.last, m, m_stale if stale else None)

    # -- the step ------------------------------------------------------------------------------------
    def process(self, index: int, timestamp: float, image: np.ndarray | None, *, gt_pose=None, depth=None,
                error: str | None = None) -> FrameResult:
        t0 = time.perf_counter()
        res = FrameResult(index=index, timestamp=float(timestamp), T_world_cam=np.eye(4), status="ok")
        if image is None:
            if not self._started:
                res.status, res.message = "failed", error or "unreadable image"
                res.T_world_cam = self.T_first.copy()
                res.time_s = time.perf_counter() - t0
                return res
            return self._finish(self._degrade(res, error or "unreadable image", restart=False), t0)
        try:
            m = self.frontend.track(image)
        except Exception as exc:
            if not self._started:
                res.status, res.message, res.T_world_cam = "failed", f"front end failed: {exc}", self.T_first.copy()
                res.time_s = time.perf_counter() - t0
                return res
            return self._finish(self._degrade(res, f"front end failed: {exc}"), t0)
        res.num_matches, res.num_features, res.keypoints = len(m), m.num_features, m.cur
        if not self._started:
            self._started = True
            self.frontend.accept(None)
            self._kf_features = len(self.frontend.current_keypoints())
            res.status, res.keyframe, res.message = "first", True, "first frame"
            res.T_world_cam = self.T_first.copy()
            res.keypoints = self.frontend.current_keypoints()
            self.map.add_keyframe(index, res.T_world_cam)
            self._kf_depth = depth
            return self._finish(res, t0)
        if len(m) < self.cfg.min_matches:
            return self._finish(self._degrade(res, f"too few matches ({len(m)} < {self.cfg.min_matches})"), t0)
        res.median_flow = m.median_flow()
        if not self._initialised:
            return self._finish(self._initialise(res, m, depth), t0, m)
        return self._finish(self._track(res, m, depth), t0, m)

    def _finish(self, res: FrameResult, t0: float, m: Matches | None = None) -> FrameResult:
        res.T_world_cam = _orthonormalise(res.T_world_cam)
        self.motion.advance(res.T_world_cam)
        # matches kept to pose the frame again: it waits for its segment's first pair, or for the next map
        keep = m if (not self._initialised and res.status == "low_parallax") else self._wait_for_map
        self._wait_for_map = None
        self._record(res, keep, m)
        res.time_s = time.perf_counter() - t0
        if res.status == "failed":
            log.warning("frame %d: %s", res.index, res.message)
        return res

    def _estimate(self, m: Matches) -> PoseEstimate:
        return self.estimator(m.ref, m.cur, self.K, m.scores, self.rng)

    def _usable(self, est: PoseEstimate, m: Matches) -> str | None:
        """Why ``est`` cannot give a keyframe pair (None: it can)."""
        if not est.success:
            return f"no pose: {est.message or 'estimator failed'}"
        need = max(self.cfg.min_inliers, int(np.ceil(self.cfg.min_inlier_ratio * len(m))))
        if est.num_inliers < need:
            return f"too few inliers ({est.num_inliers} < {need} of {len(m)})"
        if est.degenerate is not None:
            return est.degenerate.replace("_", " ")
        if est.cheirality_count < self.cfg.min_cheirality_ratio * est.num_inliers:
            return f"no cheirality majority ({est.cheirality_count} of {est.num_inliers} inliers in front)"
        return None

    def _stats(self, res: FrameResult, est: PoseEstimate, m: Matches) -> None:
        res.iterations, res.num_inliers = est.num_iterations, est.num_inliers
        res.inlier_ratio = est.num_inliers / max(len(m), 1)
        res.inlier_mask = est.inliers if est.inliers.shape[0] == len(m) else None

    def _degrade(self, res: FrameResult, why: str, restart: bool = True) -> FrameResult:
        """Constant velocity; with ``restart`` the keyframe restarts here, in a new map segment."""
        res.status, res.message = "failed", why
        res.T_world_cam = self.motion.guess()
        res.scale = self.motion.baseline
        if restart:
            try:
                self.frontend.accept(None)
            except Exception as exc:
                log.warning("frame %d: front end could not restart: %s", res.index, exc)
            self.map.add_keyframe(res.index, res.T_world_cam, new_segment=True)
            self._kf_features = len(self.frontend.current_keypoints())
            self.height.start_break()
            self._initialised = False
        return res

    # -- the first pair of a segment -----------------------------------------------------------------
    def _initialise(self, res: FrameResult, m: Matches, depth) -> FrameResult:
        kf = self.map.last
        need = max(self.cfg.init_parallax_px, self.opt.init_flow_px)
        if res.median_flow < need:
            res.status, res.T_world_cam = "low_parallax", kf.T_world_cam.copy()
            res.message = f"low parallax (median flow {res.median_flow:.2f} px < {need} px, " \
                          "waiting for the first pair)"
            self.frontend.skip()
            return res
        try:
            est = self._estimate(m)
        except Exception as exc:
            return self._degrade(res, f"estimation failed: {type(exc).__name__}: {exc}")
        self._stats(res, est, m)
        why = self._usable(est, m)
        if why is not None:
            if est.degenerate not in ("no_motion", "pure_rotation") and kf.segment > 0:
                return self._wait_moving(res, m, why)
            res.status = "low_parallax" if est.degenerate in ("no_motion", "pure_rotation") else "failed"
            res.T_world_cam = kf.T_world_cam.copy()
            res.message = f"{why}, waiting for the first pair"
            self.frontend.skip()
            return res
        pair = triangulate_first_pair(est, m, self.K, self.opt.tri_min_parallax_deg)
        good = pair.good
        if good.sum() < self.opt.init_min_points:
            why = f"{good.sum()} points of >= {self.opt.tri_min_parallax_deg} deg < {self.opt.init_min_points}"
            if kf.segment > 0:
                return self._wait_moving(res, m, why)
            res.status, res.T_world_cam = "low_parallax", kf.T_world_cam.copy()
            res.message = f"low parallax ({why}), waiting for the first pair"
            self.frontend.skip()
            return res
        s, measured = first_pair_scale(pair, m, self.cfg.scale, kf.segment, self._kf_depth, self.motion.median_depth,
                                       self.motion.baseline)
        inl, t = pair.inl, pair.t
        T_cur_kf = _pose(est.R, s * t)
        res.T_world_cam = kf.T_world_cam @ _inv(T_cur_kf)
        res.status, res.keyframe, res.scale, res.scale_measured = "ok", True, s, measured
        res.message = "first pair" if kf.segment == 0 else "first pair after a break (scale from the scene depth)"
        self.motion.baseline = s
        self.frontend.accept(est.inliers)
        self._kf_features = len(self.frontend.current_keypoints())
        new = self.map.add_keyframe(res.index, res.T_world_cam, ref_ids=m.ref_ids[inl], ref_uv=m.ref[inl],
                                    cur_ids=m.cur_ids[inl], cur_uv=m.cur[inl])
        self._initialised = True
        self._kf_count += 1
        npts = self._triangulate_new()
        self._refind()
        self._kf_tracked = npts
        res.points_world = self.map.sample_points(new, self.cfg.max_points_world)
        # frames that waited for this pair: posed on its map, still relative to the first keyframe
        def pose(h):
            T = self._map_pose(h.matches, None, h.res.T_world_cam, kf)
            return None if T is None else T[0]

        for h in self._held.repose(kf, "matches", pose):
            h.res.message += "; posed on the first pair's map" if kf.segment == 0 else "; posed on the next pair's map"
            if h.res.status == "failed":  # waited after a lost map (see _wait_moving): measured now
                h.res.status = "ok"
        self._held.link_next(kf, new)
        return res

    def _wait_moving(self, res: FrameResult, m: Matches, why: str) -> FrameResult:
        """A frame after the map was lost (segment > 0) that cannot be the next first pair although the
        camera moves (flow beyond ``init_flow_px``, a two-view pose that is not "no motion"): it is not at
        the keyframe, so it is *failed* at the constant-velocity guess, not a silent stationary pose;
        its matches wait to pose it on the next pair's map (then it is "ok"). Once fewer than half the
        keyframe's tracks are left, no pair will come from it: the segment restarts at this frame."""
        if len(m) < 0.5 * self._kf_features:
            self._held.forget_matches()  # frames that waited on the keyframe keep their guesses
            return self._degrade(res, f"map lost, no first pair from frame {self.map.last.frame} ({why}; {len(m)} "
                                      f"of {self._kf_features} tracks left): constant velocity, a new keyframe here")
        res.status, res.T_world_cam = "failed", self.motion.guess()
        res.scale = self.motion.baseline
        res.message = f"map lost, no first pair yet ({why}): constant velocity, waiting for the next pair"
        self._wait_for_map = m
        self.frontend.skip()
        return res

    # -- tracking on the map -------------------------------------------------------------------------
    def _track(self, res: FrameResult, m: Matches, depth) -> FrameResult:
        kf = self.map.last
        try:
            est = self._estimate(m)
        except Exception as exc:
            est = PoseEstimate(False, f"estimation failed: {type(exc).__name__}: {exc}")
        if est.success:
            self._stats(res, est, m)
        why = self._usable(est, m)
        pose = self._map_pose(m, est if est.success else None, self.motion.guess())
        if pose is None:
            if why is not None and why not in ("no motion", "pure rotation"):
                return self._degrade(res, why)
            if why is None:  # the map lost its points here: a new segment from this pair
                return self._restart_from_pair(res, m, est)
            res.status, res.message = ("low_parallax" if why == "no motion" else "pure_rotation"), \
                f"{why}: rotation only (too few map points)"
            res.T_world_cam = kf.T_world_cam @ _inv(_pose(est.R, np.zeros(3)))
            if why == "pure rotation" and self._rotation_keyframe(est, m):
                self._new_keyframe(res, m, est, None)
            else:  # a slow translation may hide under the rotation: posed again on the next pair's map
                self._wait_for_map = m
                self.frontend.skip()
            return res
        T, n_map, map_inl = pose
        res.T_world_cam = T
        step = T[:3, 3] - kf.T_world_cam[:3, 3]
        res.scale, res.scale_measured = float(np.linalg.norm(step)), True
        if why in ("no motion", "pure rotation"):
            res.status = "low_parallax" if why == "no motion" else "pure_rotation"
            res.message = f"{why}: posed on {n_map} map points"
        make = self._wants_keyframe(res, est, m, why, n_map)
        if make and self.scheduler.in_flight:  # decide again on the solve's map (a stale one loses inliers)
            pose = self._merge_solve(res, m, est)
            if pose is not None:
                res.T_world_cam, n_map, map_inl = pose
                make = self._wants_keyframe(res, est, m, why, n_map)
        if make:
            self._new_keyframe(res, m, est, map_inl)
        else:
            self.frontend.skip()
        if self.height.pending:
            self._correct_height(res)
        return res

    def _wants_keyframe(self, res: FrameResult, est: PoseEstimate, m: Matches, why: str | None, n_map: int) -> bool:
        """:class:`KeyframePolicy` for a frame posed on ``n_map`` map points (``why``: the two-view verdict)."""
        kp = self.opt.keyframes
        want = kp.wants(res.median_flow, n_map, self._kf_tracked, res.index - self.map.last.frame)
        return (why is None and res.median_flow >= kp.min_flow_px and want) or \
            (why == "pure rotation" and (want or self._rotation_keyframe(est, m)))

    def _merge_solve(self, res: FrameResult, m: Matches, est: PoseEstimate | None):
        """Merge the solve in flight; the frames held since it started, and this one, are posed again on
        the adjusted map. Returns this frame's :meth:`_map_pose` (or None: it keeps its place relative to
        the keyframe)."""
        self._merge_in_flight(res)
        return self._map_pose(m, est, res.T_world_cam)

    def _merge_in_flight(self, res: FrameResult) -> None:
        """Merge the solve in flight; ``res`` keeps its place relative to the newest keyframe, and the frames
        held since the solve started are posed again on the adjusted map."""
        kf = self.map.last
        T_kf_cur = _inv(kf.T_world_cam) @ res.T_world_cam
        self.scheduler.merge(self.map)
        res.T_world_cam = kf.T_world_cam @ T_kf_cur

        def pose(h):
            T = self._map_pose(h.stale, None, kf.T_world_cam @ h.T_kf_cur)
            return None if T is None else T[0]

        self._held.repose(kf, "stale", pose)

    def _rotation_keyframe(self, est: PoseEstimate, m: Matches) -> bool:
        """A purely rotating camera starts a keyframe beyond ``rotation_keyframe_deg`` from its keyframe or
        when half its tracks are gone, so the front end re-detects before the view is lost."""
        angle = float(np.degrees(np.arccos(np.clip((np.trace(est.R) - 1.0) / 2.0, -1.0, 1.0))))
        return angle > self.cfg.rotation_keyframe_deg or len(m) < 0.5 * self._kf_features

    def _map_pose(self, m: Matches, est: PoseEstimate | None, T_guess: np.ndarray, kf=None):
        """:meth:`vo.map_pose.MapPose.pose` of this frame against keyframe ``kf`` (default: the newest)."""
        return self.map_pose.pose(self.map, kf or self.map.last, m, est, T_guess)

    def _restart_from_pair(self, res: FrameResult, m: Matches, est: PoseEstimate) -> FrameResult:
        """No map points left, but a good pair: the keyframe starts a new segment whose first pair is
        (keyframe, this frame); its scale comes from the scene's median depth."""
        kf = self.map.last
        kf.segment += 1
        kf.segment_start = True
        self.height.start_break()
        kf.prev = np.full(kf.feat_ids.size, -1, dtype=np.int64)
        kf.pid = np.full(kf.feat_ids.size, -1, dtype=np.int64)
        self._initialised = False
        out = self._initialise(res, m, None)
        if out.status == "ok":
            out.message = "map lost: " + out.message
        return out

    def _new_keyframe(self, res: FrameResult, m: Matches, est: PoseEstimate, map_inl: np.ndarray | None) -> None:
        kf = self.map.last
        if self.scheduler.in_flight:  # the solve's poses and points first (no keyframe is made on a stale map)
            pose = self._merge_solve(res, m, est)
            if pose is not None and map_inl is not None:
                res.T_world_cam, _, map_inl = pose
        j = kf.index_of(m.ref_ids)
        had_point = (j >= 0) & (kf.pid[np.maximum(j, 0)] >= 0)
        keep = est.inliers.copy()
        if map_inl is not None:  # map outliers of this frame do not extend their points
            keep &= map_inl | ~had_point
        self.frontend.accept(keep)
        self._kf_features = len(self.frontend.current_keypoints())
        idx = np.flatnonzero(keep)
        new = self.map.add_keyframe(res.index, res.T_world_cam, ref_ids=m.ref_ids[idx], ref_uv=m.ref[idx],
                                    cur_ids=m.cur_ids[idx], cur_uv=m.cur[idx])
        res.keyframe = True
        self._held.forget_matches()  # their matches are to an older keyframe: they keep their poses
        self._held.link_next(kf, new)
        self._kf_count += 1
        self._triangulate_new()
        self._refind()
        if self._kf_count % max(1, int(self.opt.bundle.every)) == 0:
            self.scheduler.start(self.map, res.index)
            res.T_world_cam = new.T_world_cam.copy()
        if not self.height.pending:
            self.height.observe(new.T_world_cam, self.map.window_points(self.opt.bundle.window))
        pts = new.pid[new.pid >= 0]
        self._kf_tracked = int(pts.size)
        res.points_world = self.map.sample_points(new, self.cfg.max_points_world)
        res.message = res.message or f"keyframe ({pts.size} map points)"

    def _correct_height(self, res: FrameResult) -> None:
        """While a break waits for its height correction: measure this frame's height on the new segment's
        points (:meth:`Map.window_points`, as the references before the break were on theirs), and
        rescale the segment once enough agree (or give up after ``max_pending_frames`` held frames). A
        solve in flight is merged before the rescale: it was started on the unscaled map, and merged after
        it would write the old scale back into its keyframes and points."""
        start = self.map.segment_start()
        lam = self.height.observe(res.T_world_cam, self.map.window_points(self.opt.bundle.window))
        if lam is not None:
            if self.scheduler.in_flight:
                self._merge_in_flight(res)
            T_start_cur = _inv(start.T_world_cam) @ res.T_world_cam
            self._rescale_segment(lam)
            T_start_cur[:3, 3] *= lam
            res.T_world_cam = start.T_world_cam @ T_start_cur
            res.message = (res.message + "; " if res.message else "") + \
                f"segment rescaled x{lam:.4f} to the camera height before the break"
        elif self._held.count_from(start.id) > self.opt.max_pending_frames:
            self.height.give_up()
            log.info("frame %d: no camera height after the break; the scene-depth prior stays", res.index)

    def _rescale_segment(self, lam: float) -> None:
        """Scale the newest segment by ``lam`` about its first keyframe's centre (:meth:`Map.rescale_segment`),
        with the frames held relative to its keyframes and the loop's motion state."""
        start = self.map.segment_start()
        C = start.T_world_cam[:3, 3].copy()
        self.map.rescale_segment(lam)
        self._held.rescale(lam, start.id)
        self.motion.rescale(lam, C)
        self.height_corrections.append({"segment_start_frame": int(start.frame), "factor": round(float(lam), 6)})
        log.info("segment from frame %d rescaled by %.4f (camera height above the ground)", start.frame, lam)

    def _refind(self) -> int:
        """The newest keyframe observes again the window's points its matches missed (:mod:`vo.refind`),
        with a front end that has descriptors; it runs after the keyframe's tracks are triangulated (the
        search first, ORB-SLAM's order, measured worse here: docs/defaults.md); returns how many."""
        feats = getattr(self.frontend, "keyframe_features", lambda: None)()
        if feats is None:
            return 0
        return self.refinder.update(self.map, self.map.window(self.opt.bundle.window), feats)

    def _triangulate_new(self) -> int:
        """New points on the newest keyframe's tracks (:func:`vo.triangulation.triangulate_tracks`); returns
        the newest keyframe's map points afterwards and records the scene's median depth there."""
        triangulate_tracks(self.map, self.K, len(self.map.window(self.opt.bundle.window)),
                           min_parallax_deg=self.opt.tri_min_parallax_deg, max_error_px=self.opt.tri_max_error_px)
        new = self.map.last
        z = self.map.median_depth(new)
        if z is not None:
            self.motion.median_depth = z
        return int((new.pid >= 0).sum())
