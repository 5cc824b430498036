"""find_fundamental's spatially coherent mask (FundamentalOptions.coherence_*, ransac.models._coherence)."""
import numpy as np
import pytest

import ransac
from ransac.models._coherence import coherent_labels, coherent_mask, knn_graph


def _scene(rng, n_in=300, n_iso=6, per_cluster=10, noise=0.3):
    """Inliers: points in front of both cameras seen at x1 < 300 px. 'Isolated' rows: images of points in front
    of both cameras too (Sampson ~0, the right side of the epipoles) but at x1 > 420 px, each amid a cluster of
    mismatches (rows 10-40 px away from it in (x1, y1, x2, y2), off their epipolar lines): the pattern of a
    repeated texture where one wrong match happens to fall on its epipolar line."""
    a = 0.05
    R = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    t = np.array([1.0, 0.1, 0.2])
    f, c = 800.0, np.array([320.0, 240.0])

    def project(x1, depth):
        X = np.column_stack([(x1 - c) / f, np.ones(len(x1))]) * depth[:, None]
        Y = X @ R.T + t
        return Y[:, :2] / Y[:, 2:3] * f + c

    x1 = rng.uniform([0, 0], [300, 480], (n_in, 2))
    inl = np.column_stack([x1, project(x1, rng.uniform(3.0, 20.0, n_in))]) + rng.normal(0, noise, (n_in, 4))
    x1 = rng.uniform([420, 40], [620, 440], (n_iso, 2))
    iso = np.column_stack([x1, project(x1, rng.uniform(3.0, 20.0, n_iso))])
    step = rng.uniform(10.0, 40.0, (n_iso, per_cluster, 4)) * rng.choice([-1.0, 1.0], (n_iso, per_cluster, 4))
    clusters = (iso[:, None, :] + step).reshape(-1, 4)
    data = np.concatenate([inl, iso, clusters])
    kind = np.repeat([0, 1, 2], [n_in, n_iso, len(clusters)])
    perm = rng.permutation(len(data))
    return data[perm, :2], data[perm, 2:], kind[perm]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_isolated_rows_within_threshold_are_dropped(seed):
    p1, p2, kind = _scene(np.random.default_rng(seed))
    plain = ransac.find_fundamental(p1, p2, threshold=1.0, seed=seed,
                                    options=ransac.FundamentalOptions(coherence_lambda=None))
    ours = ransac.find_fundamental(p1, p2, threshold=1.0, seed=seed)
    assert plain.success and ours.success
    np.testing.assert_array_equal(ours.F, plain.F)              # the labelling changes the mask, not F
    # the threshold rule alone takes the rows on their epipolar lines for inliers ...
    assert plain.inliers[kind == 1].mean() >= 0.8
    # ... the coherent labelling drops them (their neighbours are mismatches), only removes rows, keeps the inliers
    assert not ours.inliers[kind == 1].any()
    assert not (ours.inliers & ~plain.inliers).any()
    assert ours.inliers[kind == 0].mean() > 0.97
    assert ours.num_inliers == int(ours.inliers.sum())


def test_magsac_mask_is_unchanged():
    p1, p2, kind = _scene(np.random.default_rng(4))
    a = ransac.find_fundamental(p1, p2, threshold=2.0, seed=1, scoring="magsac")
    b = ransac.find_fundamental(p1, p2, threshold=2.0, seed=1, scoring="magsac",
                                options=ransac.FundamentalOptions(coherence_lambda=None))
    np.testing.assert_array_equal(a.inliers, b.inliers)


def test_knn_graph_is_the_symmetric_exact_knn():
    rng = np.random.default_rng(3)
    pts = rng.uniform(0, 100, (300, 4))
    pts[50] = pts[7]                                              # a duplicated row
    pts[120:130] = pts[120]                                       # ten equal rows
    k = 6
    ptr, nbr = knn_graph(pts, k)
    d = ((pts[:, None] - pts[None]) ** 2).sum(-1)
    np.fill_diagonal(d, np.inf)
    kth = np.sort(d, axis=1)[:, k - 1]
    adj = np.zeros((len(pts), len(pts)), bool)
    for i in range(len(pts)):
        row = nbr[ptr[i]:ptr[i + 1]]
        assert len(set(row.tolist())) == len(row) and i not in row  # each edge once per end, no loops
        adj[i, row] = True
    np.testing.assert_array_equal(adj, adj.T)
    # every row has k neighbours at most its k-th distance (ties may pick either), and the reverse edges
    own = adj & (d <= kth[:, None])
    assert (own.sum(1) >= k).all()
    assert (adj <= (own | own.T)).all()


def test_labels_lower_the_energy_and_never_add_rows_beyond_the_threshold():
    rng = np.random.default_rng(0)
    pts = rng.uniform(0, 50, (400, 4))
    r = rng.exponential(1.0, 400)
    ptr, nbr = knn_graph(pts, 8)
    t, band, lam = 1.0, 1.5, 0.15

    def energy(lab):
        u = np.where(lab, (r / (band * t)) ** 2, 1.0)
        if (lab & (r > band * t)).any():
            return np.inf
        src = np.repeat(np.arange(len(r)), np.diff(ptr))
        return u.sum() + lam * 0.5 * (lab[src] != lab[nbr]).sum()

    lab, sweeps = coherent_labels(r, t, band, lam, ptr, nbr, 50)
    assert sweeps < 50
    assert energy(lab) <= energy(r <= t)
    m = coherent_mask(pts, r, t, 8, lam, band)
    assert not (m & (r > t)).any() and (m == (lab & (r <= t))).all()
    np.testing.assert_array_equal(coherent_mask(pts, r, t, 8, 0.0, band), r <= t)


def test_spatially_random_minority_inliers_are_kept():
    # 20 % of the rows within the threshold, scattered at random among the others: no spatial evidence against
    # them, so the centred energy keeps them; the plain Potts energy (w = 1/2) would push most of them out
    rng = np.random.default_rng(1)
    pts = rng.uniform(0, 500, (1000, 4))
    r = np.where(rng.uniform(size=1000) < 0.2, rng.uniform(0, 0.5, 1000), rng.uniform(5, 50, 1000))
    inl = r <= 1.0
    m = coherent_mask(pts, r, 1.0, 8, 0.15, 1.5)
    assert m[inl].mean() > 0.95
    ptr, nbr = knn_graph(pts, 8)
    potts, _ = coherent_labels(r, 1.0, 1.5, 0.15, ptr, nbr, 20, 0.5)
    assert potts[inl].mean() < 0.5


def test_message_and_info_count_the_mask_after_the_coherence_labelling():
    p1, p2, _ = _scene(np.random.default_rng(0))
    r = ransac.find_fundamental(p1, p2, threshold=1.0, seed=0)
    off = ransac.find_fundamental(p1, p2, threshold=1.0, seed=0,
                                  options=ransac.FundamentalOptions(coherence_lambda=None))
    assert r.info["coherence_removed"] == off.num_inliers - r.num_inliers > 0
    assert f"({r.num_inliers}/{len(p1)} inliers)" in r.message and "coherence" in r.message


@pytest.mark.parametrize("kw", [dict(coherence_lambda=float("nan")), dict(coherence_lambda=-1.0),
                                dict(coherence_band=0.5), dict(coherence_neighbours=2.7),
                                dict(oriented_epipole_band=-2.0), dict(oriented="yes")])
def test_bad_fundamental_options_are_one_value_error_naming_the_field(kw):
    from ransac.two_view import FundamentalOptions

    with pytest.raises(ValueError, match=f"FundamentalOptions.{next(iter(kw))} must be"):
        FundamentalOptions(**kw)
