"""vo.frontend.AutoFrontend: KLT that keeps its tracks through fast motion (low frame rates)."""
import cv2
import numpy as np
import pytest

from vo.frontend import AutoFrontend, KLTFrontend, make_frontend

K = np.array([[500.0, 0.0, 320.0], [0.0, 500.0, 240.0], [0.0, 0.0, 1.0]])


def _texture(seed: int, shape=(480, 640)) -> np.ndarray:
    """Smooth random blobs (uint8): corners everywhere, no repetition."""
    rng = np.random.default_rng(seed)
    small = (rng.random((shape[0] // 6, shape[1] // 6)) * 255).astype(np.float32)
    big = cv2.GaussianBlur(cv2.resize(small, shape[::-1], interpolation=cv2.INTER_CUBIC), (0, 0), 1.0)
    return np.clip(big, 0, 255).astype(np.uint8)


def _shifted(img: np.ndarray, dx: float, dy: float) -> np.ndarray:
    M = np.array([[1.0, 0.0, dx], [0.0, 1.0, dy]])
    return cv2.warpAffine(img, M, img.shape[::-1], flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)


def _track(fe, frames):
    fe.track(frames[0])
    fe.accept(None)
    out = []
    for f in frames[1:]:
        out.append(fe.track(f))
        fe.accept(None)
    return out


def test_auto_keeps_tracks_that_plain_klt_loses_at_a_large_shift():
    base = _texture(1, (700, 1000))
    frames = [base[60 + 70 * k // 2: 540 + 70 * k // 2, 100 + 70 * k: 740 + 70 * k] for k in range(3)]
    klt = _track(KLTFrontend(K, (640, 480)), frames)
    auto = _track(AutoFrontend(K, (640, 480)), frames)
    for mk, ma in zip(klt, auto):
        assert len(ma) > 2 * len(mk)
        assert len(ma) > 300
        flow = ma.cur - ma.ref
        assert np.median(np.abs(flow - [-70.0, -35.0]), axis=0).max() < 0.1  # they are the right tracks


def test_auto_is_plain_klt_on_slow_motion():
    img = _texture(2)
    frames = [_shifted(img, 1.5 * k, -0.7 * k) for k in range(4)]
    a, b = _track(KLTFrontend(K, (640, 480)), frames), _track(AutoFrontend(K, (640, 480)), frames)
    for ma, mb in zip(a, b):
        np.testing.assert_array_equal(ma.cur, mb.cur)
        np.testing.assert_array_equal(ma.cur_ids, mb.cur_ids)


def test_make_frontend_names_auto():
    assert isinstance(make_frontend("auto", K, (640, 480)), AutoFrontend)


@pytest.fixture(scope="module")
def handheld_1p5hz(tmp_path_factory):
    """The rendered handheld preset (30 Hz) at every 20th frame: 10 frames at 1.5 Hz, KITTI layout."""
    from vo.synthetic import build_world

    world = build_world("handheld", 200, 0)
    idx = np.arange(0, 200, 20)
    out = tmp_path_factory.mktemp("handheld_s20")
    (out / "image_0").mkdir()
    for k, i in enumerate(idx):
        cv2.imwrite(str(out / "image_0" / f"{k:06d}.png"), world.frame(int(i))[0])
    P0 = np.hstack([world.K, np.zeros((3, 1))])
    (out / "calib.txt").write_text("P0: " + " ".join(f"{x:.12e}" for x in P0.ravel()) + "\n")
    (out / "times.txt").write_text("".join(f"{t:.6e}\n" for t in world.timestamps[idx]))
    (out / "poses.txt").write_text("".join(" ".join(f"{x:.12e}" for x in T[:3, :4].ravel()) + "\n"
                                           for T in world.poses[idx]))
    import vo.io

    return vo.io.open_sequence(out)


def test_auto_tracks_handheld_motion_at_1p5_hz_where_klt_does_not(handheld_1p5hz, tmp_path):
    from vo.pipeline import VOConfig
    from vo.runner import run_sequence

    ate = {}
    for fe in ("klt", "auto"):
        s = run_sequence(handheld_1p5hz, VOConfig(frontend=fe, scale="gt"), tmp_path / fe, rerun=False,
                         write_plot=False)
        ate[fe] = s.metrics["evaluation"]["ate"]["rmse"]
    path = float(np.linalg.norm(np.diff(handheld_1p5hz.gt_poses[:, :3, 3], axis=0), axis=1).sum())
    # measured: auto 0.0021 m, KLT 0.124 m on a 3.4 m path (KLT loses ~90% of its tracks between frames)
    assert ate["auto"] < 0.005 * path
    assert ate["klt"] > 0.02 * path
