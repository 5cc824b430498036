"""A keyframe feature observing a map point (vo.map.Map.observe) and the search by projection built on it
(vo.refind), on small synthetic maps."""
import numpy as np

from tests.test_map_backend import K, SIZE, _pose, _project
from vo.map import Map
from vo.pipeline import VOConfig
from vo.refind import RefindOptions, Refinder, hamming


def _consistent(mp: Map) -> None:
    """Observations <-> points: every observation names an existing point, a keyframe observes a point at
    most once, its features are unique and its arrays agree in length."""
    for kf in mp.keyframes:
        n = kf.feat_ids.size
        assert kf.uv.shape == (n, 2) and kf.prev.size == n and kf.pid.size == n
        assert np.unique(kf.feat_ids).size == n
        p = kf.pid[kf.pid >= 0]
        assert np.unique(p).size == p.size
        assert (mp.rows_of(p) >= 0).all()


def test_observe_fills_or_adds_features_once_per_point_and_feature():
    mp = Map()
    pids = mp.add_points(np.c_[np.zeros(4), np.zeros(4), np.arange(4) + 5.0])
    mp.add_keyframe(0, np.eye(4), cur_ids=np.array([10, 11]), cur_uv=np.zeros((2, 2)))
    kf = mp.add_keyframe(1, _pose(0, 1), ref_ids=np.array([10, 11]), ref_uv=np.zeros((2, 2)),
                         cur_ids=np.array([20, 21]), cur_uv=np.ones((2, 2)))
    kf.pid[0] = pids[0]  # feature 20 observes point 0; feature 21 observes none
    done = mp.observe(kf, np.array([21, 30, 31, 20, 32, 33]), np.arange(12.0).reshape(6, 2),
                      np.array([pids[1], pids[2], pids[2], pids[3], pids[0], 999]))
    # 21 gets point 1; 30 is added with point 2; 31 repeats point 2; 20 already observes a point;
    # 32 would observe point 0 twice; point 999 does not exist
    assert done.tolist() == [True, True, False, False, False, False]
    assert kf.feat_ids.tolist() == [20, 21, 30]
    assert kf.pid.tolist() == [pids[0], pids[1], pids[2]]
    assert kf.prev[2] == -1 and np.allclose(kf.uv[2], [2.0, 3.0])
    _consistent(mp)
    assert mp.observation_counts(pids[:3]).tolist() == [1, 1, 1]


def test_observe_checks_each_pair_before_dropping_repeats():
    mp = Map()
    p = mp.add_points(np.array([[0.0, 0.0, 5.0], [0.0, 0.0, 6.0], [0.0, 0.0, 7.0]]))
    kf = mp.add_keyframe(0, np.eye(4), cur_ids=np.array([20]), cur_uv=np.zeros((1, 2)))
    kf.pid[0] = p[0]
    # feature 20 already observes a point: its pair is skipped, and point 1 goes to feature 30
    done = mp.observe(kf, np.array([20, 30]), np.ones((2, 2)), np.array([p[1], p[1]]))
    assert done.tolist() == [False, True]
    assert kf.feat_ids.tolist() == [20, 30] and kf.pid.tolist() == [p[0], p[1]]
    # a point that does not exist does not take the feature from the pair after it
    done = mp.observe(kf, np.array([40, 40]), np.ones((2, 2)), np.array([999, p[2]]))
    assert done.tolist() == [False, True]
    assert kf.feat_ids.tolist() == [20, 30, 40] and kf.pid.tolist() == [p[0], p[1], p[2]]
    _consistent(mp)


def test_observe_and_the_search_on_a_keyframe_without_features():
    mp = Map()
    p = mp.add_points(np.array([[0.0, 0.0, 5.0]]))
    kf = mp.add_keyframe(0, np.eye(4))
    assert mp.observe(kf, np.array([7]), np.full((1, 2), 3.0), p).tolist() == [True]
    assert kf.feat_ids.tolist() == [7] and kf.pid.tolist() == [p[0]]
    mp2 = Map()
    mp2.add_keyframe(0, np.eye(4))
    ref = Refinder(K, SIZE)
    assert ref.update(mp2, mp2.keyframes, (np.array([1]), np.zeros((1, 2)), np.zeros((1, 32), np.uint8))) == 0
    _consistent(mp)
    _consistent(mp2)


def test_search_by_projection_reobserves_the_points_a_keyframe_missed():
    rng = np.random.default_rng(0)
    n = 300
    X = np.c_[rng.uniform(-10, 10, n), rng.uniform(-3, 2, n), rng.uniform(8, 30, n)]
    desc = rng.integers(0, 256, (n, 32), dtype=np.uint8)
    poses = [_pose(0.0, 0.0), _pose(0.05, 1.0), _pose(0.1, 2.0, 0.02)]
    uv = [_project(T, X) for T in poses]
    both = np.flatnonzero(uv[0][1] & uv[1][1])
    mp = Map()
    mp.add_keyframe(0, poses[0])
    kf1 = mp.add_keyframe(1, poses[1], ref_ids=both, ref_uv=uv[0][0][both], cur_ids=both, cur_uv=uv[1][0][both])
    mp.attach_track(1, np.arange(both.size), mp.add_points(X[both]), 0)
    ref = Refinder(K, SIZE)
    ref.update(mp, mp.keyframes, (both, uv[1][0][both], desc[both]))  # records the points' descriptors
    # the third keyframe matched only 20 of them; its other features: the rest, noisy, their descriptors
    # with 3 bits flipped, and as many distractors
    seen = np.flatnonzero(uv[2][1] & np.isin(np.arange(n), both))
    matched, rest = seen[:20], seen[20:]
    kf2 = mp.add_keyframe(2, poses[2], ref_ids=matched, ref_uv=uv[1][0][matched], cur_ids=matched,
                          cur_uv=uv[2][0][matched])
    noisy = desc[rest].copy()
    noisy[:, :3] ^= 1
    fake = rng.integers(0, 256, (rest.size, 32), dtype=np.uint8)
    ids = np.r_[matched, 1000 + rest, 5000 + np.arange(rest.size)]
    pix = np.r_[uv[2][0][matched], uv[2][0][rest] + rng.normal(0, 0.5, (rest.size, 2)),
                rng.uniform([0, 0], SIZE, (rest.size, 2))]
    found = ref.update(mp, mp.keyframes, (ids, pix, np.r_[desc[matched], noisy, fake]))
    assert found >= 0.95 * rest.size
    j = kf2.index_of(1000 + rest)
    got = j >= 0
    assert got.sum() == found
    truth = mp.keyframes[1].pid[np.searchsorted(both, rest[got])]
    assert (kf2.pid[j[got]] == truth).all()  # each feature observes its own point
    _consistent(mp)
    assert (hamming(noisy, desc[rest]) == 3).all()


def test_window_options_carry_the_search_settings_to_the_loop():
    from vo.tracking import WindowedVO

    cfg = VOConfig(frontend="orb", backend="window",
                   window={"refind.radius_px": 4.0, "refind": {"max_distance": 30}})
    vo = WindowedVO(K, SIZE, config=cfg)
    assert vo.refinder.opt.radius_px == 4.0 and vo.refinder.opt.max_distance == 30
