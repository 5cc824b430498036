"""The per-frame monocular VO loop: matches -> robust relative pose -> scale -> T_world_cam.

Conventions: a pair's relative pose is X_cur = R @ X_kf + t (camera ``cur`` from the keyframe ``kf``), with
|t| = 1 from the essential matrix and then scaled (:mod:`vo.scale`); poses are accumulated as
``T_world_cur = T_world_kf @ inv(T_cur_kf)`` (camera-to-world, 4x4 float64). Pixels are undistorted pixels.

Every input frame gets exactly one pose, in order. Frames that cannot be estimated are *degraded*, never
fatal: too little parallax keeps the keyframe ("low_parallax"; the frame's own pose is estimated against
it, or moved along the last direction of motion, by the scale mode's length); pure rotation
("pure_rotation": a rotation explains the matches) takes the rotation, plus E's translation direction
scaled by the scale mode (about zero for a static camera); a failed estimate (too few inliers, no
cheirality majority, an exception, an unreadable image) keeps the previous frame-to-frame motion
("failed", constant velocity) and restarts the keyframe there. The reason is in ``FrameResult.message`` and is logged on the ``vo.pipeline`` logger.

With the triangulation scale nothing can be scaled before the first pair (it fixes the unit): frames until
then come back ``provisional`` and are released, with poses estimated against the first keyframe on the
first pair's map, by :meth:`VisualOdometry.take_released` (``run_sequence`` writes them then, in order).
With the gt scale they wait as well: a slow start moves too little for a direction of its own, so they
are posed once the first pair gives one (at their ground-truth distance from the first keyframe).
Likewise an off-chain frame whose translation the map cannot measure (its tracks have no points yet, e.g.
as the camera walks off after a turn in place) waits for the next pair's map. The loop also holds the
frames after a break of the track chain (every track lost, e.g. in a turn in place: the new pair's scale
is only a prior) until the new map's ground plane gives the camera height, which rescales
them to the height measured before the break (``VOConfig.height_correction``).
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np

from vo.frontend import FRONTENDS, Frontend, Matches, make_frontend
from vo.height_segment import HeightSegment
from vo.held_frames import HeldFrames
from vo.scale import SCALE_MODES

log = logging.getLogger("vo.pipeline")
# degraded frames are reported in metrics.json and the recording; no stderr output unless configured
log.addHandler(logging.NullHandler())

ESTIMATORS = ("ours", "opencv")
SOLVERS = ("5pt", "8pt")
BACKENDS = ("auto", "window", "none")


@dataclass
class VOConfig:
    """Settings of the loop. ``threshold`` is the RANSAC inlier threshold in pixels (Sampson distance)."""

    frontend: str = "auto"
    solver: str = "5pt"
    scale: str = "triangulation"
    estimator: str = "ours"  # "opencv": cv2.findEssentialMat + recoverPose, only as a benchmark baseline
    threshold: float = 1.0
    confidence: float = 0.999
    max_iterations: int = 1000
    refine: bool = False  # robust LM + local search after RANSAC (estimate_relative_pose refine=): ~30% more
    # CPU per frame and no consistent accuracy gain in the loop (PROSAC + LO already polish E; see bench_vo)
    min_parallax_px: float = 2.0  # median flow below this: frame skipped as "low parallax"
    init_parallax_px: float = 3.0  # the same for the first pair (it fixes the map and the unit of scale)
    min_matches: int = 12
    min_inliers: int = 12
    min_inlier_ratio: float = 0.25
    min_cheirality_ratio: float = 0.5
    # frames skipped for low parallax still get a pose of their own: the two-view estimate against the
    # keyframe (scaled like a keyframe pair, but the keyframe, map and scale chain are kept) from this
    # median flow (px) on; below it, or without a usable estimate, they move along the last direction of motion
    skip_pose_min_flow_px: float = 0.5
    # triangulation scale: frames before the first pair (too little parallax yet), and off-chain frames
    # whose translation the map cannot measure, are held back, up to this many, and get their poses against
    # their keyframe on the next pair's map (VisualOdometry.take_released); 0: they keep the keyframe pose.
    # gt scale: frames before the first pair are held the same way (posed with the first pair's direction)
    max_pending_frames: int = 60
    # triangulation scale: after a break of the track chain (the new pair's baseline then comes from a
    # prior) hold the frames and, once the new map shows the ground plane, rescale them so that the camera
    # keeps its height above it (the map's height before the break); False: the prior's scale stays
    height_correction: bool = True
    height_min_points: int = 200  # map points needed to measure the camera height
    height_min_inliers: int = 40  # ground-plane points needed for one height
    height_samples: int = 8  # heights (keyframes) averaged (median) after the break
    # maps remembered before a break (their mean ground normal and median camera height are the reference;
    # more maps average the tilt of single maps' floors better, a cap keeps memory flat)
    height_reference_maps: int = 24
    height_max_spread: float = 0.04  # ... only when they agree: median |h - median| <= this x median
    rotation_keyframe_deg: float = 10.0  # pure rotation beyond this (from the keyframe) starts a keyframe
    max_points_world: int = 400  # triangulated points per frame handed out for display
    seed: int | None = 0
    cv_threads: int | None = 1  # cv2.setNumThreads during a run (None: leave OpenCV's setting); LK on
    # ~1000 points is too small to gain from a thread pool, which on a shared 2-core machine only adds waits
    prosac: bool = True  # PROSAC ordered by match quality (the front end's scores); False: uniform sampling
    frontend_options: dict = field(default_factory=dict)
    # extra keywords for ransac.ransac (via the two-view API). Local optimisation off: in the loop the
    # inlier ratio is ~0.9 and RANSAC stops after a few samples; LO cost ~3 ms of ~10 ms per estimate.
    # At least the first batch (16 samples, drawn anyway) competes: PROSAC's own stopping count once ended
    # a turn frame after 4 samples on a wrong model that the best-ranked matches all fitted (2.98 deg off)
    engine_options: dict = field(default_factory=lambda: {"local_optimization": False, "min_iterations": 16})
    # "window": keyframe map + sliding-window bundle adjustment (vo.tracking.WindowedVO, its options in
    # ``window``: a vo.tracking.WindowOptions, a dict for WindowOptions.from_dict, or None for the defaults);
    # "none": this module's frame-to-frame loop; "auto": window for the triangulation and depth scales
    backend: str = "auto"
    window: object = None

    def validate(self) -> None:
        if self.frontend not in FRONTENDS:
            raise ValueError(f"frontend must be one of {FRONTENDS}, got {self.frontend!r}")
        if self.solver not in SOLVERS:
            raise ValueError(f"solver must be one of {SOLVERS}, got {self.solver!r}")
        if self.scale not in SCALE_MODES:
            raise ValueError(f"scale must be one of {SCALE_MODES}, got {self.scale!r}")
        if self.estimator not in ESTIMATORS:
            raise ValueError(f"estimator must be one of {ESTIMATORS}, got {self.estimator!r}")
        if self.backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {self.backend!r}")


@dataclass
class PoseEstimate:
    """What the loop needs from a two-view estimate (ours or the OpenCV baseline)."""

    success: bool
    message: str = ""
    R: np.ndarray = field(default_factory=lambda: np.eye(3))
    t: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inliers: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    num_inliers: int = 0
    num_iterations: int = 0
    cheirality_count: int = 0
    degenerate: str | None = None
    E: np.ndarray | None = None  # the essential matrix (also when ``degenerate`` is "pure_rotation")
    points3d: np.ndarray | None = None  # (M, 3) keyframe frame, |t| = 1
    points3d_index: np.ndarray | None = None  # (M,) indices into the matches
    # "pure_rotation": E's own decomposition (R, unit t), its inlier count, and how many of its voting
    # inliers (at most 256) are in front with it (ransac.RelativePoseResult.essential_*)
    essential_pose: tuple | None = None
    essential_inliers: int = 0
    essential_front: int = 0


@dataclass
class FrameResult:
    """One frame's outcome. ``T_world_cam`` is camera-to-world; ``keypoints`` are the current pixels of the
    matches with ``inlier_mask`` from RANSAC (None where no estimate was made)."""

    index: int
    timestamp: float
    T_world_cam: np.ndarray
    status: str  # "first" | "ok" | "pure_rotation" | "low_parallax" | "failed"
    message: str = ""
    keyframe: bool = False
    num_matches: int = 0
    num_features: int = 0
    num_inliers: int = 0
    inlier_ratio: float = 0.0
    iterations: int = 0
    scale: float = float("nan")
    scale_measured: bool = False
    median_flow: float = 0.0
    keypoints: np.ndarray | None = None
    inlier_mask: np.ndarray | None = None
    points_world: np.ndarray | None = None
    time_s: float = 0.0
    # the pose may still be revised (a frame before the first pair, see VisualOdometry.take_released)
    provisional: bool = False

    @property
    def tracked(self) -> bool:
        return self.status in ("first", "ok", "pure_rotation", "low_parallax")


def _pose(R, t) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


def _inv(T: np.ndarray) -> np.ndarray:
    Ti = np.eye(4)
    Ti[:3, :3] = T[:3, :3].T
    Ti[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return Ti


def _orthonormalise(T: np.ndarray) -> np.ndarray:
    U, _, Vt = np.linalg.svd(T[:3, :3])
    R = U @ Vt
    if np.linalg.det(R) < 0:
        R = U @ np.diag([1.0, 1.0, -1.0]) @ Vt
    out = T.copy()
    out[:3, :3] = R
    return out


def _normalise(px: np.ndarray, K: np.ndarray) -> np.ndarray:
    return (px - K[:2, 2]) / np.array([K[0, 0], K[1, 1]]) if K[0, 1] == 0 else \
        (np.linalg.solve(K, np.c_[px, np.ones(len(px))].T).T)[:, :2]


def pair_points(est: PoseEstimate, m: Matches, K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Triangulated inlier points of an estimate (keyframe frame, |t| = 1) and their match indices."""
    if est.points3d is not None and est.points3d_index is not None and len(est.points3d):
        return est.points3d.reshape(-1, 3), np.asarray(est.points3d_index, dtype=np.int64)
    idx = np.flatnonzero(est.inliers)
    if idx.size == 0:
        return np.zeros((0, 3)), idx
    from ransac.geometry import triangulate

    X, d1, d2 = triangulate(est.R, est.t, _normalise(m.ref[idx], K), _normalise(m.cur[idx], K))
    ok = (d1 > 0) & (d2 > 0)
    return np.asarray(X)[ok], idx[ok]


@dataclass
class KeyframeState:
    """The loop's keyframe: frame index, T_world_cam, ground-truth pose and depth image (None: unknown),
    and how many features it had."""

    index: int = -1
    T: np.ndarray | None = None
    gt: np.ndarray | None = None
    depth: np.ndarray | None = None
    features: int = 0


def estimate_ours(ref: np.ndarray, cur: np.ndarray, K: np.ndarray, scores: np.ndarray | None, cfg: VOConfig,
                  rng: np.random.Generator) -> PoseEstimate:
    """Our RANSAC (:func:`ransac.estimate_relative_pose`): 5-point (or 8-point) E, Sampson scoring, PROSAC."""
    from ransac import estimate_relative_pose

    r = estimate_relative_pose(ref, cur, K, threshold=cfg.threshold, confidence=cfg.confidence,
                               max_iterations=cfg.max_iterations, solver=cfg.solver,
                               scores=scores if cfg.prosac else None, refine=cfg.refine,
                               planar_check=False,  # the loop does not use the planar flag
                               seed=rng, **cfg.engine_options)
    inl = np.asarray(r.inliers, dtype=bool) if r.inliers is not None else np.zeros(len(ref), dtype=bool)
    return PoseEstimate(
        success=bool(r.success), message=str(getattr(r, "message", "")),
        R=np.asarray(r.R, dtype=np.float64) if r.R is not None else np.eye(3),
        t=np.asarray(r.t, dtype=np.float64).ravel() if r.t is not None else np.zeros(3),
        inliers=inl, num_inliers=int(r.num_inliers), num_iterations=int(r.num_iterations),
        cheirality_count=int(getattr(r, "cheirality_count", r.num_inliers) or 0),
        degenerate=getattr(r, "degenerate", None),
        E=None if getattr(r, "E", None) is None else np.asarray(r.E, dtype=np.float64),
        points3d=None if getattr(r, "points3d", None) is None else np.asarray(r.points3d, dtype=np.float64),
        points3d_index=None if getattr(r, "points3d_index", None) is None else np.asarray(r.points3d_index),
        essential_pose=None if getattr(r, "essential_R", None) is None else (r.essential_R, r.essential_t),
        essential_inliers=0 if getattr(r, "essential_inliers", None) is None else int(np.sum(r.essential_inliers)),
        essential_front=int(getattr(r, "essential_front", 0)),
    )


# ---------------------------------------------------------------------------------------------------------
# OpenCV-only baseline (benchmark yardstick, never the default): the ONE place where cv2 estimates E.
# ---------------------------------------------------------------------------------------------------------
def estimate_opencv_baseline(ref: np.ndarray, cur: np.ndarray, K: np.ndarray, cfg: VOConfig) -> PoseEstimate:
    """cv2.findEssentialMat (RANSAC, same threshold/confidence) + cv2.recoverPose; for scripts/bench_vo.py."""
    import cv2

    p1 = np.ascontiguousarray(ref, dtype=np.float64)
    p2 = np.ascontiguousarray(cur, dtype=np.float64)
    E, mask = cv2.findEssentialMat(p1, p2, K, method=cv2.RANSAC, prob=cfg.confidence, threshold=cfg.threshold,
                                   maxIters=cfg.max_iterations)
    if E is None or E.shape != (3, 3):
        return PoseEstimate(False, "cv2.findEssentialMat found no model")
    inl = mask.ravel().astype(bool)
    # a large distance threshold: far points count as in front (cv2's default drops them from the count)
    n, R, t, mask2, _ = cv2.recoverPose(E, p1, p2, K, distanceThresh=1e6, mask=mask.copy())
    front = mask2.ravel().astype(bool)
    return PoseEstimate(True, "", R=R, t=t.ravel() / max(np.linalg.norm(t), 1e-300), inliers=inl,
                        num_inliers=int(inl.sum()), num_iterations=cfg.max_iterations,
                        cheirality_count=int(n))


def warm_up(cfg: VOConfig, stage: str = "all") -> float:
    """Run the numba paths once on small synthetic problems (compiles or loads the kernels); seconds taken.

    ``stage`` "first": what the frames up to the first pose use: the estimator on a moving camera (the
    five-point solver, scoring, refinement, the pure-rotation check, cheirality and triangulation), the pose
    on the map with the window backend, the track alignment when the front end uses it. "rest": what later
    frames use: the estimator on a purely rotating camera (the rotation fit, and the five-point solver's
    fallback, which that degenerate problem reaches), the ground plane of the height correction and the
    window backend's window solve. "all": both, so that no frame of the timed loop compiles.
    """
    if stage not in ("all", "first", "rest"):
        raise ValueError(f"warm_up: stage must be 'all', 'first' or 'rest', not {stage!r}")
    t0 = time.perf_counter()
    first, rest = stage in ("all", "first"), stage in ("all", "rest")
    rng = np.random.default_rng(0)
    window = resolve_backend(cfg) == "window"
    if cfg.estimator == "ours":
        K = np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]])
        X = np.c_[rng.uniform(-3, 3, 80), rng.uniform(-2, 2, 80), rng.uniform(4, 12, 80)]
        c, s_ = np.cos(0.05), np.sin(0.05)
        R = np.array([[c, 0.0, s_], [0.0, 1.0, 0.0], [-s_, 0.0, c]])
        x1 = X @ K.T
        # exact pure rotation is degenerate for E (no model at all): a slight translation and pixel noise make
        # it a pure-rotation *detection*, which runs the rotation fit (each problem with its own generator,
        # so that either stage alone poses the same problem)
        for run, X2, noise, seed in ((first, X + np.array([0.3, 0.0, 0.1]), 0.0, 1),
                                     (rest, X @ R.T + np.array([0.01, 0.0, 0.0]), 0.3, 2)):
            if not run:
                continue
            r2 = np.random.default_rng(seed)
            x2 = X2 @ K.T
            x2 = x2[:, :2] / x2[:, 2:] + r2.normal(0.0, noise, (80, 2))
            try:
                estimate_ours(x1[:, :2] / x1[:, 2:], x2, K, np.zeros(80), cfg, r2)
            except Exception as exc:  # the real run will report problems frame by frame
                log.warning("estimator warm-up failed: %s", exc)
    if window:  # the pose on the map and the window solve (vo.bundle_lm)
        from vo.bundle_lm import warm_up_pose, warm_up_window

        if first:
            warm_up_pose()
        if rest:
            warm_up_window()
    if rest and (window or cfg.height_correction):  # the ground plane (vo.ground, ransac's plane model)
        from vo.ground import ground_plane

        g = np.random.default_rng(3)
        floor = np.c_[g.uniform(-3, 3, 60), 1.5 + g.normal(0.0, 0.005, 60), g.uniform(3, 9, 60)]
        try:
            ground_plane(floor, min_inliers=30)
        except Exception as exc:
            log.warning("ground-plane warm-up failed: %s", exc)
    if first and cfg.frontend in ("klt", "auto") and cfg.frontend_options.get("align", True):
        from vo.patch_align import PatchAligner

        img = rng.uniform(0, 255, (64, 64)).astype(np.float32)
        pa = PatchAligner()
        pts = np.array([[20.0, 20.0], [40.0, 30.0]])
        pa.align(img, pa.extract(img, pts), pts + 0.3)
    return time.perf_counter() - t0


def resolve_backend(cfg: VOConfig) -> str:
    """"window" or "none": what ``cfg.backend`` means for its scale mode ("auto": window for triangulation
    and depth, whose scale the map carries; gt and none scale each keyframe pair on its own)."""
    if cfg.backend == "auto":
        return "window" if cfg.scale in ("triangulation", "depth") else "none"
    return cfg.backend


def estimator_for(cfg: VOConfig):
    """The two-view estimator ``cfg.estimator`` names, as a callable (ref, cur, K, scores, rng) -> PoseEstimate
    (pixels, X_cur = R X_ref + t): our RANSAC, or the OpenCV baseline."""
    if cfg.estimator == "opencv":
        return lambda ref, cur, K, scores, rng: estimate_opencv_baseline(ref, cur, K, cfg)
    return lambda ref, cur, K, scores, rng: estimate_ours(ref, cur, K, scores, cfg, rng)


def make_vo(K, image_size, dist=None, config: VOConfig | None = None, *, T_world_first=None,
            frontend: Frontend | None = None, estimator=None):
    """The loop ``config.backend`` names: :class:`vo.tracking.WindowedVO` or :class:`VisualOdometry`.
    ``frontend`` and ``estimator`` (a callable as :func:`estimator_for` returns) replace the configured ones."""
    cfg = config or VOConfig()
    if resolve_backend(cfg) == "window":
        from vo.tracking import WindowedVO

        return WindowedVO(K, image_size, dist, cfg, T_world_first=T_world_first, frontend=frontend,
                          estimator=estimator)
    return VisualOdometry(K, image_size, dist, cfg, T_world_first=T_world_first, frontend=frontend,
                          estimator=estimator)


class VisualOdometry:
    """Frame-to-keyframe monocular VO. Feed images in order with :meth:`process`; one FrameResult each.

    ``T_world_first`` is the pose given to the first frame (identity, or the first GT pose so that estimate
    and ground truth share a frame in recordings). ``frontend`` may be passed ready-made (tests inject
    faulty ones); otherwise it is built from ``config.frontend``. The scale of each step comes from the
    strategy of ``config.scale`` (:mod:`vo.scale_modes`, ``self.scale_mode``).
    """

    def __init__(self, K, image_size, dist=None, config: VOConfig | None = None, *, T_world_first=None,
                 frontend: Frontend | None = None, estimator=None):
        self.cfg = config or VOConfig()
        self.cfg.validate()
        self.estimator = estimator or estimator_for(self.cfg)
        self.K = np.asarray(K, dtype=np.float64)
        self.image_size = (int(image_size[0]), int(image_size[1]))
        self.frontend = frontend or make_frontend(self.cfg.frontend, self.K, self.image_size, dist,
                                                  **self.cfg.frontend_options)
        self.rng = np.random.default_rng(self.cfg.seed)
        # off-chain estimates (frames that do not become keyframes) draw from their own stream, so that
        # estimating them leaves the keyframe chain's random draws, and so its poses, unchanged
        self.rng_offchain = np.random.default_rng(None if self.cfg.seed is None else [int(self.cfg.seed), 1])
        self.T_first = np.eye(4) if T_world_first is None else np.asarray(T_world_first, dtype=np.float64)
        from vo.scale_modes import make_scale_mode  # (vo.scale_modes imports this module's helpers)

        self.scale_mode = make_scale_mode(self.cfg.scale, self.K)
        from vo.motion import MotionState  # (these import this module's helpers)
        from vo.offchain import OffchainPoses

        self.offchain = OffchainPoses(self.cfg, self._estimate, self.scale_mode, self.rng_offchain)
        self.motion = MotionState()  # the previous frame's pose and the motion into it
        self.last_scale = 1.0
        self._started = False
        self._initialised = False  # a first pair with enough parallax has been accepted
        self.kf = KeyframeState()
        self._motion_dir = None  # unit direction of the last keyframe pair's motion, in its first camera
        self._cur_matches = None  # the frame's matches while it is processed (for _finish)
        self._cur_gt = None  # ... and its ground-truth pose (held with it when it waits for the first pair)
        # frames after a break of the track chain are held until the camera height rescales them
        self.height = HeightSegment.from_config(self.cfg)
        # frames whose poses may still change (provisional), released in order (take_released)
        self.held = HeldFrames(self.cfg.max_pending_frames)

    # -- helpers -----------------------------------------------------------------------------------------
    def _finish(self, res: FrameResult, t0: float) -> FrameResult:
        T = _orthonormalise(res.T_world_cam)
        res.T_world_cam = T
        m = self._cur_matches
        self._cur_matches = None
        # an off-chain frame whose translation the map could not measure yet (before the first pair, or
        # after a break of the track chain: its tracks have no points) waits for the next pair's map
        # (with the gt scale, frames before the first pair wait too: their motion is too small for a direction
        # of its own, the first pair's direction then places them at their ground-truth distance)
        waits = self.scale_mode.waits(self._initialised, res.scale_measured)
        revisable = (waits and not res.keyframe and res.status in ("low_parallax", "pure_rotation")
                     and m is not None and len(m) >= self.cfg.min_matches)
        if revisable or len(self.held) or self.height.active:  # later frames wait too (order kept)
            self._hold(res, m if revisable else None, self._cur_gt if revisable else None)
        self._cur_gt = None
        self.motion.advance(T)
        res.time_s = time.perf_counter() - t0
        if res.status == "failed":
            log.warning("frame %d: %s", res.index, res.message)
        elif res.status in ("low_parallax", "pure_rotation"):
            log.info("frame %d: %s", res.index, res.message)
        return res

    def _set_keyframe(self, index, T, gt_pose, depth) -> None:
        if len(self.held) and not self.height.active:  # frames held for the next pair's map refer to the old
            self.held.release_all()  # keyframe: they keep their poses
        self.kf = KeyframeState(index, T, gt_pose, depth, len(self.frontend.current_keypoints()))

    def _degrade(self, res: FrameResult, why: str, gt_pose, depth, restart_keyframe: bool = True) -> FrameResult:
        """Constant-velocity pose for a frame whose motion could not be estimated."""
        res.status = "failed"
        res.message = why
        res.T_world_cam = self.motion.guess()
        res.scale = self.last_scale
        if restart_keyframe:
            try:
                self.frontend.accept(None)
            except Exception as exc:  # a broken front end must not stop the run
                log.warning("frame %d: front end could not restart: %s", res.index, exc)
            self._set_keyframe(res.index, res.T_world_cam, gt_pose, depth)
            self.scale_mode.break_chain()
        return res

    def _estimate(self, m: Matches, rng: np.random.Generator | None = None) -> PoseEstimate:
        return self.estimator(m.ref, m.cur, self.K, m.scores, self.rng if rng is None else rng)

    def _points(self, est: PoseEstimate, m: Matches):
        return pair_points(est, m, self.K)

    def take_released(self, final: bool = False) -> list[FrameResult]:
        """Held-back frames whose poses are now final, oldest first (``final``: all still held, as they are).

        With the triangulation (or gt) scale, frames before the first pair come back from :meth:`process`
        with ``provisional=True`` and the first keyframe's pose; once the first pair is accepted each is
        estimated against the first keyframe and scaled on the new map (gt: its ground-truth distance), or
        keeps that pose when it cannot be, and is released here. So are off-chain frames whose translation
        the map could not measure (posed on the next pair's map) and the frames of a height-correction
        segment (rescaled). Frames that come after a held one are held too, so the released frames are in
        order. A caller that writes poses as it goes holds provisional frames until released.
        """
        if final:
            self.held.release_all()
        return self.held.take_released()

    def _revise_pending(self) -> None:
        """Pose the held frames matched to the current keyframe on the map of the pair just measured (the
        keyframe is not yet replaced): each is estimated against the keyframe like an off-chain frame."""
        note = ("; pose estimated against the first keyframe after the first pair" if not self._initialised else
                "; pose estimated against its keyframe on the next pair's map")
        self.held.revise(self.kf.index, lambda m, g, r: self.offchain.pose(self.kf, self._motion_dir, m, g, r), note)

    # -- height correction of a segment whose scale came from a prior ----------------------------------
    def _rescale_segment(self, res: FrameResult, c) -> None:
        """Apply a :class:`vo.height_segment.Correction`: the held frames, this one (``res``), the loop's
        motion state and the track map scaled by ``c.lam`` about ``c.C``; the held frames are released."""
        lam, C = c.lam, c.C
        log.info("frame %d: scale of frames %d..%d corrected by %.4f (camera height above the ground plane)",
                 res.index, c.start, res.index, lam)

        def move(T):
            T = T.copy()
            T[:3, 3] = C + lam * (T[:3, 3] - C)
            return T

        for r in self.held.results():
            r.T_world_cam = move(r.T_world_cam)
            if r.points_world is not None:
                r.points_world = C + lam * (r.points_world - C)
            r.message += f"; scale corrected x{lam:.4f} (ground-plane height)"
        res.T_world_cam = move(res.T_world_cam)
        if res.points_world is not None:
            res.points_world = C + lam * (res.points_world - C)
        res.message = f"scale of frames {c.start}..{res.index} corrected x{lam:.4f} (ground-plane height)"
        self.motion.rescale(lam, C)
        self.scale_mode.track_map.rescale_about(C, lam)
        self.last_scale *= lam
        res.scale *= lam
        self.held.release_all()

    def _hold(self, res: FrameResult, m: Matches | None, gt_pose=None) -> None:
        """Keep a frame whose pose may still change: before the first pair it is re-estimated then (with its
        matches ``m``), in a height-correction segment it is rescaled, else it only keeps its place in the
        order (``m`` None). At most ``max_pending_frames`` are held."""
        if self.held.cap <= 0:
            return
        if self.held.full() and self.height.active:  # no correction in time: keep the prior
            self.height.cancel()
            self.held.release_all()
            return  # this frame goes out right after them
        self.held.hold(res, m, self.kf.index, gt_pose)

    # -- the step ----------------------------------------------------------------------------------------
    def process(self, index: int, timestamp: float, image: np.ndarray | None, *, gt_pose=None, depth=None,
                error: str | None = None) -> FrameResult:
        """Estimate the pose of one frame. ``image=None`` (with ``error``) marks an unreadable frame."""
        t0 = time.perf_counter()
        if gt_pose is not None and not np.all(np.isfinite(gt_pose)):
            gt_pose = None
        res = FrameResult(index=index, timestamp=float(timestamp), T_world_cam=np.eye(4), status="ok")
        return self._finish(self._step(res, image, gt_pose, depth, error), t0)

    def _step(self, res: FrameResult, image, gt_pose, depth, error) -> FrameResult:
        """Track, then dispatch: first frame, low parallax, pure rotation, keyframe pair, or degraded."""
        if image is None:
            if not self._started:
                # nothing to continue from yet: the first readable frame will start the map here
                res.status, res.message = "failed", error or "unreadable image"
                res.T_world_cam = self.T_first.copy()
                return res
            return self._degrade(res, error or "unreadable image", gt_pose, depth, restart_keyframe=False)
        try:
            m = self.frontend.track(image)
        except Exception as exc:
            if not self._started:
                res.status, res.message, res.T_world_cam = "failed", f"front end failed: {exc}", self.T_first.copy()
                return res
            return self._degrade(res, f"front end failed: {exc}", gt_pose, depth)
        self._cur_matches = m
        self._cur_gt = gt_pose
        res.num_matches = len(m)
        res.num_features = m.num_features
        res.keypoints = m.cur
        if not self._started:
            return self._first(res, gt_pose, depth)
        if len(m) < self.cfg.min_matches:
            return self._degrade(res, f"too few matches ({len(m)} < {self.cfg.min_matches})", gt_pose, depth)
        res.median_flow = m.median_flow()
        # only the triangulation scale depends on the first pair (it fixes the unit and the first points)
        waiting = not self._initialised and self.scale_mode.first_pair_fixes_unit
        need_flow = self.cfg.init_parallax_px if waiting else self.cfg.min_parallax_px
        if res.median_flow < need_flow:
            return self._low_parallax(res, m, gt_pose, need_flow, waiting)
        try:
            est = self._estimate(m)
        except Exception as exc:  # never let one bad frame stop the run
            return self._degrade(res, f"estimation failed: {type(exc).__name__}: {exc}", gt_pose, depth)
        res.iterations = est.num_iterations
        res.num_inliers = est.num_inliers
        res.inlier_ratio = est.num_inliers / max(len(m), 1)
        res.inlier_mask = est.inliers if est.inliers.shape[0] == len(m) else None
        if est.degenerate == "no_motion":
            res.status = "low_parallax"
            res.message = "low parallax (estimator: no motion)"
            res.T_world_cam = self.kf.T.copy()
            res.scale = self.last_scale
            self.frontend.skip()
            return res
        if not est.success:
            return self._degrade(res, f"no pose: {est.message or 'estimator failed'}", gt_pose, depth)
        need = max(self.cfg.min_inliers, int(np.ceil(self.cfg.min_inlier_ratio * len(m))))
        if est.num_inliers < need:
            return self._degrade(res, f"too few inliers ({est.num_inliers} < {need} of {len(m)})", gt_pose, depth)
        if est.degenerate == "pure_rotation":
            return self._pure_rotation(res, est, m, gt_pose, depth)
        if est.cheirality_count < self.cfg.min_cheirality_ratio * est.num_inliers:
            return self._degrade(
                res, f"no cheirality majority ({est.cheirality_count} of {est.num_inliers} inliers in front)",
                gt_pose, depth)
        return self._keyframe_pair(res, est, m, gt_pose, depth)

    def _first(self, res: FrameResult, gt_pose, depth) -> FrameResult:
        """The first readable frame: the first keyframe, at ``T_world_first``."""
        self._started = True
        res.status, res.keyframe, res.message = "first", True, "first frame"
        res.T_world_cam = self.T_first.copy()
        self.frontend.accept(None)
        self._set_keyframe(res.index, res.T_world_cam, gt_pose, depth)
        res.num_features = len(self.frontend.current_keypoints())
        res.keypoints = self.frontend.current_keypoints()
        return res

    def _low_parallax(self, res: FrameResult, m: Matches, gt_pose, need_flow: float, waiting: bool) -> FrameResult:
        """A frame with median flow below ``need_flow`` keeps the keyframe; its own pose is estimated against
        it, or moved along the last direction of motion, or (``waiting`` for the first pair) the keyframe's."""
        res.status = "low_parallax"
        res.message = f"low parallax (median flow {res.median_flow:.2f} px < {need_flow} px" + \
            (", waiting for the first pair" if waiting else "") + ")"
        res.T_world_cam = self.kf.T.copy()
        res.scale = self.last_scale
        T = None
        if not waiting and res.median_flow >= self.cfg.skip_pose_min_flow_px:
            T = self.offchain.estimated(self.kf, m, gt_pose, res)
            if T is not None:
                res.message += "; pose estimated against the keyframe, keyframe kept"
        if T is None and not waiting:
            T = self.offchain.along_motion(self.kf, self._motion_dir, m, gt_pose, res)
            if T is not None:
                res.message += "; moved along the last direction of motion, keyframe kept"
        if T is not None:
            res.T_world_cam = T
        self.frontend.skip()
        return res

    def _pure_rotation(self, res: FrameResult, est: PoseEstimate, m: Matches, gt_pose, depth) -> FrameResult:
        """A rotation explains the matches: the rotation (and E's scaled translation); the keyframe is kept
        while the rotation is moderate and its tracks survive, so a slow translation hidden under it builds
        up a measurable baseline; else the frame starts a new keyframe."""
        res.status = "pure_rotation"
        res.T_world_cam = self.kf.T @ _inv(_pose(est.R, np.zeros(3)))
        res.scale = self.last_scale
        angle = float(np.degrees(np.arccos(np.clip((np.trace(est.R) - 1.0) / 2.0, -1.0, 1.0))))
        if angle > self.cfg.rotation_keyframe_deg or len(m) < 0.5 * self.kf.features:
            res.keyframe = True
            res.message = f"pure rotation ({angle:.1f} deg): rotation updated, new keyframe"
            res.T_world_cam = self.offchain.rotation_pose(self.kf, est, m, gt_pose, res)
            self.frontend.accept(est.inliers if res.inlier_mask is not None else None)
            self._set_keyframe(res.index, res.T_world_cam, gt_pose, depth)
            # the tracks' world points stay valid (the camera centre did not move); pair points do not
            self.scale_mode.rotation_keyframe()
        else:
            res.message = f"pure rotation ({angle:.1f} deg): rotation updated, keyframe kept"
            res.T_world_cam = self.offchain.rotation_pose(self.kf, est, m, gt_pose, res)
            self.frontend.skip()
        return res

    def _keyframe_pair(self, res: FrameResult, est: PoseEstimate, m: Matches, gt_pose, depth) -> FrameResult:
        """A keyframe pair: scaled by the scale mode, its points handed out, the held frames posed on its map
        (or rescaled by a height correction); the frame becomes the keyframe."""
        X, idx = self._points(est, m)
        s, measured = self.scale_mode.pair(self.kf, est, m, X, idx, gt_pose, self.last_scale)
        self.last_scale = s
        res.scale, res.scale_measured = s, measured
        t = est.t / max(np.linalg.norm(est.t), 1e-300)
        res.T_world_cam = self.kf.T @ _inv(_pose(est.R, s * t))
        self._motion_dir = -(est.R.T @ t)  # direction of motion in the keyframe's camera frame
        if X.shape[0]:
            step = max(1, X.shape[0] // self.cfg.max_points_world)
            Xs = X[::step] * s
            res.points_world = Xs @ self.kf.T[:3, :3].T + self.kf.T[:3, 3]
        if self.scale_mode.track_map is not None and self.cfg.height_correction and self._initialised:
            c = self.height.observe(self.scale_mode.track_map, self.kf.T, res.T_world_cam, res.index)
            if c is not None:
                self._rescale_segment(res, c)
        res.status, res.keyframe = "ok", True
        if len(self.held):  # the map exists now: pose the frames that waited for it
            self._revise_pending()
            if not self.height.active:  # (a height-correction segment keeps holding them: it rescales them)
                self.held.release_all()
        self._initialised = True
        self.frontend.accept(est.inliers if res.inlier_mask is not None else None)
        self._set_keyframe(res.index, res.T_world_cam, gt_pose, depth)
        return res
