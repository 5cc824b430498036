"""Scale estimation (vo.scale) on exact synthetic geometry: the chained scale equals the true step ratio."""
import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from vo.frontend import bucket_select
from vo.scale import TrackMapScale, TriangulationScale, depth_scale, distance_ratio_scale, gt_step_scale


def _rot_y(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _camera_path(steps, yaw_per_step):
    """T_world_cam of a camera moving forward (+z) by ``steps`` metres, turning a little each step."""
    T = [np.eye(4)]
    for k, d in enumerate(steps):
        R = T[-1][:3, :3] @ _rot_y(yaw_per_step)
        c = T[-1][:3, 3] + T[-1][:3, :3] @ np.array([0.1 * d, 0.0, d])
        Tn = np.eye(4)
        Tn[:3, :3], Tn[:3, 3] = R, c
        T.append(Tn)
    return T


def _rel(Ta, Tb):
    """(R, t) of X_b = R X_a + t for two T_world_cam poses, t of unit norm, and its true length."""
    T = np.linalg.inv(Tb) @ Ta
    t = T[:3, 3]
    return T[:3, :3], t / np.linalg.norm(t), np.linalg.norm(t)


def _observe(T, P):
    Xc = (P - T[:3, 3]) @ T[:3, :3]
    return Xc[:, :2] / Xc[:, 2:], Xc


@given(st.lists(st.floats(0.8, 2.0), min_size=3, max_size=6), st.floats(-0.03, 0.03), st.integers(0, 10_000))
def test_track_map_scale_recovers_the_step_ratios(steps, yaw, seed):
    """Exact observations of a street-like scene (points beside and ahead of a forward-moving camera)."""
    rng = np.random.default_rng(seed)
    P = np.c_[rng.choice([-1, 1], 300) * rng.uniform(3, 15, 300), rng.uniform(-4, 1.5, 300), rng.uniform(6, 30, 300)]
    T = _camera_path(steps, yaw)
    sc = TrackMapScale()
    ids = np.arange(len(P))
    T_kf = T[0].copy()
    scales = []
    for k in range(1, len(T)):
        R, t, _ = _rel(T[k - 1], T[k])
        x_ref, X_ref = _observe(T[k - 1], P)
        x_cur, _ = _observe(T[k], P)
        s, measured = sc.update(T_world_kf=T_kf, R=R, t=t, xn_ref=x_ref, xn_cur=x_cur, ids=ids, f=700.0)
        assert measured
        scales.append(s)
        # the estimated pose of the new keyframe (units of the first step)
        Tc = np.eye(4)
        Tc[:3, :3], Tc[:3, 3] = R, s * t
        T_kf = T_kf @ np.linalg.inv(Tc)
    true = np.array([_rel(T[k - 1], T[k])[2] for k in range(1, len(T))])
    np.testing.assert_allclose(np.array(scales), true / true[0], rtol=1e-6)


def test_pairwise_distance_ratio_is_exact_for_a_scaled_copy():
    rng = np.random.default_rng(1)
    Q = rng.normal(size=(50, 3))
    assert abs(distance_ratio_scale(2.5 * Q, Q) - 2.5) < 1e-12
    assert distance_ratio_scale(Q[:2], Q[:2]) is None  # too few points


def test_pairwise_chain_starts_at_one():
    tri = TriangulationScale()
    X = np.c_[np.zeros(20), np.zeros(20), np.linspace(5, 20, 20)] + np.random.default_rng(0).normal(0, 1, (20, 3))
    s, measured = tri.update(np.eye(3), np.array([0, 0, -1.0]), X, np.arange(20), np.arange(20))
    assert s == 1.0 and measured


def test_depth_scale_is_the_median_ratio_of_measured_to_unit_depth():
    depth = np.full((10, 10), 6.0, np.float32)
    depth[0, 0] = 0  # unknown
    px = np.array([[u, v] for u in range(1, 10) for v in range(1, 4)], float)
    pts = np.c_[np.zeros(len(px)), np.zeros(len(px)), np.full(len(px), 2.0)]
    assert abs(depth_scale(depth, px, pts) - 3.0) < 1e-12
    assert depth_scale(None, px, pts) is None


def test_gt_step_scale_is_the_distance_between_centres():
    a, b = np.eye(4), np.eye(4)
    b[:3, 3] = [3.0, 4.0, 0.0]
    assert gt_step_scale(a, b) == 5.0
    b[0, 3] = np.nan
    assert gt_step_scale(a, b) is None


def test_bucketing_caps_each_cell_and_keeps_the_strongest():
    rng = np.random.default_rng(0)
    flat = rng.choice(100 * 100, 2000, replace=False)  # distinct pixels: the 1 px spacing rule removes none
    pts = np.c_[flat % 100, flat // 100].astype(float) + 0.5
    resp = rng.uniform(0, 1, 2000)
    keep = bucket_select(pts, resp, (100, 100), (4, 4), per_cell=5, min_distance=1.0)
    cells = (pts[keep, 1] // 25).astype(int) * 4 + (pts[keep, 0] // 25).astype(int)
    assert np.bincount(cells, minlength=16).tolist() == [5] * 16
    allc = (pts[:, 1] // 25).astype(int) * 4 + (pts[:, 0] // 25).astype(int)
    for c in range(16):  # the five strongest of each cell
        np.testing.assert_array_equal(np.sort(resp[keep][cells == c]), np.sort(resp[allc == c])[-5:])


def test_bucketing_respects_existing_tracks():
    pts = np.array([[10.0, 10.0], [11.0, 10.0], [60.0, 60.0]])
    keep = bucket_select(pts, np.ones(3), (100, 100), (2, 2), per_cell=3, existing=np.array([[10.5, 10.0]]),
                         min_distance=8.0)
    assert keep.tolist() == [2]


def _pair_inputs(Ta, Tb, P):
    """What the loop hands TrackMapScale.update for the keyframe pair a -> b: (R, unit t, x_a, x_b, unit-baseline
    points in frame a, true length)."""
    R, t, length = _rel(Ta, Tb)
    x_a, X_a = _observe(Ta, P)
    x_b, _ = _observe(Tb, P)
    return R, t, x_a, x_b, X_a / length, length


def _chain(sc, T, P, ids):
    """Feed the pairs T[0] -> T[1] -> ... (exact poses) to ``sc``; returns the scales."""
    out = []
    for k in range(1, len(T)):
        R, t, x_a, x_b, X, _ = _pair_inputs(T[k - 1], T[k], P)
        T_kf = T[k - 1].copy()
        T_kf[:3, 3] = T_kf[:3, 3] / np.linalg.norm(T[1][:3, 3] - T[0][:3, 3])  # map units: first step = 1
        s, _ = sc.update(T_world_kf=T_kf, R=R, t=t, xn_ref=x_a, xn_cur=x_b, ids=ids, f=700.0, points=X,
                         points_index=np.arange(len(P)))
        out.append(s)
    return out


def _street(seed, n=300):
    rng = np.random.default_rng(seed)
    return np.c_[rng.choice([-1, 1], n) * rng.uniform(3, 15, n), rng.uniform(-4, 1.5, n), rng.uniform(8, 30, n)]


def test_unlinked_pair_keeps_the_scene_depth_not_the_last_baseline():
    """All tracks lost (new ids, e.g. after a long pure rotation): the next pair's baseline comes from the
    median scene depth of the last measured pair, so a step twice as long is found (about) twice as long;
    without the prior it repeats the last baseline."""
    P = _street(3)
    T = _camera_path([1.0, 1.0, 2.0], 0.0)
    for prior in (True, False):
        sc = TrackMapScale()
        sc.depth_prior = prior
        s = _chain(sc, T[:3], P, np.arange(len(P)))
        np.testing.assert_allclose(s, [1.0, 1.0], rtol=1e-6)
        sc.break_chain()
        R, t, x_a, x_b, X, length = _pair_inputs(T[2], T[3], P)
        T_kf = T[2].copy()
        s3, _ = sc.update(T_world_kf=T_kf, R=R, t=t, xn_ref=x_a, xn_cur=x_b, ids=np.arange(len(P)) + 10_000,
                          f=700.0, points=X, points_index=np.arange(len(P)))
        if prior:
            assert sc.last_source == "depth_prior"
            # scene depth seen from the third keyframe is ~1 step shorter than from the second: within 15 %
            assert abs(s3 / 2.0 - 1.0) < 0.15, s3
        else:
            assert sc.last_source == "last" and abs(s3 - 1.0) < 1e-9


def test_pairwise_chain_keeps_points_in_the_chosen_scale():
    """When the map gives the scale and the pairwise chain could not measure (broken after a pure-rotation
    keyframe), its stored points follow the chosen scale, not its own fallback (the last baseline)."""
    P = _street(4)
    T = _camera_path([1.0, 1.5, 1.2], 0.0)
    for rescale in (True, False):
        sc = TrackMapScale()
        sc.rescale_pairwise = rescale
        _chain(sc, T[:3], P, np.arange(len(P)))
        sc.pairwise.break_chain()
        R, t, x_a, x_b, X, _ = _pair_inputs(T[2], T[3], P)
        unit = np.linalg.norm(T[1][:3, 3] - T[0][:3, 3])
        T_kf = T[2].copy()
        T_kf[:3, 3] /= unit
        s, _ = sc.update(T_world_kf=T_kf, R=R, t=t, xn_ref=x_a, xn_cur=x_b, ids=np.arange(len(P)), f=700.0,
                         points=X, points_index=np.arange(len(P)))
        assert sc.last_source == "map" and abs(s - 1.2) < 1e-6
        # the stored pairwise points: the last pair's points in the new keyframe's frame, in map units
        _, Xc = _observe(T[3], P)
        err = np.max(np.abs(sc.pairwise._pts / (Xc[sc.pairwise._ids] / unit) - 1.0))
        assert (err < 1e-6) if rescale else (err > 0.2)


def test_resection_start_is_not_one_dominant_near_point():
    """One near map point with a wrong observation carries most of the weight: the robust start must not be
    it (capped share), so the residual test drops it and the baseline stays the true one."""
    rng = np.random.default_rng(5)
    X = np.c_[rng.uniform(-10, 10, 60), rng.uniform(-3, 3, 60), rng.uniform(15, 40, 60)]
    X = np.r_[X, [[1.8, 1.2, 6.0]]]  # near point
    R, t, s_true = np.eye(3), np.array([0.0, 0.0, -1.0]), 1.5  # forward motion, X_cur = X + s t
    Xc = X + s_true * t
    xn = Xc[:, :2] / Xc[:, 2:]
    xn[-1] *= 0.7  # wrong track (its baseline alone: far off)
    par = np.full(len(X), 5.0)
    par[-1] = 30.0
    got = {}
    for share in (0.1, 1.0):
        sc = TrackMapScale()
        sc.start_max_share = share
        got[share] = sc._resect(X, R, t, xn, 700.0, par)
    assert got[0.1] is not None and abs(got[0.1] - s_true) < 1e-6
    assert got[1.0] is None or abs(got[1.0] - s_true) > 1e-3


def test_scale_modes_one_strategy_per_mode():
    """vo.scale_modes: each --scale mode's strategy; gt lengths are ground-truth steps, none unit steps, and
    the triangulation mode alone chains a track map, fixes the unit with the first pair and holds frames
    whose length it could not measure."""
    from types import SimpleNamespace

    from vo.scale import SCALE_MODES
    from vo.scale_modes import make_scale_mode

    K = np.array([[700.0, 0, 320], [0, 700, 240], [0, 0, 1]])
    modes = {name: make_scale_mode(name, K) for name in SCALE_MODES}
    assert all(m.name == name for name, m in modes.items())
    assert [n for n, m in modes.items() if m.track_map is not None] == ["triangulation"]
    assert [n for n, m in modes.items() if m.first_pair_fixes_unit] == ["triangulation"]
    tri, gt = modes["triangulation"], modes["gt"]
    assert tri.waits(False, True) and tri.waits(True, False) and not tri.waits(True, True)
    assert gt.waits(False, True) and not gt.waits(True, False)
    assert not modes["none"].waits(False, False) and not modes["depth"].waits(False, False)
    cur = np.eye(4)
    cur[:3, 3] = [0.0, 0.0, 2.5]
    kf = SimpleNamespace(T=np.eye(4), gt=np.eye(4), depth=None)
    assert gt.pair(kf, None, None, None, None, cur, 7.0) == (2.5, True)
    assert gt.pair(kf, None, None, None, None, None, 7.0) == (7.0, False)
    assert gt.offchain(kf, None, None, None, None, cur) == 2.5
    assert modes["none"].pair(kf, None, None, None, None, cur, 7.0) == (1.0, True)
    assert modes["none"].offchain(kf, None, None, None, None, cur) is None


def test_track_map_rescale_about_a_point():
    """TrackMapScale.rescale_about(C, lam): map points and first centres scale about C, baselines by lam."""
    P = _street(6)
    T = _camera_path([1.0, 1.2], 0.0)
    sc = TrackMapScale()
    s = _chain(sc, T, P, np.arange(len(P)))
    P0, b0 = (a.copy() for a in sc.map_points())
    C = np.array([1.0, -2.0, 3.0])
    sc.rescale_about(C, 2.0)
    P1, b1 = sc.map_points()
    ok = np.isfinite(P0[:, 0])
    assert ok.sum() > 10
    np.testing.assert_allclose(P1[ok], C + 2.0 * (P0[ok] - C))
    np.testing.assert_array_equal(b1, b0)
    assert sc.last_scale == 2.0 * s[-1]


def test_height_segment_waits_for_a_break():
    """vo.height_segment.HeightSegment: maps that link (source "map") are only remembered; without a break
    no segment starts and no correction comes."""
    from types import SimpleNamespace

    from vo.height_segment import HeightSegment

    hs = HeightSegment(min_points=5)
    P = np.c_[np.linspace(-5, 5, 50), np.full(50, 1.5), np.linspace(4, 30, 50)]
    tm = SimpleNamespace(last_source="map", min_parallax_deg=0.5, map_points=lambda: (P, np.full(50, 3.0)))
    for i in range(5):
        assert hs.observe(tm, np.eye(4), np.eye(4), i) is None
    assert not hs.active and len(hs._snapshots) == 5
    hs.cancel()
    assert not hs.active


def test_height_segment_corrects_a_break_to_the_height_before_it():
    """A break (source "depth_prior") after maps whose floor is 1.5 below the camera, then maps in other
    units (floor 3.0 below): once ``samples`` heights agree the correction is 1.5 / 3.0 about the last
    keyframe's centre before the break, and the segment ends."""
    from types import SimpleNamespace

    from vo.height_segment import HeightSegment

    rng = np.random.default_rng(0)

    def floor(h):
        return np.c_[rng.uniform(-3, 3, 300) * h, np.full(300, h), rng.uniform(3, 9, 300) * h]

    hs = HeightSegment(min_points=100, samples=2)
    tm = SimpleNamespace(last_source="map", min_parallax_deg=0.5)
    for i in range(3):
        P = floor(1.5)
        tm.map_points = lambda P=P: (P, np.full(len(P), 3.0))
        assert hs.observe(tm, np.eye(4), np.eye(4), i) is None
    T_kf = np.eye(4)
    T_kf[:3, 3] = [1.0, 0.0, 2.0]
    tm.last_source = "depth_prior"
    assert hs.observe(tm, T_kf, np.eye(4), 3) is None and hs.active
    tm.last_source = "map"
    out = []
    for i in range(4, 6):
        P = floor(3.0)
        tm.map_points = lambda P=P: (P, np.full(len(P), 3.0))
        out.append(hs.observe(tm, np.eye(4), np.eye(4), i))
    assert out[0] is None and out[1] is not None and not hs.active
    c = out[1]
    assert c.start == 3 and abs(c.lam - 0.5) < 1e-6
    np.testing.assert_array_equal(c.C, [1.0, 0.0, 2.0])
