"""Camera height above the ground plane (vo.ground), the triangulation scale's prior across a chain break."""
import numpy as np
import pytest

from vo.ground import camera_height


def _scene(rng, h=1.5, pitch_deg=3.0, n_floor=300, n_wall=300, noise=0.005):
    """Points in a camera frame (y down): a floor h below the camera, a wall ahead, relative depth noise."""
    floor = np.c_[rng.uniform(-6, 6, n_floor), np.full(n_floor, h), rng.uniform(2.5, 15, n_floor)]
    wall = np.c_[rng.uniform(-8, 8, n_wall), rng.uniform(-4, h, n_wall), np.full(n_wall, 16.0)]
    box = np.c_[rng.uniform(-1, 1, 60), np.full(60, h - 0.6), rng.uniform(5, 6, 60)]  # a crate's top
    P = np.concatenate([floor, wall, box])
    a = np.radians(pitch_deg)
    Rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    P = P @ Rx.T
    return P * (1 + noise * rng.standard_normal((len(P), 1)))


def test_height_of_a_floor_among_walls_and_crates():
    rng = np.random.default_rng(0)
    h = camera_height(_scene(rng))
    assert h == pytest.approx(1.5, rel=0.02)


def test_height_scales_with_the_points():
    P = _scene(np.random.default_rng(1))
    assert camera_height(P * 7.0) == pytest.approx(7.0 * camera_height(P), rel=1e-6)


def test_no_floor_gives_none():
    rng = np.random.default_rng(2)
    P = _scene(rng, n_floor=0)
    P = P[P[:, 1] < 0.5 * P[:, 2] * np.tan(np.radians(8))]  # nothing seen well below the horizon
    assert camera_height(P) is None


def test_too_few_points_give_none():
    assert camera_height(_scene(np.random.default_rng(3))[:10]) is None
    assert camera_height(np.full((50, 3), np.nan)) is None
