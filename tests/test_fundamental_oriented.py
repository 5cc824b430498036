"""find_fundamental's oriented epipolar constraint (FundamentalOptions.oriented, ransac.models._oriented)."""
import numpy as np
import pytest

import ransac
from ransac.models._oriented import oriented_residuals_kernel, oriented_sample_mask
from ransac.solvers.seven_point import seven_point_batch


def _scene(rng, n_in=200, n_wrong=30, n_rand=60, noise=0.3):
    """Two cameras, camera 2 moved 4 units forward: inliers are points in front of both; 'wrong-side'
    mismatches are images of points between the cameras (in front of camera 1, behind camera 2), so exactly on
    their epipolar lines (Sampson 0) but on the other side of the epipoles than the inliers."""
    a = 0.1
    R = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    t = np.array([-0.5, 0.1, -4.0])
    f, c = 800.0, np.array([320.0, 240.0])
    size = np.array([640.0, 480.0])

    def draw(k, front2):
        for _ in range(100):
            m = 50 * k
            x1 = rng.uniform([0, 0], size, (m, 2))
            X = np.column_stack([(x1 - c) / f, np.ones(m)]) * rng.uniform(1.0, 20.0, (m, 1))
            Y = X @ R.T + t
            x2 = Y[:, :2] / Y[:, 2:3] * f + c
            ok = (Y[:, 2] > 0.5) if front2 else (Y[:, 2] < -0.5)
            ok &= (x2 > 0).all(1) & (x2 < size).all(1)
            if ok.sum() >= k:
                return np.column_stack([x1[ok], x2[ok]])[:k]
        raise AssertionError("scene generation failed")

    inl = draw(n_in, True)
    inl += rng.normal(0, noise, inl.shape)
    wrong = draw(n_wrong, False)
    rand = rng.uniform(0, 1, (n_rand, 4)) * np.tile(size, 2)
    data = np.concatenate([inl, wrong, rand])
    kind = np.repeat([0, 1, 2], [n_in, n_wrong, n_rand])
    perm = rng.permutation(len(data))
    return data[perm, :2], data[perm, 2:], kind[perm]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_wrong_side_mismatches_are_outliers(seed):
    p1, p2, kind = _scene(np.random.default_rng(seed))
    plain = ransac.find_fundamental(p1, p2, threshold=1.0, seed=seed,
                                    options=ransac.FundamentalOptions(oriented=False))
    ours = ransac.find_fundamental(p1, p2, threshold=1.0, seed=seed)
    assert plain.success and ours.success
    # the plain Sampson rule takes the mismatches on their epipolar lines for inliers ...
    assert plain.inliers[kind == 1].mean() > 0.8
    # ... the oriented rule rejects them all and keeps the true inliers
    assert not ours.inliers[kind == 1].any()
    assert ours.inliers[kind == 0].mean() > 0.95
    assert ours.num_inliers == int(ours.inliers.sum())


def test_oriented_kernels():
    p1, p2, kind = _scene(np.random.default_rng(5), noise=0.0)
    true = np.flatnonzero(kind == 0)[:7]
    wrong = np.flatnonzero(kind == 1)[:1]
    x1, x2 = np.ascontiguousarray(p1), np.ascontiguousarray(p2)
    # a 7-point sample of true correspondences gives the true F, which puts the whole sample on one side
    Fs, owner = seven_point_batch(x1, x2, true[None])
    assert oriented_sample_mask(x1, x2, true[None], Fs, owner, 0.0).any()
    # residuals: the sample's points are on F's side (finite, ~0); the mismatch behind camera 2 is +inf
    # although it lies on its epipolar line
    F_true = Fs[oriented_sample_mask(x1, x2, true[None], Fs, owner, 0.0)]
    r = oriented_residuals_kernel(np.ascontiguousarray(F_true), x1, x2, 1.0, 0.0)
    good = np.isfinite(r[:, true]).all(axis=1) & (r[:, true] < 1e-6).all(axis=1)
    assert good.any()
    k = int(np.argmax(good))
    assert np.isinf(r[k, wrong]).all()
    plain = ransac.geometry.sampson_distance(F_true[k], x1[wrong], x2[wrong])
    assert plain.max() < 1e-6
    # a sample with one point on the other side: its F (the true one fits all 7 exactly) splits the sample
    mixed = np.concatenate([true[:6], wrong])
    Fm, om = seven_point_batch(x1, x2, mixed[None])
    keep = oriented_sample_mask(x1, x2, mixed[None], Fm, om, 0.0)
    rm = oriented_residuals_kernel(np.ascontiguousarray(Fm), x1, x2, 1.0, 0.0)
    # every solution that explains all 7 exactly and also the other true points is dropped
    fits_all = (np.nan_to_num(rm[:, true], posinf=1e9) < 1e-3).all(axis=1)
    assert fits_all.any() and not (keep & fits_all).any()
