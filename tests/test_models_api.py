"""The one-call entry points: named result fields, engine keywords passed through, bad input."""
from __future__ import annotations

import numpy as np
import pytest

import ransac
from ransac.api import fit_circle, fit_line, fit_plane, fit_rigid, find_homography
from ransac.engine import RansacResult


def line_points(rng, n=300, outliers=0.5):
    x = rng.uniform(-10, 10, n)
    pts = np.column_stack([x, 0.5 * x + 2 + rng.normal(0, 0.05, n)])
    k = int(outliers * n)
    pts[:k] = rng.uniform(-10, 10, (k, 2))
    return pts


def test_fit_line_returns_the_line_with_named_fields():
    res = fit_line(line_points(np.random.default_rng(0)), threshold=0.2, seed=3)
    assert isinstance(res, RansacResult) and res.success
    assert res.line.shape == (3,) and abs(np.hypot(*res.normal) - 1) < 1e-12
    # 0.5 x - y + 2 = 0, up to sign and scale
    truth = np.array([0.5, -1.0, 2.0]) / np.hypot(0.5, 1.0)
    assert min(np.abs(res.line - truth).max(), np.abs(res.line + truth).max()) < 0.02
    np.testing.assert_allclose(res.normal, res.line[:2])
    assert res.offset == res.line[2]


def test_top_level_names_are_the_api_functions():
    assert ransac.fit_plane is fit_plane and ransac.find_homography is find_homography


def test_engine_keywords_pass_through_and_seeds_reproduce():
    pts = line_points(np.random.default_rng(1))
    a = fit_line(pts, 0.2, seed=5, scoring="ransac", confidence=0.99, refinement=None,
                 local_optimization=False, max_iterations=500)
    b = fit_line(pts, 0.2, seed=5, scoring="ransac", confidence=0.99, refinement=None,
                 local_optimization=False, max_iterations=500)
    assert a.info["scoring"] == "ransac"
    assert np.array_equal(a.model, b.model) and np.array_equal(a.inliers, b.inliers)
    capped = fit_circle(np.random.default_rng(2).uniform(-1, 1, (200, 2)), 1e-3, seed=0, max_iterations=7)
    assert capped.num_iterations <= 7


def test_named_fields_are_none_without_a_model():
    x = np.linspace(0, 1, 20)
    res = fit_plane(np.column_stack([x, x, x]), 0.1, seed=0, max_iterations=50)
    assert not res.success and res.normal is None and res.offset is None


BAD_CALLS = [
    (lambda: fit_line(np.zeros((10, 3)), 1.0), "points"),
    (lambda: fit_circle([[0.0, 1.0], [np.nan, 2.0], [3.0, 4.0], [1.0, 1.0]], 1.0), "points"),
    (lambda: fit_circle(np.random.rand(10, 2), 0.0), "threshold"),
    (lambda: fit_plane(np.random.rand(10, 2), 1.0), "points"),
    (lambda: fit_plane(np.random.rand(10, 3), -1.0), "threshold"),
    (lambda: fit_plane(np.random.rand(10, 3), 1.0, confidence=1.5), "confidence"),
    (lambda: fit_plane("not points", 1.0), "points"),
    (lambda: fit_rigid(np.random.rand(10, 3), np.random.rand(9, 3), 1.0), "src and dst"),
    (lambda: fit_rigid(np.random.rand(10, 3), np.random.rand(10, 2), 1.0), "dst"),
    (lambda: fit_rigid(np.random.rand(10, 3), np.random.rand(10, 3), 1.0, with_scale="yes"), "with_scale"),
    (lambda: find_homography(np.random.rand(10, 2), np.random.rand(11, 2)), "pts1 and pts2"),
    (lambda: find_homography(np.random.rand(10, 2), np.full((10, 2), np.inf)), "pts2"),
    (lambda: find_homography(np.random.rand(10, 2), np.random.rand(10, 2), threshold=float("nan")), "threshold"),
    (lambda: find_homography(np.random.rand(10, 2), np.random.rand(10, 2), residual="l1"), "residual"),
    (lambda: find_homography(np.random.rand(10, 2), np.random.rand(10, 2), confidence=0.0), "confidence"),
]


@pytest.mark.parametrize("call, name", BAD_CALLS, ids=[f"{i}-{n}" for i, (_, n) in enumerate(BAD_CALLS)])
def test_bad_input_raises_value_error_naming_the_argument(call, name):
    with pytest.raises(ValueError, match=name):
        call()


def test_large_inputs_pretest_by_default_and_pretest_zero_turns_it_off():
    rng = np.random.default_rng(4)
    pts = line_points(rng, n=3000, outliers=0.8)
    auto = fit_line(pts, 0.2, seed=1)
    off = fit_line(pts, 0.2, seed=1, pretest=0)
    assert auto.info["pretest_rejected"] > 0 and off.info["pretest_rejected"] == 0
    assert auto.num_models < off.num_models
    assert np.abs(auto.line - off.line).max() < 1e-3       # same line either way
    small = fit_line(pts[:500], 0.2, seed=1)
    assert small.info["pretest_rejected"] == 0
