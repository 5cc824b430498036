"""Five-point essential-matrix solver: recovery, completeness against an eigen-solve, constraints, degeneracy.

All tests run the COMPILED numba kernels (five_point and five_point_batch call them).
"""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ransac.solvers.five_point import _batch_kernel, five_point, five_point_batch, five_point_batch_kernel
from tests.test_solvers_problems import MOTIONS, distance_up_to_sign, essential_true, make_problem

# ---------------------------------------------------------------------------------------------------------
# numpy reference: Stewenius' action-matrix formulation (10x10 eigen-solve), vectorised over problems.
# The 10x20 constraint matrix is obtained by INTERPOLATION of the constraints at sample points (not by the
# symbolic expansion the solver uses), so the reference shares no code with the solver.
# ---------------------------------------------------------------------------------------------------------
_CUBIC = [(3, 0, 0), (2, 1, 0), (2, 0, 1), (1, 2, 0), (1, 1, 1), (1, 0, 2), (0, 3, 0), (0, 2, 1), (0, 1, 2),
          (0, 0, 3)]
_BASIS = [(2, 0, 0), (1, 1, 0), (1, 0, 1), (0, 2, 0), (0, 1, 1), (0, 0, 2), (1, 0, 0), (0, 1, 0), (0, 0, 1),
          (0, 0, 0)]
_PTS = np.random.default_rng(123).uniform(-1.0, 1.0, size=(60, 3))
_MON = np.array([[x ** a * y ** b * z ** c for a, b, c in _CUBIC + _BASIS] for x, y, z in _PTS])
_MON_PINV = np.linalg.pinv(_MON)


def reference_five_point(x1s, x2s, imag_tol=1e-6):
    """x1s, x2s (P, 5, 2) -> (list of (k, 3, 3) unit-norm E per problem, number of real eigenvalues (P,))."""
    P = len(x1s)
    h1 = np.concatenate([x1s, np.ones((P, 5, 1))], axis=2)
    h2 = np.concatenate([x2s, np.ones((P, 5, 1))], axis=2)
    Q = np.einsum("pni,pnj->pnij", h2, h1).reshape(P, 5, 9)
    N = np.linalg.svd(Q)[2][:, 5:]  # (P, 4, 9) null space
    coef = np.c_[_PTS, np.ones(len(_PTS))]  # (60, 4): x, y, z, 1
    E = np.einsum("sk,pkj->psj", coef, N).reshape(P, len(_PTS), 3, 3)
    EEt = E @ np.swapaxes(E, -1, -2)
    C = 2 * EEt @ E - np.trace(EEt, axis1=-2, axis2=-1)[..., None, None] * E
    vals = np.concatenate([np.linalg.det(E)[..., None], C.reshape(P, len(_PTS), 9)], axis=2)  # (P, 60, 10)
    A = np.swapaxes(np.einsum("ms,psr->pmr", _MON_PINV, vals), 1, 2)  # (P, 10, 20)
    G = np.linalg.solve(A[:, :, :10], A[:, :, 10:])
    M = np.zeros((P, 10, 10))
    M[:, :6] = -G[:, :6]  # x * (x^2, xy, xz, y^2, yz, z^2) are the first six cubics
    M[:, 6, 0] = M[:, 7, 1] = M[:, 8, 2] = M[:, 9, 6] = 1.0  # x * (x, y, z, 1)
    w, V = np.linalg.eig(M)
    real = np.abs(w.imag) <= imag_tol * np.maximum(1.0, np.abs(w.real))
    out = []
    for p in range(P):
        Es = []
        for k in np.flatnonzero(real[p]):
            v = V[p, :, k].real
            e = (v[6] * N[p, 0] + v[7] * N[p, 1] + v[8] * N[p, 2] + v[9] * N[p, 3]).reshape(3, 3)
            Es.append(e / np.linalg.norm(e))
        out.append(np.array(Es).reshape(-1, 3, 3))
    return out, real.sum(axis=1)


def _constraint_residuals(Es):
    """|det E| and max |2 E E^T E - tr(E E^T) E| for each unit-norm E."""
    EEt = Es @ np.swapaxes(Es, -1, -2)
    C = 2 * EEt @ Es - np.trace(EEt, axis1=-2, axis2=-1)[:, None, None] * Es
    return np.abs(np.linalg.det(Es)), np.abs(C).max(axis=(1, 2))


# ---------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("motion", MOTIONS)
def test_five_point_recovers_the_true_essential_matrix_on_almost_every_problem(motion):
    # 600 seeded problems per motion. Measured on 3000 per motion: no miss for random and sideways motion,
    # 1 for forward, 6 for a 5 cm baseline (4 of them also missed by the 10x10 eigen-solve): a handful of
    # ill-conditioned samples, which costs RANSAC one sample each. A broken solver misses far more.
    misses = 0
    for seed in range(600):
        x1, x2, R, t, _ = make_problem(np.random.default_rng(seed), 5, motion)
        Es = five_point(x1, x2)
        assert len(Es) <= 10
        if not (len(Es) and distance_up_to_sign(Es, essential_true(R, t)).min() < 1e-6):
            misses += 1
    assert misses <= (3 if motion == "small" else 1), misses


@given(st.integers(0, 2**32 - 1), st.sampled_from(MOTIONS))
def test_every_returned_matrix_is_essential_and_fits_the_five_points(seed, motion):
    rng = np.random.default_rng(seed)
    x1, x2, _, _, _ = make_problem(rng, 5, motion)
    Es = five_point(x1, x2)
    np.testing.assert_allclose(np.linalg.norm(Es, axis=(1, 2)), 1.0, rtol=1e-12)
    det, trace = _constraint_residuals(Es)
    assert det.max() < 1e-10 and trace.max() < 1e-9
    h1 = np.c_[x1, np.ones(5)]
    h2 = np.c_[x2, np.ones(5)]
    res = np.abs(np.einsum("ni,kij,nj->kn", h2, Es, h1)).max(axis=1)
    # exact up to rounding; an ill-conditioned (small-baseline) sample may leave a root polished only to
    # ~1e-10, or projected onto the essential manifold (then ~1e-8)
    assert res.max() < (1e-6 if motion == "small" else 1e-9)


def test_five_point_is_complete_on_thousands_of_problems():
    """Same number of real solutions as the 10x10 eigen-solve and the true E found, in >= 99.5% of cases.

    Problems mix random, forward (driving), sideways and small-baseline motion; solved in ONE batched call.
    """
    rng = np.random.default_rng(2024)
    P = 2000
    probs = [make_problem(rng, 5, MOTIONS[i % len(MOTIONS)]) for i in range(P)]
    x1s = np.array([p[0] for p in probs])
    x2s = np.array([p[1] for p in probs])
    Es, owner = five_point_batch(x1s.reshape(-1, 2), x2s.reshape(-1, 2), np.arange(5 * P).reshape(P, 5))
    counts = np.bincount(owner, minlength=P)
    ref, ref_counts = reference_five_point(x1s, x2s)
    found = np.zeros(P, bool)
    ref_found = np.zeros(P, bool)
    starts = np.r_[0, np.cumsum(counts)]
    for p in range(P):
        Et = essential_true(probs[p][2], probs[p][3])
        mine = Es[starts[p]:starts[p + 1]]
        found[p] = len(mine) > 0 and distance_up_to_sign(mine, Et).min() < 1e-6
        ref_found[p] = len(ref[p]) > 0 and distance_up_to_sign(ref[p], Et).min() < 1e-6
    agree = counts == ref_counts
    print(f"true E found: ours {found.mean():.4f}, eigen-solve {ref_found.mean():.4f}; counts agree {agree.mean():.4f}")
    assert ref_found.mean() > 0.95  # the reference itself works (it is the less accurate one at small baselines)
    assert found.mean() >= 0.995, f"true E found in {found.mean():.4f}"
    assert found.mean() >= ref_found.mean()
    # where the eigen-solve is accurate (it found the true E to 1e-6), the real-solution counts must agree
    assert agree[ref_found].mean() >= 0.995, f"counts agree in {agree[ref_found].mean():.4f}"
    # the real solutions are 2..10 and even in number is NOT required, but the average is about 4 -5 (Nister)
    assert 3.0 < counts.mean() < 6.0
    det, trace = _constraint_residuals(Es)
    assert np.percentile(det, 99.9) < 1e-10 and np.percentile(trace, 99.9) < 1e-9


def test_batch_matches_single_calls_and_owner_indexes_samples():
    rng = np.random.default_rng(5)
    x1, x2, _, _, _ = make_problem(rng, 30)
    samples = rng.permuted(np.tile(np.arange(30), (12, 1)), axis=1)[:, :5]
    Es, owner = five_point_batch(x1, x2, samples)
    assert _batch_kernel.signatures  # the compiled path ran
    assert np.all(np.diff(owner) >= 0) and set(owner) <= set(range(12))
    for b in range(12):
        single = five_point(x1[samples[b]], x2[samples[b]])
        np.testing.assert_allclose(Es[owner == b], single, atol=0)


def test_ill_conditioned_samples_go_to_the_action_matrix_and_merge_back_in_sample_order():
    # a tiny baseline makes most eliminations ill-conditioned: those samples are solved by the separate
    # action-matrix kernel and merged back, so the batch equals solving each sample on its own
    rng = np.random.default_rng(5)
    n = 60
    X = np.c_[rng.uniform(-3, 3, n), rng.uniform(-2, 2, n), rng.uniform(4, 40, n)]
    c, s = np.cos(0.02), np.sin(0.02)
    R = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    # rows 0..n-1: a tiny baseline (ill-conditioned samples), rows n..2n-1: a well-conditioned baseline
    Y = np.concatenate([X @ R.T + np.array([1e-4, 0.0, 0.0]), X @ R.T + np.array([0.3, 0.0, 0.1])])
    x1 = np.ascontiguousarray(np.concatenate([X, X])[:, :2] / np.concatenate([X, X])[:, 2:])
    x2 = np.ascontiguousarray(Y[:, :2] / Y[:, 2:])
    samples = np.stack([rng.choice(n, 5, replace=False) + n * (b % 2) for b in range(40)]).astype(np.int64)
    _, _, pending = _batch_kernel(x1, x2, samples)
    assert 0 < len(pending) < len(samples)  # both paths run
    Es, owner = five_point_batch(x1, x2, samples)
    assert np.all(np.diff(owner) >= 0)
    for b in range(len(samples)):
        single = five_point(x1[samples[b]], x2[samples[b]])
        np.testing.assert_array_equal(Es[owner == b], single)
    det, trace = _constraint_residuals(Es)
    assert det.max() < 1e-9 and trace.max() < 1e-9


def test_degenerate_samples_give_no_solutions_and_no_nans():
    rng = np.random.default_rng(6)
    x1, x2, R, t, _ = make_problem(rng, 5)
    same1 = np.repeat(x1[:1], 5, axis=0)
    same2 = np.repeat(x2[:1], 5, axis=0)
    assert len(five_point(same1, same2)) == 0  # all five correspondences identical
    # five points on one 3-D line: collinear in both images
    P0 = np.array([0.2, -0.1, 4.0])
    d = np.array([0.5, 0.3, 2.0])
    X = P0 + np.linspace(0, 1, 5)[:, None] * d
    X2 = X @ R.T + t
    assert len(five_point(X[:, :2] / X[:, 2:], X2[:, :2] / X2[:, 2:])) == 0
    # no motion at all (x1 == x2): whatever comes out is finite
    Es = five_point(x1, x1)
    assert np.isfinite(Es).all()


def test_five_point_rejects_bad_input():
    with pytest.raises(ValueError, match="exactly 5"):
        five_point(np.zeros((4, 2)), np.zeros((4, 2)))
    with pytest.raises(ValueError, match="samples"):
        five_point_batch(np.zeros((6, 2)), np.zeros((6, 2)), np.zeros((2, 4), int))
    with pytest.raises(ValueError, match="outside"):
        five_point_batch(np.zeros((6, 2)), np.zeros((6, 2)), np.full((2, 5), 6))
    with pytest.raises(ValueError, match="x1 contains NaN"):
        five_point(np.full((5, 2), np.nan), np.zeros((5, 2)))
