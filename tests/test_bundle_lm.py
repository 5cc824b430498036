"""vo.bundle_lm: the numba window solve and pose-only refinement (cam_from_world, pixels, Cauchy cost)."""
import numpy as np
import pytest

from vo.bundle_lm import _cost, _exp_so3, refine_pose, solve_window
from vo.transforms import rotation_angle, so3_exp

FX, FY, CX, CY = 500.0, 500.0, 320.0, 240.0


def _scene(rng, n_cam=5, n_pts=300, noise=0.3):
    """Cameras on a short forward path looking at points 5-20 m ahead; every camera sees every point."""
    X = np.c_[rng.uniform(-6, 6, n_pts), rng.uniform(-3, 3, n_pts), rng.uniform(5, 20, n_pts)]
    R = np.stack([so3_exp(rng.normal(0, 0.03, 3)) for _ in range(n_cam)])
    C = np.c_[rng.normal(0, 0.2, n_cam), rng.normal(0, 0.05, n_cam), np.arange(n_cam) * 0.5]
    t = -np.einsum("nij,nj->ni", R, C)
    cam = np.repeat(np.arange(n_cam), n_pts)
    pt = np.tile(np.arange(n_pts), n_cam)
    Xc = np.einsum("nij,nj->ni", R[cam], X[pt]) + t[cam]
    uv = np.c_[FX * Xc[:, 0] / Xc[:, 2] + CX, FY * Xc[:, 1] / Xc[:, 2] + CY] + rng.normal(0, noise, (cam.size, 2))
    return R, t, X, cam.astype(np.int64), pt.astype(np.int64), uv


def _perturb_cam(R, t, rng, rot=0.02, trans=0.1):
    E = so3_exp(rng.normal(0, rot, 3))
    return E @ R, E @ t + rng.normal(0, trans, 3)


def test_a_converged_window_is_a_stationary_point_of_its_cost():
    """Finite differences of the cost in every free pose direction vanish at the solution (a Jacobian
    with a wrong sign converges somewhere else)."""
    rng = np.random.default_rng(3)
    R, t, X, cam, pt, uv = _scene(rng)
    R0, t0 = R.copy(), t.copy()
    for c in range(2, R.shape[0]):
        R0[c], t0[c] = _perturb_cam(R[c], t[c], rng)
    X0 = X + rng.normal(0, 0.1, X.shape)
    use = np.ones(cam.size, dtype=bool)
    it, c0, c1 = solve_window(R0, t0, X0, cam, pt, uv, use, 2, FX, FY, CX, CY, 1.0, 100, 1e-14)
    assert c1 < 0.05 * c0  # down to the noise floor (0.3 px)
    f = lambda Rs, ts: _cost(Rs, ts, X0, cam, pt, uv, use, FX, FY, CX, CY, 1.0)
    h, scale = 1e-6, f(R0, t0) / cam.size
    for c in range(2, R.shape[0]):
        for i in range(6):
            d = np.zeros(6)
            d[i] = h
            g = []
            for sgn in (1, -1):
                Rs, ts = R0.copy(), t0.copy()
                E = _exp_so3(sgn * d[:3])
                Rs[c], ts[c] = E @ R0[c], E @ t0[c] + sgn * d[3:]
                g.append(f(Rs, ts))
            grad = (g[0] - g[1]) / (2 * h)
            assert abs(grad) < 1e-2 * cam.size * scale, (c, i, grad)


def test_the_gauge_cameras_do_not_move():
    rng = np.random.default_rng(4)
    R, t, X, cam, pt, uv = _scene(rng)
    R0, t0 = R.copy(), t.copy()
    R0[3], t0[3] = _perturb_cam(R[3], t[3], rng)
    solve_window(R0, t0, X.copy(), cam, pt, uv, np.ones(cam.size, bool), 3, FX, FY, CX, CY, 1.0, 20, 1e-10)
    assert np.array_equal(R0[:3], R[:3]) and np.array_equal(t0[:3], t[:3])


@pytest.mark.parametrize("seed", range(5))
def test_pose_refinement_recovers_the_pose_through_outliers(seed):
    rng = np.random.default_rng(seed)
    R, t, X, cam, pt, uv = _scene(rng, n_cam=1, n_pts=200, noise=0.5)
    bad = rng.random(200) < 0.2  # 20 % gross mismatches
    uv[bad] += rng.uniform(-60, 60, (bad.sum(), 2))
    Rg, tg = _perturb_cam(R[0], t[0], rng, rot=0.03, trans=0.3)
    Rg, tg = np.ascontiguousarray(Rg), np.ascontiguousarray(tg)
    it, c0, c1 = refine_pose(Rg, tg, X, uv, FX, FY, CX, CY, 1.0, 30, 1e-10)
    assert c1 < c0
    assert np.degrees(rotation_angle(Rg.T @ R[0])) < 0.05
    assert np.linalg.norm(Rg.T @ tg - R[0].T @ t[0]) < 0.02  # camera centre, metres
