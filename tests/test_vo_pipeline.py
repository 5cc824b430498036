"""End-to-end behaviour of the VO loop (vo.pipeline + vo.runner.run_sequence) on rendered sequences.

The rendered sequence is a short, reduced-size drive (KITTI layout, exact ground truth); runs use no
recording (tests/test_viz_* and the review tests check recordings) so the file stays fast.
"""
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import shared_data
from vo.runner import run_sequence
from vo.frontend import Matches
from vo.pipeline import VisualOdometry, VOConfig

FRAMES = 45


@pytest.fixture(scope="module")
def drive(tmp_path_factory) -> Path:
    """45 frames of the drive preset at 620x188 (first 5 near-static, then speeding up), with depth."""
    from vo.synthetic import render_sequence

    out = tmp_path_factory.mktemp("seq") / "drive"
    render_sequence(out, "drive", frames=FRAMES, seed=3, width=620, height=188, depth=True)
    return out


@pytest.fixture(scope="module")
def drive_seq(drive):
    import vo.io

    return vo.io.open_sequence(drive)


def _run(seq, tmp_path, **cfg):
    return run_sequence(seq, VOConfig(**cfg), tmp_path, rerun=False, progress=False)


def _ate(summary) -> float:
    return summary.metrics["evaluation"]["ate"]["rmse"]


def _path_length(seq) -> float:
    return float(np.linalg.norm(np.diff(seq.gt_poses[:, :3, 3], axis=0), axis=1).sum())


def test_gt_scale_tracks_the_rendered_drive(drive_seq, tmp_path):
    s = _run(drive_seq, tmp_path, scale="gt")
    assert s.metrics["counts"]["failed"] == 0
    # well under 1 % of the distance travelled after Sim(3) alignment
    assert _ate(s) < 0.005 * _path_length(drive_seq)


def test_triangulation_scale_tracks_the_rendered_drive(drive_seq, tmp_path):
    s = _run(drive_seq, tmp_path, scale="triangulation")
    assert s.metrics["scale_mode"] == "triangulation"
    assert _ate(s) < 0.02 * _path_length(drive_seq)


def test_aligned_tracks_track_the_rendered_drive(drive_seq, tmp_path):
    # the front end with vo.patch_align (tracks anchored to their first patch) in the whole loop. At this
    # reduced size it is not better than plain KLT (0.0077 vs 0.0056 m); at 1241x376 it is (scripts/bench_vo.py)
    s = _run(drive_seq, tmp_path, scale="gt", frontend_options={"align": True})
    assert s.metrics["counts"]["failed"] == 0
    assert _ate(s) < 0.005 * _path_length(drive_seq)


def test_depth_scale_is_metric(drive_seq, tmp_path):
    s = _run(drive_seq, tmp_path, scale="depth")
    ev = s.metrics["evaluation"]
    # metric: the Sim(3) alignment needs (almost) no scale correction
    assert abs(ev["alignment"]["scale"] - 1.0) < 0.05
    assert _ate(s) < 0.01 * _path_length(drive_seq)


def test_exact_tracks_give_a_near_exact_triangulation_scale_trajectory(drive, drive_seq, tmp_path):
    # the estimator and the scale chain on their own: the oracle front end puts every clean track at the
    # exact projection of its corner's 3-D point, so what is left is the loop's own error (measured 3e-5 of
    # the path; the KLT front end gives 5e-4)
    from vo.synthetic.oracle import OracleKLT, world_of

    fe = OracleKLT(world_of(drive), drive_seq.K, drive_seq.image_size, mode="exact")
    s = run_sequence(drive_seq, VOConfig(scale="triangulation"), tmp_path, rerun=False, progress=False,
                     frontend=fe, write_plot=False)
    assert s.metrics["counts"]["failed"] == 0
    assert _ate(s) < 1e-4 * _path_length(drive_seq)
    # the oracle measured the KLT positions before replacing them: within a pixel at the median
    assert 0.0 < np.median(np.concatenate(fe.errors)) < 1.0


def test_one_pose_per_frame_in_order(drive_seq, tmp_path):
    from vo.trajectory import read_kitti, read_tum

    s = _run(drive_seq, tmp_path, scale="none", max_iterations=200)
    tum = read_tum(tmp_path / "trajectory_tum.txt")
    kitti = read_kitti(tmp_path / "trajectory_kitti.txt")
    assert len(tum) == len(kitti) == len(drive_seq)
    np.testing.assert_allclose(tum.timestamps, drive_seq.timestamps, atol=1e-6)
    np.testing.assert_allclose(tum.poses, kitti.poses, atol=1e-6)
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["frames"] == len(drive_seq) and len(m["per_frame"]["status"]) == len(drive_seq)
    assert m["scale_mode"] == "none" and (tmp_path / "trajectory.png").stat().st_size > 0


def test_start_and_max_frames_select_a_window(drive_seq, tmp_path):
    from vo.trajectory import read_tum

    s = run_sequence(drive_seq, VOConfig(scale="gt"), tmp_path, start=20, max_frames=10, rerun=False)
    tum = read_tum(tmp_path / "trajectory_tum.txt")
    assert len(tum) == 10 and s.metrics["frames"] == 10
    np.testing.assert_allclose(tum.timestamps, drive_seq.timestamps[20:30], atol=1e-6)
    # the first pose is the ground truth's first pose of the window
    np.testing.assert_allclose(tum.poses[0], drive_seq.gt_poses[20], atol=1e-6)


def test_static_camera_gives_low_parallax_frames_not_a_crash(drive, tmp_path):
    import vo.io

    static = tmp_path / "static"
    shutil.copytree(drive, static)
    first = static / "image_0" / "000000.png"
    for p in sorted((static / "image_0").glob("*.png"))[1:]:
        shutil.copyfile(first, p)
    seq = vo.io.open_sequence(static)
    s = run_sequence(seq, VOConfig(), tmp_path / "out", rerun=False)
    st = s.metrics["per_frame"]["status"]
    assert len(st) == len(seq) and st[0] == "first"
    assert all(x == "low_parallax" for x in st[1:])
    from vo.trajectory import read_tum

    poses = read_tum(tmp_path / "out" / "trajectory_tum.txt").poses
    np.testing.assert_allclose(poses, np.broadcast_to(poses[0], poses.shape), atol=1e-9)


class ShuffledMatches:
    """A front end whose matches are all wrong: current points permuted at random."""

    def __init__(self, inner, seed=0):
        self.inner, self.rng = inner, np.random.default_rng(seed)

    def track(self, image):
        m = self.inner.track(image)
        p = self.rng.permutation(len(m))
        return Matches(m.ref, m.cur[p], m.scores, m.ref_ids, m.cur_ids[p], m.num_features)

    def accept(self, keep=None):
        self.inner.accept(None)

    def skip(self):
        self.inner.skip()

    def current_keypoints(self):
        return self.inner.current_keypoints()


def test_all_wrong_matches_give_degraded_frames(drive_seq, tmp_path):
    from vo.frontend import KLTFrontend

    fe = ShuffledMatches(KLTFrontend(drive_seq.K, drive_seq.image_size))
    s = run_sequence(drive_seq, VOConfig(scale="gt", max_iterations=200), tmp_path, rerun=False, frontend=fe,
                     max_frames=25)
    st = s.metrics["per_frame"]["status"]
    assert len(st) == 25
    moving = [x for x in st[10:]]  # after the near-static start
    assert moving.count("failed") >= 0.8 * len(moving)
    assert s.metrics["failures"] and all(f["message"] for f in s.metrics["failures"])


def test_unreadable_frame_mid_run_is_degraded(drive, tmp_path):
    import vo.io

    broken = tmp_path / "broken"
    shutil.copytree(drive, broken)
    (broken / "image_0" / "000030.png").write_bytes(b"not a png at all")
    seq = vo.io.open_sequence(broken)
    s = run_sequence(seq, VOConfig(scale="gt"), tmp_path / "out", rerun=False, start=22)
    st = s.metrics["per_frame"]["status"]
    assert len(st) == len(seq) - 22 and st[8] == "failed"
    assert any(f["frame"] == 30 and "000030.png" in f["message"] for f in s.metrics["failures"])
    assert st[9:].count("failed") == 0  # it recovers


class InterruptAt:
    """A front end that raises KeyboardInterrupt (like Ctrl-C) when it is given frame ``k``."""

    def __init__(self, inner, k):
        self.inner, self.k, self.n = inner, k, 0

    def track(self, image):
        if self.n == self.k:
            raise KeyboardInterrupt
        self.n += 1
        return self.inner.track(image)

    def __getattr__(self, name):
        return getattr(self.inner, name)


def test_ctrl_c_keeps_the_frames_done(drive_seq, tmp_path):
    from vo.frontend import KLTFrontend
    from vo.trajectory import read_tum

    fe = InterruptAt(KLTFrontend(drive_seq.K, drive_seq.image_size), 12)
    s = run_sequence(drive_seq, VOConfig(scale="gt"), tmp_path, rerun=False, frontend=fe)
    assert s.interrupted
    assert len(read_tum(tmp_path / "trajectory_tum.txt")) == 12
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["interrupted"] and m["frames"] == 12 and "evaluation" in m


@pytest.mark.parametrize("backend, note", [("none", "after the first pair"), ("window", "on the first pair's map")])
def test_frames_before_the_first_pair_are_posed_once_it_is_found(drive_seq, tmp_path, backend, note):
    from vo.trajectory import read_tum

    s = _run(drive_seq, tmp_path, scale="triangulation", backend=backend)
    st = s.metrics["per_frame"]["status"]
    k = st.index("ok")  # the first pair: frames 1 .. k-1 had too little parallax before it
    assert k >= 4 and all(x == "low_parallax" for x in st[1:k])
    revised = [f for f in s.metrics["failures"] if f["frame"] < k and note in f["message"]]
    assert len(revised) == k - 1
    tum = read_tum(tmp_path / "trajectory_tum.txt")
    np.testing.assert_allclose(tum.timestamps, drive_seq.timestamps, atol=1e-6)  # still in order
    # each waiting frame sits where the ground truth has it along the first pair's baseline
    p, g = tum.poses[: k + 1, :3, 3], drive_seq.gt_poses[: k + 1, :3, 3]
    frac_est = np.linalg.norm(p - p[0], axis=1) / np.linalg.norm(p[k] - p[0])
    frac_gt = np.linalg.norm(g - g[0], axis=1) / np.linalg.norm(g[k] - g[0])
    np.testing.assert_allclose(frac_est[2:k], frac_gt[2:k], atol=0.05)
    assert np.all(np.diff(frac_est[1:k]) > 0)


def test_gt_scale_frames_before_the_first_pair_move_by_their_ground_truth_length(drive_seq, tmp_path):
    from vo.trajectory import read_tum

    s = _run(drive_seq, tmp_path, scale="gt")
    st = s.metrics["per_frame"]["status"]
    k = st.index("ok")
    assert k >= 4 and all(x == "low_parallax" for x in st[1:k])
    tum = read_tum(tmp_path / "trajectory_tum.txt")
    np.testing.assert_allclose(tum.timestamps, drive_seq.timestamps, atol=1e-6)
    # before the fix they sat at the first pose while the camera crept forward (7 cm by frame 5)
    p, g = tum.poses[:k, :3, 3], drive_seq.gt_poses[:k, :3, 3]
    moved = np.linalg.norm(g - g[0], axis=1)
    assert moved[k - 1] > 0.02
    np.testing.assert_allclose(np.linalg.norm(p - p[0], axis=1), moved, atol=1e-6)  # ground-truth lengths
    assert np.all(np.linalg.norm(p - g, axis=1) < 0.2 * moved + 1e-3)


def test_ctrl_c_while_waiting_for_the_first_pair_keeps_the_frames(drive_seq, tmp_path):
    from vo.frontend import KLTFrontend
    from vo.trajectory import read_tum

    fe = InterruptAt(KLTFrontend(drive_seq.K, drive_seq.image_size), 4)
    s = run_sequence(drive_seq, VOConfig(scale="triangulation"), tmp_path, rerun=False, frontend=fe)
    assert s.interrupted and s.metrics["frames"] == 4
    tum = read_tum(tmp_path / "trajectory_tum.txt")
    np.testing.assert_allclose(tum.timestamps, drive_seq.timestamps[:4], atol=1e-6)
    # held frames keep the first keyframe's pose when the first pair never came
    np.testing.assert_allclose(tum.poses, np.broadcast_to(tum.poses[0], tum.poses.shape), atol=1e-9)


def test_same_seed_same_trajectory(drive_seq, tmp_path):
    a = run_sequence(drive_seq, VOConfig(scale="gt", seed=7), tmp_path / "a", rerun=False, start=25, max_frames=8)
    b = run_sequence(drive_seq, VOConfig(scale="gt", seed=7), tmp_path / "b", rerun=False, start=25, max_frames=8)
    assert (tmp_path / "a" / "trajectory_tum.txt").read_text() == (tmp_path / "b" / "trajectory_tum.txt").read_text()
    assert a.metrics["per_frame"]["num_inliers"] == b.metrics["per_frame"]["num_inliers"]


class _TwoViewFrontend:
    """A stand-in front end: no matches for the first frame, then x1 -> observed() (pixels) on every later one."""

    def __init__(self, x1, x2, observed):
        self.x1, self.x2, self.observed, self.calls = x1, x2, observed, 0

    def track(self, image):
        self.calls += 1
        if self.calls == 1:
            return Matches.empty()
        ids = np.arange(len(self.x1))
        return Matches(self.x1, self.observed(), np.zeros(len(self.x1)), ids, ids, len(self.x1))

    def accept(self, keep=None):
        pass

    def skip(self):
        pass

    def current_keypoints(self):
        return self.x2


def test_pure_rotation_updates_rotation_only():
    """Two synthetic views of random points, the second only rotated: the loop keeps the centre."""
    rng = np.random.default_rng(0)
    K = np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]])
    X = np.c_[rng.uniform(-4, 4, 400), rng.uniform(-3, 3, 400), rng.uniform(5, 20, 400)]
    a = np.deg2rad(4.0)
    R = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])

    def project(P):
        p = P @ K.T
        return p[:, :2] / p[:, 2:]

    x1, x2 = project(X), project(X @ R.T)

    frontend = _TwoViewFrontend(x1, x2, lambda: x2 + rng.normal(0, 0.2, x2.shape))
    vo = VisualOdometry(K, (640, 480), None, VOConfig(scale="none"), frontend=frontend)
    vo.process(0, 0.0, np.zeros((480, 640), np.uint8))
    r = vo.process(1, 0.1, np.zeros((480, 640), np.uint8))
    assert r.status == "pure_rotation"
    np.testing.assert_allclose(r.T_world_cam[:3, 3], 0.0, atol=1e-12)
    # T_world_cam rotation = R^T (camera 2 rotated by R relative to camera 1)
    ang = np.degrees(np.arccos(np.clip((np.trace(r.T_world_cam[:3, :3] @ R) - 1) / 2, -1, 1)))
    assert ang < 0.2


def test_kitti_excerpt_runs_with_bounded_ate(tmp_path):
    import vo.io

    seq = vo.io.open_sequence(shared_data("kitti_excerpt_seq1"))
    s = run_sequence(seq, VOConfig(scale="gt"), tmp_path, rerun=False, max_frames=30)
    assert s.metrics["frames"] == 30 and s.metrics["counts"]["failed"] == 0
    # ~35 m of nearly straight driving: a few centimetres after Sim(3)
    assert _ate(s) < 0.1


def _rotation_with_slow_translation():
    """Keyframe, then a frame rotated by 4 deg that also moved 2 cm sideways (points 5-20 m away: 0.5-2 px of
    parallax, so the estimator calls it pure rotation; nearly exact matches, so E still has the direction);
    ground-truth scale. Returns (result, true centre)."""
    rng = np.random.default_rng(1)
    K = np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]])
    X = np.c_[rng.uniform(-4, 4, 400), rng.uniform(-3, 3, 400), rng.uniform(5, 20, 400)]
    a = np.deg2rad(4.0)
    R = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    c = np.array([0.02, 0.0, 0.0])  # camera 2 centre in camera-1 (= world) coordinates

    def project(P):
        p = P @ K.T
        return p[:, :2] / p[:, 2:]

    x1, x2 = project(X), project((X - c) @ R.T)
    noise = rng.normal(0, 0.01, x2.shape)

    T2 = np.eye(4)
    T2[:3, :3], T2[:3, 3] = R.T, c
    cfg = VOConfig(scale="gt")
    vo = VisualOdometry(K, (640, 480), None, cfg, frontend=_TwoViewFrontend(x1, x2, lambda: x2 + noise))
    vo.process(0, 0.0, np.zeros((480, 640), np.uint8), gt_pose=np.eye(4))
    return vo.process(1, 0.1, np.zeros((480, 640), np.uint8), gt_pose=T2), c


def test_pure_rotation_frame_keeps_a_slow_translation():
    """A frame the estimator calls pure rotation still gets E's translation direction, scaled (here by the
    ground-truth step): its centre lands near the true one instead of staying at the keyframe."""
    r, c = _rotation_with_slow_translation()
    assert r.status == "pure_rotation"
    assert np.linalg.norm(r.T_world_cam[:3, 3] - c) < 0.3 * np.linalg.norm(c)


def test_low_parallax_frame_without_estimate_moves_along_the_last_motion():
    """Keyframe, a forward step of 1 m (a keyframe pair), then a frame that moved 1 cm further (< 0.5 px:
    no estimate at all): with ground-truth scale it moves 1 cm along the last direction of motion instead
    of staying at the keyframe."""
    rng = np.random.default_rng(2)
    K = np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]])
    X = np.c_[rng.uniform(-8, 8, 400), rng.uniform(-4, 4, 400), rng.uniform(10, 40, 400)]
    centres = [np.zeros(3), np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 1.01])]

    def project(P):
        p = P @ K.T
        return p[:, :2] / p[:, 2:]

    views = [project(X - c) for c in centres]

    class Fixed:
        calls = 0
        kf = 0

        def track(self, image):
            self.calls += 1
            if self.calls == 1:
                return Matches.empty()
            ids = np.arange(len(X))
            cur = views[self.calls - 1] + rng.normal(0, 0.05, views[0].shape)
            return Matches(views[self.kf], cur, np.zeros(len(X)), ids, ids, len(X))

        def accept(self, keep=None):
            self.kf = max(self.calls - 1, 0)

        def skip(self):
            pass

        def current_keypoints(self):
            return views[self.kf]

    vo = VisualOdometry(K, (640, 480), None, VOConfig(scale="gt"), frontend=Fixed())
    gts = []
    for c in centres:
        T = np.eye(4)
        T[:3, 3] = c
        gts.append(T)
    rs = [vo.process(i, 0.1 * i, np.zeros((480, 640), np.uint8), gt_pose=gts[i]) for i in range(3)]
    assert rs[1].status == "ok" and rs[2].status == "low_parallax"
    # 1 cm from the keyframe (centres[1]): within 2 mm of the true centre
    assert np.linalg.norm(rs[2].T_world_cam[:3, 3] - centres[2]) < 2e-3


@pytest.fixture(scope="module")
def turn_in_place(tmp_path_factory):
    """The rotation preset at 480x360: a walk, a 60-90 degree turn in place that loses every track, a walk."""
    import vo.io
    from vo.synthetic import render_sequence

    out = tmp_path_factory.mktemp("seq") / "rotation"
    render_sequence(out, "rotation", frames=150, seed=1, width=480, height=360)
    return vo.io.open_sequence(out)


# per backend: the options that turn the height correction off / make it give up, and its message
TURN = {"none": ({"height_correction": False}, {"max_pending_frames": 4}, "scale corrected", "on the next pair's map"),
        "window": ({"window": {"height.enabled": False}}, {"window": {"max_pending_frames": 4}}, "rescaled",
                   "on the next pair's map")}


def _corrections(s, note):
    """Frames whose message says their scale was corrected, or the window's recorded corrections."""
    return [f for f in s.metrics["failures"] if note in f["message"]] + \
        s.metrics.get("backend", {}).get("height_corrections", [])


@pytest.mark.parametrize("backend", TURN)
def test_scale_across_a_turn_in_place_is_corrected_by_the_camera_height(turn_in_place, tmp_path, backend):
    from vo.trajectory import read_tum

    off, _, note, _ = TURN[backend]
    prior = _run(turn_in_place, tmp_path / "prior", backend=backend, **off)
    s = _run(turn_in_place, tmp_path / "height", backend=backend)
    assert _corrections(s, note), "the break after the turn was not corrected"
    # the frames after the break wait for the correction but still come out in order, one per frame
    tum = read_tum(tmp_path / "height" / "trajectory_tum.txt")
    np.testing.assert_allclose(tum.timestamps, turn_in_place.timestamps, atol=1e-6)
    assert _ate(s) < 0.5 * _ate(prior)


@pytest.mark.parametrize("backend", TURN)
def test_frames_moving_off_after_a_turn_in_place_are_posed_on_the_next_map(turn_in_place, tmp_path, backend):
    from vo.trajectory import read_tum

    s = _run(turn_in_place, tmp_path, backend=backend)
    revised = [f for f in s.metrics["failures"] if TURN[backend][3] in f["message"] and f["frame"] > 20]
    assert revised, "no frame after the break waited for the next pair's map"
    # the camera starts to walk again with every old track lost: no frame may stay put while it moves
    p = read_tum(tmp_path / "trajectory_tum.txt").poses[:, :3, 3]
    g = turn_in_place.gt_poses[:, :3, 3]
    moved = np.linalg.norm(np.diff(g, axis=0), axis=1) > 0.005
    still = np.linalg.norm(np.diff(p, axis=0), axis=1) < 1e-9
    assert not np.any(moved & still), np.flatnonzero(moved & still) + 1


@pytest.mark.parametrize("backend", TURN)
def test_height_correction_that_cannot_wait_keeps_the_prior(turn_in_place, tmp_path, backend):
    from vo.trajectory import read_tum

    off, short, note, _ = TURN[backend]
    prior = _run(turn_in_place, tmp_path / "prior", backend=backend, **{**short, **off} if backend == "none"
                 else {"window": {**off["window"], **short["window"]}})
    s = _run(turn_in_place, tmp_path / "short", backend=backend, **short)  # the new map needs more frames
    assert not _corrections(s, note)
    a = read_tum(tmp_path / "prior" / "trajectory_tum.txt")
    b = read_tum(tmp_path / "short" / "trajectory_tum.txt")
    np.testing.assert_allclose(b.timestamps, turn_in_place.timestamps, atol=1e-6)
    np.testing.assert_allclose(b.poses, a.poses, atol=1e-9)
    assert prior.metrics["counts"] == s.metrics["counts"]


def test_warm_up_runs_every_compiled_path_of_the_loop(monkeypatch):
    """No frame of a timed run compiles a numba kernel: the warm-up also reaches the pure-rotation fit, the ground
    plane and, with aligned tracks, the alignment kernels (the rotation fit once cost a fresh install's 8th frame
    7 s). Stage "first" (before the loop) is what the frames up to the first pose use, "rest" the others."""
    import ransac.two_view as tv
    import vo.ground
    import vo.patch_align as pa
    from vo.pipeline import VOConfig, warm_up

    called = []
    fit, align, plane = tv._fit_rotation, pa.PatchAligner.align, vo.ground.ground_plane
    monkeypatch.setattr(tv, "_fit_rotation", lambda *a, **k: called.append("rotation") or fit(*a, **k))
    monkeypatch.setattr(pa.PatchAligner, "align", lambda *a, **k: called.append("align") or align(*a, **k))

    def ground(*a, **k):
        r = plane(*a, **k)
        called.append("plane" if r is not None else "no plane")
        return r

    monkeypatch.setattr(vo.ground, "ground_plane", ground)
    warm_up(VOConfig(frontend_options={"align": False}))
    assert called == ["rotation", "plane"]
    called.clear()
    warm_up(VOConfig())  # tracks are aligned by default
    assert called == ["rotation", "plane", "align"]
    called.clear()
    warm_up(VOConfig(), "first")
    assert called == ["align"]
    called.clear()
    warm_up(VOConfig(), "rest")
    assert called == ["rotation", "plane"]
    with pytest.raises(ValueError):
        warm_up(VOConfig(), "second")


def test_run_warm_up_prints_one_line_when_kernels_compile_and_none_when_cached(monkeypatch, capsys):
    """vo run's warm-up says on stderr, once, that numba compiles (a cache miss of a ransac or vo kernel);
    a warm-up that only loads or reuses kernels prints nothing."""
    import numba

    import vo.pipeline
    from vo import runner

    def make(module, offset):
        def add(x):
            return x + offset

        add.__module__ = module
        return numba.njit(cache=False)(add)

    kernels = [make("vo.fake_kernels", 1), make("ransac.fake_kernels", 2)]
    monkeypatch.setattr(vo.pipeline, "warm_up", lambda cfg, stage="all": [k(1) for k in kernels] and 0.0)
    cfg = vo.pipeline.VOConfig(backend="none")
    seconds, rest = runner._warm_up(cfg, False)
    assert seconds == 0.0
    rest()
    first = capsys.readouterr().err
    runner._warm_up(cfg, False)[1]()  # compiled now: nothing to say
    second = capsys.readouterr().err
    assert first.count("compiling numba kernels") == 1 and first.count("\n") == 1, first
    assert second == ""


def test_run_warm_up_leaves_for_after_the_first_pose_what_the_frames_before_do_not_use(monkeypatch, tmp_path,
                                                                                       drive_seq):
    """vo run's warm-up before the loop is stage "first" (the estimator on a moving camera, the pose on the map,
    the track alignment); the loop runs stage "rest" (the rotation fit, the five-point fallback, the ground
    plane, the window solve) once the first pose is written (the frames up to it need none of it), outside its
    timed part, and not at all when no pose is written."""
    import vo.pipeline
    from vo import runner
    from vo.pipeline import VOConfig

    seen = []
    monkeypatch.setattr(vo.pipeline, "warm_up", lambda cfg, stage="all": seen.append((cfg.backend, stage)) or 0.0)
    seconds, rest = runner._warm_up(VOConfig(backend="window"), False)
    assert seen == [("window", "first")] and seconds >= 0.0 and callable(rest)
    assert rest() >= 0.0 and seen == [("window", "first"), ("window", "rest")]
    seen.clear()
    seconds, rest = runner._warm_up(VOConfig(backend="none"), False)
    rest.cancel()
    assert seen == [("none", "first")]
    seen.clear()
    runner.run_sequence(drive_seq, VOConfig(backend="window"), tmp_path / "out", max_frames=25, rerun=False,
                        write_plot=False)
    assert [st for _, st in seen] == ["first", "rest"]