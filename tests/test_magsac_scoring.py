"""scoring="magsac": MAGSAC++ sigma-consensus loss and weights (ransac.magsac), and the estimators that use it."""
from __future__ import annotations

import numpy as np
import pytest

from ransac import find_essential, find_fundamental, find_homography, fit_line
from ransac.geometry import sampson_distance
from ransac.magsac import SIGMA_QUANTILE, magsac_cost, magsac_weights
from tests.test_two_view_api import K, make_scene


def _f1(mask, labels):
    tp = (mask & labels).sum()
    p, r = tp / max(mask.sum(), 1), tp / labels.sum()
    return 2 * p * r / (p + r)


@pytest.mark.parametrize("dof", sorted(SIGMA_QUANTILE))
def test_loss_is_zero_at_zero_increasing_and_the_outlier_cost_beyond_the_threshold(dof):
    t = 1.7
    r = np.linspace(0.0, 3 * t, 2001)
    rho = np.array([magsac_cost(np.array([[x]]), t, dof)[0][0] for x in r])
    assert rho[0] == 0.0
    assert np.all(np.diff(rho) >= -1e-12)
    assert np.allclose(rho[r > t], t * t)
    # continuous at the threshold, below the MSAC loss r^2 near zero's quadratic scale
    assert abs(rho[r <= t][-1] - t * t) < 1e-2 * t * t
    assert np.all(rho[(r > 0) & (r < t)] < t * t)


@pytest.mark.parametrize("dof", sorted(SIGMA_QUANTILE))
def test_weights_are_positive_decreasing_inside_and_zero_outside(dof):
    t = 2.0
    r = np.linspace(0.0, 2 * t, 501)
    w = magsac_weights(r, t, dof)
    inside = r < t
    assert np.all(w[inside] > 0) and np.all(w[~inside] == 0)
    assert np.all(np.diff(w[inside]) <= 1e-15)


def test_nan_residual_costs_as_an_outlier_and_counts_are_within_the_threshold():
    cost, n = magsac_cost(np.array([[0.0, 0.5, np.nan, 5.0]]), 1.0, 4)
    assert n[0] == 2
    assert np.isclose(cost[0], magsac_cost(np.array([[0.0, 0.5]]), 1.0, 4)[0][0] + 2 * 1.0)


def test_fused_sampson_kernel_equals_the_generic_residual_path():
    s = make_scene(5, n=300, outlier_ratio=0.3)
    rng = np.random.default_rng(0)
    from ransac.models.fundamental import FundamentalModel

    m = FundamentalModel()
    data = np.column_stack([s["p1"], s["p2"]])
    Fs = rng.normal(size=(6, 3, 3))
    r = find_fundamental(s["p1"], s["p2"], seed=0)
    Fs[0] = r.F
    fused, n_fused = m.magsac_score(Fs, data, 1.5)
    generic, n_generic = magsac_cost(sampson_distance(Fs, s["p1"], s["p2"]), 1.5, 4)
    assert np.allclose(fused, generic, rtol=1e-9) and np.array_equal(n_fused, n_generic)


def test_magsac_gives_a_stable_f1_across_thresholds_on_a_synthetic_F_problem():
    # sigma = 0.5 px, 40% uniform outliers: F1 stays within 0.01 from 1.5 to 4.5 px (3x), and is as good as
    # MSAC's at the same threshold (measured: magsac 0.992 / 0.996 / 0.995 / 0.993 at 1.5 / 2 / 3 / 4.5 px)
    s = make_scene(31, n=400, outlier_ratio=0.4, sigma=0.5)
    f1 = {t: _f1(find_fundamental(s["p1"], s["p2"], threshold=t, seed=0, scoring="magsac").inliers, s["labels"])
          for t in (1.5, 3.0, 4.5)}
    assert max(f1.values()) - min(f1.values()) < 0.01
    msac = _f1(find_fundamental(s["p1"], s["p2"], threshold=4.5, seed=0).inliers, s["labels"])
    assert f1[4.5] >= msac - 0.005


def test_magsac_scoring_for_essential_and_homography_finds_the_model():
    s = make_scene(7, n=300, outlier_ratio=0.4)
    e = find_essential(s["p1"], s["p2"], K, threshold=2.0, seed=0, scoring="magsac")
    assert e.success and _f1(e.inliers, s["labels"]) > 0.95
    p = make_scene(8, n=300, outlier_ratio=0.4, planar=True)
    h = find_homography(p["p1"], p["p2"], 3.0, seed=0, scoring="magsac")
    assert h.success and _f1(h.inliers, p["labels"]) > 0.95


def test_magsac_scoring_works_through_the_generic_residual_path():
    rng = np.random.default_rng(3)
    x = rng.uniform(-10, 10, 200)
    pts = np.column_stack([x, 0.5 * x + 1 + rng.normal(0, 0.1, 200)])
    pts[:60] = rng.uniform(-10, 10, (60, 2))
    r = fit_line(pts, 0.5, seed=0, scoring="magsac")
    assert r.success and r.num_inliers >= 130
