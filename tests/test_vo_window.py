"""The windowed loop (vo.tracking.WindowedVO: keyframe map + sliding-window bundle adjustment) end to end
on a short rendered drive (the default backend of the triangulation scale)."""
import json

import numpy as np
import pytest

from tests.test_vo_pipeline import FRAMES, InterruptAt, _ate, _path_length, _run  # noqa: F401 (fixtures below)
from tests.test_vo_pipeline import drive, drive_seq  # noqa: F401
from vo.runner import run_sequence
from vo.pipeline import VOConfig, make_vo
from vo.tracking import WindowedVO


def test_triangulation_scale_uses_the_window_backend_by_default(drive_seq, tmp_path):
    s = _run(drive_seq, tmp_path, scale="triangulation")
    assert s.metrics["config"]["backend"] == "window"
    b = s.metrics["backend"]
    assert b["kind"] == "window" and b["solved"] >= 2 and b["ba_ms_median"] > 0
    assert s.metrics["counts"]["failed"] == 0


def test_window_beats_frame_to_frame_with_the_triangulation_scale(drive_seq, tmp_path):
    # 0.04 % of the 25.6 m path: the frame-to-frame loop misses it on this drive (0.014 m), the window
    # meets it (0.007 m)
    bound = 0.0004 * _path_length(drive_seq)
    window = _ate(_run(drive_seq, tmp_path / "w", scale="triangulation"))
    none = _ate(_run(drive_seq, tmp_path / "n", scale="triangulation", backend="none"))
    assert window < bound < none


def test_fixed_lag_output_keeps_one_pose_per_frame_in_order(drive_seq, tmp_path):
    from vo.trajectory import read_tum

    _run(drive_seq, tmp_path, scale="triangulation")
    tum = read_tum(tmp_path / "trajectory_tum.txt")
    assert len(tum) == FRAMES and np.all(np.diff(tum.timestamps) > 0)
    assert np.allclose(tum.timestamps, drive_seq.timestamps[:FRAMES])
    assert np.isfinite(tum.poses).all()


def test_frames_are_held_until_their_keyframe_is_final(drive_seq):
    vo = make_vo(drive_seq.K, drive_seq.image_size, drive_seq.dist, VOConfig(scale="triangulation"))
    assert isinstance(vo, WindowedVO)
    released, held_max = [], 0
    for i in range(FRAMES):
        r = vo.process(i, drive_seq.timestamps[i], drive_seq.load_image(i))
        assert r.provisional
        released += [x.index for x in vo.take_released()]
        held_max = max(held_max, i + 1 - len(released))
    released += [x.index for x in vo.take_released(final=True)]
    assert released == list(range(FRAMES))  # every frame once, in order
    assert held_max > 5  # the window really lags (frames wait for their keyframe's last solve)


def test_ctrl_c_inside_the_window_keeps_every_frame_done(drive_seq, tmp_path):
    from vo.frontend import KLTFrontend
    from vo.trajectory import read_tum

    fe = InterruptAt(KLTFrontend(drive_seq.K, drive_seq.image_size), 30)
    s = run_sequence(drive_seq, VOConfig(scale="triangulation"), tmp_path, rerun=False, frontend=fe)
    assert s.interrupted
    tum = read_tum(tmp_path / "trajectory_tum.txt")
    assert len(tum) == 30 and np.isfinite(tum.poses).all()
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["interrupted"] and m["frames"] == 30


def test_same_seed_same_trajectory_with_the_solve_on_a_thread(drive_seq, tmp_path):
    a = (tmp_path / "a")
    b = (tmp_path / "b")
    threaded = {"bundle.asynchronous": True}  # merged a keyframe later, whatever the thread's timing
    sa = _run(drive_seq, a, scale="triangulation", window=threaded)
    _run(drive_seq, b, scale="triangulation", window=threaded)
    assert sa.metrics["backend"]["asynchronous"] and sa.metrics["backend"]["solved"] >= 2
    assert (a / "trajectory_tum.txt").read_text() == (b / "trajectory_tum.txt").read_text()


def test_synchronous_and_threaded_solves_track_alike(drive_seq, tmp_path):
    sync = _ate(_run(drive_seq, tmp_path / "s", scale="triangulation", window={"bundle.asynchronous": False}))
    thr = _ate(_run(drive_seq, tmp_path / "t", scale="triangulation", window={"bundle.asynchronous": True}))
    assert max(sync, thr) < 0.01 * _path_length(drive_seq)


def test_depth_scale_is_metric_with_the_window(drive_seq, tmp_path):
    s = _run(drive_seq, tmp_path, scale="depth")
    assert s.metrics["config"]["backend"] == "window"
    # metric: the Sim(3) alignment to the ground truth needs almost no scale
    assert abs(s.metrics["evaluation"]["scale"] - 1.0) < 0.03


@pytest.mark.parametrize("scale", ["gt", "none"])
def test_window_backend_refuses_the_per_pair_scales(drive_seq, scale):
    with pytest.raises(ValueError, match="window backend needs"):
        make_vo(drive_seq.K, drive_seq.image_size, drive_seq.dist, VOConfig(scale=scale, backend="window"))


def test_the_two_view_estimator_is_injectable(drive_seq, tmp_path):
    from vo.pipeline import estimator_for

    calls = []
    ours = estimator_for(VOConfig())

    def counting(ref, cur, K, scores, rng):
        calls.append(len(ref))
        return ours(ref, cur, K, scores, rng)

    s = run_sequence(drive_seq, VOConfig(scale="triangulation"), tmp_path / "a", rerun=False, max_frames=30,
                     estimator=counting)
    run_sequence(drive_seq, VOConfig(scale="triangulation"), tmp_path / "b", rerun=False, max_frames=30)
    assert len(calls) >= 10 and s.metrics["frames"] == 30  # every frame from the first pair on asks it
    assert (tmp_path / "a" / "trajectory_tum.txt").read_text() == (tmp_path / "b" / "trajectory_tum.txt").read_text()


def test_a_frame_between_two_keyframes_follows_both_when_the_span_stretches():
    from vo.map import Map
    from vo.pipeline import FrameResult
    from vo.fixed_lag import Held

    mp = Map()
    a = mp.add_keyframe(0, np.eye(4))
    T_b = np.eye(4)
    T_b[:3, 3] = [0.0, 0.0, 1.0]
    b = mp.add_keyframe(4, T_b)
    T_cur = np.eye(4)
    T_cur[:3, 3] = [0.0, 0.0, 0.25]  # a quarter of the way from a to b
    held = Held(FrameResult(index=1, timestamp=0.1, T_world_cam=T_cur, status="ok"), a.id, T_cur.copy())
    held.next_id, held.T_next_cur, held.w = b.id, np.linalg.inv(T_b) @ T_cur, 0.25
    assert np.allclose(held.pose(mp), T_cur)  # nothing moved: the pose it had
    b.T_world_cam = b.T_world_cam.copy()
    b.T_world_cam[:3, 3] = [0.0, 0.0, 1.2]  # a solve stretches the span by 20 %
    assert np.allclose(held.pose(mp)[:3, 3], [0.0, 0.0, 0.3])


def test_a_frame_between_two_keyframes_turns_with_them():
    from scipy.spatial.transform import Rotation

    from vo.map import Map
    from vo.pipeline import FrameResult
    from vo.fixed_lag import Held

    mp = Map()
    a = mp.add_keyframe(0, np.eye(4))
    b = mp.add_keyframe(2, np.eye(4))
    held = Held(FrameResult(index=1, timestamp=0.1, T_world_cam=np.eye(4), status="ok"), a.id, np.eye(4))
    held.next_id, held.T_next_cur, held.w = b.id, np.eye(4), 0.5
    b.T_world_cam = np.eye(4)
    b.T_world_cam[:3, :3] = Rotation.from_rotvec([0.0, 0.2, 0.0]).as_matrix()
    R = held.pose(mp)[:3, :3]
    assert np.allclose(Rotation.from_matrix(R).as_rotvec(), [0.0, 0.1, 0.0])


def _kitti_every(stride: int):
    """Final frames of the window loop on the real KITTI excerpt at every ``stride``-th frame."""
    import vo.io
    from tests.conftest import shared_data
    from vo.runner import slice_sequence

    seq = slice_sequence(vo.io.open_sequence(shared_data("kitti_excerpt_seq1")), 0, None, stride)
    gt = np.asarray(seq.gt_poses)
    v = make_vo(seq.K, seq.image_size, seq.dist, VOConfig(scale="triangulation"), T_world_first=gt[0])
    out = {}
    for i in range(len(seq)):
        r = v.process(i, seq.timestamps[i], seq.load_image(i))
        out.update({rr.index: rr for rr in v.take_released()})
        if not r.provisional:
            out[r.index] = r
    out.update({rr.index: rr for rr in v.take_released(final=True)})
    return [out[i] for i in range(len(seq))]


def test_a_moving_frame_after_a_lost_map_is_failed_not_parked_on_the_keyframe():
    """KITTI at every 8th frame (~9.5 m per step) loses the map; the frames that cannot start the next
    segment moved tens of pixels: they are failed at the constant-velocity guess, none is 'low parallax'
    at the keyframe's pose (before: 3 such frames, 11.9 m ATE, 1 failure reported)."""
    res = _kitti_every(8)
    assert any(r.message.startswith("map lost") for r in res)
    parked = [r.index for r in res if r.status == "low_parallax" and r.median_flow >= 10.0]
    assert parked == []
    failed = [r for r in res if r.status == "failed"]
    assert failed and all("constant velocity" in r.message for r in failed)


def test_a_segment_that_cannot_start_from_its_keyframe_restarts_at_a_newer_frame():
    """After the map is lost, the keyframe's tracks run out before a first pair comes (KITTI every 8th
    frame): the segment restarts at the frame where fewer than half are left, and the next frame makes
    its first pair with it (before: no first pair after frame 16, every later frame waited on it)."""
    res = _kitti_every(8)
    k = next(i for i, r in enumerate(res) if "a new keyframe here" in r.message)
    assert res[k].status == "failed" and res[k + 1].status == "ok" and res[k + 1].keyframe
    assert "first pair after a break" in res[k + 1].message


def test_orb_keeps_its_map_through_the_drive(drive_seq, tmp_path, monkeypatch):
    # ORB matches each keyframe to the next only; the search by projection (vo.refind) gives a keyframe
    # back the window's points its matches missed. On this drive, with ORB's pixel_noise = 2 both ways:
    # without the search 0.0294 m, with it one map segment, 0.0218 m (the frame-to-frame loop: 0.117 m)
    import vo.refind

    found = []
    update = vo.refind.Refinder.update
    monkeypatch.setattr(vo.refind.Refinder, "update",
                        lambda self, *a, **k: found.append(update(self, *a, **k)) or found[-1])
    window = _run(drive_seq, tmp_path / "w", scale="triangulation", frontend="orb")
    assert window.metrics["backend"]["segments"] == 1
    assert sum(found) > 0
    monkeypatch.setattr(WindowedVO, "_refind", lambda self: 0)
    off = _run(drive_seq, tmp_path / "n", scale="triangulation", frontend="orb")
    assert _ate(window) < 0.85 * _ate(off)


def test_a_height_correction_merges_the_solve_in_flight_before_it_rescales():
    # a solve started on the unscaled segment, merged after the rescale, would write the old scale back
    from tests.test_window_parts import _two_segment_map
    from vo.pipeline import FrameResult

    v = WindowedVO(np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]]), (640, 480))
    v.map, start, kf = _two_segment_map()

    class Solve:  # in flight: moves the newest keyframe to z = 3.1 when merged
        in_flight = True

        def merge(self, mp):
            mp.last.T_world_cam[2, 3] = 3.1
            self.in_flight = False

    v.scheduler = Solve()
    v.height.observe = lambda T, X: 2.0  # the segment is twice too small
    res = FrameResult(index=10, timestamp=1.0, T_world_cam=kf.T_world_cam.copy(), status="ok")
    v._correct_height(res)
    assert not v.scheduler.in_flight
    assert kf.T_world_cam[2, 3] == pytest.approx(2.0 + 2.0 * (3.1 - 2.0))  # the solve's pose, rescaled about the start
    assert res.T_world_cam[2, 3] == pytest.approx(kf.T_world_cam[2, 3])  # the frame keeps its place on the keyframe


def test_the_height_after_a_break_is_measured_on_the_new_segments_points_only():
    # the older segment's points, still in view after a turn in place, are in the old scale
    from tests.test_window_parts import _T
    from vo.map import Map
    from vo.pipeline import FrameResult

    v = WindowedVO(np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]]), (640, 480))
    mp = Map()
    ids, uv = np.arange(2), np.array([[300.0, 100], [320, 120]])
    mp.add_keyframe(0, _T([0, 0, 0]), cur_ids=ids, cur_uv=uv)
    mp.attach_track(0, np.arange(2), mp.add_points(np.array([[0.0, 1, 10.0], [1.0, 1, 11.0]])), 0)
    mp.add_keyframe(5, _T([0, 0, 2.0]), new_segment=True)
    kf = mp.add_keyframe(9, _T([0, 0, 3.0]), ref_ids=ids + 10, ref_uv=uv, cur_ids=ids + 10, cur_uv=uv)
    mp.attach_track(2, np.arange(2), mp.add_points(np.array([[0.0, 2, 20.0], [1.0, 2, 21.0]])), 1)
    v.map = mp
    seen = []
    v.height.observe = lambda T, X: seen.append(np.asarray(X).copy())
    v._correct_height(FrameResult(index=10, timestamp=1.0, T_world_cam=kf.T_world_cam.copy(), status="ok"))
    assert len(seen) == 1 and np.allclose(np.sort(seen[0][:, 2]), [20.0, 21.0])
