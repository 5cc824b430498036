"""The engine's contract: stopping rule, reproducibility, result fields, bad input, degenerate data, user models."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import ransac as rs
from ransac.engine import RansacResult, ransac, required_iterations
from ransac.models.line import LineModel


# ---------------------------------------------------------------- synthetic data (shared by test_engine_*)

def line_from_angle(angle: float, offset: float) -> np.ndarray:
    """Unit-normal line (a, b, c) whose normal is at ``angle`` radians and which passes at distance offset."""
    return np.array([np.cos(angle), np.sin(angle), -offset])


def noisy_line(rng, n_points=500, outlier_ratio=0.7, sigma=0.5, extent=100.0, line=None):
    """Points on ``line`` with Gaussian orthogonal noise, mixed with uniform outliers in a square.

    Returns (points (N, 2), true line (3,), true inlier mask (N,)).
    """
    if line is None:
        line = line_from_angle(rng.uniform(0, np.pi), rng.uniform(-20, 20))
    n_in = int(round(n_points * (1.0 - outlier_ratio)))
    normal, c = line[:2], line[2]
    direction = np.array([-normal[1], normal[0]])
    t = rng.uniform(-extent / 2, extent / 2, n_in)
    pts_in = -c * normal + t[:, None] * direction + rng.normal(0, sigma, n_in)[:, None] * normal
    pts_out = rng.uniform(-extent / 2, extent / 2, (n_points - n_in, 2))
    pts = np.vstack([pts_in, pts_out])
    mask = np.arange(n_points) < n_in
    perm = rng.permutation(n_points)
    return pts[perm], line, mask[perm]


def angle_error_deg(est, truth) -> float:
    c = abs(float(np.dot(est[:2], truth[:2])))
    return float(np.degrees(np.arccos(min(1.0, c))))


class Recording:
    """Wraps a model and records every minimal sample the engine asks it to fit, in order."""

    def __init__(self, inner):
        self.inner = inner
        self.sample_size = inner.sample_size
        self.param_shape = inner.param_shape
        self.samples = []

    def minimal_fit(self, data, samples):
        self.samples.append(np.array(samples))
        return self.inner.minimal_fit(data, samples)

    def fit(self, data, weights=None):
        return self.inner.fit(data, weights)

    def residuals(self, models, data):
        return self.inner.residuals(models, data)


def sequential_stop(data, model, samples, threshold, confidence, min_iterations, max_iterations, scoring="msac",
                    need_fn=None):
    """The one-sample-at-a-time stopping rule, evaluated independently of the engine.

    Returns (k, best sample number, best params): stop at the first k with
    k >= max(N(w_k), min_iterations) or k == max_iterations. ``need_fn(params)``, if given,
    replaces N(w) (e.g. the PROSAC criterion).
    """
    N = len(data)
    best_cost, best_w, best_k, best_p = np.inf, 0.0, 0, None
    for k, smp in enumerate(samples, start=1):
        params, _ = model.minimal_fit(data, smp[None])
        if len(params):
            r = model.residuals(params, data)                       # every candidate of this sample
            costs = np.minimum(r * r, threshold ** 2).sum(axis=1) if scoring == "msac" \
                else -np.sum(r <= threshold, axis=1).astype(float)
            i = int(np.argmin(costs))
            if costs[i] < best_cost:
                best_cost, best_w, best_k, best_p = costs[i], np.sum(r[i] <= threshold) / N, k, params[i]
        if need_fn is not None:
            need = math.ceil(need_fn(best_p)) if best_p is not None else math.inf
        else:
            need = math.ceil(math.log(1 - confidence) / math.log(1 - best_w ** model.sample_size)) \
                if 0 < best_w < 1 else (0 if best_w == 1 else math.inf)
        if k >= max(need, min_iterations) or k >= max_iterations:
            return k, best_k, best_p
    return len(samples), best_k, best_p


# ---------------------------------------------------------------- required_iterations

@given(st.floats(0.01, 0.99), st.integers(1, 8), st.floats(0.5, 0.9999))
def test_required_iterations_is_the_formula(w, s, p):
    expected = math.ceil(math.log(1 - p) / math.log(1 - w ** s))
    # the naive log(1 - w^s) loses digits when w^s is tiny; the engine evaluates it with log1p
    # (relative error about 1e-16 / w^s)
    assert abs(required_iterations(w, s, p) - expected) <= 1 + expected * 1e-15 / w ** s
    assert required_iterations(w, s, p) == math.ceil(math.log1p(-p) / math.log1p(-w ** s))


def test_required_iterations_known_values_and_clamps():
    assert required_iterations(0.5, 4, 0.99) == 72            # ceil(log(0.01) / log(15/16)) = ceil(71.36)
    assert required_iterations(0.3, 2, 0.999) == 74           # ceil(-6.9078 / -0.094311) = ceil(73.24)
    assert required_iterations(1.0, 5, 0.999) == 0
    assert required_iterations(0.0, 5, 0.999, max_iterations=1000) == 1000
    assert required_iterations(0.0, 5, 0.999) > 10 ** 15
    assert required_iterations(1e-200, 5, 0.999, max_iterations=77) == 77
    assert required_iterations(0.2, 5, 0.999, max_iterations=500) == 500       # 21583 clamped


@given(st.floats(0.05, 0.95), st.floats(0.05, 0.95), st.integers(1, 6))
def test_required_iterations_decreases_with_inlier_ratio(w1, w2, s):
    lo, hi = sorted((w1, w2))
    assert required_iterations(hi, s, 0.99) <= required_iterations(lo, s, 0.99)


@pytest.mark.parametrize("args, name", [((1.5, 2, 0.9), "inlier_ratio"), ((0.5, 0, 0.9), "sample_size"),
                                        ((0.5, 2, 1.0), "confidence"), ((0.5, 2, 0.0), "confidence")])
def test_required_iterations_rejects_bad_arguments(args, name):
    with pytest.raises(ValueError, match=name):
        required_iterations(*args)


# ---------------------------------------------------------------- exact stopping rule despite batching

@pytest.mark.parametrize("outliers, min_it, batch", [(0.5, 0, None), (0.7, 0, None), (0.8, 0, 7),
                                                     (0.6, 300, None), (0.5, 0, 1)])
def test_num_iterations_follows_the_one_at_a_time_stopping_rule(outliers, min_it, batch):
    rng = np.random.default_rng(11)
    pts, _, _ = noisy_line(rng, 400, outliers, sigma=0.3)
    rec = Recording(LineModel())
    res = ransac(pts, rec, 1.0, confidence=0.99, min_iterations=min_it, local_optimization=False,
                 refinement=None, batch_size=batch, seed=5)
    drawn = np.concatenate(rec.samples)
    k, best_k, best_p = sequential_stop(pts, LineModel(), drawn, 1.0, 0.99, min_it, 10000)
    assert res.stop_reason == "converged"
    assert res.num_iterations == k
    assert res.info["best_iteration"] == best_k
    np.testing.assert_array_equal(res.model, best_p)
    # and the count is the formula for the final inlier ratio (or the sample that found the best)
    n_req = required_iterations(res.num_inliers / len(pts), 2, 0.99)
    assert res.num_iterations == max(n_req, min_it, res.info["best_iteration"])


@given(outliers=st.floats(0.0, 0.8), confidence=st.floats(0.5, 0.999), min_it=st.integers(0, 150),
       batch=st.one_of(st.none(), st.integers(1, 64)), scoring=st.sampled_from(["msac", "ransac"]),
       seed=st.integers(0, 2 ** 31))
def test_stopping_rule_property(outliers, confidence, min_it, batch, scoring, seed):
    rng = np.random.default_rng(seed)
    pts, _, _ = noisy_line(rng, 120, outliers, sigma=0.3)
    rec = Recording(LineModel())
    res = ransac(pts, rec, 1.0, confidence=confidence, min_iterations=min_it, max_iterations=400,
                 scoring=scoring, local_optimization=False, refinement=None, batch_size=batch, seed=seed)
    k, best_k, best_p = sequential_stop(pts, LineModel(), np.concatenate(rec.samples), 1.0, confidence, min_it,
                                        400, scoring=scoring)
    assert res.num_iterations == k
    assert res.info["best_iteration"] == best_k
    np.testing.assert_array_equal(res.model, best_p)


@pytest.mark.parametrize("outliers", [0.5, 0.8])
def test_prosac_stopping_follows_the_one_at_a_time_rule(outliers):
    from ransac.sampling import ProsacSampler
    rng = np.random.default_rng(12)
    pts, _, inl = noisy_line(rng, 400, outliers, sigma=0.3)
    scores = inl + rng.normal(0, 0.6, len(pts))
    rec = Recording(LineModel())
    res = ransac(pts, rec, 1.0, confidence=0.99, sampler="prosac", scores=scores, local_optimization=False,
                 refinement=None, seed=5)
    smp = ProsacSampler(len(pts), 2, scores=scores, growth_max_samples=10000)

    def need(params):
        return smp.required_samples(LineModel().residuals(params[None], pts)[0] <= 1.0, 0.99)

    k, best_k, best_p = sequential_stop(pts, LineModel(), np.concatenate(rec.samples), 1.0, 0.99, 0, 10000,
                                        need_fn=need)
    assert res.stop_reason == "converged"
    assert (res.num_iterations, res.info["best_iteration"]) == (k, best_k)
    np.testing.assert_array_equal(res.model, best_p)


def test_ransac_scoring_also_stops_by_the_rule():
    rng = np.random.default_rng(3)
    pts, _, _ = noisy_line(rng, 300, 0.6)
    rec = Recording(LineModel())
    res = ransac(pts, rec, 1.5, scoring="ransac", local_optimization=False, refinement=None, seed=2)
    k, _, best_p = sequential_stop(pts, LineModel(), np.concatenate(rec.samples), 1.5, 0.999, 0, 10000,
                                   scoring="ransac")
    assert res.num_iterations == k
    np.testing.assert_array_equal(res.model, best_p)


def test_stopping_rule_with_several_candidates_per_sample():
    rng = np.random.default_rng(4)
    src = rng.uniform(0, 100, (300, 2))
    dst = src + np.array([12.5, -3.0]) + rng.normal(0, 0.2, src.shape)
    dst[:200] = rng.uniform(0, 100, (200, 2))
    data = np.hstack([src, dst])
    rec = Recording(MultiCandidateOffset())
    res = ransac(data, rec, 1.0, confidence=0.999, local_optimization=False, refinement=None, seed=1)
    k, best_k, best_p = sequential_stop(data, MultiCandidateOffset(), np.concatenate(rec.samples), 1.0, 0.999, 0,
                                        10000)
    assert res.num_iterations == k and res.info["best_iteration"] == best_k
    np.testing.assert_array_equal(res.model, best_p)
    assert res.num_models == 3 * sum(len(s) for s in rec.samples)


def test_max_iterations_caps_the_loop_and_says_so():
    rng = np.random.default_rng(0)
    pts, _, _ = noisy_line(rng, 500, 0.95)
    res = ransac(pts, LineModel(), 0.5, confidence=0.9999, max_iterations=40, seed=0)
    assert res.num_iterations == 40
    assert res.stop_reason == "max_iterations"


def test_min_iterations_is_respected():
    rng = np.random.default_rng(0)
    pts, _, _ = noisy_line(rng, 200, 0.0, sigma=0.1)
    res = ransac(pts, LineModel(), 1.0, min_iterations=123, seed=0)
    assert res.num_iterations == 123
    assert res.stop_reason == "converged"


# ---------------------------------------------------------------- reproducibility and result fields

@pytest.mark.parametrize("kw", [{}, {"sampler": "prosac"}, {"pretest": 30}, {"refinement": "tukey"},
                                {"scoring": "ransac", "batch_size": 5}])
def test_same_seed_gives_bit_identical_results(kw):
    rng = np.random.default_rng(7)
    pts, _, _ = noisy_line(rng, 600, 0.7)
    if kw.get("sampler") == "prosac":
        kw = dict(kw, scores=rng.normal(size=len(pts)))
    a = ransac(pts, LineModel(), 1.0, seed=42, **kw)
    b = ransac(pts, LineModel(), 1.0, seed=42, **kw)
    c = ransac(pts, LineModel(), 1.0, seed=np.random.default_rng(42), **kw)
    for other in (b, c):
        assert a.model.tobytes() == other.model.tobytes()
        assert np.array_equal(a.inliers, other.inliers)
        assert (a.score, a.num_iterations, a.num_models) == (other.score, other.num_iterations, other.num_models)


def test_different_seeds_draw_different_samples():
    rng = np.random.default_rng(7)
    pts, _, _ = noisy_line(rng, 600, 0.7)
    recs = [Recording(LineModel()) for _ in range(2)]
    for seed, rec in enumerate(recs):
        ransac(pts, rec, 1.0, seed=seed)
    assert not np.array_equal(recs[0].samples[0], recs[1].samples[0])


def test_result_fields_are_consistent():
    rng = np.random.default_rng(1)
    pts, line, truth = noisy_line(rng, 500, 0.5, sigma=0.3)
    res = ransac(pts, LineModel(), 1.0, seed=0)
    assert isinstance(res, RansacResult) and res.success
    assert res.model.shape == (3,) and res.inliers.dtype == bool and res.inliers.shape == (500,)
    assert res.num_inliers == res.inliers.sum()
    assert res.inlier_ratio == pytest.approx(res.num_inliers / 500)
    r = LineModel().residuals(res.model[None], pts)[0]
    assert res.score == pytest.approx(np.minimum(r ** 2, 1.0).sum())
    np.testing.assert_array_equal(res.inliers, r <= 1.0)
    assert res.num_models >= 1 and res.time_s > 0 and res.message
    assert rs.ransac is ransac and rs.RansacResult is RansacResult


def test_batches_grow_and_model_counts_add_up():
    rng = np.random.default_rng(2)
    pts, _, _ = noisy_line(rng, 300, 0.5)
    rec = Recording(LineModel())
    res = ransac(pts, rec, 1.0, min_iterations=2000, max_iterations=2000, local_optimization=False,
                 refinement=None, seed=0)
    sizes = [len(s) for s in rec.samples]
    assert sizes[:4] == [16, 32, 64, 128] and max(sizes) == 512 and sum(sizes) == 2000
    assert res.num_iterations == 2000 and res.num_models == 2000


# ---------------------------------------------------------------- bad input

@pytest.mark.parametrize("kw, name", [
    ({"threshold": 0.0}, "threshold"), ({"threshold": -1.0}, "threshold"), ({"threshold": np.nan}, "threshold"),
    ({"confidence": 1.0}, "confidence"), ({"confidence": 0.0}, "confidence"), ({"confidence": 2}, "confidence"),
    ({"scoring": "lmeds"}, "scoring"), ({"sampler": "napsac"}, "sampler"), ({"refinement": "l1"}, "refinement"),
    ({"max_iterations": 0}, "max_iterations"), ({"min_iterations": -1}, "min_iterations"),
    ({"min_iterations": 50, "max_iterations": 10}, "min_iterations"), ({"pretest": -3}, "pretest"),
    ({"batch_size": 0}, "batch_size"), ({"scores": np.ones(7)}, "scores"), ({"scores": np.ones((50, 2))}, "scores"),
    ({"seed": "abc"}, "seed"), ({"local_optimization": "yes"}, "local_optimization"),
    ({"lo_max_inlier_ratio": 0.0}, "lo_max_inlier_ratio"), ({"lo_max_inlier_ratio": 1.5}, "lo_max_inlier_ratio"),
])
def test_bad_arguments_raise_value_error_naming_them(kw, name):
    pts = np.random.default_rng(0).normal(size=(50, 2))
    args = dict(threshold=1.0)
    args.update(kw)
    thr = args.pop("threshold")
    with pytest.raises(ValueError, match=name):
        ransac(pts, LineModel(), thr, **args)


@pytest.mark.parametrize("data, what", [
    (np.ones(10), "2-D"), (np.ones((10, 3)), "columns"),
    (np.array([[0.0, 1.0], [np.nan, 2.0], [3.0, 4.0]]), "NaN"), (np.array([[0.0, 1.0], [np.inf, 2.0]]), "NaN or inf"),
    ([["a", "b"], ["c", "d"]], "numeric"),
])
def test_bad_data_raises_value_error_naming_data(data, what):
    with pytest.raises(ValueError, match="data") as err:
        ransac(data, LineModel(), 1.0)
    assert what in str(err.value)


def test_object_that_is_not_a_model_is_rejected():
    with pytest.raises(ValueError, match="model"):
        ransac(np.zeros((5, 2)), object(), 1.0)


# ---------------------------------------------------------------- degenerate data

def test_all_degenerate_data_gives_no_valid_model_without_exception():
    pts = np.tile([[3.0, -2.0]], (40, 1))          # every pair of points coincides
    with np.errstate(all="raise"):                  # and no floating-point trouble escapes the engine
        res = ransac(pts, LineModel(), 1.0, max_iterations=500, seed=0)
    assert not res.success
    assert res.stop_reason == "no_valid_model"
    assert res.model is None and res.num_inliers == 0 and not res.inliers.any()
    assert "no valid model" in res.message
    assert res.num_iterations == 500


def test_degenerate_samples_are_skipped_when_some_are_fine():
    pts = np.vstack([np.tile([[0.0, 0.0]], (30, 1)), [[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]]])
    res = ransac(pts, LineModel(), 0.1, seed=0)
    assert res.success
    assert abs(abs(res.model[0]) - abs(res.model[1])) < 1e-9 and abs(res.model[2]) < 1e-9


# ---------------------------------------------------------------- a model written by a user

class OffsetModel:
    """A user model: a 2-D translation between point sets (rows [x1, y1, x2, y2]), one pair per sample."""

    sample_size = 1
    param_shape = (2,)

    def minimal_fit(self, data, samples):
        d = data[samples[:, 0]]
        return d[:, 2:] - d[:, :2], np.arange(len(samples))

    def fit(self, data, weights=None):
        w = np.ones(len(data)) if weights is None else weights
        if w.sum() <= 0:
            return None
        return (w @ (data[:, 2:] - data[:, :2])) / w.sum()

    def residuals(self, models, data):
        diff = (data[None, :, 2:] - data[None, :, :2]) - models[:, None, :]
        return np.sqrt((diff ** 2).sum(axis=-1))


class MultiCandidateOffset(OffsetModel):
    """Returns three candidates per sample (two of them wrong) and a custom fused score hook."""

    def minimal_fit(self, data, samples):
        m, _ = super().minimal_fit(data, samples)
        B = len(samples)
        cands = np.concatenate([m + 50.0, m, m - 50.0])
        return cands, np.tile(np.arange(B), 3)

    def score(self, models, data, threshold, scoring):
        r = self.residuals(models, data)
        n = (r <= threshold).sum(axis=1)
        cost = np.minimum(r ** 2, threshold ** 2).sum(axis=1) if scoring == "msac" else -n.astype(float)
        return cost, n


@pytest.mark.parametrize("model", [OffsetModel(), MultiCandidateOffset()])
def test_user_model_runs_through_the_engine(model):
    rng = np.random.default_rng(4)
    src = rng.uniform(0, 100, (300, 2))
    shift = np.array([12.5, -3.0])
    dst = src + shift + rng.normal(0, 0.2, src.shape)
    dst[:200] = rng.uniform(0, 100, (200, 2))          # 2/3 outliers
    res = rs.ransac(np.hstack([src, dst]), model, 1.0, seed=0)
    assert res.success and res.stop_reason == "converged"
    np.testing.assert_allclose(res.model, shift, atol=0.1)
    assert abs(res.num_inliers - 100) <= 3


def test_memory_stays_bounded_on_100k_points():
    import tracemalloc
    rng = np.random.default_rng(0)
    pts, _, _ = noisy_line(rng, 100_000, 0.5, sigma=0.3)
    tracemalloc.start()
    res = ransac(pts, LineModel(), 1.0, min_iterations=1024, max_iterations=1024, local_optimization=False,
                 refinement=None, seed=0)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert res.success
    assert peak < 40e6        # an unchunked 512 x 100,000 residual matrix alone would be 410 MB


def test_pretest_not_smaller_than_the_data_is_ignored():
    rng = np.random.default_rng(5)
    pts, _, _ = noisy_line(rng, 100, 0.5)
    a = ransac(pts, LineModel(), 1.0, pretest=100, seed=3)
    b = ransac(pts, LineModel(), 1.0, pretest=0, seed=3)
    assert a.info["pretest_rejected"] == 0
    assert a.model.tobytes() == b.model.tobytes() and a.num_models == b.num_models


def test_local_optimization_is_reported_and_raises_support():
    rng = np.random.default_rng(6)
    pts, _, _ = noisy_line(rng, 500, 0.6, sigma=1.0)
    res = ransac(pts, LineModel(), 3.0, refinement=None, seed=0)
    raw = ransac(pts, LineModel(), 3.0, refinement=None, local_optimization=False, seed=0)
    assert res.info["lo_runs"] >= 1 and res.info["lo_improved"] >= 1
    assert res.score < raw.score


def test_local_optimization_skips_models_above_the_inlier_ratio_cap():
    rng = np.random.default_rng(6)
    pts, _, _ = noisy_line(rng, 500, 0.6, sigma=1.0)  # 40% inliers
    capped = ransac(pts, LineModel(), 3.0, refinement=None, lo_max_inlier_ratio=0.2, seed=0)
    raw = ransac(pts, LineModel(), 3.0, refinement=None, local_optimization=False, seed=0)
    assert capped.info["lo_runs"] == 0
    assert capped.model.tobytes() == raw.model.tobytes() and capped.num_iterations == raw.num_iterations
    loose = ransac(pts, LineModel(), 3.0, refinement=None, lo_max_inlier_ratio=0.9, seed=0)
    assert loose.info["lo_runs"] >= 1
