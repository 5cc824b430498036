"""Pose from an essential matrix: decomposition, triangulation, cheirality (X2 = R @ X1 + t)."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ransac.geometry import (choose_pose, decompose_essential, essential_from_pose, front_inlier_cost,
                             fundamental_from_essential, sampson_distance, skew, triangulate)
from tests.test_solvers_problems import MOTIONS, K, essential_true, make_problem


def test_skew_is_the_cross_product_matrix():
    rng = np.random.default_rng(0)
    v, w = rng.normal(size=(2, 3))
    np.testing.assert_allclose(skew(v) @ w, np.cross(v, w), atol=1e-15)
    np.testing.assert_allclose(skew(v), -skew(v).T)


def test_fundamental_from_essential_satisfies_the_pixel_epipolar_constraint():
    rng = np.random.default_rng(1)
    x1, x2, R, t, _ = make_problem(rng, 20)
    F = fundamental_from_essential(essential_from_pose(R, t), K)
    p1 = np.c_[x1 * K[0, 0] + K[:2, 2], np.ones(20)]
    p2 = np.c_[x2 * K[0, 0] + K[:2, 2], np.ones(20)]
    assert np.abs(np.einsum("ni,ij,nj->n", p2, F, p1)).max() < 1e-9 * np.abs(F).max() * 640 ** 2


@given(st.integers(0, 2**32 - 1), st.sampled_from(MOTIONS))
def test_decompose_essential_gives_proper_rotations_one_of_them_true(seed, motion):
    rng = np.random.default_rng(seed)
    _, _, R, t, _ = make_problem(rng, 5, motion)
    E = essential_true(R, t) * rng.choice([-3.0, 0.5])
    R1, R2, tt = decompose_essential(E)
    for Rc in (R1, R2):
        np.testing.assert_allclose(Rc @ Rc.T, np.eye(3), atol=1e-12)
        assert abs(np.linalg.det(Rc) - 1.0) < 1e-12
        Ec = essential_true(Rc, tt)
        assert min(np.abs(Ec - essential_true(R, t)).max(), np.abs(Ec + essential_true(R, t)).max()) < 1e-10
    assert abs(np.linalg.norm(tt) - 1.0) < 1e-12
    assert min(np.abs(R1 - R).max(), np.abs(R2 - R).max()) < 1e-9
    assert abs(abs(tt @ t) / np.linalg.norm(t) - 1.0) < 1e-9


@given(st.integers(0, 2**32 - 1), st.sampled_from(MOTIONS), st.booleans())
def test_choose_pose_returns_the_true_rotation_and_translation_sign(seed, motion, flip):
    rng = np.random.default_rng(seed)
    x1, x2, R, t, _ = make_problem(rng, 60, motion, noise_px=0.5)
    E = essential_true(R, t) * (-1.0 if flip else 1.0)
    Rc, tc, in_front = choose_pose(E, x1, x2)
    assert np.abs(Rc - R).max() < 1e-9
    assert tc @ t / np.linalg.norm(t) > 1 - 1e-9
    assert abs(np.linalg.norm(tc) - 1) < 1e-12
    assert in_front.dtype == bool and in_front.shape == (60,)
    # noise flips the depth sign of low-parallax points (most of them with a 2 cm baseline)
    assert in_front.mean() > (0.5 if motion == "small" else 0.9)


def test_choose_pose_masks_points_behind_a_camera():
    rng = np.random.default_rng(7)
    x1, x2, R, t, X = make_problem(rng, 40)
    # ten extra correspondences from points BEHIND camera 1 (projections are still finite)
    Xb = X[:10] * np.array([1.0, 1.0, -1.0])
    X2b = Xb @ R.T + t
    x1b = Xb[:, :2] / Xb[:, 2:]
    x2b = X2b[:, :2] / X2b[:, 2:]
    Rc, tc, in_front = choose_pose(essential_true(R, t), np.r_[x1, x1b], np.r_[x2, x2b])
    np.testing.assert_allclose(Rc, R, atol=1e-9)
    assert in_front[:40].all() and not in_front[40:].any()


def test_triangulate_recovers_points_and_depths_in_both_cameras():
    rng = np.random.default_rng(8)
    x1, x2, R, t, X = make_problem(rng, 25, "forward")
    Xt, d1, d2 = triangulate(R, t, x1, x2)
    np.testing.assert_allclose(Xt, X, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(d1, X[:, 2], rtol=1e-9)
    np.testing.assert_allclose(d2, (X @ R.T + t)[:, 2], rtol=1e-9)


def test_triangulate_without_parallax_gives_infinite_depth_not_nan():
    x = np.array([[0.1, -0.2], [0.0, 0.0]])
    Xt, d1, d2 = triangulate(np.eye(3), np.zeros(3), x, x)
    assert not np.isnan(Xt).any() and np.isinf(d1).all() and np.isinf(d2).all()


@given(st.integers(0, 2**32 - 1), st.sampled_from(MOTIONS), st.booleans())
def test_front_inlier_cost_matches_sampson_and_triangulation(seed, motion, flip):
    rng = np.random.default_rng(seed)
    x1, x2, R, t, _ = make_problem(rng, 60, motion)
    off = rng.random(60) < 0.3
    x2 = x2 + rng.normal(scale=2e-3, size=x2.shape) * off[:, None]  # some rows off the epipolar line
    t = -t if flip else t
    thr = 1e-3
    r = sampson_distance(essential_from_pose(R, t), x1, x2)
    _, d1, d2 = triangulate(R, t, x1, x2)
    front = (r < thr) & (d1 > 0) & (d2 > 0)
    cost, use = front_inlier_cost(R, t, np.ascontiguousarray(x1), np.ascontiguousarray(x2), thr)
    assert np.array_equal(use, front)
    expect = np.square(r[front]).sum() + (~front).sum() * thr ** 2
    assert abs(cost - expect) <= 1e-12 * expect
    if flip:  # the wrong sign of t puts the exact points behind the cameras: they count as outliers
        assert not use[~off].any()
    else:
        assert use[~off].all()
    # below min_parallax (sin of the ray angle) the depth sign does not count: every Sampson inlier is kept
    _, kept = front_inlier_cost(R, t, np.ascontiguousarray(x1), np.ascontiguousarray(x2), thr, 2.0)
    assert np.array_equal(kept, r < thr)
    # with s2 > 0: the truncated Cauchy cost s2 log(1 + r^2 / s2) of the same rows (s2 log(1 + thr^2 / s2) others)
    s2 = (0.3 * thr) ** 2
    cc, use_c = front_inlier_cost(R, t, np.ascontiguousarray(x1), np.ascontiguousarray(x2), thr, 0.0, s2)
    assert np.array_equal(use_c, front)
    expect_c = s2 * np.log1p(np.square(r[front]) / s2).sum() + (~front).sum() * s2 * np.log1p(thr ** 2 / s2)
    assert abs(cc - expect_c) <= 1e-12 * expect_c


def test_choose_pose_ignores_far_points_in_the_vote():
    """Points at near-infinite depth have noise-decided depth signs; the near points decide the pose."""
    rng = np.random.default_rng(9)
    x1, x2, R, t, X = make_problem(rng, 30, "forward", noise_px=0.3)
    far = make_problem(np.random.default_rng(10), 200, "forward")[4]  # another pose's point cloud
    Xf = far * 1e4  # very far away
    X2f = Xf @ R.T + t
    x1f = Xf[:, :2] / Xf[:, 2:] + rng.normal(scale=0.5 / 800, size=(200, 2))
    x2f = X2f[:, :2] / X2f[:, 2:] + rng.normal(scale=0.5 / 800, size=(200, 2))
    Rc, tc, _ = choose_pose(essential_true(R, t), np.r_[x1, x1f], np.r_[x2, x2f])
    np.testing.assert_allclose(Rc, R, atol=1e-6)
    assert tc @ t > 0.99


@pytest.mark.parametrize("call, match", [
    (lambda: decompose_essential(np.eye(2)), "E must be a 3x3"),
    (lambda: triangulate(np.eye(3), np.zeros(2), np.zeros((3, 2)), np.zeros((3, 2))), "t must be"),
    (lambda: choose_pose(np.eye(3), np.zeros((3, 2)), np.zeros((4, 2))), "same number of rows"),
])
def test_pose_functions_reject_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def _svd_rotation(S):
    U, _, Vt = np.linalg.svd(S)
    if np.linalg.det(U @ Vt) < 0:
        U[:, 2] = -U[:, 2]
    return U @ Vt


@given(st.integers(0, 2**32 - 1), st.floats(1e-6, 1e3), st.booleans())
def test_proper_rotation_is_the_svd_solution_for_any_correlation_matrix(seed, scale, flip):
    from ransac.geometry import _proper_rotation

    S = np.random.default_rng(seed).normal(size=(3, 3)) * scale
    if flip:  # det(S) < 0: the polar factor is a reflection, the answer is not
        S[:, 0] = -S[:, 0] if np.linalg.det(S) > 0 else S[:, 0]
    R = _proper_rotation(S)
    np.testing.assert_allclose(R, _svd_rotation(S), atol=1e-9)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)


@given(st.integers(0, 2**32 - 1))
def test_fit_rotation_kernel_recovers_a_camera_rotation_among_outliers(seed):
    from ransac.geometry import fit_rotation_kernel

    rng = np.random.default_rng(seed)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    angle = rng.uniform(0.01, 0.3)
    Kx = skew(axis)
    R = np.eye(3) + np.sin(angle) * Kx + (1 - np.cos(angle)) * Kx @ Kx
    x1 = rng.uniform(-0.5, 0.5, size=(200, 2))
    y = np.c_[x1, np.ones(200)] @ R.T
    x2 = y[:, :2] / y[:, 2:] + rng.normal(scale=1e-4, size=(200, 2))
    out = rng.random(200) < 0.3
    x2[out] += rng.uniform(-0.05, 0.05, size=(out.sum(), 2))
    b = [np.c_[x, np.ones(200)] / np.linalg.norm(np.c_[x, np.ones(200)], axis=1, keepdims=True) for x in (x1, x2)]
    pairs = np.array([rng.choice(200, 2, replace=False) for _ in range(16)])
    pairs[0] = rng.choice(np.flatnonzero(~out), 2, replace=False)  # at least one clean sample
    R_est, inl = fit_rotation_kernel(b[0], b[1], x1, x2, pairs, 1e-3)
    assert np.mean(inl[~out]) > 0.95
    assert np.degrees(np.arccos(np.clip((np.trace(R_est.T @ R) - 1) / 2, -1, 1))) < 0.05
