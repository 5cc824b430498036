"""Sequential multi-model RANSAC: extract model instances one after another.

Each round runs :func:`ransac.ransac` on the rows not yet claimed, keeps the
model if it has at least ``min_inliers`` inliers, and removes those inliers from
play. Every returned result's ``inliers`` mask refers to the ORIGINAL rows of
``data`` (the masks of different models are disjoint); ``info["indices"]`` holds
the same rows as indices; ``inlier_ratio`` is relative to all N rows (the ratio
among the rows still in play is ``info["round_inlier_ratio"]``).
"""
from __future__ import annotations

import numpy as np

from ransac._checks import as_points, check_int, check_positive, make_rng
from ransac.engine import RansacResult, check_engine_options, ransac


def sequential_ransac(data, model, threshold, *, min_inliers=None, max_models=10, seed=None,
                      **ransac_kwargs) -> list[RansacResult]:
    """Models found one at a time, strongest first, until the remaining support is too small.

    min_inliers: a model needs at least this many inliers among the remaining rows to be kept
      (default: max(2 * sample_size, 1% of the rows)). The search stops at the first round
      whose best model has fewer, when fewer than ``min_inliers`` rows remain, or after
      ``max_models`` models.
    max_models: at most this many models.
    seed: one seed for the whole sequence (one Generator drives every round).
    Other keyword options go to :func:`ransac.ransac` unchanged (see there): scoring, confidence,
    min_iterations, max_iterations, sampler, scores (per row of ``data``), local_optimization,
    lo_max_inlier_ratio, refinement, pretest, batch_size, max_nfa. A round whose best model is no
    better than chance (``max_nfa``) ends the sequence; fewer rows than a minimal sample give [].
    """
    s = getattr(model, "sample_size", None)
    if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or s < 1:
        raise ValueError(f"model.sample_size must be an integer >= 1, got {s!r}")
    check_engine_options(ransac_kwargs, "sequential_ransac", ("seed",))
    data = as_points(data, "data", dim=getattr(model, "data_dim", None))
    check_positive(threshold, "threshold")
    N = len(data)
    if min_inliers is None:
        min_inliers = max(2 * int(s), int(np.ceil(0.01 * N)))
    min_inliers = check_int(min_inliers, "min_inliers", 1)
    max_models = check_int(max_models, "max_models", 1)
    if "scores" in ransac_kwargs and ransac_kwargs["scores"] is not None:
        scores = np.asarray(ransac_kwargs.pop("scores"), dtype=np.float64)
        if scores.shape != (N,):
            raise ValueError(f"scores must have shape ({N},) (one value per data row), got shape {scores.shape}")
    else:
        ransac_kwargs.pop("scores", None)
        scores = None
    rng = make_rng(seed)

    remaining = np.arange(N)
    results: list[RansacResult] = []
    while len(results) < max_models and len(remaining) >= max(min_inliers, s):
        kw = dict(ransac_kwargs)
        if scores is not None:
            kw["scores"] = scores[remaining]
        res = ransac(data[remaining], model, threshold, seed=rng, **kw)
        if not res.success or res.num_inliers < min_inliers:
            break
        idx = remaining[res.inliers]
        full = np.zeros(N, dtype=bool)
        full[idx] = True
        res.inliers = full
        res.info = dict(res.info, indices=idx, round=len(results), rows_in_play=len(remaining),
                        round_inlier_ratio=res.inlier_ratio)
        res.inlier_ratio = res.num_inliers / N
        results.append(res)
        remaining = remaining[~full[remaining]]
    return results
