"""Levenberg-Marquardt refinement of F on the Sampson error (ransac.solvers.fundamental_lm), FundamentalModel(nonlinear)."""
from __future__ import annotations

import numpy as np
import pytest

from ransac.geometry import sampson_distance
from ransac.models.fundamental import FundamentalModel
from ransac.solvers.eight_point import eight_point_fundamental
from ransac.solvers.fundamental_lm import refine_fundamental
from tests.test_two_view_api import make_scene


def _cost(F, p1, p2, w=None):
    r2 = sampson_distance(F, p1, p2) ** 2
    return float(r2.sum() if w is None else (w * r2).sum())


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_refinement_never_raises_the_sampson_cost_and_keeps_rank_two_unit_norm(seed):
    s = make_scene(40 + seed, n=150, outlier_ratio=0.0, sigma=1.0)
    p1, p2 = s["p1"], s["p2"]
    F0 = eight_point_fundamental(p1, p2)
    F, c0, c1, _ = refine_fundamental(F0, p1, p2)
    assert np.isclose(c0, _cost(F0, p1, p2), rtol=1e-8) and np.isclose(c1, _cost(F, p1, p2), rtol=1e-8)
    assert c1 <= c0
    assert np.isclose(np.linalg.norm(F), 1.0) and abs(np.linalg.det(F)) < 1e-12


@pytest.mark.parametrize("seed", [0, 1])
def test_noise_free_data_from_a_perturbed_start_converge_to_zero_error(seed):
    s = make_scene(50 + seed, n=100, outlier_ratio=0.0, sigma=0.0)
    p1, p2 = s["p1"], s["p2"]
    F_true = eight_point_fundamental(p1, p2)
    rng = np.random.default_rng(seed)
    F0 = F_true + 1e-3 * rng.normal(size=(3, 3)) * np.abs(F_true).max()
    F, c0, c1, _ = refine_fundamental(F0, p1, p2, max_iterations=50)
    assert c0 > 1.0
    assert np.sqrt(c1 / len(p1)) < 1e-6


def test_weights_act_as_repeated_rows():
    s = make_scene(60, n=80, outlier_ratio=0.0, sigma=1.0)
    p1, p2 = s["p1"], s["p2"]
    F0 = eight_point_fundamental(p1, p2)
    w = np.ones(len(p1))
    w[:10] = 2.0
    Fw, *_ = refine_fundamental(F0, p1, p2, weights=w, max_iterations=50)
    Fr, *_ = refine_fundamental(F0, np.vstack([p1, p1[:10]]), np.vstack([p2, p2[:10]]), max_iterations=50)
    Fw, Fr = Fw * np.sign(Fw.ravel() @ Fr.ravel()), Fr
    assert np.allclose(Fw, Fr, atol=1e-6)


def test_nonlinear_fit_has_a_lower_sampson_cost_than_the_linear_fit():
    s = make_scene(61, n=200, outlier_ratio=0.0, sigma=1.0)
    data = np.column_stack([s["p1"], s["p2"]])
    lin = FundamentalModel().fit(data)
    nl = FundamentalModel(nonlinear=True).fit(data)
    assert _cost(nl, s["p1"], s["p2"]) < _cost(lin, s["p1"], s["p2"])
