"""Minimal-sample generators for the engine, batched and seeded.

Every sampler draws a whole batch of minimal samples at once as an int array
(B, sample_size) of row indices into the data; all randomness comes from the
``numpy.random.Generator`` passed in, so the same seed gives the same samples.

* :class:`UniformSampler` -- each sample is ``sample_size`` distinct rows drawn
  uniformly (Floyd's algorithm, vectorised over the batch).
* :class:`ProsacSampler` -- PROSAC (Chum & Matas, CVPR 2005): samples are drawn
  from the best-ranked rows first and the pool grows by the PROSAC growth
  function until every row is in play, after which it is uniform sampling.

Each sampler also says how many samples a model needs before the search may stop
(``required_samples``): the standard RANSAC count for uniform sampling, and for
PROSAC additionally its own maximality / non-randomness criterion, which can stop
much earlier when the best-ranked data are mostly inliers.
"""
from __future__ import annotations

import math

import numba
import numpy as np

SAMPLERS = ("uniform", "prosac")

#: PROSAC non-randomness test: a wrong model is supported by a random datum with probability
#: PROSAC_BETA; the support I_n of the top n rows must exceed its mean by PROSAC_Z deviations
PROSAC_BETA = 0.05
PROSAC_Z = 1.96
#: and a top-n set only counts when it holds at least this share of the model's inliers, and at
#: least PROSAC_MIN_SUPPORT * sample_size of them
PROSAC_MIN_SHARE = 0.5
PROSAC_MIN_SUPPORT = 5


def standard_required(inlier_ratio, sample_size: int, confidence: float):
    """log(1 - p) / log(1 - w^s) as floats (0 for w = 1, inf for w = 0), before rounding up."""
    w = np.clip(np.asarray(inlier_ratio, dtype=np.float64), 0.0, 1.0)
    ws = w ** sample_size
    with np.errstate(divide="ignore", invalid="ignore"):
        n = np.log1p(-confidence) / np.log1p(-ws)     # log1p: accurate for tiny w^s
    return np.where(ws <= 0.0, np.inf, np.where(ws >= 1.0, 0.0, n))


def standard_required_scalar(w: float, s: int, p: float) -> float:
    """:func:`standard_required` for one inlier ratio, in scalar arithmetic (no numpy call overhead)."""
    ws = min(max(w, 0.0), 1.0) ** s
    if ws <= 0.0:
        return math.inf
    if ws >= 1.0:
        return 0.0
    return math.log1p(-p) / math.log1p(-ws)


@numba.njit(cache=True)
def _floyd_kernel(u, n, k, out):
    """Floyd's algorithm per row of ``out`` (size, k) from uniforms u (k, size); ``n`` (size,)."""
    for r in range(out.shape[0]):
        for i in range(k):
            j = n[r] - k + i
            t = np.int64(u[i, r] * (j + 1))
            if t > j:
                t = j
            for c in range(i):
                if out[r, c] == t:
                    t = j
                    break
            out[r, i] = t


def floyd_sample(rng: np.random.Generator, n, k: int, size: int) -> np.ndarray:
    """``size`` rows of ``k`` distinct integers from ``[0, n)``, as an int64 array (size, k).

    ``n`` is a scalar or an int array (size,) (a different range per row, each >= k).
    Robert Floyd's algorithm, vectorised over the rows: for j = n-k .. n-1 draw t
    uniformly in [0, j] and take t unless the row already holds it, then take j.
    Each row is a uniformly distributed k-subset (its order is not a uniform permutation).
    All uniforms of the batch come from one ``rng.random((size, k))`` call; t = floor(u (j + 1)),
    whose deviation from exact uniformity is of the order (j + 1) / 2**53.
    """
    out = np.empty((size, k), dtype=np.int64)
    if size == 0 or k == 0:
        return out
    u = rng.random((k, size))
    n = np.full(size, n, dtype=np.int64) if np.ndim(n) == 0 else np.ascontiguousarray(n, dtype=np.int64)
    # compiled loop: t = floor(u (j + 1)) capped at j (guards rounding up), j if already taken
    _floyd_kernel(u, n, k, out)
    return out


class UniformSampler:
    """Minimal samples of ``sample_size`` distinct rows out of ``n_data``, uniformly."""

    name = "uniform"

    def __init__(self, n_data: int, sample_size: int):
        if n_data < sample_size:
            raise ValueError(f"data has {n_data} rows; at least sample_size={sample_size} are needed")
        self.n_data = int(n_data)
        self.sample_size = int(sample_size)

    def draw(self, rng: np.random.Generator, start: int, size: int) -> np.ndarray:
        """Samples number ``start+1 .. start+size`` (1-based); uniform sampling ignores the number."""
        return floyd_sample(rng, self.n_data, self.sample_size, size)

    def required_samples(self, inliers: np.ndarray, confidence: float) -> float:
        """Samples needed for a model with this inlier mask: log(1 - p) / log(1 - w^s), w = #inliers / N."""
        return float(standard_required(np.count_nonzero(inliers) / self.n_data, self.sample_size, confidence))


def rank_by_scores(scores: np.ndarray) -> np.ndarray:
    """Row indices ordered best first: higher score is better, ties keep data order, NaN ranks last."""
    s = np.asarray(scores, dtype=np.float64)
    key = np.where(np.isnan(s), -np.inf, s)
    # stable sort on the negated key: equal scores (and all NaN) keep their original order;
    # NaN rows are placed after every finite or -inf row by a second key
    return np.lexsort((np.arange(len(s)), -key, np.isnan(s)))


@numba.njit(cache=True, nogil=True)
def _prosac_required(I_all, t_prime, m, confidence, beta, z, min_share, min_support):
    """Smallest PROSAC count k_n over the admissible n (see ProsacSampler.required_samples); inf if none.

    I_all (N,): inliers among the top 1..N ranked rows; t_prime (N - m + 1,): T'_n for n = m .. N."""
    N = I_all.shape[0]
    log_q = math.log1p(-confidence)
    best = math.inf
    total = I_all[N - 1]
    for n in range(m, N):
        I_n = float(I_all[n - 1])
        excess = n - m
        if I_n < m + excess * beta + z * math.sqrt(excess * beta * (1.0 - beta)):
            continue  # not clearly more support than a wrong model gets at random
        if I_n < min_share * total or I_n < min_support * m:
            continue  # the top n hold too little of the model's support
        P = 1.0
        for j in range(m):
            P *= max(I_n - j, 0.0) / (n - j)
        if P <= 0.0:
            continue
        k = 0.0 if P >= 1.0 else log_q / math.log1p(-P)
        if t_prime[n - m] >= k and k < best:
            best = k
    return best


class ProsacSampler:
    """PROSAC progressive sampling (Chum & Matas 2005).

    ``scores`` is one quality value per datum, **higher is better** (pass e.g.
    ``-descriptor_distance`` or a matching ratio-test margin); NaN ranks last and
    ties keep the data order. Without scores the data are taken to be already
    sorted best first.

    Growth function: with m = sample_size, N = n_data and T_N = ``growth_max_samples``
    (the number of samples after which PROSAC is meant to equal RANSAC),
    T_n = T_N * C(n, m) / C(N, m) and T'_m = 1, T'_{n+1} = T'_n + ceil(T_{n+1} - T_n).
    Sample number t (1-based) uses the pool size n(t) = min{n >= m : T'_n >= t}; it
    consists of the row ranked n(t) plus m-1 distinct rows drawn uniformly from the
    n(t)-1 better-ranked ones. Once n(t) reaches N (every row is in play) sampling is
    uniform over all rows.
    """

    name = "prosac"

    def __init__(self, n_data: int, sample_size: int, scores=None, growth_max_samples: int = 10000):
        m, N = int(sample_size), int(n_data)
        if N < m:
            raise ValueError(f"data has {N} rows; at least sample_size={m} are needed")
        self.n_data, self.sample_size = N, m
        self.order = np.arange(N, dtype=np.int64) if scores is None else rank_by_scores(scores)
        T_N = float(max(int(growth_max_samples), 1))
        # T_m = T_N * prod_{i<m} (m - i) / (N - i); T_{n+1} = T_n (n + 1) / (n + 1 - m)
        T_m = T_N * float(np.prod((m - np.arange(m, dtype=np.float64)) / (N - np.arange(m, dtype=np.float64))))
        n = np.arange(m, N, dtype=np.float64)               # n = m .. N-1
        T = T_m * np.concatenate(([1.0], np.cumprod((n + 1.0) / (n + 1.0 - m))))   # T_m .. T_N
        inc = np.ceil(np.maximum(np.diff(T), 0.0))
        # T'_n for n = m .. N (index n - m); float so that huge values cannot overflow
        self.t_prime = 1.0 + np.concatenate(([0.0], np.cumsum(inc)))

    def pool_size(self, t: np.ndarray) -> np.ndarray:
        """n(t) for sample numbers ``t`` (1-based), capped at n_data."""
        n = self.sample_size + np.searchsorted(self.t_prime, t, side="left")
        return np.minimum(n, self.n_data)

    def required_samples(self, inliers: np.ndarray, confidence: float) -> float:
        """Samples needed before stopping with a model whose inlier mask is ``inliers`` (N,).

        The smaller of the standard count N(w) (w = I_N / N, as for uniform sampling) and the
        PROSAC count over the top-n rows: with I_n = inliers among the n best-ranked rows and
        P_n = prod_{j<m} (I_n - j) / (n - j) (an all-inlier sample from those rows),
        k_n = log(1 - p) / log(1 - P_n). Only n < N count for which (a) non-randomness:
        I_n >= m + (n - m) beta + z sqrt((n - m) beta (1 - beta)), beta = PROSAC_BETA, z = PROSAC_Z,
        and (b) T'_n >= k_n: at least k_n of the samples lie entirely in the top n rows (sample t
        does exactly when t <= T'_n), so after k >= k_n samples some all-inlier sample from the top
        n was drawn with probability >= p; and (c) the top n hold at least PROSAC_MIN_SHARE of all
        the model's inliers and at least PROSAC_MIN_SUPPORT * m of them.
        """
        m, N = self.sample_size, self.n_data
        I_all = np.cumsum(np.asarray(inliers, dtype=bool)[self.order])
        standard = standard_required_scalar(I_all[-1] / N, m, confidence)
        if N <= m:
            return standard
        k = _prosac_required(I_all, self.t_prime, m, float(confidence), PROSAC_BETA, PROSAC_Z,
                             PROSAC_MIN_SHARE, float(PROSAC_MIN_SUPPORT))
        return min(standard, k)

    def draw(self, rng: np.random.Generator, start: int, size: int) -> np.ndarray:
        """Samples number ``start+1 .. start+size`` (1-based), as row indices into the data."""
        m, N = self.sample_size, self.n_data
        t = np.arange(start + 1, start + size + 1, dtype=np.float64)
        n_t = self.pool_size(t)
        progressive = n_t < N
        out = np.empty((size, m), dtype=np.int64)
        n_uni = int(np.count_nonzero(~progressive))
        if n_uni:
            out[~progressive] = floyd_sample(rng, N, m, n_uni)
        n_pro = size - n_uni
        if n_pro:
            pools = n_t[progressive]
            ranks = np.empty((n_pro, m), dtype=np.int64)
            ranks[:, 0] = pools - 1                                 # the newest row of the pool
            if m > 1:
                ranks[:, 1:] = floyd_sample(rng, pools - 1, m - 1, n_pro)   # m-1 of the better rows
            out[progressive] = self.order[ranks]
        return out


def make_sampler(name: str, n_data: int, sample_size: int, scores=None, growth_max_samples: int = 10000):
    """The sampler called ``name`` ("uniform" or "prosac") for this data size."""
    if name == "uniform":
        return UniformSampler(n_data, sample_size)
    if name == "prosac":
        return ProsacSampler(n_data, sample_size, scores=scores, growth_max_samples=growth_max_samples)
    raise ValueError(f"sampler must be one of {', '.join(map(repr, SAMPLERS))}; got {name!r}")
