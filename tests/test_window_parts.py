"""The small parts the windowed loop is composed of: keyframe policy, first-pair scale, motion state, map
segment rescale and the keyframe's median depth."""
import numpy as np

from vo.first_pair import FirstPair, first_pair_scale
from vo.frontend import Matches
from vo.map import Map
from vo.motion import MotionState
from vo.window_options import KeyframePolicy


def _T(t, yaw=0.0):
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    T[:3, 3] = t
    return T


def test_keyframe_policy_asks_on_flow_on_lost_map_points_or_on_gap():
    kp = KeyframePolicy(flow_px=40.0, min_tracked_ratio=0.6, max_gap=20)
    assert not kp.wants(flow_px=10.0, tracked=70, kf_tracked=100, gap=3)
    assert kp.wants(flow_px=40.0, tracked=70, kf_tracked=100, gap=3)
    assert kp.wants(flow_px=10.0, tracked=59, kf_tracked=100, gap=3)
    assert kp.wants(flow_px=10.0, tracked=70, kf_tracked=100, gap=20)


def _pair(z):
    X = np.c_[np.zeros(len(z)), np.zeros(len(z)), z]
    return FirstPair(np.arange(len(z)), np.array([0.0, 0, -1]), X, np.ones(len(z), bool))


def _matches(n):
    uv = np.full((n, 2), 10.0)
    ids = np.arange(n)
    return Matches(ref=uv, cur=uv, ref_ids=ids, cur_ids=ids, scores=np.zeros(n), num_features=n)


def test_first_pair_of_the_sequence_is_the_unit_and_is_measured():
    assert first_pair_scale(_pair(np.full(20, 5.0)), _matches(20), "triangulation", 0, None, None, 0.3) == (1.0, True)


def test_first_pair_after_a_break_keeps_the_scene_median_depth_unmeasured():
    s, measured = first_pair_scale(_pair(np.full(20, 4.0)), _matches(20), "triangulation", 2, None, 10.0, 0.3)
    assert s == 2.5 and not measured
    # too few points for a median: the last baseline, unmeasured
    assert first_pair_scale(_pair(np.full(5, 4.0)), _matches(5), "triangulation", 2, None, 10.0, 0.3) == (0.3, False)


def test_first_pair_with_depth_images_uses_them_else_the_last_baseline():
    depth = np.full((40, 40), 8.0)
    assert first_pair_scale(_pair(np.full(20, 4.0)), _matches(20), "depth", 0, depth, None, 0.3) == (2.0, True)
    assert first_pair_scale(_pair(np.full(20, 4.0)), _matches(20), "depth", 0, None, None, 0.3) == (0.3, False)


def test_motion_state_guesses_constant_velocity_and_rescales_about_a_centre():
    ms = MotionState()
    ms.advance(_T([0, 0, 0]))
    ms.advance(_T([0, 0, 1.0], 0.1))
    assert np.allclose(ms.guess()[:3, 3], _T([0, 0, 1.0], 0.1)[:3, :3] @ [0, 0, 1.0] + [0, 0, 1.0])
    ms.baseline, ms.median_depth = 1.0, 10.0
    ms.rescale(2.0, np.array([0.0, 0, 1.0]))
    assert np.allclose(ms.T_prev[:3, 3], [0, 0, 1.0]) and np.allclose(ms.velocity[:3, 3], [0, 0, 2.0])
    assert (ms.baseline, ms.median_depth) == (2.0, 20.0)


def _two_segment_map():
    mp = Map()
    mp.add_keyframe(0, _T([0, 0, 0]))
    start = mp.add_keyframe(5, _T([0, 0, 2.0]), new_segment=True)
    ids = np.arange(3)
    uv = np.array([[300.0, 100], [320, 120], [340, 140]])
    kf = mp.add_keyframe(9, _T([0, 0, 3.0]), ref_ids=ids, ref_uv=uv, cur_ids=ids, cur_uv=uv)
    pids = mp.add_points(np.array([[0.0, 0, 12.0], [1.0, 0, 13.0], [-1.0, 0, 14.0]]))
    mp.attach_track(2, np.arange(3), pids, 0)
    return mp, start, kf


def test_rescale_segment_scales_the_newest_segment_about_its_start_only():
    mp, start, kf = _two_segment_map()
    assert mp.segment_start() is start
    assert mp.rescale_segment(2.0) is start
    assert np.allclose(mp.keyframes[0].T_world_cam[:3, 3], 0.0)  # the older segment stays
    assert np.allclose(start.T_world_cam[:3, 3], [0, 0, 2.0])
    assert np.allclose(kf.T_world_cam[:3, 3], [0, 0, 4.0])
    X, _ = mp.point_positions(kf.pid)
    assert np.allclose(X[:, 2], 2.0 + 2.0 * (np.array([12.0, 13.0, 14.0]) - 2.0))


def test_median_depth_is_along_the_keyframe_axis_and_needs_enough_points():
    mp, _, kf = _two_segment_map()
    assert mp.median_depth(kf, min_points=3) == 10.0  # points at z 12, 13, 14 seen from z = 3
    assert mp.median_depth(kf) is None  # fewer than 10 points


def test_window_points_are_those_of_the_newest_segment():
    mp = Map()
    ids = np.arange(2)
    uv = np.array([[300.0, 100], [320, 120]])
    mp.add_keyframe(0, _T([0, 0, 0]), cur_ids=ids, cur_uv=uv)
    old = mp.add_points(np.array([[0.0, 1, 10.0], [1.0, 1, 11.0]]))
    mp.attach_track(0, np.arange(2), old, 0)
    mp.add_keyframe(5, _T([0, 0, 2.0]), new_segment=True)
    kf = mp.add_keyframe(9, _T([0, 0, 3.0]), ref_ids=ids + 10, ref_uv=uv, cur_ids=ids + 10, cur_uv=uv)
    new = mp.add_points(np.array([[0.0, 2, 20.0], [1.0, 2, 21.0]]))
    mp.attach_track(2, np.arange(2), new, 1)
    assert np.allclose(np.sort(mp.window_points(10)[:, 2]), [20.0, 21.0])  # not the older segment's
    assert mp.window_points(10).shape == (2, 3) and kf.segment == 1
