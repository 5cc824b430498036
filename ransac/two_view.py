"""Robust two-view geometry: relative pose, essential and fundamental matrices (public API).

Conventions
- Image points are **pixels** (N, 2) at this API; they are normalised inside (x_n = K^-1 [u, v, 1]).
- Relative pose: X2 = R @ X1 + t maps camera-1 coordinates into camera 2; ``t`` has unit norm
  (monocular scale is unknown); E = [t]x R, so x2n^T E x1n = 0; F = K2^-T E K1^-1.
- ``threshold`` is in pixels and bounds the Sampson distance (not squared: inliers have r <= threshold,
  the rule OpenCV's USAC flags use too). For the essential matrix it is converted to normalised units as
  ``threshold / f_mean`` with f_mean the mean of fx, fy of K1 and K2 (OpenCV does the same with its single
  camera matrix). With ``scoring="magsac"`` it is the largest plausible inlier residual (MAGSAC++,
  :mod:`ransac.magsac`). Every model's definition, and how it relates to OpenCV's: ``docs/thresholds.md``.
- Too few correspondences (< 5 for the five-point solver, < 8 for eight-point, < 7 / 8 for F) are
  *not* an exception: the result has ``success=False`` and ``degenerate="too_few_points"``, so a
  tracker can react; nor is a consensus no better than chance (``degenerate="not_significant"``,
  :mod:`ransac.significance`). Malformed input (wrong shape, NaN/inf, mismatched lengths, singular K,
  bad options) raises ``ValueError`` naming the argument; an unknown keyword ``TypeError`` naming the
  function called. Every function below lists its keyword options.

Pipeline of :func:`estimate_relative_pose`: (1) no-motion check (most points static); (2) the engine
(:func:`ransac.ransac`) with :class:`ransac.models.essential.EssentialModel` (five- or eight-point
minimal solver, fused Sampson scoring, a pretest on min(100, N//4) rows for N >= 200, LO refits polished
by LM on the Sampson error; with ``refine`` LO only below 40% inliers); (3) with ``refine=True``: the cheirality-correct
decomposition of E, then robust LM on the Sampson inliers (within 2x the threshold when RANSAC found >= 40%
inliers) that lie in front of both cameras (re-selected each round), and a local search (minimal samples of
the inliers, best candidates polished) below 35% inliers, below 80 inliers or when the inliers' parallax is
small; the cost compared is MSAC with an inlier behind a camera counted as an outlier, never worse than the
RANSAC model's; then, where the inliers' measured noise is well below the threshold, the same refinement at
a loss scale of twice that noise (a truncated Cauchy cost compared);
(4) degeneracy: a rotation-only model and a homography fitted to the inliers (pure rotation -> R from the
rotation, t = 0; planar -> reported, the E pose kept), each after a cheap pre-check; (5) cheirality (the
decomposition of E with most inliers in front of both cameras; voted on <= 256 random inliers) and
triangulation.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ransac import _precompile
from ransac._repr import result_repr
from ransac._checks import (as_points, check_camera_matrix, check_choice, check_int, check_positive,
                            check_probability, check_same_length, make_rng)
from ransac.geometry import (_proper_rotation, decompose_essential, fit_rotation_kernel, rotation_inliers_kernel,
                             skew)

__all__ = ["RelativePoseResult", "EssentialResult", "FundamentalResult", "RelativePoseOptions",
           "FundamentalOptions", "DEFAULT_RELATIVE_POSE_OPTIONS", "DEFAULT_FUNDAMENTAL_OPTIONS",
           "estimate_relative_pose", "find_essential", "find_fundamental", "recover_pose"]

@dataclass(frozen=True)
class RelativePoseOptions:
    """Tuning of :func:`estimate_relative_pose` (and of :func:`find_essential`: ``pretest_rows``,
    ``nonlinear_lo``), with the measured defaults; pass ``options=RelativePoseOptions(...)`` or
    ``dataclasses.replace(DEFAULT_RELATIVE_POSE_OPTIONS, front_band=1.0)``. Thresholds below are multiples
    of the (normalised) Sampson threshold unless they say otherwise.
    """
    #: a point is "static" when it moved less than the threshold; this share of static points means no motion
    no_motion_static_fraction: float = 0.5
    #: degeneracy checks: share of the E inliers a rotation (or homography) must explain
    pure_rotation_ratio: float = 0.85
    planar_ratio: float = 0.85
    #: the degeneracy ratios are measured on at most this many (random) inliers
    degeneracy_rows: int = 300
    #: cheap pre-checks skip the full rotation / homography fits when a first estimate explains less than this
    #: fraction of the ratio needed (E's rotation refitted to the inliers; the best 4-point homography)
    precheck_fraction: float = 0.5
    precheck_band: float = 8.0
    #: the cheirality vote (four decompositions of E, all triangulated) uses at most this many random inliers;
    #: the chosen pose then triangulates every inlier
    cheirality_rows: int = 256
    #: transfer errors (rotation, homography) are 2-D and carry the noise of both images: their inlier band
    #: is this multiple of the (1-D, Sampson) threshold
    transfer_threshold_factor: float = 2.0
    #: robust loss of the final refinement and its iterations
    refine_loss: str = "cauchy"
    refine_iterations: int = 10
    #: after the refinement at scale = threshold (and the local search), a second one at the measured noise:
    #: loss scale s = this x sigma, sigma = 1.4826 x the median |Sampson residual| of the inliers in front
    #: (re-measured each round; rounds kept only when they lower the truncated Cauchy cost at s, see
    #: _polish_noise): real matches are often far tighter than the threshold, with a sparse tail up to it
    #: (docs/defaults.md). None: off
    refine_scale_sigmas: float | None = 2.0
    #: ... and only where s is below this multiple of the threshold (at sigma = threshold / 2, the synthetic
    #: benchmark's noise, s is the threshold already and this stage would only cost time)
    refine_scale_max: float = 0.75
    #: rounds of the final cheirality-filtered refinement (rows re-selected each round, see _polish_front)
    front_rounds: int = 4
    #: ... and it stops once a round lowers that cost by less than this fraction
    front_min_gain: float = 1e-3
    #: the refinement's rows (and the cost it compares) use this multiple of the threshold where RANSAC found
    #: at least front_band_min_ratio inliers (the robust loss keeps scale = threshold): the tails of the inlier
    #: noise (~16% of the inliers at sigma = thr / 2) then still count. With more outliers the wider band lets
    #: in more of them than it gains (measured at N = 4000, 70% outliers), and the band is the threshold itself
    front_band: float = 2.0
    front_band_min_ratio: float = 0.4
    #: ... and an inlier behind a camera still counts when its rays' parallax (sin) is below this multiple of
    #: the threshold: its depth sign is noise (small baselines, far points), and dropping it biased the pose
    front_min_parallax: float = 4.0
    #: engine pretest (rows scored first; only hypotheses plausible there are fully scored): min(this, N // 4)
    #: for N >= 200
    pretest_rows: int = 100
    #: local search after RANSAC (see _local_search), by the inlier ratio of the polished pose: (below this
    #: ratio, minimal samples per round, rounds); none above the last ratio (measured: no gain there, only time)
    search_tiers: tuple = ((0.25, 400, 3), (0.35, 80, 1))
    #: ... and (samples, rounds) at any inlier ratio when the inliers' median parallax (sin of the ray angle)
    #: is below this multiple of the threshold (normalised units)
    search_low_parallax: float = 6.0
    search_low_parallax_tier: tuple = (100, 2)
    #: ... and (samples, rounds) = the last two when the polished pose has fewer inliers than the first (and no
    #: tier above applies): with so few points an all-inlier sample can still lead to a wrong basin
    #: (docs/defaults.md). None: off
    search_few_inliers: tuple | None = (80, 80, 1)
    search_polish: int = 2
    search_band: float = 4.0
    search_sample_band: float = 1.0
    #: LO-RANSAC refits of E are polished by a few LM steps on the Sampson error (see EssentialModel)
    nonlinear_lo: bool = True
    #: LO-RANSAC only for a best model with at most this inlier ratio (above it the loop stops after a few
    #: dozen samples and the final refinement does LO's work once; measured faster, as accurate); with refine
    lo_max_inlier_ratio: float = 0.4


@dataclass(frozen=True)
class FundamentalOptions:
    """Tuning of :func:`find_fundamental`, with the measured defaults (``options=FundamentalOptions(...)``;
    the measurements behind them: docs/defaults.md). Multiples are of the pixel threshold."""
    #: LO refits and the final refinement of F are polished by Levenberg-Marquardt on the Sampson error of
    #: their rows (ransac.solvers.fundamental_lm); False: the linear eight-point fit (an algebraic error) only
    nonlinear: bool = True
    #: ... with a Cauchy loss of scale (this x threshold) in that LM: the rows a refit gets reach to the
    #: threshold (LO: 3x), and at full weight the outliers near it pull F. None: least squares
    nonlinear_loss_scale: float | None = 0.5
    #: (MSAC / RANSAC scoring) a batch without a new best still has its best candidate locally optimised when
    #: its cost is within (1 + this) of the best (at most ransac.engine.LO_NEAR_MAX_RUNS times), so that the
    #: search does not keep an LO-polished model of a worse basin. Not with scoring="magsac". None: off
    lo_near_best: float | None = 0.5
    #: with ``nonlinear``: LO threshold factors and final refits (ransac.refine.local_optimize) of the
    #: LM-polished fits: two steps and one final refit, as for E
    lo_factors: tuple = (3.0, 1.0)
    lo_final_iterations: int = 1
    #: engine pretest rows, min(this, N // 4) for N >= 200
    pretest_rows: int = 100
    #: the oriented epipolar constraint (ransac.models._oriented; Chum, Werner, Matas 2004): a 7- / 8-point F
    #: that puts its own sample on both sides of its epipoles is dropped, and a correspondence on the other
    #: side than F's (the side of lower MSAC cost) is an outlier however close to its epipolar line -- no point
    #: in front of both cameras explains it -- in the scoring (MSAC / RANSAC), the LO and final refits and the
    #: returned mask (docs/thresholds.md). Not with scoring="magsac" (it would make magsac's F1 depend more on
    #: the threshold, docs/defaults.md). False: the plain Sampson rule
    oriented: bool = True
    #: ... points within this multiple of the threshold of an epipole (either image) count on both sides: there
    #: the side is noise
    oriented_epipole_band: float = 2.0
    #: (MSAC / RANSAC scoring) spatial coherence of the returned mask (ransac.models._coherence; the labelling of
    #: Graph-Cut RANSAC, Barath & Matas 2018, that OpenCV's USAC_ACCURATE uses in its LO): a row within the
    #: threshold stays an inlier only where the labelling energy sum D_i + lambda * #(disagreeing edges of the
    #: k-NN graph in (x1, y1, x2, y2)), minimised by ICM, keeps it one -- a mismatch near its epipolar line whose
    #: nearest correspondences are outliers is dropped (where outliers are the majority the pairwise term is centred
    #: on the inlier ratio, so spatially random labels push nothing out). F is not changed, and no row beyond the
    #: threshold becomes an inlier (docs/thresholds.md). The weight lambda of a disagreeing edge (the data term
    #: of an outlier is 1); None: off
    coherence_lambda: float | None = 0.15
    #: ... the neighbours per row of that graph (an edge when either row is among the other's k nearest)
    coherence_neighbours: int = 8
    #: ... the labelling's data term reaches to this multiple of the threshold (OpenCV's GC uses 1.5): a row
    #: between the threshold and it is no returned inlier, but its label supports its neighbours
    coherence_band: float = 1.5

    def __post_init__(self):
        def bad(name, rule):
            raise ValueError(f"FundamentalOptions.{name} must be {rule}, got {getattr(self, name)!r}")

        def number(x, lo, strict):
            return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and \
                (x > lo if strict else x >= lo)

        for name in ("nonlinear", "oriented"):
            if not isinstance(getattr(self, name), bool):
                bad(name, "True or False")
        for name in ("nonlinear_loss_scale", "lo_near_best", "coherence_lambda"):
            v = getattr(self, name)
            if v is not None and not number(v, 0.0, strict=True):
                bad(name, "a finite number > 0 or None")
        if not number(self.oriented_epipole_band, 0.0, strict=False):
            bad("oriented_epipole_band", "a finite number >= 0")
        if not number(self.coherence_band, 1.0, strict=False):
            bad("coherence_band", "a finite number >= 1 (the data term must reach the threshold)")
        for name, lo in (("coherence_neighbours", 1), ("lo_final_iterations", 0), ("pretest_rows", 0)):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < lo:
                bad(name, f"an integer >= {lo}")


DEFAULT_RELATIVE_POSE_OPTIONS = RelativePoseOptions()
DEFAULT_FUNDAMENTAL_OPTIONS = FundamentalOptions()


def _check_options(options, cls, default):
    if options is None:
        return default
    if not isinstance(options, cls):
        raise ValueError(f"options must be a {cls.__name__} (or None for the defaults), got {type(options).__name__}")
    return options


# ----------------------------------------------------------------------------------------------- results
def _result_repr(res, model_names):
    names = ["success", *model_names, "num_inliers", "inlier_ratio", "num_iterations", "stop_reason"]
    if res.degenerate is not None:
        names.append("degenerate")
    return result_repr(res, names + ["message"])


@dataclass(repr=False)
class RelativePoseResult:
    """Relative pose X2 = R @ X1 + t between two calibrated views (see the module docstring).

    R (3, 3), t (3,) unit norm (zeros for pure rotation or failure), E (3, 3) = [t]x R (the RANSAC E when
    pure rotation is reported), inliers (N,) bool. On failure R = I, t = 0, E = 0 and ``success`` is False
    with ``message``/``degenerate`` saying why. points3d (M, 3): triangulated inliers in front of both
    cameras, camera-1 frame, in units of |t| = 1; points3d_index (M,): their rows in the input.
    degenerate: None | "too_few_points" | "not_significant" | "no_motion" | "pure_rotation" | "planar";
    homography_ratio:
    homography inliers / E inliers (near 1 for planar scenes and pure rotation).
    For "pure_rotation" also what E itself says, for a caller that wants the slow translation a rotation
    can hide: essential_inliers (N,) bool (Sampson distance <= threshold), essential_R (3, 3) and
    essential_t (3,) unit norm (the decomposition most of them see in front of both cameras, None when
    none could be chosen) and essential_front: how many of the voting inliers (at most
    ``RelativePoseOptions.cheirality_rows``, evenly spaced) are in front with it.
    """
    R: np.ndarray
    t: np.ndarray
    E: np.ndarray
    inliers: np.ndarray
    num_inliers: int
    inlier_ratio: float
    num_iterations: int
    success: bool
    message: str
    stop_reason: str
    time_s: float
    cheirality_count: int = 0
    points3d: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    points3d_index: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    degenerate: str | None = None
    homography_ratio: float = 0.0
    num_models: int = 0
    info: dict = field(default_factory=dict)
    essential_inliers: np.ndarray | None = None
    essential_R: np.ndarray | None = None
    essential_t: np.ndarray | None = None
    essential_front: int = 0

    def __repr__(self) -> str:
        return _result_repr(self, ["R", "t"])


@dataclass(repr=False)
class EssentialResult:
    """Essential matrix E (3, 3) (normalised coordinates, x2n^T E x1n = 0) and its inliers (N,) bool."""
    E: np.ndarray | None
    inliers: np.ndarray
    num_inliers: int
    inlier_ratio: float
    num_iterations: int
    num_models: int
    success: bool
    message: str
    stop_reason: str
    time_s: float
    degenerate: str | None = None
    info: dict = field(default_factory=dict)

    def __repr__(self) -> str:
        return _result_repr(self, ["E"])


@dataclass(repr=False)
class FundamentalResult:
    """Fundamental matrix F (3, 3) in pixels (x2^T F x1 = 0, unit Frobenius norm) and its inliers (N,) bool."""
    F: np.ndarray | None
    inliers: np.ndarray
    num_inliers: int
    inlier_ratio: float
    num_iterations: int
    num_models: int
    success: bool
    message: str
    stop_reason: str
    time_s: float
    degenerate: str | None = None
    info: dict = field(default_factory=dict)

    def __repr__(self) -> str:
        return _result_repr(self, ["F"])


# ------------------------------------------------------------------------------------------------ inputs
def _points_pair(pts1, pts2):
    p1 = as_points(pts1, "pts1", 2)
    p2 = as_points(pts2, "pts2", 2)
    check_same_length(p1, p2, "pts1", "pts2")
    return p1, p2


def _cameras(K1, K2):
    K1 = check_camera_matrix(K1, "K1")
    K2 = K1 if K2 is None else check_camera_matrix(K2, "K2")
    return K1, K2


def _normalise(p: np.ndarray, K: np.ndarray, name: str) -> np.ndarray:
    """Normalised coordinates (N, 2) of pixels p (N, 2): K^-1 [u, v, 1], divided by its third entry."""
    Ki = np.linalg.inv(K)
    if Ki[2, 0] == 0.0 and Ki[2, 1] == 0.0 and Ki[2, 2] != 0.0:  # the usual K: an affine map
        return np.ascontiguousarray((p @ Ki[:2, :2].T + Ki[:2, 2]) / Ki[2, 2])
    h = np.column_stack([p, np.ones(len(p))]) @ Ki.T
    z = h[:, 2]
    if len(p) and np.any(np.abs(z) < 1e-12):
        raise ValueError(f"{name} maps some points to infinity (K has a non-standard last row)")
    return np.ascontiguousarray(h[:, :2] / z[:, None])


def _mean_focal(K1, K2) -> float:
    return float(np.mean(np.abs([K1[0, 0], K1[1, 1], K2[0, 0], K2[1, 1]])))


def _check_scores(scores, n):
    if scores is None:
        return None
    try:
        s = np.asarray(scores, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError("scores must be a numeric array with one value per correspondence") from None
    if s.shape != (n,):
        raise ValueError(f"scores must have shape ({n},) (one value per correspondence), got {s.shape}")
    if np.isinf(s).any():
        raise ValueError("scores contains inf (NaN is allowed and ranks last)")
    return s


def _default_pretest(n: int, rows: int = 100) -> int:
    """Rows the engine pre-tests each hypothesis on (0 = off): a quarter of N, at most ``rows``
    (options.pretest_rows), from N = 200 on (measured at N = 200: 50 rows as accurate, 6-16% faster at 50-70%
    outliers)."""
    return min(rows, n // 4) if n >= 200 else 0


#: engine options a two-view function sets itself or takes under its own name
_TAKEN = ("confidence", "max_iterations", "scores", "seed")


def _engine_options(confidence, max_iterations, scores, engine_kw, function):
    from ransac.engine import check_engine_options

    check_engine_options(engine_kw, function, _TAKEN)
    confidence = check_probability(confidence, "confidence")
    max_iterations = check_int(max_iterations, "max_iterations", 1)
    opts = dict(engine_kw)
    opts.setdefault("confidence", confidence)
    opts["confidence"] = confidence
    opts["max_iterations"] = max_iterations
    if scores is not None:
        opts["sampler"] = "prosac"
        opts["scores"] = scores
    return opts


def _run_engine(data, model, threshold, rng, opts):
    from ransac.engine import ransac

    return ransac(data, model, threshold, seed=rng, **opts)


def _res_get(res, name, default=None):
    return getattr(res, name, default)


# ----------------------------------------------------------------------------------------------- helpers
def _sampson_inliers(E, x1n, x2n, thr):
    from ransac.models.essential import sampson_residuals_kernel

    return sampson_residuals_kernel(np.ascontiguousarray(E, dtype=np.float64).reshape(1, 3, 3),
                                    x1n, x2n)[0] < thr


def _bearings(xn):
    b = np.column_stack([xn, np.ones(len(xn))])
    return b / np.linalg.norm(b, axis=1, keepdims=True)


def _rotation_inliers(R, x1n, x2n, thr):
    """Inlier masks (B, N) of rotations R (B, 3, 3): transfer distance (normalised units) below ``thr``."""
    return rotation_inliers_kernel(np.ascontiguousarray(R, dtype=np.float64),
                                   np.ascontiguousarray(x1n, dtype=np.float64),
                                   np.ascontiguousarray(x2n, dtype=np.float64), float(thr))


def _fit_rotation(x1n, x2n, thr, rng, n_samples=16):
    """Rotation-only model x2 ~ R x1 (pure camera rotation), robust: 2-point samples, then LS refits.

    Returns (R, inlier mask) with inliers within ``thr`` (normalised units, transfer distance).
    """
    n = len(x1n)
    if n < 2:
        return np.eye(3), np.zeros(n, dtype=bool)
    i = rng.integers(0, n, size=(n_samples, 2))
    i[:, 1] = (i[:, 0] + 1 + rng.integers(0, n - 1, size=n_samples)) % n
    x1n = np.ascontiguousarray(x1n, dtype=np.float64)
    x2n = np.ascontiguousarray(x2n, dtype=np.float64)
    return fit_rotation_kernel(_bearings(x1n), _bearings(x2n), x1n, x2n, np.ascontiguousarray(i), float(thr))


def _homography_support(p1, p2, thr_px, rng, n_samples=32, min_fraction=0.0):
    """Inliers (N,) of a homography fitted robustly to pixel correspondences (transfer error < thr_px).

    A cheap check, not a full RANSAC: ``n_samples`` four-point homographies scored at once, then two
    least-squares refits on the best one's inliers (enough to see whether ~85% of the points share one);
    the refits are skipped when the best sample explains less than ``min_fraction`` of the points.
    """
    n = len(p1)
    if n < 8:
        return np.zeros(n, dtype=bool)
    try:
        from ransac.models.homography import HomographyModel
    except ImportError:  # the homography model is another module's; without it no planarity check
        return np.zeros(n, dtype=bool)
    model = HomographyModel()
    data = np.ascontiguousarray(np.column_stack([p1, p2]))
    from ransac.sampling import floyd_sample

    samples = floyd_sample(rng, n, 4, n_samples)
    try:
        Hs, _ = model.minimal_fit(data, samples)
        if len(Hs) == 0:
            return np.zeros(n, dtype=bool)
        _, counts = model.score(Hs, data, thr_px, "ransac")
        H = Hs[int(np.argmax(counts))]
        inl = model.residuals(H[None], data)[0] < thr_px
        if inl.sum() < min_fraction * n:
            return inl
        for _ in range(2):
            if inl.sum() < 8:
                break
            H2 = model.fit(data[inl])
            if H2 is None:
                break
            new = model.residuals(np.asarray(H2)[None], data)[0] < thr_px
            if new.sum() <= inl.sum():
                inl = new if new.sum() == inl.sum() else inl
                break
            inl = new
        return inl
    except (ValueError, np.linalg.LinAlgError):
        return np.zeros(n, dtype=bool)


def _front_cost(R, t, x1n, x2n, thr, min_parallax=DEFAULT_RELATIVE_POSE_OPTIONS.front_min_parallax, scale=0.0):
    """(cost, rows) of the pose (R, t) with cheirality: MSAC sum(min(r^2, thr^2)) where a Sampson inlier
    triangulated behind either camera counts as an outlier (thr^2); rows = the inliers in front. With
    ``scale`` > 0 the truncated Cauchy cost of that scale instead (ransac.geometry.front_inlier_cost)."""
    from ransac.geometry import front_inlier_cost

    cost, use = front_inlier_cost(np.ascontiguousarray(R, dtype=np.float64),
                                  np.ascontiguousarray(t, dtype=np.float64), x1n, x2n, float(thr),
                                  min_parallax * float(thr), float(scale) ** 2)
    return float(cost), np.flatnonzero(use)


def _noise_sigma(R, t, x1n, x2n, thr, o=DEFAULT_RELATIVE_POSE_OPTIONS) -> float:
    """Robust noise level (normalised units) of the pose (R, t): 1.4826 x the median |Sampson residual| of
    its inliers (within ``thr``) in front of both cameras; 0 with fewer than 5 of them."""
    from ransac.refine_pose import sampson_residuals

    _, use = _front_cost(R, t, x1n, x2n, thr, o.front_min_parallax)
    if len(use) < 5:
        return 0.0
    h1 = np.column_stack([x1n[use], np.ones(len(use))])
    h2 = np.column_stack([x2n[use], np.ones(len(use))])
    return 1.4826 * float(np.median(np.abs(sampson_residuals(skew(t) @ R, h1, h2))))


def _polish_noise(R, t, x1n, x2n, thr, band=1.0, o=DEFAULT_RELATIVE_POSE_OPTIONS):
    """With ``o.refine_scale_sigmas`` = k: the refinement of :func:`_polish_front` again, at the loss scale
    s = min(thr, k sigma) of the measured noise (:func:`_noise_sigma`, re-measured each round) instead of the
    threshold, each round kept only when it lowers the truncated Cauchy cost at s (:func:`_front_cost` with
    ``scale``); nothing where s >= ``o.refine_scale_max`` x thr. Returns (R, t, info)."""
    from ransac.refine_pose import refine_relative_pose

    k = o.refine_scale_sigmas
    info = {}
    if k is None:
        return R, t, info
    rows_thr = band * thr
    for i in range(o.front_rounds):
        sigma = _noise_sigma(R, t, x1n, x2n, thr, o)
        if sigma <= 0.0:
            break
        s = min(thr, k * sigma)
        info.setdefault("noise_sigma_first", sigma)
        info["noise_scale"] = s
        if s >= o.refine_scale_max * thr:
            break
        cost, use = _front_cost(R, t, x1n, x2n, rows_thr, o.front_min_parallax, s)
        if len(use) < 5:
            break
        rr = refine_relative_pose(R, t, x1n[use], x2n[use], scale=s, loss=o.refine_loss,
                                  max_iterations=o.refine_iterations)
        if not rr.improved:
            break
        c, _ = _front_cost(rr.R, rr.t, x1n, x2n, rows_thr, o.front_min_parallax, s)
        if c >= cost:
            break
        R, t = rr.R, rr.t
        info["noise_rounds"] = i + 1
        if cost - c <= o.front_min_gain * cost:
            break
    return R, t, info


def _polish_front(R, t, x1n, x2n, thr, band=1.0, o=DEFAULT_RELATIVE_POSE_OPTIONS):
    """Robust LM (ransac.refine_pose) on the Sampson inliers of (R, t) (within ``band`` x ``thr``; the loss
    scale is ``thr``) that lie in front of both cameras.

    (R, t) must already be the cheirality-correct decomposition. Outliers that happen to lie within the
    threshold of their epipolar line mostly triangulate behind a camera (in forward motion: a point near
    the epipole of one image matched to a point anywhere in the other); left in, a handful of them pull
    the weakly determined epipole, and were the main error of the translation direction under forward
    motion. The rows are re-selected each round; returns (R, t, cost) with the cost of :func:`_front_cost`,
    never higher than the input's.
    """
    from ransac.refine_pose import refine_relative_pose

    scale = thr
    thr = band * thr
    cost, use = _front_cost(R, t, x1n, x2n, thr, o.front_min_parallax)
    prev = None
    for _ in range(o.front_rounds):
        if len(use) < 5 or (prev is not None and np.array_equal(use, prev)):
            break
        prev = use
        rr = refine_relative_pose(R, t, x1n[use], x2n[use], scale=scale, loss=o.refine_loss,
                                  max_iterations=o.refine_iterations)
        if not rr.improved:
            break
        c, u = _front_cost(rr.R, rr.t, x1n, x2n, thr, o.front_min_parallax)
        if c > cost:
            break
        converged = cost - c <= o.front_min_gain * cost
        R, t, cost, use = rr.R, rr.t, c, u
        if converged:
            break
    return R, t, cost


def _median_parallax(R, x1n, x2n, rows) -> float:
    """Median over ``rows`` of sin(angle between the two rays) under the rotation R (0 for no rows)."""
    if len(rows) == 0:
        return 0.0
    a = _bearings(x1n[rows])
    b = _bearings(x2n[rows]) @ R  # rows R^T f2: ray-2 directions in the camera-1 frame
    return float(np.median(np.linalg.norm(np.cross(a, b), axis=1)))


def _local_search(model, data, x1n, x2n, R, t, cost, thr, rng, band=1.0, tier=None, o=DEFAULT_RELATIVE_POSE_OPTIONS):
    """Explore around (R, t): minimal samples from its inliers, the best few candidates polished.

    Minimal samples of the inliers give hypotheses that are *not* tied to the current inlier set (LO
    refits are: an estimate's inliers are consistent with it); in forward motion the epipole is weakly
    determined and this finds lower-cost poses that LO alone misses. (R, t) must be cheirality-correct;
    candidates are settled by the cheirality vote, polished by :func:`_polish_front` and compared by
    :func:`_front_cost`. Returns (cost, R, t, rounds that improved), never a higher cost than the input's.
    """
    from ransac.geometry import choose_pose
    from ransac.sampling import floyd_sample

    improved_rounds = 0
    # low inlier ratios: RANSAC saw few all-inlier samples, so the search draws more
    inl = _sampson_inliers(skew(t) @ R, x1n, x2n, thr)
    ratio = inl.mean()
    tiers = [tr for tr in o.search_tiers if ratio < tr[0]] if tier is None else [(1.0,) + tuple(tier)]
    if not tiers and o.search_few_inliers is not None and inl.sum() < o.search_few_inliers[0]:
        tiers = [(1.0,) + tuple(o.search_few_inliers[1:])]
    if not tiers:
        return cost, R, t, 0
    _, n_samples, rounds = tiers[0]
    for _ in range(rounds):
        idx = np.flatnonzero(_sampson_inliers(skew(t) @ R, x1n, x2n, o.search_sample_band * thr))
        if len(idx) < 2 * model.sample_size:
            break
        samples = idx[floyd_sample(rng, len(idx), model.sample_size, n_samples)]
        Es, _ = model.minimal_fit(data, samples)
        if len(Es) == 0:
            break
        # rank the candidates on the rows near the current model only (the others are outliers to every
        # nearby candidate and add the same t^2 to each cost); the few polished ones compete on all rows
        near = _sampson_inliers(skew(t) @ R, x1n, x2n, o.search_band * thr)
        costs, _ = model.score(Es, np.ascontiguousarray(data[near]), thr, "msac")
        better = False
        for j in np.argsort(costs, kind="stable")[:o.search_polish]:
            vote = _vote_rows(_sampson_inliers(Es[j], x1n, x2n, thr), rng, o.cheirality_rows)
            if len(vote) < model.sample_size:
                continue
            Rj, tj, _ = choose_pose(Es[j], x1n[vote], x2n[vote])
            Rj, tj, cj = _polish_front(Rj, tj, x1n, x2n, thr, band, o)
            if cj < cost:
                cost, R, t, better = cj, Rj, tj, True
        if not better:
            break
        improved_rounds += 1
    return cost, R, t, improved_rounds


def _vote_rows(inl, rng, rows=DEFAULT_RELATIVE_POSE_OPTIONS.cheirality_rows):
    """Rows of the cheirality vote: the inliers, at most ``rows`` of them at random (sorted)."""
    idx = np.flatnonzero(inl)
    return idx if len(idx) <= rows else np.sort(rng.choice(idx, rows, replace=False))


def _essential_pose(E, inl, x1n, x2n, rows) -> dict:
    """E's own pose beside a pure-rotation verdict (see :class:`RelativePoseResult`): the cheirality vote of
    at most ``rows`` evenly spaced inliers (no random draw, so the caller's generator is not advanced)."""
    from ransac.geometry import choose_pose

    idx = np.flatnonzero(inl)
    out = {"essential_inliers": np.asarray(inl, dtype=bool).copy()}
    if idx.size == 0 or not np.all(np.isfinite(E)):
        return out
    if idx.size > rows:
        idx = idx[np.linspace(0, idx.size - 1, rows).astype(np.int64)]
    try:
        R, t, front = choose_pose(E, x1n[idx], x2n[idx])
    except Exception:
        return out
    out.update(essential_R=R, essential_t=t / max(np.linalg.norm(t), 1e-300), essential_front=int(np.sum(front)))
    return out


def _failure(n, t0, message, degenerate=None, stop_reason="no_valid_model", **kw):
    return RelativePoseResult(R=np.eye(3), t=np.zeros(3), E=np.zeros((3, 3)),
                              inliers=np.zeros(n, dtype=bool), num_inliers=0, inlier_ratio=0.0,
                              num_iterations=kw.pop("num_iterations", 0), success=False, message=message,
                              stop_reason=stop_reason, time_s=time.perf_counter() - t0,
                              degenerate=degenerate, **kw)


# ------------------------------------------------------------------------------------------------ public
def recover_pose(E, pts1, pts2, K1, K2=None, mask=None):
    """Pose (R, t) of an essential matrix by the cheirality test; pixels in, X2 = R @ X1 + t out.

    K1, K2 3x3 intrinsics (``K2`` defaults to K1). Of the four decompositions of E, the one with the most
    correspondences (rows of ``mask``, all when None) in front of both cameras is chosen. Returns ``(R (3,3), t (3,) unit, in_front (N,) bool, count)``
    where in_front is False outside ``mask`` and count = in_front.sum().
    """
    from ransac.geometry import choose_pose

    try:
        E = np.asarray(E, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError("E must be a numeric 3x3 matrix") from None
    if E.shape != (3, 3):
        raise ValueError(f"E must be a 3x3 matrix, got shape {E.shape}")
    if not np.isfinite(E).all():
        raise ValueError("E contains NaN or inf")
    if np.linalg.norm(E) == 0:
        raise ValueError("E is the zero matrix")
    p1, p2 = _points_pair(pts1, pts2)
    K1, K2 = _cameras(K1, K2)
    n = len(p1)
    if mask is None:
        m = np.ones(n, dtype=bool)
    else:
        m = np.asarray(mask)
        if m.shape not in ((n,), (n, 1)):
            raise ValueError(f"mask must have shape ({n},), got {m.shape}")
        m = m.reshape(n).astype(bool)
    x1n = _normalise(p1, K1, "K1")
    x2n = _normalise(p2, K2, "K2")
    idx = np.flatnonzero(m)
    front = np.zeros(n, dtype=bool)
    if len(idx) == 0:
        R, _, t = decompose_essential(E)
        return R, t, front, 0
    R, t, f = choose_pose(E, x1n[idx], x2n[idx])
    front[idx] = f
    return R, t, front, int(front.sum())


def find_essential(pts1, pts2, K1, K2=None, *, threshold=1.0, confidence=0.999, max_iterations=10000,
                   solver="5pt", scores=None, seed=None, options=None, **engine_kw) -> EssentialResult:
    """Robust essential matrix (no pose refinement) from pixel correspondences; see the module docstring.

    pts1, pts2 (N, 2) pixels; K1, K2 3x3 intrinsics (K2 defaults to K1). Keyword options: ``threshold``
    pixels (Sampson); ``confidence`` and ``max_iterations`` of the stopping rule; ``solver`` "5pt" |
    "8pt"; ``scores`` (N,) match qualities, higher is better, switch to PROSAC sampling; ``seed``;
    ``options`` a :class:`RelativePoseOptions` (its ``pretest_rows``, ``nonlinear_lo``; None = defaults).
    Engine options (``engine_kw``, passed to :func:`ransac.ransac`, see there): scoring, min_iterations,
    sampler, local_optimization, lo_max_inlier_ratio, refinement, pretest (default: a pretest on
    min(100, N // 4) rows from N = 200), batch_size, max_nfa.
    """
    t0 = time.perf_counter()
    p1, p2 = _points_pair(pts1, pts2)
    K1, K2 = _cameras(K1, K2)
    threshold = check_positive(threshold, "threshold")
    check_choice(solver, "solver", ("5pt", "8pt"))
    s = _check_scores(scores, len(p1))
    opts = _engine_options(confidence, max_iterations, s, engine_kw, "find_essential")
    o = _check_options(options, RelativePoseOptions, DEFAULT_RELATIVE_POSE_OPTIONS)
    rng = make_rng(seed)
    n = len(p1)
    need = 5 if solver == "5pt" else 8
    if n < need:
        return EssentialResult(None, np.zeros(n, bool), 0, 0.0, 0, 0, False,
                               f"too few points: {n} correspondences; the {solver} solver needs at least {need}",
                               "no_valid_model", time.perf_counter() - t0, "too_few_points")
    from ransac.models.essential import EssentialModel

    x1n = _normalise(p1, K1, "K1")
    x2n = _normalise(p2, K2, "K2")
    data = np.ascontiguousarray(np.column_stack([x1n, x2n]))
    thr = threshold / _mean_focal(K1, K2)
    opts.setdefault("pretest", _default_pretest(n, o.pretest_rows))
    res = _run_engine(data, EssentialModel(solver, nonlinear_scale=thr if o.nonlinear_lo else None), thr, rng, opts)
    inl = np.zeros(n, bool) if res.inliers is None else np.asarray(res.inliers, bool)
    E = None if res.model is None else np.asarray(res.model, dtype=np.float64)
    if E is not None:
        E = E / np.linalg.norm(E)
    return EssentialResult(E, inl, int(inl.sum()), float(inl.mean()) if n else 0.0, int(res.num_iterations),
                           int(_res_get(res, "num_models", 0)), bool(res.success and E is not None),
                           res.message, res.stop_reason, time.perf_counter() - t0, res.degenerate,
                           dict(_res_get(res, "info", {}) or {}))


def find_fundamental(pts1, pts2, *, threshold=1.0, confidence=0.999, max_iterations=10000, solver="7pt",
                     scores=None, seed=None, options=None, **engine_kw) -> FundamentalResult:
    """Robust fundamental matrix from pixel correspondences (x2^T F x1 = 0; Sampson threshold in pixels).

    Keyword options: ``threshold`` pixels (Sampson); ``confidence`` and ``max_iterations`` of the stopping
    rule; ``solver`` "7pt" (default; 1 or 3 candidates per sample) or "8pt"; ``scores`` (N,), higher is
    better, switch to PROSAC; ``seed``. F has unit Frobenius norm. LO refits and the final refit are
    polished by Levenberg-Marquardt on the Sampson error (:class:`FundamentalOptions`; ``options``). With MSAC /
    RANSAC scoring an inlier must also satisfy the oriented epipolar constraint (``FundamentalOptions.oriented``:
    a row on the other side of the epipoles is an outlier however close to its line), and the returned mask keeps
    only the rows within the threshold that a spatial-coherence labelling (``FundamentalOptions.coherence_lambda``:
    the neighbours in (x1, y1, x2, y2) of a mismatch are mostly outliers) keeps: ``info["coherence_removed"]``
    counts the rows it removed, and a mask it empties is ``success=False``. ``scoring="magsac"`` (an engine
    option) treats ``threshold`` as the largest plausible inlier residual (docs/thresholds.md).
    ``options``: a :class:`FundamentalOptions` (None = the documented defaults).
    Engine options (``engine_kw``, passed to :func:`ransac.ransac`, see there): scoring, min_iterations,
    sampler, local_optimization, lo_max_inlier_ratio, refinement, pretest (default: a pretest on
    min(100, N // 4) rows from N = 200), batch_size, max_nfa.
    """
    t0 = time.perf_counter()
    p1, p2 = _points_pair(pts1, pts2)
    threshold = check_positive(threshold, "threshold")
    check_choice(solver, "solver", ("7pt", "8pt"))
    s = _check_scores(scores, len(p1))
    opts = _engine_options(confidence, max_iterations, s, engine_kw, "find_fundamental")
    o = _check_options(options, FundamentalOptions, DEFAULT_FUNDAMENTAL_OPTIONS)
    rng = make_rng(seed)
    n = len(p1)
    need = 7 if solver == "7pt" else 8
    if n < need:
        return FundamentalResult(None, np.zeros(n, bool), 0, 0.0, 0, 0, False,
                                 f"too few points: {n} correspondences; the {solver} solver needs at least {need}",
                                 "no_valid_model", time.perf_counter() - t0, "too_few_points")
    from ransac.models.fundamental import FundamentalModel

    data = np.ascontiguousarray(np.column_stack([p1, p2]))
    magsac = opts.get("scoring", "msac") == "magsac"
    near = None if magsac else o.lo_near_best
    scale = None if o.nonlinear_loss_scale is None else o.nonlinear_loss_scale * threshold
    model = FundamentalModel(solver, nonlinear=o.nonlinear, lo_near_best=near, nonlinear_scale=scale,
                             lo_factors=o.lo_factors if o.nonlinear else None,
                             lo_final_iterations=o.lo_final_iterations if o.nonlinear else None,
                             oriented_threshold=threshold if o.oriented and not magsac else None,
                             oriented_radius=o.oriented_epipole_band * threshold)
    res = _run_engine(data, model, threshold, rng, opts)
    inl = np.zeros(n, bool) if res.inliers is None else np.asarray(res.inliers, bool)
    F = None if res.model is None else np.asarray(res.model, dtype=np.float64)
    success, message, degenerate = bool(res.success and F is not None), res.message, res.degenerate
    info = dict(_res_get(res, "info", {}) or {})
    if o.coherence_lambda is not None and not magsac and F is not None and inl.any():
        from ransac.engine import loop_message
        from ransac.models._coherence import coherent_mask

        r = model.residuals(F[None], data)[0]
        kept = inl & coherent_mask(data, r, threshold, o.coherence_neighbours, o.coherence_lambda, o.coherence_band)
        info["coherence_removed"] = removed = int(inl.sum() - kept.sum())
        inl = kept
        if removed and success:
            message = loop_message(res.stop_reason, int(res.num_iterations), opts["max_iterations"],
                                   opts["confidence"], int(inl.sum()), n) + \
                f" after the spatial-coherence mask removed {removed} within the threshold"
        if not inl.any():
            success, degenerate = False, "no_coherent_inliers"
            message = f"the spatial-coherence mask removed all {removed} inliers of the model; no model returned"
            F = None
    if F is not None:
        F = F / np.linalg.norm(F)
    return FundamentalResult(F, inl, int(inl.sum()), float(inl.mean()) if n else 0.0, int(res.num_iterations),
                             int(_res_get(res, "num_models", 0)), success, message, res.stop_reason,
                             time.perf_counter() - t0, degenerate, info)


def estimate_relative_pose(pts1, pts2, K1, K2=None, *, threshold=1.0, confidence=0.999, max_iterations=10000,
                           solver="5pt", scores=None, refine=True, planar_check=True, seed=None, options=None,
                           **engine_kw) -> RelativePoseResult:
    """Robust relative pose X2 = R @ X1 + t (|t| = 1) from pixel correspondences of two calibrated views.

    pts1, pts2 (N, 2) pixels; K1, K2 3x3 intrinsics (K2 defaults to K1). Keyword options: ``threshold``
    pixels (Sampson); ``confidence`` and ``max_iterations`` of the stopping rule (the engine's);
    ``solver`` "5pt" | "8pt"; ``scores`` (N,) match qualities, higher is better, switch to PROSAC;
    ``refine`` runs a robust (Cauchy, scale = threshold, then twice the measured noise where that is
    smaller: ``RelativePoseOptions.refine_scale_sigmas``) Levenberg-Marquardt refinement of (R, t) on the
    inliers; ``planar_check=False`` skips the homography test (``degenerate`` is then never "planar",
    ``homography_ratio`` only reflects the rotation test); ``seed`` makes the run reproducible.
    Engine options (``engine_kw``, passed to :func:`ransac.ransac`, see there): scoring, min_iterations,
    sampler, local_optimization, lo_max_inlier_ratio, refinement, pretest (default: a pretest on
    min(100, N // 4) rows from N = 200), batch_size, max_nfa.
    With ``refine`` the defaults of refinement (None: the final refinement above replaces it) and
    lo_max_inlier_ratio (``options.lo_max_inlier_ratio``) differ from the engine's. ``options``: a
    :class:`RelativePoseOptions` (tuning with documented, measured defaults; None = the defaults).
    After RANSAC: refinement, cheirality (pose with most points in front), triangulation, and the
    degeneracy checks (no motion, pure rotation, planar scene) of :class:`RelativePoseResult`.
    """
    t0 = time.perf_counter()
    p1, p2 = _points_pair(pts1, pts2)
    K1, K2 = _cameras(K1, K2)
    threshold = check_positive(threshold, "threshold")
    check_choice(solver, "solver", ("5pt", "8pt"))
    if not isinstance(refine, (bool, np.bool_)):
        raise ValueError(f"refine must be True or False, got {refine!r}")
    if not isinstance(planar_check, (bool, np.bool_)):
        raise ValueError(f"planar_check must be True or False, got {planar_check!r}")
    n = len(p1)
    s = _check_scores(scores, n)
    opts = _engine_options(confidence, max_iterations, s, engine_kw, "estimate_relative_pose")
    o = _check_options(options, RelativePoseOptions, DEFAULT_RELATIVE_POSE_OPTIONS)
    rng = make_rng(seed)
    need = 5 if solver == "5pt" else 8
    if n < need:
        return _failure(n, t0, f"too few points: {n} correspondences; the {solver} solver needs at least {need}",
                        "too_few_points")

    from ransac.geometry import choose_pose, triangulate
    from ransac.models.essential import EssentialModel

    f_mean = _mean_focal(K1, K2)
    thr = threshold / f_mean
    x1n = _normalise(p1, K1, "K1")
    x2n = _normalise(p2, K2, "K2")

    # no motion: most points did not move (measured in normalised units, so different K1, K2 are fine)
    flow = np.hypot(*(x2n - x1n).T)
    static = flow < thr
    if static.mean() >= o.no_motion_static_fraction:
        return _failure(n, t0, f"no motion: {int(static.sum())} of {n} points moved less than "
                        f"{threshold:g} px", "no_motion", stop_reason="degenerate")

    data = np.ascontiguousarray(np.column_stack([x1n, x2n]))
    opts.setdefault("pretest", _default_pretest(n, o.pretest_rows))
    if refine:  # the engine's final least-squares refit (and LO at high inlier ratios) is superseded below
        opts.setdefault("refinement", None)
        opts.setdefault("lo_max_inlier_ratio", o.lo_max_inlier_ratio)
    _precompile.start()  # cold cache: a helper process compiles the later-stage kernels meanwhile
    t_ransac = time.perf_counter()
    res = _run_engine(data, EssentialModel(solver, nonlinear_scale=thr if o.nonlinear_lo else None), thr, rng, opts)
    t_ransac = time.perf_counter() - t_ransac
    _precompile.wait()  # no-op unless that helper runs: load its kernels rather than compile them again
    info = {"engine": dict(_res_get(res, "info", {}) or {}), "ransac_time_s": t_ransac,
            "threshold_normalised": thr}
    if not res.success or res.model is None:
        return _failure(n, t0, res.message if res.degenerate else f"RANSAC found no essential matrix: {res.message}",
                        res.degenerate, stop_reason=res.stop_reason, num_iterations=int(res.num_iterations),
                        num_models=int(_res_get(res, "num_models", 0)), info=info)
    E = np.asarray(res.model, dtype=np.float64)
    E = E / np.linalg.norm(E)
    inl = np.asarray(res.inliers, dtype=bool)
    idx = np.flatnonzero(inl)

    # final refinement (see _polish_front): the cheirality-correct pose, robust LM on the inliers in front
    # of both cameras (re-selected each round), and at low inlier ratios a local search around the result
    chosen = None  # (R, t) with the cheirality already settled
    if refine and len(idx) >= need:
        t_ref = time.perf_counter()
        vote = _vote_rows(inl, rng, o.cheirality_rows)
        R, t, _ = choose_pose(E, x1n[vote], x2n[vote])
        band = o.front_band if inl.mean() >= o.front_band_min_ratio else 1.0
        cost0, _ = _front_cost(R, t, x1n, x2n, band * thr, o.front_min_parallax)
        R, t, cost1 = _polish_front(R, t, x1n, x2n, thr, band, o)
        cost, rounds = cost1, 0
        # little parallax (small baseline, distant scene): the Sampson cost is flat along t and LM stops in a
        # local minimum near the RANSAC pose, so the search runs whatever the inlier ratio
        low = _median_parallax(R, x1n, x2n, _vote_rows(inl, rng, o.cheirality_rows)) < o.search_low_parallax * thr
        cost, R, t, rounds = _local_search(EssentialModel(solver), data, x1n, x2n, R, t, cost1, thr, rng, band,
                                           tier=o.search_low_parallax_tier if low else None, o=o)
        R, t, noise = _polish_noise(R, t, x1n, x2n, thr, band, o)
        new = _sampson_inliers(skew(t) @ R, x1n, x2n, thr)
        if new.sum() >= need:
            inl = new
        chosen = (R, t)
        info["refine"] = {"front_cost_ransac": cost0, "front_cost_polished": cost1, "front_cost_final": cost,
                          "search_rounds_improved": rounds, **noise}
        info["refine_time_s"] = time.perf_counter() - t_ref
        E = skew(t) @ R
        E = E / np.linalg.norm(E)

    # degeneracy: does a rotation alone, or a homography, explain the E inliers as well? (ratios
    # estimated on at most DEGENERACY_ROWS random inliers)
    idx = np.flatnonzero(inl)
    n_inl = len(idx)
    sub = idx if n_inl <= o.degeneracy_rows else np.sort(rng.choice(idx, o.degeneracy_rows, replace=False))
    thr_transfer = o.transfer_threshold_factor * thr
    # pure rotation: one of E's two rotations is then the camera's, to within a degree or so (t absorbs the
    # rest), so it refitted by least squares to the bearings within PRECHECK_BAND times the band must explain
    # at least half of what the robust rotation fit has to; only then is that fit run
    m = max(len(sub), 1)
    b1, b2 = _bearings(x1n[sub]), _bearings(x2n[sub])
    x1s, x2s = np.ascontiguousarray(x1n[sub]), np.ascontiguousarray(x2n[sub])
    near12 = _rotation_inliers(np.stack(decompose_essential(E)[:2]), x1s, x2s, o.precheck_band * thr_transfer)
    near = near12[int(np.argmax(near12.sum(axis=1)))]
    rot_ratio = 0.0
    if near.sum() >= 2:
        R_ls = _proper_rotation(np.ascontiguousarray(b2[near].T @ b1[near]))[None]
        rot_ratio = float(_rotation_inliers(R_ls, x1s, x2s, thr_transfer)[0].sum() / m)
    R_rot = None
    if rot_ratio >= o.precheck_fraction * o.pure_rotation_ratio:
        R_rot, rot_inl = _fit_rotation(x1s, x2s, thr_transfer, rng)
        rot_ratio = max(rot_ratio, rot_inl.sum() / m)
    h_ratio = 0.0
    if planar_check:
        h_inl = _homography_support(p1[sub], p2[sub], o.transfer_threshold_factor * threshold, rng,
                                    min_fraction=o.precheck_fraction * o.planar_ratio)
        h_ratio = float(h_inl.sum() / max(len(sub), 1))
    info["rotation_ratio"] = float(rot_ratio)
    common = dict(num_iterations=int(res.num_iterations), stop_reason=res.stop_reason,
                  num_models=int(_res_get(res, "num_models", 0)), homography_ratio=max(h_ratio, float(rot_ratio)),
                  info=info)
    if rot_ratio >= o.pure_rotation_ratio and R_rot is not None:
        full = np.zeros(n, dtype=bool)
        # all points the rotation explains, not only the E inliers
        full[:] = _rotation_inliers(R_rot[None], x1n, x2n, thr_transfer)[0]
        if np.median(flow[full]) < thr:
            return _failure(n, t0, "no motion: the inliers moved less than the threshold", "no_motion",
                            stop_reason="degenerate", **{k: v for k, v in common.items()
                                                        if k != "stop_reason"})
        return RelativePoseResult(R=R_rot, t=np.zeros(3), E=E, inliers=full, num_inliers=int(full.sum()),
                                  **_essential_pose(E, inl, x1n, x2n, o.cheirality_rows),
                                  inlier_ratio=float(full.mean()), success=True,
                                  message=f"pure rotation: a rotation explains {rot_ratio:.0%} of the "
                                          f"{n_inl} essential-matrix inliers (no parallax; t is undetermined; "
                                          f"{int(full.sum())}/{n} inliers)",
                                  time_s=time.perf_counter() - t0, degenerate="pure_rotation", **common)

    # cheirality: of the four decompositions of E, the one with the most inliers in front of both cameras
    if chosen is not None:
        R, t = chosen
    else:
        vote = _vote_rows(inl, rng, o.cheirality_rows)
        R, t, _ = choose_pose(E, x1n[vote], x2n[vote])
    X1, d1, d2 = triangulate(R, t, x1n[idx], x2n[idx])
    front = (d1 > 0) & (d2 > 0) & np.isfinite(d1) & np.isfinite(d2)
    degenerate = "planar" if h_ratio >= o.planar_ratio else None
    from ransac.engine import loop_message

    msg = loop_message(res.stop_reason, int(res.num_iterations), opts["max_iterations"], opts["confidence"],
                       n_inl, n) if degenerate is None else (
        f"planar scene: a homography explains {h_ratio:.0%} of the inliers (pose from E, less reliable; "
        f"{n_inl}/{n} inliers)")
    return RelativePoseResult(R=R, t=t / np.linalg.norm(t), E=E, inliers=inl, num_inliers=n_inl,
                              inlier_ratio=n_inl / n, success=True, message=msg,
                              time_s=time.perf_counter() - t0, cheirality_count=int(front.sum()),
                              points3d=X1[front], points3d_index=idx[front], degenerate=degenerate, **common)
