"""One-call robust fitting of the simple models: lines, circles, planes, rigid transforms, homographies.

Each function validates its input, runs :func:`ransac.ransac` with the right
model and returns a :class:`ransac.RansacResult` subclass that adds named views
of ``result.model``:

=====================  ============================  ==========================================
function               result type                   named fields (None when ``success`` is False)
=====================  ============================  ==========================================
``fit_line``           :class:`LineResult`           ``line`` (= model), ``normal`` (2,), ``offset``
``fit_circle``         :class:`CircleResult`         ``circle`` (= model), ``center`` (2,), ``radius``
``fit_plane``          :class:`PlaneResult`          ``plane`` (= model), ``normal`` (3,) unit, ``offset``
``fit_rigid``          :class:`RigidResult`          ``T`` (4, 4) = T_dst_src, ``R``, ``t``, ``scale``
``find_homography``    :class:`HomographyResult`     ``H`` (3, 3), x2 ~ H x1, scaled so H[2, 2] = 1
=====================  ============================  ==========================================

Failures: ``success`` is False, with ``message`` saying why, ``model`` and the named fields None,
and ``degenerate`` naming the data problem, when there are fewer points than one minimal sample
("too_few_points"), when no sample gives a model (``stop_reason`` "no_valid_model"), or when the
best consensus is no better than chance ("not_significant", :mod:`ransac.significance`). Malformed
arguments (wrong shape, NaN/inf, mismatched lengths, bad options) raise ``ValueError`` naming the
argument; an unknown keyword raises ``TypeError`` naming the function called.

Every engine keyword passes through unchanged (``scoring``, ``confidence``,
``min_iterations``, ``max_iterations``, ``sampler``, ``scores``,
``local_optimization``, ``lo_max_inlier_ratio``, ``refinement``, ``pretest``, ``batch_size``, ``seed``,
``max_nfa``); see :func:`ransac.engine.ransac`. One default differs from the engine's: unless
``pretest`` is given, inputs of at least :data:`PRETEST_MIN_ROWS` rows use
``pretest=min(PRETEST_ROWS, N // 20)`` (:func:`auto_pretest`: each candidate is
first counted on that many random rows and fully scored only if it can compete
with the best so far), which saves most of the scoring work at high outlier ratios.
Thresholds are in the units of the data (pixels for homographies; ``find_homography``
thresholds the Sampson distance unless ``residual="transfer"``).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from ransac._checks import as_points, check_same_length, check_positive
from ransac.engine import RansacResult, check_engine_options, ransac
from ransac.models.circle import CircleModel
from ransac.models.homography import HomographyModel
from ransac.models.plane import PlaneModel
from ransac.models.rigid import RigidModel


#: automatic pretest: at most PRETEST_ROWS rows (and at most 5% of the data) are tested
#: first, on inputs of at least PRETEST_MIN_ROWS rows
PRETEST_ROWS = 100
PRETEST_MIN_ROWS = 1000


def auto_pretest(num_rows: int) -> int:
    """The pretest size the one-call functions use when ``pretest`` is not given."""
    return min(PRETEST_ROWS, num_rows // 20) if num_rows >= PRETEST_MIN_ROWS else 0


def _run(data, model, threshold, kwargs, function):
    check_engine_options(kwargs, function)
    if kwargs.get("pretest") is None:
        kwargs = dict(kwargs, pretest=auto_pretest(len(data)))
    return ransac(data, model, threshold, **kwargs)


def _wrap(cls, result: RansacResult):
    """The same result as an instance of the subclass ``cls`` (fields shared, not copied)."""
    if hasattr(result, "__dict__"):
        out = cls.__new__(cls)
        out.__dict__.update(result.__dict__)
        return out
    return cls(**{f.name: getattr(result, f.name) for f in dataclasses.fields(result)})


@dataclasses.dataclass(repr=False)
class LineResult(RansacResult):
    """Result of :func:`fit_line`; model = ``line`` = (a, b, c), a x + b y + c = 0 with unit normal (a, b)."""

    _model_attr = "line"

    @property
    def line(self):
        return self.model

    @property
    def normal(self):
        return None if self.model is None else self.model[:2]

    @property
    def offset(self):
        return None if self.model is None else float(self.model[2])


@dataclasses.dataclass(repr=False)
class CircleResult(RansacResult):
    """Result of :func:`fit_circle`; model = ``circle`` = (cx, cy, r)."""

    _model_attr = "circle"

    @property
    def circle(self):
        return self.model

    @property
    def center(self):
        return None if self.model is None else self.model[:2]

    @property
    def radius(self):
        return None if self.model is None else float(self.model[2])


@dataclasses.dataclass(repr=False)
class PlaneResult(RansacResult):
    """Result of :func:`fit_plane`; model = ``plane`` = (nx, ny, nz, d), unit normal, n . x + d = 0."""

    _model_attr = "plane"

    @property
    def plane(self):
        return self.model

    @property
    def normal(self):
        return None if self.model is None else self.model[:3]

    @property
    def offset(self):
        return None if self.model is None else float(self.model[3])


@dataclasses.dataclass(repr=False)
class RigidResult(RansacResult):
    """Result of :func:`fit_rigid`; model = ``T`` = T_dst_src (4, 4) = [[s R, t], [0, 1]], dst = s R src + t."""

    _model_attr = "T"

    @property
    def T(self):
        return self.model

    @property
    def scale(self):
        if self.model is None:
            return None
        return float(np.cbrt(np.linalg.det(self.model[:3, :3])))

    @property
    def R(self):
        return None if self.model is None else self.model[:3, :3] / self.scale

    @property
    def t(self):
        return None if self.model is None else self.model[:3, 3]


@dataclasses.dataclass(repr=False)
class HomographyResult(RansacResult):
    """Result of :func:`find_homography`.

    ``model`` is H with unit Frobenius norm (H[2, 2] >= 0); ``H`` is the same
    homography scaled so H[2, 2] = 1 like ``cv2.findHomography`` (left at unit
    norm in the rare case H[2, 2] ~ 0, i.e. the image-1 origin maps to infinity).
    """

    _model_attr = "H"

    @property
    def H(self):
        if self.model is None:
            return None
        h22 = self.model[2, 2]
        return self.model / h22 if abs(h22) > 1e-12 else self.model


def _points(x, name, dim):
    # accept OpenCV's (N, 1, d) layout as well as (N, d)
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        a = x                      # as_points reports the problem, naming the argument
    else:
        if a.ndim == 3 and a.shape[1] == 1:
            a = a[:, 0, :]
    return as_points(a, name, dim=dim)    # too few rows: the engine reports it (success=False)


def fit_line(points, threshold, **kwargs) -> LineResult:
    """Robust 2-D line through points (N, 2); ``threshold`` bounds the orthogonal point-to-line distance.

    Keyword options, passed to :func:`ransac.ransac` (see there): scoring, confidence, min_iterations,
    max_iterations, sampler, scores, local_optimization, lo_max_inlier_ratio, refinement, pretest
    (default: :func:`auto_pretest`), batch_size, seed, max_nfa.
    """
    from ransac.models.line import LineModel

    pts = _points(points, "points", 2)
    check_positive(threshold, "threshold")
    return _wrap(LineResult, _run(pts, LineModel(), threshold, kwargs, "fit_line"))


def fit_circle(points, threshold, **kwargs) -> CircleResult:
    """Robust circle through 2-D points (N, 2); ``threshold`` bounds | ||p - c|| - r |.

    Keyword options, passed to :func:`ransac.ransac` (see there): scoring, confidence, min_iterations,
    max_iterations, sampler, scores, local_optimization, lo_max_inlier_ratio, refinement, pretest
    (default: :func:`auto_pretest`), batch_size, seed, max_nfa.
    """
    pts = _points(points, "points", 2)
    check_positive(threshold, "threshold")
    return _wrap(CircleResult, _run(pts, CircleModel(), threshold, kwargs, "fit_circle"))


def fit_plane(points, threshold, **kwargs) -> PlaneResult:
    """Robust plane through 3-D points (N, 3); ``threshold`` bounds the point-to-plane distance.

    Keyword options, passed to :func:`ransac.ransac` (see there): scoring, confidence, min_iterations,
    max_iterations, sampler, scores, local_optimization, lo_max_inlier_ratio, refinement, pretest
    (default: :func:`auto_pretest`), batch_size, seed, max_nfa.
    """
    pts = _points(points, "points", 3)
    check_positive(threshold, "threshold")
    return _wrap(PlaneResult, _run(pts, PlaneModel(), threshold, kwargs, "fit_plane"))


def fit_rigid(src, dst, threshold, with_scale: bool = False, **kwargs) -> RigidResult:
    """Robust rigid (or, ``with_scale=True``, similarity) transform with dst = s R src + t.

    ``src``, ``dst``: (N, 3) corresponding points; ``threshold`` bounds
    ||dst - (s R src + t)||. ``result.T`` is T_dst_src (4, 4). ``with_scale``: estimate s too.

    Keyword options, passed to :func:`ransac.ransac` (see there): scoring, confidence, min_iterations,
    max_iterations, sampler, scores, local_optimization, lo_max_inlier_ratio, refinement, pretest
    (default: :func:`auto_pretest`), batch_size, seed, max_nfa.
    """
    a = _points(src, "src", 3)
    b = _points(dst, "dst", 3)
    check_same_length(a, b, "src", "dst")
    check_positive(threshold, "threshold")
    if not isinstance(with_scale, (bool, np.bool_)):
        raise ValueError(f"with_scale must be True or False, got {with_scale!r}")
    data = np.hstack([a, b])
    return _wrap(RigidResult, _run(data, RigidModel(with_scale=bool(with_scale)), threshold, kwargs,
                                     "fit_rigid"))


def find_homography(pts1, pts2, threshold=3.0, *, residual: str = "sampson", **kwargs) -> HomographyResult:
    """Robust homography H with x2 ~ H x1 from pixel correspondences (N, 2) (or (N, 1, 2)).

    ``threshold`` (pixels) bounds the ``residual``: ``"sampson"`` (default: the
    first-order geometric distance of the pair (x1, y1, x2, y2) to the nearest pair
    that H maps exactly, i.e. both points may move) or ``"transfer"`` (symmetric
    transfer error, RMS of the forward and backward distances; closer to OpenCV's
    forward-only reprojection error, and about sqrt(2) times the Sampson distance
    when both images are equally noisy). ``result.H`` is scaled so H[2, 2] = 1
    (like ``cv2.findHomography``).

    Keyword options, passed to :func:`ransac.ransac` (see there): scoring, confidence, min_iterations,
    max_iterations, sampler, scores, local_optimization, lo_max_inlier_ratio, refinement, pretest
    (default: :func:`auto_pretest`), batch_size, seed, max_nfa.
    """
    a = _points(pts1, "pts1", 2)
    b = _points(pts2, "pts2", 2)
    check_same_length(a, b, "pts1", "pts2")
    check_positive(threshold, "threshold")
    if residual not in ("transfer", "sampson"):
        raise ValueError(f"residual must be 'transfer' or 'sampson', got {residual!r}")
    data = np.hstack([a, b])
    return _wrap(HomographyResult, _run(data, HomographyModel(residual=residual), threshold, kwargs,
                                          "find_homography"))
