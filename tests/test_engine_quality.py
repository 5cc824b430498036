"""What the engine's options buy: robustness, MSAC vs RANSAC, LO and IRLS, PROSAC, sequential extraction."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ransac.engine import ransac
from ransac.models.line import LineModel, line_errors
from ransac.multi import sequential_ransac
from tests.test_engine_core import Recording, angle_error_deg, line_from_angle, noisy_line

FIXED = dict(local_optimization=False, refinement=None, min_iterations=100, max_iterations=100)


def mean_angle_error(n_seeds=24, outliers=0.5, sigma=1.0, threshold=3.0, **kw):
    errs = []
    for sd in range(n_seeds):
        rng = np.random.default_rng(1000 + sd)
        pts, line, _ = noisy_line(rng, 300, outliers, sigma=sigma)
        res = ransac(pts, LineModel(), threshold, seed=sd, **kw)
        errs.append(angle_error_deg(res.model, line))
    return float(np.mean(errs))


@given(angle=st.floats(0.0, np.pi), offset=st.floats(-30.0, 30.0), seed=st.integers(0, 2 ** 31))
def test_line_is_recovered_under_70_percent_outliers(angle, offset, seed):
    rng = np.random.default_rng(seed)
    truth = line_from_angle(angle, offset)
    pts, _, true_inliers = noisy_line(rng, 400, 0.7, sigma=0.5, line=truth)
    res = ransac(pts, LineModel(), 1.5, seed=seed)
    assert res.success
    ang, off = line_errors(res.model, truth)
    assert ang < 1.0 and off < 1.0
    # most of the true inliers are found, and hardly more outliers are let in than the true
    # line itself would admit (outliers that happen to fall inside its band)
    assert (res.inliers & true_inliers).sum() >= 0.9 * true_inliers.sum()
    in_band = LineModel().residuals(truth[None], pts)[0] <= 1.5
    assert (res.inliers & ~true_inliers).sum() <= (in_band & ~true_inliers).sum() + 5


def test_msac_beats_ransac_on_noisy_data_on_average():
    msac = mean_angle_error(scoring="msac", **FIXED)
    plain = mean_angle_error(scoring="ransac", **FIXED)
    assert msac < 0.8 * plain


def test_local_optimization_reduces_the_error_on_average():
    without = mean_angle_error(**FIXED)
    with_lo = mean_angle_error(**dict(FIXED, local_optimization=True))
    assert with_lo < 0.8 * without


@pytest.mark.parametrize("method", ["ls", "huber", "cauchy", "tukey"])
def test_final_refinement_reduces_the_error_on_average(method):
    without = mean_angle_error(**FIXED)
    refined = mean_angle_error(**dict(FIXED, refinement=method))
    assert refined < 0.8 * without


def test_refinement_never_makes_the_cost_worse():
    for sd in range(10):
        rng = np.random.default_rng(sd)
        pts, _, _ = noisy_line(rng, 300, 0.6, sigma=1.0)
        for method in ("ls", "huber", "cauchy", "tukey"):
            raw = ransac(pts, LineModel(), 3.0, seed=sd, local_optimization=False, refinement=None)
            ref = ransac(pts, LineModel(), 3.0, seed=sd, local_optimization=False, refinement=method)
            assert ref.score <= raw.score
            assert ref.info["refinement"]["cost_after"] <= ref.info["refinement"]["cost_before"]


def _first_all_inlier_sample(rec, inlier_mask):
    drawn = np.concatenate(rec.samples)
    good = inlier_mask[drawn].all(axis=1)
    return int(np.argmax(good)) + 1 if good.any() else len(drawn) + 1


def test_prosac_finds_the_model_faster_with_good_scores():
    firsts = {"uniform": [], "prosac": []}
    hits = {"uniform": 0, "prosac": 0}
    for sd in range(20):
        rng = np.random.default_rng(500 + sd)
        pts, line, inl = noisy_line(rng, 1000, 0.9, sigma=0.3)
        # informative but imperfect quality: inliers score higher on average
        scores = np.where(inl, 1.0, 0.0) + rng.normal(0, 0.5, len(pts))
        for name in firsts:
            rec = Recording(LineModel())
            res = ransac(pts, rec, 1.0, sampler=name, scores=scores, max_iterations=30, seed=sd)
            firsts[name].append(_first_all_inlier_sample(rec, inl))
            # a search that never drew an all-inlier sample reports no model (success=False): a miss
            hits[name] += res.success and angle_error_deg(res.model, line) < 1.0
    assert np.median(firsts["prosac"]) * 5 < np.median(firsts["uniform"])
    assert hits["prosac"] >= 18 and hits["prosac"] > hits["uniform"] + 5


def _prosac_runs(kind, outliers=0.9, n_seeds=12):
    its, errs = {"uniform": [], "prosac": []}, {"uniform": [], "prosac": []}
    for sd in range(n_seeds):
        rng = np.random.default_rng(300 + sd)
        pts, line, inl = noisy_line(rng, 1000, outliers, sigma=0.3)
        scores = inl + rng.normal(0, 0.5, len(pts)) if kind == "informative" else rng.normal(size=len(pts))
        for name in its:
            res = ransac(pts, LineModel(), 1.0, sampler=name, scores=scores, seed=sd)
            its[name].append(res.num_iterations)
            errs[name].append(angle_error_deg(res.model, line))
    return its, errs


def test_prosac_stops_much_earlier_with_informative_scores_at_the_same_accuracy():
    its, errs = _prosac_runs("informative")
    assert np.median(its["prosac"]) < 0.1 * np.median(its["uniform"])
    assert max(errs["prosac"]) < 0.5 and max(errs["uniform"]) < 0.5


def test_prosac_with_uninformative_scores_does_not_stop_early():
    its, errs = _prosac_runs("random", outliers=0.8)
    assert np.median(its["prosac"]) > 0.5 * np.median(its["uniform"])
    assert max(errs["prosac"]) < 0.5


def test_prosac_required_samples_never_exceed_the_standard_count():
    from ransac.sampling import ProsacSampler, UniformSampler
    rng = np.random.default_rng(0)
    for trial in range(30):
        N, m = int(rng.integers(20, 400)), int(rng.integers(2, 6))
        mask = rng.random(N) < rng.uniform(0.05, 1.0)
        smp = ProsacSampler(N, m, scores=rng.normal(size=N) + 2 * mask * rng.random(), growth_max_samples=5000)
        std = UniformSampler(N, m).required_samples(mask, 0.99)
        assert smp.required_samples(mask, 0.99) <= std
    # perfectly ranked data with many inliers: a few samples suffice
    N = 1000
    mask = np.arange(N) < 300
    smp = ProsacSampler(N, 2, scores=mask.astype(float), growth_max_samples=10000)
    assert smp.required_samples(mask, 0.999) < 10 < UniformSampler(N, 2).required_samples(mask, 0.999)


def test_prosac_without_informative_scores_still_works():
    rng = np.random.default_rng(8)
    pts, line, _ = noisy_line(rng, 500, 0.6, sigma=0.3)
    res = ransac(pts, LineModel(), 1.0, sampler="prosac", scores=np.full(len(pts), np.nan), seed=0)
    assert angle_error_deg(res.model, line) < 1.0


def test_pretest_keeps_the_answer_and_scores_fewer_models():
    rng = np.random.default_rng(9)
    pts, line, _ = noisy_line(rng, 5000, 0.7, sigma=0.3)
    full = ransac(pts, LineModel(), 1.0, min_iterations=1000, max_iterations=1000, seed=1)
    pre = ransac(pts, LineModel(), 1.0, min_iterations=1000, max_iterations=1000, pretest=60, seed=1)
    assert pre.num_models < 0.5 * full.num_models
    assert pre.info["pretest_rejected"] > 0
    assert angle_error_deg(pre.model, line) < 0.5
    assert abs(pre.num_inliers - full.num_inliers) <= 0.02 * full.num_inliers


def test_sequential_ransac_finds_three_lines():
    rng = np.random.default_rng(21)
    truths = [line_from_angle(0.2, 10.0), line_from_angle(1.4, -15.0), line_from_angle(2.5, 0.0)]
    parts, labels = [], []
    for i, ln in enumerate(truths):
        p, _, _ = noisy_line(rng, 150, 0.0, sigma=0.2, line=ln)
        parts.append(p)
        labels.append(np.full(150, i))
    parts.append(rng.uniform(-50, 50, (150, 2)))
    labels.append(np.full(150, -1))
    pts, labels = np.vstack(parts), np.concatenate(labels)
    found = sequential_ransac(pts, LineModel(), 0.8, min_inliers=60, seed=3)
    assert len(found) == 3
    matched = set()
    for res in found:
        errs = [line_errors(res.model, t) for t in truths]
        best = int(np.argmin([a for a, _ in errs]))
        assert errs[best][0] < 1.0 and errs[best][1] < 1.0
        matched.add(best)
        # the mask refers to the original rows: they are mostly points of that line
        assert res.inliers.shape == (len(pts),)
        assert (labels[res.inliers] == best).mean() > 0.9
        np.testing.assert_array_equal(np.nonzero(res.inliers)[0], np.sort(res.info["indices"]))
    assert matched == {0, 1, 2}
    # masks are disjoint
    assert np.sum([r.inliers for r in found], axis=0).max() == 1


def test_sequential_ransac_stops_when_support_runs_out():
    rng = np.random.default_rng(2)
    pts, _, _ = noisy_line(rng, 200, 0.3, sigma=0.2)
    found = sequential_ransac(pts, LineModel(), 0.6, min_inliers=80, max_models=5, seed=0)
    assert len(found) == 1
    with pytest.raises(ValueError, match="min_inliers"):
        sequential_ransac(pts, LineModel(), 0.6, min_inliers=0)
