"""The a-contrario test behind ``success`` (ransac.significance): its parts, and its decisions both ways."""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import stats
from scipy.special import logsumexp

import ransac
from ransac.models.line import LineModel
from ransac.significance import background, log_binomial_tail

sys.path.insert(0, str(Path(__file__).parent))
from test_two_view_api import K, make_scene  # noqa: E402


# ----------------------------------------------------------------------------------------------- parts
@pytest.mark.parametrize("n, k, p", [(93, 7, 0.0065), (100, 1, 0.3), (1000, 900, 0.01), (50, 50, 0.5),
                                     (10000, 150, 0.01), (25, 4, 0.005)])
def test_log_binomial_tail_is_the_binomial_survival_function(n, k, p):
    exact = logsumexp(stats.binom.logpmf(np.arange(k, n + 1), n, p))    # no underflow at 1e-1660
    assert log_binomial_tail(n, k, p) == pytest.approx(exact, rel=1e-9, abs=1e-12)


def test_log_binomial_tail_edges():
    assert log_binomial_tail(10, 0, 0.1) == 0.0 and log_binomial_tail(10, 11, 0.9) == -math.inf
    assert log_binomial_tail(10, 3, 0.0) == -math.inf and log_binomial_tail(10, 3, 1.0) == 0.0


def test_background_keeps_an_image_box_and_widens_a_thin_one():
    rng = np.random.default_rng(0)
    image = np.column_stack([rng.uniform(0, 640, 500), rng.uniform(0, 480, 500)])
    bg = background(image, 2)
    assert np.ptp(bg[:, 0]) == pytest.approx(0.98 * 640, rel=0.03)
    assert np.ptp(bg[:, 1]) == pytest.approx(0.98 * 480, rel=0.03)
    floor = np.column_stack([rng.uniform(0, 10, 500), rng.normal(0, 0.01, 500), rng.uniform(0, 8, 500)])
    assert np.ptp(background(floor, 3)[:, 1]) == pytest.approx(0.5 * np.ptp(background(floor, 3)[:, 0]), rel=0.03)


def test_background_draws_the_points_of_a_row_independently():
    rng = np.random.default_rng(1)
    x = rng.uniform(0, 100, (400, 2))
    bg = background(np.hstack([x, x]), 2)           # image 2 = image 1 exactly
    assert abs(np.corrcoef(bg[:, 0], bg[:, 2])[0, 1]) < 0.05


# ---------------------------------------------------------------------------- structureless data: False
def _random_pairs(seed, n=100):
    r = np.random.default_rng(seed)
    return r.uniform(0, [640, 480], (n, 2)), r.uniform(0, [640, 480], (n, 2))


def _random_3d(seed, n=100):
    return np.random.default_rng(seed).uniform(0, [10, 7, 5], (n, 3))


RANDOM_CALLS = {
    "fit_line": lambda: ransac.fit_line(np.random.default_rng(1).uniform(0, [10, 7], (100, 2)), 0.1, seed=0),
    "fit_circle": lambda: ransac.fit_circle(np.random.default_rng(2).uniform(0, [10, 7], (100, 2)), 0.1, seed=0),
    "fit_plane": lambda: ransac.fit_plane(_random_3d(3), 0.1, seed=0),
    "fit_rigid": lambda: ransac.fit_rigid(_random_3d(4), _random_3d(5), 0.3, seed=0),
    "find_homography": lambda: ransac.find_homography(*_random_pairs(6), 3.0, seed=0),
    "find_fundamental": lambda: ransac.find_fundamental(*_random_pairs(7), threshold=1.0, seed=0),
    "find_essential": lambda: ransac.find_essential(*_random_pairs(8), K, threshold=1.0, seed=0),
    "estimate_relative_pose": lambda: ransac.estimate_relative_pose(*_random_pairs(9), K, threshold=1.0, seed=0),
}


@pytest.mark.parametrize("name", RANDOM_CALLS)
def test_random_data_gives_no_model_and_says_why(name):
    res = RANDOM_CALLS[name]()
    assert not res.success and res.degenerate == "not_significant"
    assert res.message.startswith("not significant") and "NFA" in res.message
    assert res.num_inliers == 0 and not res.inliers.any()


def test_the_rejected_model_and_its_numbers_are_in_info():
    res = RANDOM_CALLS["find_fundamental"]()
    sig = res.info["significance"]
    assert sig["nfa"] > sig["max_nfa"] == 0.01 and sig["num_tests"] > 1000
    assert sig["model"].shape == (3, 3) and sig["inliers"].sum() == sig["num_inliers"] >= 7


def test_max_nfa_none_turns_the_test_off():
    pts = np.random.default_rng(1).uniform(0, [10, 7], (100, 2))
    res = ransac.fit_line(pts, 0.1, seed=0, max_nfa=None)
    assert res.success and res.num_inliers > 2 and "significance" not in res.info


def test_max_nfa_must_be_positive():
    with pytest.raises(ValueError, match="max_nfa"):
        ransac.fit_line(np.zeros((10, 2)), 0.1, max_nfa=0.0)


# ------------------------------------------------------------------------------- genuine data: still True
def _line(seed, n, w=0.3):
    r = np.random.default_rng(seed)
    k = int(round(w * n))
    x = r.uniform(0, 10, k)
    inl = np.column_stack([x, 0.3 * x + 2 + r.normal(0, 0.03, k)])
    return np.vstack([inl, r.uniform(0, [10, 7], (n - k, 2))]), np.arange(n) < k


def _plane(seed, n, w=0.3):
    r = np.random.default_rng(seed)
    k = int(round(w * n))
    xy = r.uniform(0, [10, 7], (k, 2))
    inl = np.column_stack([xy, 0.2 * xy[:, 0] - 0.1 * xy[:, 1] + 2 + r.normal(0, 0.03, k)])
    return np.vstack([inl, r.uniform(0, [10, 7, 5], (n - k, 3))]), np.arange(n) < k


def _homography(seed, n, w=0.3):
    r = np.random.default_rng(seed)
    k = int(round(w * n))
    H = np.array([[1.1, 0.05, 20], [-0.03, 0.95, 10], [1e-4, -5e-5, 1]])
    p1 = r.uniform(0, [640, 480], (n, 2))
    h = np.column_stack([p1, np.ones(n)]) @ H.T
    p2 = h[:, :2] / h[:, 2:] + r.normal(0, 0.7, (n, 2))
    p2[k:] = r.uniform(0, [640, 480], (n - k, 2))
    return p1, p2, np.arange(n) < k


def _scene(seed, n, w=0.3):
    s = make_scene(seed, n=n, outlier_ratio=1 - w)
    return s["p1"], s["p2"], s["labels"]


GENUINE_CALLS = {  # 30% inliers, at sizes where the search finds the model (ransac.significance lists them)
    "fit_line (12 of 40)": lambda: (lambda d, lab: (ransac.fit_line(d, 0.1, seed=0), lab))(*_line(1, 40)),
    "fit_plane (15 of 50)": lambda: (lambda d, lab: (ransac.fit_plane(d, 0.1, seed=0), lab))(*_plane(2, 50)),
    "find_homography (9 of 30)": lambda: (lambda a, b, lab: (ransac.find_homography(a, b, 3.0, seed=0), lab))(
        *_homography(3, 30)),
    "find_essential (18 of 60)": lambda: (lambda a, b, lab: (ransac.find_essential(a, b, K, seed=0), lab))(
        *_scene(4, 60)),
    "estimate_relative_pose (18 of 60)": lambda: (
        lambda a, b, lab: (ransac.estimate_relative_pose(a, b, K, seed=0), lab))(*_scene(5, 60)),
    "find_fundamental (30 of 100)": lambda: (lambda a, b, lab: (ransac.find_fundamental(a, b, seed=0), lab))(
        *_scene(6, 100)),
}


@pytest.mark.parametrize("name", GENUINE_CALLS)
def test_genuine_data_with_30_percent_inliers_at_low_counts_succeeds(name):
    res, labels = GENUINE_CALLS[name]()
    assert res.success and res.degenerate is None, res.message
    assert res.info.get("significance", res.info.get("engine", {}).get("significance"))["nfa"] <= 0.01
    # and the model found is the true one: its inliers are the generator's
    assert (res.inliers & labels).sum() >= 0.8 * min(res.inliers.sum(), labels.sum())


def test_the_test_does_not_change_what_the_search_returns():
    p1, p2, _ = _scene(7, 300, w=0.5)
    a = ransac.estimate_relative_pose(p1, p2, K, seed=3)
    b = ransac.estimate_relative_pose(p1, p2, K, seed=3, max_nfa=None)
    assert a.success and b.success
    assert np.array_equal(a.R, b.R) and np.array_equal(a.t, b.t) and np.array_equal(a.inliers, b.inliers)
    assert a.num_iterations == b.num_iterations


def test_a_thin_point_set_on_its_own_plane_is_significant():
    r = np.random.default_rng(8)
    floor = np.column_stack([r.uniform(-5, 5, 60), 1.5 + r.normal(0, 0.01, 60), r.uniform(2, 20, 60)])
    res = ransac.fit_plane(floor, 0.05, seed=0)
    assert res.success and res.num_inliers >= 58


def test_a_user_model_without_point_dim_is_tested_on_its_whole_row():
    class Wrapped:                    # a user model: no point_dim, no fused score
        sample_size, param_shape = 2, (3,)

        def __init__(self):
            self.inner = LineModel()

        def minimal_fit(self, data, samples):
            return self.inner.minimal_fit(data, samples)

        def fit(self, data, weights=None):
            return self.inner.fit(data, weights)

        def residuals(self, models, data):
            return self.inner.residuals(models, data)

    x = np.random.default_rng(9).uniform(0, 20, 50)
    flat = np.column_stack([x, 9.6 + np.random.default_rng(10).normal(0, 0.3, 50)])   # a thin, level line
    assert ransac.ransac(flat, Wrapped(), 1.0, seed=0).success
    assert not ransac.ransac(np.random.default_rng(11).uniform(0, 10, (100, 2)), Wrapped(), 0.1, seed=0).success
