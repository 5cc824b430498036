"""Scoring of candidate models: MSAC (truncated quadratic) and RANSAC (inlier count).

Both return a *cost* per candidate, lower is better:

* ``"msac"``:   cost = sum_i min(r_i^2, t^2)  (Torr & Zisserman's M-estimator SAC)
* ``"ransac"``: cost = -#{i : r_i <= t}
* ``"magsac"``: cost = sum_i rho(r_i), MAGSAC++'s loss marginalised over noise scales sigma up to
  sigma_max = t / k (:mod:`ransac.magsac`; ``t`` is then the largest plausible inlier residual)

A datum is an inlier when its residual r_i <= t (the threshold, in residual units).
Residual matrices are scored in row chunks so that memory stays bounded for
large N; a model may instead provide a fused ``score(models, data, threshold,
scoring) -> (cost, num_inliers)`` hook, which is then used as is.
"""
from __future__ import annotations

import numpy as np

SCORINGS = ("msac", "ransac", "magsac")

#: residual-matrix elements scored per chunk (2**17 float64 = 1 MiB: stays in cache, bounds memory)
CHUNK_ELEMENTS = 1 << 17
#: when N alone fills a chunk, data rows are split so that each residual call still serves this
#: many candidates (measured: 2.5x faster line scoring at N = 100,000; no gain for N <= 30,000)
MIN_BLOCK_MODELS = 8


def cost_from_residuals(res: np.ndarray, threshold: float, scoring: str, counts: bool = True,
                        overwrite: bool = False, dof: int = 2):
    """(cost (M,), num_inliers (M,) or None) for a residual matrix ``res`` (M, N).

    With ``overwrite=True`` the residual array is used as scratch space (saves a copy).
    For ``"ransac"`` and ``"magsac"`` the inlier counts are always returned (cost = -count for RANSAC);
    ``dof``: degrees of freedom of the residual for MAGSAC++ (:func:`ransac.magsac.model_dof`).
    """
    res = np.asarray(res, dtype=np.float64)
    if scoring == "magsac":
        from ransac.magsac import magsac_cost

        return magsac_cost(res, threshold, dof)
    if scoring == "ransac":
        n = np.count_nonzero(res <= threshold, axis=-1).astype(np.int64)
        return -n.astype(np.float64), n
    if scoring != "msac":
        raise ValueError(f"scoring must be one of {', '.join(map(repr, SCORINGS))}; got {scoring!r}")
    if not (overwrite and res.flags.writeable):
        res = res.copy()
    n = np.count_nonzero(res <= threshold, axis=-1).astype(np.int64) if counts else None
    # residuals are >= 0, so min(r^2, t^2) = min(r, t)^2: clip, then a fused sum of squares
    np.minimum(res, threshold, out=res)
    cost = np.einsum("...i,...i->...", res, res)
    # a NaN residual (a broken candidate) must not win: it counts as a full outlier
    bad = np.isnan(cost)
    if bad.any():
        cost[bad] = np.inf
    return cost, n


def score_models(model, models: np.ndarray, data: np.ndarray, threshold: float, scoring: str,
                 counts: bool = True, bound: float = np.inf):
    """(cost (M,), num_inliers (M,) or None) of every candidate in ``models`` on ``data``.

    ``bound`` (early termination, optional): candidates whose cost exceeds it may be reported
    with any cost > bound and a partial count; used only with MSAC scoring and only by a model
    whose ``score`` hook declares ``score_bound = True`` (it then gets ``bound=``). Candidates
    with cost <= bound always get their exact cost and count.

    Uses ``model.score`` when the model has one, else ``model.residuals`` on blocks of at most
    :data:`CHUNK_ELEMENTS` matrix elements: blocks of candidate rows, and when N alone fills a
    chunk also blocks of data rows (then :data:`MIN_BLOCK_MODELS` candidates per call, so that
    per-call work of a model, such as building homogeneous coordinates, is shared).
    Costs and counts add up over data blocks, so the result does not depend on the blocking.
    """
    M, N = len(models), len(data)
    dof = 2
    if scoring == "magsac":
        from ransac.magsac import model_dof

        dof = model_dof(model)
        hook = getattr(model, "magsac_score", None)
        if hook is not None:
            cost, n = hook(models, data, threshold)
            cost = np.asarray(cost, dtype=np.float64).reshape(M)
            return np.where(np.isnan(cost), np.inf, cost), np.asarray(n, dtype=np.int64).reshape(M)
    hook = None if scoring == "magsac" else getattr(model, "score", None)
    if hook is not None:
        if bound < np.inf and scoring == "msac" and getattr(model, "score_bound", False):
            cost, n = hook(models, data, threshold, scoring, bound=float(bound))
        else:
            cost, n = hook(models, data, threshold, scoring)
        cost = np.asarray(cost, dtype=np.float64).reshape(M)
        cost = np.where(np.isnan(cost), np.inf, cost)
        return cost, np.asarray(n, dtype=np.int64).reshape(M)
    rows = max(1, CHUNK_ELEMENTS // max(N, 1))
    if M <= rows:
        return cost_from_residuals(model.residuals(models, data), threshold, scoring, counts, overwrite=True,
                                   dof=dof)
    want_n = counts or scoring in ("ransac", "magsac")
    cost = np.zeros(M, dtype=np.float64)
    n = np.zeros(M, dtype=np.int64) if want_n else None
    if rows > 1:
        cols = N
    else:
        rows = min(M, MIN_BLOCK_MODELS)
        n_blocks = -(-N * rows // CHUNK_ELEMENTS)          # ceil: balanced data blocks
        cols = -(-N // n_blocks)
    for a in range(0, M, rows):
        b = min(a + rows, M)
        for c0 in range(0, N, cols):
            block = data if cols >= N else data[c0:c0 + cols]
            c, k = cost_from_residuals(model.residuals(models[a:b], block), threshold, scoring, want_n,
                                       overwrite=True, dof=dof)
            cost[a:b] += c
            if n is not None:
                n[a:b] += k
    return cost, n


def inlier_mask(model, params: np.ndarray, data: np.ndarray, threshold: float) -> np.ndarray:
    """Boolean (N,) mask of the rows within ``threshold`` of one model ``params``."""
    r = np.asarray(model.residuals(params[None], data), dtype=np.float64)[0]
    return r <= threshold
