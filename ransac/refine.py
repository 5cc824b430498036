"""Refinement of a model on its consensus set: least squares and IRLS M-estimators, and LO-RANSAC.

All costs here are the engine's scoring cost (:mod:`ransac.scoring`) at the
engine threshold ``t``, so a refit is kept only when it is not worse by the same
measure the engine optimises.

M-estimator weights take the scaled residual u = r / t (the scale is the
threshold) and use unit tuning constants in those units:

* Huber:  w(u) = 1 for u <= 1, else 1 / u
* Cauchy: w(u) = 1 / (1 + u^2)
* Tukey:  w(u) = (1 - u^2)^2 for u < 1, else 0
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ransac.scoring import cost_from_residuals, score_models

REFINEMENTS = ("ls", "huber", "cauchy", "tukey")

#: IRLS iterations at most, and the support band (rows with r <= IRLS_SUPPORT * t take part)
IRLS_MAX_ITERATIONS = 10
IRLS_SUPPORT = 3.0
#: iterated least squares on the inliers: at most this many refits
LS_MAX_ITERATIONS = 10
#: sigma-consensus++ (scoring "magsac", refinement "ls"): weighted refits at most
MAGSAC_ITERATIONS = 5
#: LO-RANSAC: thresholds shrink geometrically from LO_START * t to t over LO_STEPS refits,
#: then at most LO_FINAL_ITERATIONS refits at t
LO_START = 3.0
LO_STEPS = 4
LO_FINAL_ITERATIONS = 3
#: the LO threshold factors t_k / t (LO_START .. 1, geometric)
LO_FACTORS = tuple(float(f) for f in np.geomspace(LO_START, 1.0, LO_STEPS))


def huber_weights(u: np.ndarray) -> np.ndarray:
    """Huber weights of scaled residuals ``u`` (>= 0): 1 inside the unit band, 1/u outside."""
    u = np.abs(np.asarray(u, dtype=np.float64))
    return np.where(u <= 1.0, 1.0, 1.0 / np.maximum(u, 1.0))


def cauchy_weights(u: np.ndarray) -> np.ndarray:
    """Cauchy (Lorentzian) weights 1 / (1 + u^2)."""
    u = np.asarray(u, dtype=np.float64)
    return 1.0 / (1.0 + u * u)


def tukey_weights(u: np.ndarray) -> np.ndarray:
    """Tukey biweight weights (1 - u^2)^2 for |u| < 1, else 0 (redescending)."""
    u = np.asarray(u, dtype=np.float64)
    v = 1.0 - u * u
    return np.where(np.abs(u) < 1.0, v * v, 0.0)


WEIGHT_FUNCTIONS = {"huber": huber_weights, "cauchy": cauchy_weights, "tukey": tukey_weights}


@dataclass
class Refined:
    """Outcome of a refinement: the kept parameters and their cost / inlier count."""
    params: np.ndarray
    cost: float
    num_inliers: int
    improved: bool          # a refit was accepted (its cost is not worse than the start)
    fits: int = 0
    info: dict = field(default_factory=dict)


def _residuals(model, params, data):
    return np.asarray(model.residuals(params[None], data), dtype=np.float64)[0]


def _rows(data, mask):
    """The rows of ``data`` where ``mask`` holds (``take`` on the indices: faster than a boolean index)."""
    return data.take(np.flatnonzero(mask), axis=0)


def _safe_fit(model, data, weights=None):
    """``model.fit`` that returns None instead of raising on degenerate input or giving non-finite params."""
    min_rows = int(getattr(model, "sample_size", 1))
    if len(data) < min_rows:
        return None
    try:
        with np.errstate(all="ignore"):
            p = model.fit(data, weights) if weights is not None else model.fit(data)
    except (np.linalg.LinAlgError, ValueError, ZeroDivisionError, FloatingPointError):
        return None
    if p is None:
        return None
    p = np.asarray(p, dtype=np.float64)
    shape = tuple(getattr(model, "param_shape", p.shape))
    if p.shape != shape or not np.isfinite(p).all():
        return None
    return p


def _evaluate(model, params, data, threshold, scoring):
    """(cost, inlier count, residuals (N,)) of one model: one residual pass unless the model has a score hook."""
    r = _residuals(model, params, data)
    if getattr(model, "score", None) is not None or scoring == "magsac":
        c, n = score_models(model, params[None], data, threshold, scoring, counts=True)
    else:
        c, n = cost_from_residuals(r[None], threshold, scoring, counts=True, overwrite=False)
    return float(c[0]), int(n[0]), r


def refine(model, data: np.ndarray, params: np.ndarray, threshold: float, method: str = "ls",
           scoring: str = "msac", cost: float | None = None, fit_mask: np.ndarray | None = None,
           residuals: np.ndarray | None = None) -> Refined:
    """Refine ``params`` on ``data`` and keep the result only if its cost is not worse.

    ``fit_mask`` / ``residuals`` (optional, from :func:`local_optimize`): the rows ``params``
    was fitted on and its residuals on ``data``. For "ls", when the inliers of ``params`` are
    exactly ``fit_mask`` the refit would reproduce ``params``, so nothing is refitted.
    ``info["residuals"]`` of the result holds the residuals of the returned parameters.

    ``method``: "ls" -- iterated least squares (``model.fit``) on the inliers r <= t until the
    inlier set stops changing (at most :data:`LS_MAX_ITERATIONS` refits); with ``scoring="magsac"``
    instead sigma-consensus++: weighted ``model.fit`` on the rows r < t with MAGSAC++ weights
    (:func:`ransac.magsac.magsac_weights`), recomputed each time (at most :data:`MAGSAC_ITERATIONS`); "huber" / "cauchy" /
    "tukey" -- IRLS: weighted ``model.fit`` on the rows with r <= IRLS_SUPPORT * t, weights
    w(r / t), residuals and weights recomputed each iteration (at most
    :data:`IRLS_MAX_ITERATIONS`). The best-cost iterate is returned.
    """
    if method not in REFINEMENTS:
        raise ValueError(f"refinement must be one of {', '.join(map(repr, REFINEMENTS))} or None; got {method!r}")
    params = np.asarray(params, dtype=np.float64)
    if (method == "ls" and scoring != "magsac" and fit_mask is not None and residuals is not None and cost is not None
            and np.array_equal(residuals <= threshold, fit_mask)):
        return Refined(params, float(cost), int(np.count_nonzero(fit_mask)), False, 0,
                       {"method": method, "fits": 0, "residuals": residuals})
    c0, n0, r = _evaluate(model, params, data, threshold, scoring)
    if cost is not None and cost < c0:      # the caller's cost is authoritative if given
        c0 = cost
    best = Refined(params, c0, n0, False)
    best_r = r
    fits = 0
    if method == "ls" and scoring == "magsac":
        # sigma-consensus++: IRLS with MAGSAC++ weights of the rows within the threshold (ransac.magsac)
        from ransac.magsac import magsac_weights, model_dof

        dof = model_dof(model)

        def weights(r):
            w = magsac_weights(r, threshold, dof)
            use = np.flatnonzero(w > 0)
            return use, w[use]
        best, best_r, fits = _reweighted(model, data, threshold, scoring, r, weights, MAGSAC_ITERATIONS, best, best_r)
    elif method == "ls":
        prev = fit_mask
        for _ in range(LS_MAX_ITERATIONS):
            inl = r <= threshold
            if prev is not None and np.array_equal(inl, prev):
                break
            prev = inl
            p = _safe_fit(model, _rows(data, inl))
            fits += 1
            if p is None:
                break
            c, n, r = _evaluate(model, p, data, threshold, scoring)
            if c <= best.cost:
                best, best_r = Refined(p, c, n, True), r
    else:
        wfun = WEIGHT_FUNCTIONS[method]

        def weights(r):
            use = np.flatnonzero(r <= IRLS_SUPPORT * threshold)
            w = wfun(r[use] / threshold)
            keep = w > 0
            return use[keep], w[keep]
        best, best_r, fits = _reweighted(model, data, threshold, scoring, r, weights, IRLS_MAX_ITERATIONS, best, best_r)
    best.fits = fits
    best.info = {"method": method, "fits": fits, "residuals": best_r}
    return best


def _reweighted(model, data, threshold, scoring, r, weights, iterations, best, best_r):
    """Iteratively reweighted fits: ``weights(r)`` gives (rows, their weights) from the residuals of the
    last fit; stops when the residuals stop changing. Returns (best refinement, its residuals, fits)."""
    fits = 0
    for _ in range(iterations):
        use, w = weights(r)
        p = _safe_fit(model, data.take(use, axis=0), w)
        fits += 1
        if p is None:
            break
        c, n, r_new = _evaluate(model, p, data, threshold, scoring)
        if c <= best.cost:
            best, best_r = Refined(p, c, n, True), r_new
        if np.allclose(r_new, r, rtol=1e-9, atol=1e-12 * threshold):
            break
        r = r_new
    return best, best_r, fits


def local_optimize(model, data: np.ndarray, params: np.ndarray, threshold: float, scoring: str,
                   cost: float, residuals: np.ndarray | None = None) -> Refined:
    """LO-RANSAC step for a new best model: iterated refits with a shrinking threshold.

    Refit ``model.fit`` on the rows within t_k of the current estimate, with t_k going
    geometrically from LO_START * t down to t in LO_STEPS steps, then at most
    LO_FINAL_ITERATIONS further refits at t while the cost improves. A model may set its own
    ``lo_factors`` (the t_k / t) and ``lo_final_iterations`` (e.g. when its fit is already iterative). Every refit is
    scored at t with the engine's scoring; the best one is returned (``improved`` says
    whether it beat ``params``). Work is capped at LO_STEPS + LO_FINAL_ITERATIONS fits.
    ``info`` of the result holds ``residuals`` (of the returned parameters) and, when a refit
    was kept, ``fit_mask`` (the rows it was fitted on), for :func:`refine`.
    """
    best = Refined(np.asarray(params, dtype=np.float64), float(cost), -1, False)
    r = best_r = _residuals(model, best.params, data) if residuals is None else residuals
    best_mask = None
    fits = 0
    prev = None
    factors = getattr(model, "lo_factors", None) or LO_FACTORS
    final_iterations = getattr(model, "lo_final_iterations", None)
    final_iterations = LO_FINAL_ITERATIONS if final_iterations is None else int(final_iterations)
    for f in factors:
        inl = r <= f * threshold
        if prev is not None and np.array_equal(inl, prev):
            continue                                  # same rows as the last refit: same fit
        prev = inl
        p = _safe_fit(model, _rows(data, inl))
        fits += 1
        if p is None:
            continue
        c, n, r = _evaluate(model, p, data, threshold, scoring)
        if c < best.cost:
            best, best_r, best_mask = Refined(p, c, n, True), r, inl
    r = best_r
    for _ in range(final_iterations):
        inl = r <= threshold
        if prev is not None and np.array_equal(inl, prev):
            break                                     # converged: the refit would repeat the last one
        prev = inl
        p = _safe_fit(model, _rows(data, inl))
        fits += 1
        if p is None:
            break
        c, n, r = _evaluate(model, p, data, threshold, scoring)
        if not c < best.cost:
            break
        best, best_r, best_mask = Refined(p, c, n, True), r, inl
    best.fits = fits
    best.info = {"residuals": best_r, "fit_mask": best_mask}
    return best
