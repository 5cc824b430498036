"""The keyframe map (vo.map) and the sliding-window bundle adjustment (vo.backend) on synthetic windows."""
import numpy as np
import pytest

from vo.backend import BundleOptions, LocalBundleAdjuster, reprojection_errors
from vo.map import Map

K = np.array([[400.0, 0, 320], [0, 400, 120], [0, 0, 1]])
SIZE = (640, 240)


def _pose(x, z, yaw=0.0):
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    T[:3, 3] = [x, 0.0, z]
    return T


def _project(T_world_cam, X):
    Tc = np.linalg.inv(T_world_cam)
    Xc = X @ Tc[:3, :3].T + Tc[:3, 3]
    uv = Xc[:, :2] / Xc[:, 2:] * [K[0, 0], K[1, 1]] + K[:2, 2]
    vis = (Xc[:, 2] > 0.5) & (uv[:, 0] > 0) & (uv[:, 0] < SIZE[0]) & (uv[:, 1] > 0) & (uv[:, 1] < SIZE[1])
    return uv, vis


def synthetic_map(n_kf=8, n_pts=600, noise_px=0.3, seed=0):
    """A map of ``n_kf`` keyframes driving forward 1 m each, points seen by every keyframe that sees them,
    tracks chained keyframe to keyframe (KLT-style ids: the point index). Returns (map, true poses, true X)."""
    rng = np.random.default_rng(seed)
    X = np.c_[rng.uniform(-15, 15, n_pts), rng.uniform(-3, 2, n_pts), rng.uniform(8, 40, n_pts)]
    poses = [_pose(0.05 * k, 1.0 * k, 0.01 * k) for k in range(n_kf)]
    mp = Map()
    prev = None
    for k, T in enumerate(poses):
        uv, vis = _project(T, X)
        uv = uv + rng.normal(0, noise_px, uv.shape)
        if prev is None:
            mp.add_keyframe(k, T)
        else:
            both = np.flatnonzero(vis & prev[1])
            kf = mp.add_keyframe(k, T, ref_ids=both, ref_uv=prev[0][both], cur_ids=both, cur_uv=uv[both])
            # as the loop does: tracks without a point get one at the newest keyframe, observed along the chain
            fresh = np.flatnonzero((kf.pid < 0) & (kf.prev >= 0))
            mp.attach_track(k, fresh, mp.add_points(X[kf.feat_ids[fresh]]), 0)
        prev = (uv, vis)
    return mp, poses, X


def test_observations_and_points_agree():
    mp, _, X = synthetic_map()
    ki, fi, pi = mp.observations()
    assert set(np.unique(pi)) == set(mp.point_ids)
    # each observation's feature is the point's true track (ids are the true point index here)
    truth = np.array([mp.keyframes[k].feat_ids[f] for k, f in zip(ki, fi)])
    Xp, ok = mp.point_positions(pi)
    assert ok.all() and np.allclose(Xp, X[truth])
    assert (mp.observation_counts(mp.point_ids) >= 2).all()


def test_removing_observations_deletes_points_left_with_one():
    mp, _, _ = synthetic_map(n_kf=3)
    kf1, kf2 = mp.keyframes[1], mp.keyframes[2]
    j2 = np.flatnonzero(kf2.pid >= 0)
    pids = kf2.pid[j2][mp.observation_counts(kf2.pid[j2]) == 3][:30]  # seen by all three keyframes
    assert pids.size == 30
    mp.remove_observations(kf2.id, np.flatnonzero(np.isin(kf2.pid, pids)))
    assert (mp.observation_counts(pids) == 2).all() and (mp.rows_of(pids) >= 0).all()
    mp.remove_observations(kf1.id, np.flatnonzero(np.isin(kf1.pid, pids)))
    assert (mp.rows_of(pids) == -1).all()  # one observation left: the point is gone, and so is that one
    assert not np.isin(mp.keyframes[0].pid, pids).any()
    ki, fi, pi = mp.observations()
    assert np.isin(pi, mp.point_ids).all()


def test_sim3_moves_poses_and_points_alike():
    mp, _, _ = synthetic_map(n_kf=4)
    e0, _ = reprojection_errors(K, mp.keyframes, mp, *mp.observations())
    a = 0.4
    R = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    c0 = mp.keyframes[1].T_world_cam[:3, 3].copy()
    mp.apply_sim3(2.5, R, np.array([1.0, -2.0, 3.0]))
    e1, _ = reprojection_errors(K, mp.keyframes, mp, *mp.observations())
    assert np.allclose(e0, e1, atol=1e-9)  # images do not change under a similarity
    assert np.allclose(mp.keyframes[1].T_world_cam[:3, 3], 2.5 * R @ c0 + [1.0, -2.0, 3.0])
    assert np.allclose(mp.keyframes[1].T_world_cam[:3, :3] @ mp.keyframes[1].T_world_cam[:3, :3].T, np.eye(3))


def test_dropping_keyframes_bounds_the_map():
    mp, _, _ = synthetic_map(n_kf=8)
    n_points = mp.point_ids.size
    mp.drop_before(mp.keyframes[5].id)
    assert [kf.frame for kf in mp.keyframes] == [5, 6, 7]
    assert (mp.keyframes[0].prev == -1).all()
    seen = np.unique(np.concatenate([kf.pid[kf.pid >= 0] for kf in mp.keyframes]))
    assert set(mp.point_ids) == set(seen) and mp.point_ids.size < n_points


def _perturb(mp, rng, keep_first=2, rot=0.01, trans=0.1, scale=1.0):
    for kf in mp.keyframes[keep_first:]:
        a = rng.normal(0, rot, 3)
        th = np.linalg.norm(a)
        k = a / th
        Kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        dR = np.eye(3) + np.sin(th) * Kx + (1 - np.cos(th)) * Kx @ Kx
        T = kf.T_world_cam.copy()
        T[:3, :3] = dR @ T[:3, :3]
        T[:3, 3] = scale * T[:3, 3] + rng.normal(0, trans, 3)
        kf.T_world_cam = T
    mp.points = mp.points * scale + rng.normal(0, 0.2, mp.points.shape)


def _errors(mp, poses):
    pos = np.array([np.linalg.norm(kf.T_world_cam[:3, 3] - T[:3, 3]) for kf, T in zip(mp.keyframes, poses)])
    last = np.linalg.norm(mp.keyframes[-1].T_world_cam[:3, 3]) / np.linalg.norm(poses[-1][:3, 3])
    return pos, abs(last - 1.0)


SOLVERS = pytest.mark.parametrize("solver", ["numba", "ceres"])


@SOLVERS
def test_bundle_adjustment_recovers_a_perturbed_window_and_keeps_the_gauge(solver):
    mp, poses, _ = synthetic_map(n_kf=8)
    rng = np.random.default_rng(1)
    _perturb(mp, rng, scale=1.05)  # 5 % scale error and pose noise on all but the two gauge keyframes
    gauge = [kf.T_world_cam.copy() for kf in mp.keyframes[:2]]
    pos0, s0 = _errors(mp, poses)
    rep = LocalBundleAdjuster(K, SIZE, BundleOptions(window=8, fixed=2, max_iterations=30, solver=solver)).run(mp)
    pos1, s1 = _errors(mp, poses)
    assert rep.solved and rep.final_rms_px < 0.6 < rep.initial_rms_px
    assert pos1[2:].max() < 0.1 * pos0[2:].max()
    assert s1 < 0.005 < s0
    for kf, T in zip(mp.keyframes[:2], gauge):
        assert np.array_equal(kf.T_world_cam, T)


@SOLVERS
def test_bundle_adjustment_removes_outlier_observations(solver):
    mp, poses, _ = synthetic_map(n_kf=6)
    rng = np.random.default_rng(2)
    kf = mp.keyframes[4]
    j = rng.choice(np.flatnonzero(kf.pid >= 0), 25, replace=False)
    kf.uv[j] += rng.choice([-1, 1], (25, 2)) * rng.uniform(8, 30, (25, 2))  # 25 gross mismatches
    bad = set(zip([kf.id] * 25, j))
    rep = LocalBundleAdjuster(K, SIZE, BundleOptions(window=6, max_iterations=20, solver=solver)).run(mp)
    assert rep.removed >= 25
    assert all(kf.pid[f] == -1 for _, f in bad)
    pos, _ = _errors(mp, poses)
    assert pos.max() < 0.05


def test_numba_and_ceres_solvers_reach_the_same_window():
    """Same cost, same gauge, converged: the two solvers agree to well below the noise."""
    out = {}
    for solver in ("numba", "ceres"):
        mp, _, _ = synthetic_map(n_kf=8)
        _perturb(mp, np.random.default_rng(1), scale=1.05)
        opt = BundleOptions(window=8, fixed=2, max_iterations=100, function_tolerance=1e-12, solver=solver)
        LocalBundleAdjuster(K, SIZE, opt).run(mp)
        out[solver] = (np.array([kf.T_world_cam for kf in mp.keyframes]), mp.points.copy())
    (Ta, Xa), (Tb, Xb) = out["numba"], out["ceres"]
    assert np.abs(Ta[:, :3, 3] - Tb[:, :3, 3]).max() < 1e-4  # metres, on a 7 m path
    assert np.abs(Ta[:, :3, :3] - Tb[:, :3, :3]).max() < 1e-6
    assert np.median(np.linalg.norm(Xa - Xb, axis=1)) < 1e-4


def test_an_unknown_solver_is_named():
    with pytest.raises(ValueError, match="bundle.solver"):
        LocalBundleAdjuster(K, SIZE, BundleOptions(solver="gtsam"))


def test_window_of_only_gauge_keyframes_is_left_alone():
    mp, _, _ = synthetic_map(n_kf=2)
    before = [kf.T_world_cam.copy() for kf in mp.keyframes]
    rep = LocalBundleAdjuster(K, SIZE, BundleOptions(window=5, fixed=2)).run(mp)
    assert not rep.solved and "nothing free" in rep.message
    assert all(np.array_equal(a.T_world_cam, b) for a, b in zip(mp.keyframes, before))


@pytest.mark.parametrize("bad", [{"bundle.nope": 1}, {"nope": 1}, {"keyframes": {"flow": 3}}])
def test_unknown_window_options_are_named(bad):
    from vo.tracking import WindowOptions

    with pytest.raises(ValueError, match="nope|flow"):
        WindowOptions.from_dict(bad)


def test_a_merged_solve_moves_what_its_segment_made_since_and_leaves_a_newer_segment_alone():
    from vo.backend import BundleReport, BundleResult

    mp, _, _ = synthetic_map(n_kf=4)
    ba = LocalBundleAdjuster(K, SIZE, BundleOptions(window=5, fixed=1))
    job = ba.snapshot(mp)
    # while the solve runs: a keyframe of the same segment with a new point, then a break and a new segment
    same = mp.add_keyframe(4, _pose(0.0, 4.0), cur_ids=np.array([10_000]), cur_uv=np.array([[320.0, 120.0]]))
    p_same = mp.add_points(np.array([[0.0, 0.0, 20.0]]))
    mp.observe(same, np.array([10_000]), np.array([[320.0, 120.0]]), p_same)
    new = mp.add_keyframe(5, _pose(0.0, 5.0), new_segment=True, cur_ids=np.array([10_001]),
                          cur_uv=np.array([[320.0, 120.0]]))
    p_new = mp.add_points(np.array([[0.0, 0.0, 10.0]]))
    mp.observe(new, np.array([10_001]), np.array([[320.0, 120.0]]), p_new)
    T = job.T_world_cam.copy()
    T[-1, :3, 3] += [0.5, 0.0, 0.0]  # the solve moved the segment's newest keyframe by 0.5 m in x
    ba.apply(mp, BundleResult(job, T, job.X.copy(), np.zeros((0, 2), dtype=np.int64), BundleReport()))
    assert np.allclose(mp.point_positions(p_same)[0], [[0.5, 0.0, 20.0]])
    assert np.allclose(same.T_world_cam[:3, 3], [0.5, 0.0, 4.0])
    assert np.allclose(mp.point_positions(p_new)[0], [[0.0, 0.0, 10.0]])
    assert np.allclose(new.T_world_cam[:3, 3], [0.0, 0.0, 5.0])


def test_a_merged_solve_leaves_a_segment_begun_at_its_newest_keyframe_alone():
    from vo.backend import BundleReport, BundleResult

    mp, _, _ = synthetic_map(n_kf=4)
    ba = LocalBundleAdjuster(K, SIZE, BundleOptions(window=5, fixed=1))
    job = ba.snapshot(mp)
    kf = mp.last  # while the solve runs the map is lost: kf starts a new segment with a first pair
    kf.segment += 1
    kf.segment_start = True
    kf.prev = np.full(kf.feat_ids.size, -1, dtype=np.int64)
    kf.pid = np.full(kf.feat_ids.size, -1, dtype=np.int64)
    ids = kf.feat_ids[:3]
    new = mp.add_keyframe(4, _pose(0.0, 4.0), ref_ids=ids, ref_uv=kf.uv[:3], cur_ids=ids, cur_uv=kf.uv[:3])
    p = mp.add_points(np.array([[0.0, 0.0, 20.0], [1.0, 0.0, 21.0], [2.0, 0.0, 22.0]]))
    mp.attach_track(len(mp.keyframes) - 1, np.arange(3), p, len(mp.keyframes) - 2)
    before = kf.T_world_cam.copy()
    T = job.T_world_cam.copy()
    T[-1, :3, 3] += [0.5, 0.0, 0.0]  # the solve moved kf (as the old segment's newest keyframe) ...
    removed = np.array([[kf.id, 0], [kf.id, 1]])  # ... and removed two of its old observations
    ba.apply(mp, BundleResult(job, T, job.X.copy(), removed, BundleReport()))
    assert np.array_equal(kf.T_world_cam, before)
    assert (mp.rows_of(p) >= 0).all() and (kf.pid[:3] == p).all()
    assert np.allclose(mp.point_positions(p)[0][:, 2], [20.0, 21.0, 22.0])
