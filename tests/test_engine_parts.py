"""Building blocks of the engine: samplers, scoring, M-estimator weights, the 2-D line model."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ransac.models.line import LineModel, line_errors
from ransac.refine import cauchy_weights, huber_weights, tukey_weights
from ransac.sampling import ProsacSampler, UniformSampler, floyd_sample, rank_by_scores
from ransac.scoring import cost_from_residuals, score_models

# ---------------------------------------------------------------- samplers


@given(n=st.integers(1, 500), k=st.integers(1, 8), size=st.integers(0, 64), seed=st.integers(0, 2 ** 32 - 1))
def test_floyd_rows_are_distinct_and_in_range(n, k, size, seed):
    k = min(k, n)
    s = floyd_sample(np.random.default_rng(seed), n, k, size)
    assert s.shape == (size, k) and s.dtype == np.int64
    assert ((s >= 0) & (s < n)).all()
    assert all(len(set(row)) == k for row in s.tolist())


def test_floyd_subsets_are_uniform():
    # all C(5, 2) = 10 subsets should be equally likely
    s = np.sort(floyd_sample(np.random.default_rng(0), 5, 2, 100_000), axis=1)
    codes = s[:, 0] * 5 + s[:, 1]
    counts = np.unique(codes, return_counts=True)[1]
    assert len(counts) == 10
    assert np.abs(counts / 10_000 - 1).max() < 0.05
    # and each element appears in 2/5 of the samples
    per_elem = np.bincount(s.ravel(), minlength=5) / 100_000
    np.testing.assert_allclose(per_elem, 0.4, atol=0.01)


def test_floyd_with_a_range_per_row():
    n = np.array([3, 10, 1000, 4])
    s = floyd_sample(np.random.default_rng(1), n, 3, 4)
    assert (s < n[:, None]).all()
    assert sorted(s[0].tolist()) == [0, 1, 2]


def test_uniform_sampler_covers_all_rows():
    smp = UniformSampler(50, 3)
    s = smp.draw(np.random.default_rng(0), 0, 2000)
    assert s.shape == (2000, 3)
    assert set(np.unique(s)) == set(range(50))


def test_rank_by_scores_higher_first_ties_stable_nan_last():
    order = rank_by_scores(np.array([0.5, np.nan, 2.0, 0.5, -np.inf, 2.0]))
    assert order.tolist() == [2, 5, 0, 3, 4, 1]


def test_prosac_growth_function_starts_small_and_reaches_all_rows():
    smp = ProsacSampler(100, 2, growth_max_samples=1000)
    tp = smp.t_prime
    assert tp[0] == 1 and np.all(np.diff(tp) >= 1)        # T'_n strictly increasing
    n = smp.pool_size(np.array([1, 2, 3, 10, tp[-1], tp[-1] + 5]))
    assert n[0] == 2 and n[1] == 3 and n[2] == 4          # one new row per sample at first
    assert (np.diff(n) >= 0).all() and n[-1] == 100


def test_prosac_draws_best_ranked_rows_first():
    scores = np.arange(200, dtype=float)            # row 199 is the best
    smp = ProsacSampler(200, 3, scores=scores, growth_max_samples=5000)
    rng = np.random.default_rng(0)
    first = smp.draw(rng, 0, 1)[0]
    assert sorted(first.tolist()) == [197, 198, 199]    # the top 3 rows
    early = smp.draw(rng, 0, 20)
    assert early.min() >= 200 - 22                      # sample t uses only the top t+2 rows
    for t, row in enumerate(early, start=1):
        pool = smp.pool_size(np.array([t]))[0]
        ranks = 199 - row
        assert ranks.max() == pool - 1                   # contains the newest row of its pool
        assert len(set(row.tolist())) == 3


def test_prosac_becomes_uniform_once_all_rows_are_in_play():
    smp = ProsacSampler(30, 2, scores=np.arange(30.0), growth_max_samples=100)
    late = smp.draw(np.random.default_rng(0), int(smp.t_prime[-1]) + 10, 3000)
    counts = np.bincount(late.ravel(), minlength=30)
    assert counts.min() > 0.7 * counts.mean()           # worst-ranked rows are drawn as often as the best


# ---------------------------------------------------------------- scoring

@given(st.lists(st.floats(0, 10), min_size=1, max_size=40), st.floats(0.1, 5))
def test_msac_and_ransac_costs(residuals, t):
    r = np.array([residuals])
    cost, n = cost_from_residuals(r, t, "msac")
    assert cost[0] == pytest.approx(np.minimum(r ** 2, t * t).sum())
    assert n[0] == np.sum(r <= t)
    cost_r, n_r = cost_from_residuals(r, t, "ransac")
    assert cost_r[0] == -np.sum(r <= t) and n_r[0] == n[0]


@pytest.mark.parametrize("chunk", [700, 200])       # 2 models per call; 8 models x 25-row data blocks
@pytest.mark.parametrize("scoring", ["msac", "ransac"])
def test_chunked_scoring_equals_one_shot(monkeypatch, chunk, scoring):
    import ransac.scoring as sc
    rng = np.random.default_rng(0)
    data = rng.normal(size=(300, 2))
    models, _ = LineModel().minimal_fit(data, rng.integers(0, 300, (50, 2)))
    ref = cost_from_residuals(LineModel().residuals(models, data), 0.3, scoring)
    calls = []
    real = LineModel.residuals

    class Counting(LineModel):
        score = None                    # no fused hook: the chunked residual path is under test

        def residuals(self, m, d):
            calls.append(m.shape[0] * d.shape[0])
            return real(self, m, d)

    monkeypatch.setattr(sc, "CHUNK_ELEMENTS", chunk)
    got = score_models(Counting(), models, data, 0.3, scoring)
    np.testing.assert_allclose(got[0], ref[0], rtol=1e-12)
    np.testing.assert_array_equal(got[1], ref[1])
    assert len(calls) > 1 and max(calls) <= max(chunk, 8 * 25)


@pytest.mark.parametrize("scoring", ["msac", "ransac"])
def test_line_score_hook_equals_residual_scoring(scoring):
    rng = np.random.default_rng(1)
    data = rng.normal(size=(2500, 2)) * 10.0           # more rows than one kernel block
    models, _ = LineModel().minimal_fit(data, rng.integers(0, 2500, (20, 2)))
    ref = cost_from_residuals(LineModel().residuals(models, data), 1.5, scoring)
    cost, n = LineModel().score(models, data, 1.5, scoring)
    np.testing.assert_allclose(cost, ref[0], rtol=1e-10)
    np.testing.assert_array_equal(n, ref[1])


def test_nan_residuals_never_win():
    cost, _ = cost_from_residuals(np.array([[np.nan, 0.0], [0.5, 0.5]]), 1.0, "msac")
    assert cost[0] == np.inf and np.isfinite(cost[1])


# ---------------------------------------------------------------- M-estimator weights

@pytest.mark.parametrize("wfun", [huber_weights, cauchy_weights, tukey_weights])
@given(u=st.lists(st.floats(0, 100), min_size=2, max_size=30))
def test_weights_are_in_unit_interval_and_non_increasing(wfun, u):
    u = np.sort(np.array(u))
    w = wfun(u)
    assert ((w >= 0) & (w <= 1)).all()
    assert (np.diff(w) <= 1e-15).all()
    assert wfun(np.array([0.0]))[0] == 1.0


def test_weight_values():
    np.testing.assert_allclose(huber_weights(np.array([0.5, 1.0, 2.0, 4.0])), [1, 1, 0.5, 0.25])
    np.testing.assert_allclose(cauchy_weights(np.array([0.0, 1.0, 3.0])), [1, 0.5, 0.1])
    np.testing.assert_allclose(tukey_weights(np.array([0.0, 0.5, 1.0, 2.0])), [1, 0.5625, 0, 0])


# ---------------------------------------------------------------- the line model

points = st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3))


@given(points, points)
def test_minimal_line_passes_through_both_points(p, q):
    p, q = np.array(p), np.array(q)
    if np.linalg.norm(p - q) < 1e-6 * max(1.0, np.abs(p).max(), np.abs(q).max()):
        return
    data = np.array([p, q])
    models, owner = LineModel().minimal_fit(data, np.array([[0, 1]]))
    assert models.shape == (1, 3) and owner.tolist() == [0]
    assert np.hypot(*models[0, :2]) == pytest.approx(1.0)
    np.testing.assert_allclose(LineModel().residuals(models, data), 0.0, atol=1e-9 * max(1.0, np.abs(data).max()))


@given(st.floats(0, np.pi), st.floats(-50, 50), st.integers(0, 2 ** 31))
def test_line_residuals_are_zero_on_its_own_points_and_distances_elsewhere(angle, offset, seed):
    rng = np.random.default_rng(seed)
    line = np.array([np.cos(angle), np.sin(angle), -offset])
    direction = np.array([-line[1], line[0]])
    on = -line[2] * line[:2] + rng.uniform(-100, 100, (20, 1)) * direction
    np.testing.assert_allclose(LineModel().residuals(line[None], on)[0], 0.0, atol=1e-9)
    d = rng.uniform(-5, 5, 20)
    off = on + d[:, None] * line[:2]
    np.testing.assert_allclose(LineModel().residuals(line[None], off)[0], np.abs(d), atol=1e-9)
    fit = LineModel().fit(on)
    ang, dist = line_errors(fit, line)
    assert ang < 1e-6 and dist < 1e-6


def test_coincident_points_give_no_candidate_and_no_fit():
    data = np.array([[1.0, 2.0], [1.0, 2.0], [3.0, 4.0]])
    models, owner = LineModel().minimal_fit(data, np.array([[0, 1], [0, 2], [1, 1]]))
    assert owner.tolist() == [1] and len(models) == 1
    assert LineModel().fit(data[:2]) is None
    assert LineModel().fit(data[:1]) is None
    assert LineModel().fit(data, weights=np.array([1.0, 1.0, 0.0])) is None


def test_weighted_fit_follows_the_weights():
    rng = np.random.default_rng(0)
    x = rng.uniform(-10, 10, 50)
    a = np.column_stack([x, 0.5 * x + 1])           # y = 0.5 x + 1
    b = np.column_stack([x, -2 * x])                # y = -2 x
    data = np.vstack([a, b])
    w = np.r_[np.ones(50), np.full(50, 1e-9)]
    fit = LineModel().fit(data, w)
    normal = np.array([0.5, -1.0]) / np.hypot(0.5, 1.0)
    ang, off = line_errors(fit, np.r_[normal, 1.0 / np.hypot(0.5, 1.0)])
    assert ang < 1e-3 and off < 1e-3


def test_line_parameters_are_canonical():
    rng = np.random.default_rng(3)
    data = rng.normal(size=(100, 2))
    models, _ = LineModel().minimal_fit(data, rng.integers(0, 100, (100, 2)))
    lead = np.where(np.abs(models[:, 0]) >= np.abs(models[:, 1]), models[:, 0], models[:, 1])
    assert (lead > 0).all()


def test_weighted_fit_does_not_depend_on_the_weight_scale():
    rng = np.random.default_rng(1)
    data = rng.normal(size=(40, 2)) * [10.0, 0.5]
    w = rng.uniform(0.1, 1.0, 40)
    a = LineModel().fit(data, w)
    b = LineModel().fit(data, w * 1e-12)
    np.testing.assert_allclose(a, b, atol=1e-9)


def test_line_score_bound_is_exact_below_and_a_lower_bound_above():
    rng = np.random.default_rng(2)
    data = rng.uniform(0, 100, size=(5000, 2))           # several kernel blocks
    models, _ = LineModel().minimal_fit(data, rng.integers(0, 5000, (30, 2)))
    exact, n_exact = LineModel().score(models, data, 2.0, "msac")
    bound = float(np.median(exact))
    cost, n = LineModel().score(models, data, 2.0, "msac", bound=bound)
    below = exact <= bound
    np.testing.assert_array_equal(cost[below], exact[below])
    np.testing.assert_array_equal(n[below], n_exact[below])
    assert (cost[~below] > bound).all() and (cost[~below] <= exact[~below]).all()


def test_early_termination_does_not_change_the_result():
    from ransac.engine import ransac

    class NoBound(LineModel):
        score_bound = False

    rng = np.random.default_rng(3)
    x = rng.uniform(0, 100, 4000)
    pts = np.column_stack([x, 0.5 * x + rng.normal(0, 0.5, 4000)])
    pts[:3000] = rng.uniform(0, 100, (3000, 2))
    a = ransac(pts, LineModel(), 1.5, seed=7)
    b = ransac(pts, NoBound(), 1.5, seed=7)
    assert np.array_equal(a.model, b.model) and np.array_equal(a.inliers, b.inliers)
    assert (a.score, a.num_iterations, a.num_models) == (b.score, b.num_iterations, b.num_models)


def test_local_optimize_follows_a_models_own_lo_schedule():
    from ransac.refine import LO_FACTORS, LO_FINAL_ITERATIONS, local_optimize

    rng = np.random.default_rng(3)
    x = rng.uniform(-10, 10, 300)
    pts = np.column_stack([x, 0.5 * x + 1 + rng.normal(0, 0.3, 300)])
    pts[:100] = rng.uniform(-10, 10, (100, 2))
    model = LineModel()
    start = model.fit(pts[100:110])  # a rough line from a few inliers
    cost = float(score_models(model, start[None], pts, 1.0, "msac")[0][0])
    default = local_optimize(model, pts, start, 1.0, "msac", cost)
    assert 1 <= default.fits <= len(LO_FACTORS) + LO_FINAL_ITERATIONS
    model.lo_factors, model.lo_final_iterations = (1.0,), 0
    own = local_optimize(model, pts, start, 1.0, "msac", cost)
    assert own.fits == 1 and own.improved and own.cost < cost


def test_lo_near_best_runs_only_for_models_that_ask_for_it():
    from ransac.engine import ransac
    from ransac.models.fundamental import FundamentalModel
    from tests.test_two_view_api import make_scene

    s = make_scene(70, n=300, outlier_ratio=0.5)
    data = np.column_stack([s["p1"], s["p2"]])
    plain = ransac(data, FundamentalModel(nonlinear=True), 1.0, seed=0)
    assert plain.info["lo_near_runs"] == 0
    near = ransac(data, FundamentalModel(nonlinear=True, lo_near_best=0.5), 1.0, seed=0)
    assert 0 < near.info["lo_near_runs"] <= 10
    again = ransac(data, FundamentalModel(nonlinear=True, lo_near_best=0.5), 1.0, seed=0)
    assert np.array_equal(near.model, again.model) and near.score == again.score
