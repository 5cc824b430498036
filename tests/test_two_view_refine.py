"""Robust Levenberg-Marquardt refinement of (R, t) on the essential manifold (ransac.refine_pose)."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ransac.refine_pose import (_LOSS_CODES, _cost_kernel, _normal_kernel, _residuals_and_jacobian, _sphere_step,
                                _tangent_basis, refine_relative_pose, sampson_residuals, skew, so3_exp)


def scene(seed, n=300, sigma_px=0.5, f=800.0):
    rng = np.random.default_rng(seed)
    X = np.column_stack([rng.uniform(-6, 6, (n, 2)), rng.uniform(2, 30, n)])
    R = so3_exp(rng.normal(size=3) * 0.1)
    t = rng.normal(size=3)
    t /= np.linalg.norm(t)
    X2 = X @ R.T + t
    keep = X2[:, 2] > 0.5
    x1 = X[keep, :2] / X[keep, 2:]
    x2 = X2[keep, :2] / X2[keep, 2:]
    x1 = x1 + rng.normal(0, sigma_px / f, x1.shape)
    x2 = x2 + rng.normal(0, sigma_px / f, x2.shape)
    return R, t, x1, x2


def homog(x):
    return np.column_stack([x, np.ones(len(x))])


def angle(Ra, Rb):
    return np.degrees(np.arccos(np.clip((np.trace(Ra @ Rb.T) - 1) / 2, -1, 1)))


def test_jacobian_matches_finite_differences():
    R, t, x1, x2 = scene(0)
    b1, b2 = _tangent_basis(t)
    r, J = _residuals_and_jacobian(R, t, b1, b2, homog(x1), homog(x2))
    eps = 1e-7
    for j in range(5):
        d = np.zeros(5)
        d[j] = eps
        Rp = R @ so3_exp(d[:3])
        tp = _sphere_step(t, b1, b2, d[3], d[4])
        rp = sampson_residuals(skew(tp) @ Rp, homog(x1), homog(x2))
        num = (rp - r) / eps
        assert np.abs(num - J[:, j]).max() < 1e-5 * max(1.0, np.abs(J[:, j]).max())


@pytest.mark.parametrize("loss", ["cauchy", "huber", "ls"])
def test_compiled_normal_equations_match_the_numpy_reference(loss):
    R, t, x1, x2 = scene(1)
    R = R @ so3_exp(np.array([0.01, -0.02, 0.005]))  # off the optimum: residuals are not tiny
    b1, b2 = _tangent_basis(t)
    r, J = _residuals_and_jacobian(R, t, b1, b2, homog(x1), homog(x2))
    scale = 1.0 / 800
    u2 = (r / scale) ** 2
    w = {"cauchy": 1 / (1 + u2), "huber": np.where(np.abs(r) <= scale, 1.0, scale / np.abs(r)),
         "ls": np.ones_like(r)}[loss]
    G = np.empty((5, 3, 3))
    for k in range(3):
        G[k] = skew(t) @ R @ skew(np.eye(3)[k])
    G[3], G[4] = skew(b1) @ R, skew(b2) @ R
    H, g = _normal_kernel(skew(t) @ R, G, np.ascontiguousarray(x1), np.ascontiguousarray(x2), 
                          scale**2, _LOSS_CODES[loss], np.zeros(0))
    np.testing.assert_allclose(H, (J * w[:, None]).T @ J, rtol=1e-9, atol=1e-12 * np.abs(H).max())
    np.testing.assert_allclose(g, (J * w[:, None]).T @ r, rtol=1e-9, atol=1e-12 * np.abs(g).max())
    cost = _cost_kernel(skew(t) @ R, np.ascontiguousarray(x1), np.ascontiguousarray(x2), scale**2,
                        _LOSS_CODES[loss], np.zeros(0))
    ref = {"cauchy": 0.5 * scale**2 * np.log1p(u2).sum(),
           "huber": np.where(np.abs(r) <= scale, 0.5 * r**2, scale * np.abs(r) - 0.5 * scale**2).sum(),
           "ls": 0.5 * (r**2).sum()}[loss]
    assert np.isclose(cost, ref, rtol=1e-10)


def test_refinement_from_a_perturbed_pose_converges_to_the_noise_level():
    R, t, x1, x2 = scene(2, n=400)
    R0 = R @ so3_exp(np.radians([0.5, -0.5, 0.3]))
    b1, b2 = _tangent_basis(t)
    t0 = _sphere_step(t, b1, b2, np.radians(1.0), np.radians(-1.0))
    res = refine_relative_pose(R0, t0, x1, x2, scale=1.0 / 800)
    assert res.improved and res.final_cost < res.initial_cost
    assert angle(res.R, R) < 0.05
    assert np.degrees(np.arccos(np.clip(res.t @ t, -1, 1))) < 0.3
    assert np.allclose(res.R @ res.R.T, np.eye(3), atol=1e-12) and np.isclose(np.linalg.norm(res.t), 1.0)


def test_robust_loss_ignores_gross_outliers():
    R, t, x1, x2 = scene(3, n=400)
    rng = np.random.default_rng(3)
    x2 = x2.copy()
    x2[:40] += rng.normal(0, 0.05, (40, 2))  # 10% gross outliers (~40 px)
    R0 = R @ so3_exp(np.radians([0.3, 0.2, -0.3]))
    cauchy = refine_relative_pose(R0, t, x1, x2, scale=1.0 / 800, loss="cauchy")
    ls = refine_relative_pose(R0, t, x1, x2, scale=1.0 / 800, loss="ls")
    assert angle(cauchy.R, R) < 0.1
    assert angle(cauchy.R, R) < angle(ls.R, R)


@settings(max_examples=25)
@given(seed=st.integers(0, 10_000), size=st.floats(0.0, 3.0), loss=st.sampled_from(["cauchy", "huber", "ls"]))
def test_refinement_never_returns_a_worse_pose(seed, size, loss):
    R, t, x1, x2 = scene(seed, n=60)
    rng = np.random.default_rng(seed)
    R0 = R @ so3_exp(np.radians(rng.normal(size=3) * size))
    b1, b2 = _tangent_basis(t)
    t0 = _sphere_step(t, b1, b2, *np.radians(rng.normal(size=2) * size))
    res = refine_relative_pose(R0, t0, x1, x2, scale=1.0 / 800, loss=loss, max_iterations=5)
    assert res.final_cost <= res.initial_cost
    if not res.improved:
        assert np.array_equal(res.R, R0)


def test_bad_loss_name_raises():
    R, t, x1, x2 = scene(4, n=20)
    with pytest.raises(ValueError, match="loss"):
        refine_relative_pose(R, t, x1, x2, scale=1e-3, loss="tukey")


# ---------------------------------------------------------------- estimate_relative_pose's noise-scaled stage
def _heavy_tailed_pair(seed, n=400, sigma_px=0.15, tail=0.15, tail_px=0.6, outliers=0.2, f=800.0):
    """Pixels of a random-motion pair: most points localised to sigma_px, a share ``tail`` Laplace(tail_px)
    (real matches: tight, with a sparse tail towards a 1 px threshold), ``outliers`` uniform in image 2."""
    rng = np.random.default_rng(seed)
    X = np.column_stack([rng.uniform(-6, 6, (n, 2)), rng.uniform(4, 30, n)])
    axis = rng.normal(size=3)
    R = so3_exp(axis / np.linalg.norm(axis) * np.radians(rng.uniform(3, 10)))
    C = rng.normal(size=3)
    t = -R @ (C / np.linalg.norm(C))
    X2 = X @ R.T + t
    c = np.array([320.0, 240.0])
    p1, p2 = X[:, :2] / X[:, 2:] * f + c, X2[:, :2] / X2[:, 2:] * f + c
    noise = rng.normal(0, sigma_px, (n, 2, 2))
    heavy = rng.random(n) < tail
    noise[heavy] = rng.laplace(0, tail_px, (int(heavy.sum()), 2, 2))
    p1, p2 = p1 + noise[:, 0], p2 + noise[:, 1]
    bad = rng.choice(n, int(outliers * n), replace=False)
    p2[bad] = rng.uniform([0, 0], [640, 480], (len(bad), 2))
    K = np.array([[f, 0, c[0]], [0, f, c[1]], [0, 0, 1.0]])
    return p1, p2, K, R, t


def _pose_errors(r, R, t):
    return angle(r.R, R), np.degrees(np.arccos(np.clip(r.t @ t, -1, 1)))


def test_noise_scaled_refinement_beats_the_threshold_scaled_one_under_heavy_tailed_noise():
    import dataclasses

    from ransac import estimate_relative_pose
    from ransac.two_view import DEFAULT_RELATIVE_POSE_OPTIONS

    off = dataclasses.replace(DEFAULT_RELATIVE_POSE_OPTIONS, refine_scale_sigmas=None)
    new, old = [], []
    for seed in range(12):
        p1, p2, K, R, t = _heavy_tailed_pair(seed)
        new.append(_pose_errors(estimate_relative_pose(p1, p2, K, seed=0), R, t))
        old.append(_pose_errors(estimate_relative_pose(p1, p2, K, seed=0, options=off), R, t))
    new, old = np.array(new), np.array(old)
    # measured here (20 seeds): median rotation 0.0068 -> 0.0047 deg, direction 0.041 -> 0.035; better on 80% / 70%
    assert np.median(new[:, 0]) < np.median(old[:, 0])
    assert np.median(new[:, 1]) < np.median(old[:, 1])
    assert (new[:, 0] < old[:, 0]).mean() >= 0.6


def test_noise_scaled_refinement_is_a_no_op_at_the_noise_the_threshold_assumes():
    """sigma = threshold / 2 (bench_two_view's noise): the measured scale 2 sigma is the threshold, the stage
    is skipped (refine_scale_max) and the pose is the one without it, bit for bit."""
    import dataclasses

    from ransac import estimate_relative_pose
    from ransac.two_view import DEFAULT_RELATIVE_POSE_OPTIONS

    off = dataclasses.replace(DEFAULT_RELATIVE_POSE_OPTIONS, refine_scale_sigmas=None)
    for seed in range(4):
        p1, p2, K, _, _ = _heavy_tailed_pair(seed, sigma_px=0.5, tail=0.0)
        a = estimate_relative_pose(p1, p2, K, seed=0)
        b = estimate_relative_pose(p1, p2, K, seed=0, options=off)
        assert a.info["refine"]["noise_scale"] >= 0.75 * a.info["threshold_normalised"]
        assert "noise_rounds" not in a.info["refine"]
        assert np.array_equal(a.R, b.R) and np.array_equal(a.t, b.t)
