"""Is a consensus better than chance? The a-contrario test behind every ``success`` flag.

RANSAC always finds *some* model: on data without any structure the best of thousands of random
hypotheses still collects a few inliers (7-10 of 100 random correspondences for a fundamental or
essential matrix, 5 for a homography). So after the search the engine (:func:`ransac.ransac`, and
with it every ``fit_*`` / ``find_*`` / ``estimate_*`` function) asks whether the returned model's
support could be chance, with the *number of false alarms* of the a-contrario framework (ORSA,
Moisan & Stival 2004; AC-RANSAC, Moisan, Moulon & Monasse 2012):

    NFA = T * P[ Binomial(N - s, p) >= k - s ]

* N data rows, k inliers of the model (residual <= threshold), s = ``model.sample_size``: the s rows
  of a minimal sample lie on their model by construction and are no evidence.
* p: the probability that one row of *structureless* data is an inlier of this model at this
  threshold. Structureless data (the background model): the columns of a row are split into points
  of ``model.point_dim`` coordinates (2 for correspondence rows [x1, y1, x2, y2]: the points of the
  two images independent; 3 for a 3-D point; without ``point_dim`` the whole row is one point),
  and each point is uniform in a box: the central 98% of the data's coordinates (quantiles 0.01 and
  0.99), with every side shorter than half the longest widened to half of it (MIN_SIDE_RATIO), so
  that a thin point set (a floor, a horizontal line) does not make its own plane or line look like
  chance; an image's box (aspect 4:3 or 16:9) is kept as it is. p is measured, not derived, so it
  holds for every model and residual: the fraction of BACKGROUND_ROWS rows drawn from the background
  (a fixed seed; the caller's random stream is not touched) within the threshold of the model, as
  (hits + 1) / (BACKGROUND_ROWS + 1): never 0, and slightly conservative.
* T: the number of hypotheses the search tested (the candidate models of the samples it used, and
  the LO refits): the best of T chance models is expected to look T times better than one.

Under the background model the expected number of tested hypotheses with NFA <= eps is at most eps,
so a result has ``success=True`` only when NFA <= ``max_nfa`` (default MAX_NFA = 0.01: on
structureless data about one call in a hundred or fewer reports a model). Otherwise ``success`` is
False, ``degenerate`` is "not_significant", the message states the numbers and no model is returned
(the rejected one is in ``info["significance"]``). ``max_nfa=None`` turns the test off.

What this means, measured with the defaults: on structureless data (100 rows uniform in a box, 100
calls per model) NFA <= 0.01 came up in none of the calls for lines, planes, circles, rigid
transforms, homographies and fundamental matrices, and in 4 of 300 for the essential matrix (its LO
refits add an inlier or two that the count of tests does not cover). On genuine data with 30%
inliers (20 calls per size) every call succeeded from N = 30 rows on for lines, rigid transforms and
homographies, from N = 40 for planes (circles: 95% at 40, all at 60), from N = 60 for the essential
matrix and the relative pose (85% at 40), and 90% at N = 100 for the fundamental matrix, whose
failures there are searches that never drew an all-inlier 7-point sample (the chance of drawing one
in 10000 samples is 1 - (1 - 0.3^7)^10000 = 0.89). Below these sizes the support is too close to
what chance gives for ``success`` to mean anything; ``max_nfa=1`` (AC-RANSAC's choice) accepts weaker
evidence. The test never changes the search: a result that passes is exactly what it was without it.
"""
from __future__ import annotations

import math

import numpy as np

#: default bound on the number of false alarms (the engine's ``max_nfa``)
MAX_NFA = 0.01
#: rows of structureless data drawn to measure a model's chance inlier probability p
BACKGROUND_ROWS = 8192
#: the background cube spans these quantiles of each coordinate (its longest side, see above)
BACKGROUND_QUANTILES = (0.01, 0.99)
#: sides of a point's background box shorter than this fraction of its longest side are widened to it
MIN_SIDE_RATIO = 0.5
#: seed of the background draw (fixed: the same data give the same decision)
BACKGROUND_SEED = 20240611


def log_binomial_tail(n: int, k: int, p: float) -> float:
    """Natural log of P[X >= k] for X ~ Binomial(n, p) (0.0 for k <= 0, -inf for k > n)."""
    n, k = int(n), int(k)
    if k <= 0:
        return 0.0
    if k > n or p <= 0.0:
        return -math.inf
    if p >= 1.0:
        return 0.0
    lp, lq = math.log(p), math.log1p(-p)
    mean, sd = n * p, math.sqrt(n * p * (1.0 - p))
    if k < mean - 40.0 * sd:          # the lower tail below k is negligible
        return 0.0
    # terms pmf(j), j = k .. n, through the ratio pmf(j + 1) / pmf(j); summed relative to the first
    log_first = math.lgamma(n + 1) - math.lgamma(k + 1) - math.lgamma(n - k + 1) + k * lp + (n - k) * lq
    odds = p / (1.0 - p)
    total, term, j = 1.0, 1.0, k
    while j < n:
        term *= (n - j) / (j + 1) * odds
        j += 1
        total += term
        if term < 1e-17 * total and j > mean:
            break
    return min(0.0, log_first + math.log(total))


def background(data: np.ndarray, point_dim: int | None, rows: int = BACKGROUND_ROWS,
               seed: int = BACKGROUND_SEED) -> np.ndarray:
    """``rows`` rows of structureless data shaped like ``data`` (N, d): every point (``point_dim``
    columns; None: the whole row) uniform in its box (see the module docstring)."""
    d = data.shape[1]
    lo, hi = np.quantile(data, BACKGROUND_QUANTILES, axis=0)
    step = int(point_dim) if point_dim and d % int(point_dim) == 0 else d
    sides, centre = hi - lo, 0.5 * (lo + hi)
    for c in range(0, d, step):
        sides[c:c + step] = np.maximum(sides[c:c + step], MIN_SIDE_RATIO * sides[c:c + step].max())
    return centre + (_unit_draw(rows, d, seed) - 0.5) * sides


_UNIT_DRAWS: dict = {}  # (rows, d, seed) -> the fixed uniform draw in [0, 1)^d (read-only, a few of them)


def _unit_draw(rows: int, d: int, seed: int) -> np.ndarray:
    key = (int(rows), int(d), int(seed))
    u = _UNIT_DRAWS.get(key)
    if u is None:
        u = np.random.default_rng(seed).random((rows, d))
        u.flags.writeable = False
        if len(_UNIT_DRAWS) < 16:
            _UNIT_DRAWS[key] = u
    return u


def chance_probability(model, params: np.ndarray, data: np.ndarray, threshold: float) -> float:
    """p: the share of structureless rows (:func:`background`) within ``threshold`` of ``params``."""
    bg = background(data, getattr(model, "point_dim", None))
    with np.errstate(all="ignore"):
        r = np.asarray(model.residuals(np.asarray(params)[None], bg), dtype=np.float64)[0]
    hits = int(np.count_nonzero(r <= threshold))
    return (hits + 1) / (len(bg) + 1)


def significance(model, params: np.ndarray, data: np.ndarray, threshold: float, num_inliers: int,
                 num_tests: int) -> dict:
    """The test of the module docstring for one model: a dict with ``log10_nfa``, ``nfa``,
    ``chance_probability`` (p), ``chance_inliers`` (the inliers a chance model expects, s + (N - s) p),
    ``num_inliers``, ``num_tests`` and ``sample_size``."""
    s = int(model.sample_size)
    n = len(data)
    p = chance_probability(model, params, data, threshold)
    t = max(int(num_tests), 1)
    log_nfa = math.log(t) + log_binomial_tail(n - s, int(num_inliers) - s, p)
    log10 = log_nfa / math.log(10.0)
    return {"log10_nfa": log10, "nfa": 10.0 ** log10 if log10 > -300 else 0.0, "chance_probability": p,
            "chance_inliers": s + (n - s) * p, "num_inliers": int(num_inliers), "num_tests": t,
            "sample_size": s}
