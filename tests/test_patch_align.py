"""vo.patch_align: template-anchored affine alignment of KLT tracks (and the KLT front end that uses it)."""
import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vo.patch_align import PatchAligner


def _texture(seed: int, shape=(400, 600)) -> np.ndarray:
    """Smooth random blobs (grey levels 0-255, float32): corners everywhere, no repetition."""
    rng = np.random.default_rng(seed)
    small = (rng.random((shape[0] // 4, shape[1] // 4)) * 255).astype(np.float32)
    return cv2.GaussianBlur(cv2.resize(small, shape[::-1], interpolation=cv2.INTER_CUBIC), (0, 0), 1.0)


def _warp(img, scale, angle_deg, shift, centre=(300.0, 200.0)):
    """img warped by x' = S (x - centre) + centre + shift; returns the image and the point map."""
    th = np.radians(angle_deg)
    S = scale * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    c = np.asarray(centre)
    t = c + np.asarray(shift) - S @ c
    out = cv2.warpAffine(img, np.c_[S, t], img.shape[::-1], flags=cv2.INTER_CUBIC, borderMode=cv2.BORDER_REFLECT)
    return out, (lambda p: p @ S.T + t), S


def _points(seed, n=200):
    rng = np.random.default_rng(seed)
    return np.c_[rng.uniform(120, 480, n), rng.uniform(100, 300, n)]


@settings(max_examples=15, deadline=None)
@given(scale=st.floats(0.85, 1.3), angle=st.floats(-8.0, 8.0), seed=st.integers(0, 2**16))
def test_alignment_recovers_a_similarity_warp_from_a_perturbed_start(scale, angle, seed):
    img = _texture(seed)
    pts = _points(seed)
    al = PatchAligner(size=11, iterations=8)
    tpl = al.extract(img, pts)
    warped, f, S = _warp(img, scale, angle, (2.3, -1.1))
    true = f(pts)
    start = true + np.random.default_rng(seed + 1).normal(0.0, 0.6, true.shape)
    c, A, zncc, ok = al.align(warped, tpl, start)
    assert ok.mean() > 0.95
    err = np.linalg.norm(c[ok] - true[ok], axis=1)
    # from 0.6 px per axis of start noise to a few hundredths of a pixel
    assert np.median(err) < 0.08
    assert np.median(np.abs(A[ok] - S), axis=0).max() < 0.02  # the warp itself is recovered


def test_alignment_ignores_gain_and_bias():
    img = _texture(3)
    pts = _points(3)
    al = PatchAligner()
    tpl = al.extract(img, pts)
    warped, f, _ = _warp(img, 1.1, 2.0, (1.5, 0.5))
    start = f(pts) + 0.5
    c, _, zncc, ok = al.align(0.6 * warped + 40.0, tpl, start)
    assert ok.mean() > 0.95 and np.median(zncc) > 0.99
    assert np.median(np.linalg.norm(c[ok] - f(pts)[ok], axis=1)) < 0.08


def test_a_track_on_a_different_patch_is_reported_lost():
    # the template's corner is gone (an occluder now covers it): low correlation, not ok
    img = _texture(5)
    pts = _points(5)
    al = PatchAligner()
    tpl = al.extract(img, pts)
    other = _texture(6)
    _, _, zncc, ok = al.align(other, tpl, pts)
    assert np.median(zncc) < 0.5
    assert ok.mean() < 0.1  # the few kept found a look-alike within max_shift (>= the 0.7 floor)
    assert PatchAligner(zncc_mads=None).align(other, tpl, pts)[3].mean() < 0.02  # fixed 0.95 threshold


def test_on_a_noisy_image_the_threshold_follows_the_typical_correlation():
    # sensor noise lowers every track's ZNCC: the threshold is then a few robust deviations below the
    # median, so the well-aligned majority is kept (a fixed 0.95 would drop most of it)
    img = _texture(8)
    pts = _points(8)
    tpl = PatchAligner().extract(img, pts)
    warped, f, _ = _warp(img, 1.05, 1.0, (1.0, 1.0))
    noisy = warped + np.random.default_rng(0).normal(0.0, 40.0, warped.shape).astype(np.float32)
    c, _, zncc, ok = PatchAligner().align(noisy, tpl, f(pts))
    assert np.median(zncc) < 0.95
    assert ok.mean() > 0.8
    assert PatchAligner(zncc_mads=None).align(noisy, tpl, f(pts))[3].mean() < 0.1


def test_a_track_far_from_its_template_position_is_reported_lost():
    img = _texture(7)
    pts = _points(7)
    al = PatchAligner(max_shift=2.0)
    tpl = al.extract(img, pts)
    shifted, f, _ = _warp(img, 1.0, 0.0, (6.0, 0.0))
    # LK put the tracks where they were: the template is found 6 px away, beyond max_shift
    c, _, _, ok = al.align(shifted, tpl, pts)
    assert not ok[np.linalg.norm(c - pts, axis=1) > 2.0].any()


def test_templates_are_refreshed_when_their_warp_scales_too_far():
    al = PatchAligner(max_scale=1.5)
    A = np.array([np.eye(2), 1.6 * np.eye(2), 0.6 * np.eye(2), 1.2 * np.eye(2)])
    assert al.needs_refresh(A).tolist() == [False, True, True, False]


def test_template_size_must_be_odd():
    with pytest.raises(ValueError, match="odd"):
        PatchAligner(size=10)


def test_aligned_klt_tracks_stay_closer_to_their_corners_on_a_rendered_drive(tmp_path):
    # the point of the aligner: frame-to-frame LK drifts off its corner; anchored to the template it
    # does not. Measured against the renderer's exact projections of the corners' 3-D points.
    import vo.io
    from vo.frontend import KLTFrontend
    from vo.synthetic import render_sequence
    from vo.synthetic.oracle import OracleKLT, world_of

    out = tmp_path / "drive"
    render_sequence(out, "drive", frames=30, seed=2, width=620, height=188)
    seq = vo.io.open_sequence(out)
    world = world_of(out)
    errs = {}
    for align in (False, True):
        fe = OracleKLT(world, seq.K, seq.image_size, mode="klt", align=align)
        assert isinstance(fe, KLTFrontend)
        for i in range(len(seq)):
            fe.track(seq.load_image(i))
            fe.accept()
        errs[align] = np.concatenate(fe.errors[10:])  # tracks old enough to have drifted
    assert np.median(errs[True]) < 0.6 * np.median(errs[False])
