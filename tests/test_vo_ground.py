"""Camera height above the ground plane (vo.ground), the triangulation scale's prior across a chain break."""
import numpy as np
import pytest

from vo.ground import camera_height, ground_plane, height_along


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


def _floor_ahead(rng, h=1.5, pitch_deg=3.0, noise=0.02):
    """A floor seen only 4-7 m ahead (as from a camera looking forward) and a wall, 2% depth noise; and
    the floor's normal in the camera frame."""
    floor = np.c_[rng.uniform(-3, 3, 100), np.full(100, h), rng.uniform(4, 7, 100)]
    wall = np.c_[rng.uniform(-4, 4, 150), rng.uniform(-3, h, 150), np.full(150, 8.0)]
    a = np.radians(pitch_deg)
    Rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    P = np.concatenate([floor, wall]) @ Rx.T
    return P * (1 + noise * rng.standard_normal((len(P), 1))), np.array([0.0, np.cos(a), np.sin(a)])


def test_ground_plane_normal_points_down_along_the_floor_normal():
    P, n = _floor_ahead(np.random.default_rng(4), noise=0.002)
    normal, h = ground_plane(P)
    assert np.degrees(np.arccos(min(1.0, normal @ n))) < 0.5
    assert h == pytest.approx(1.5, rel=0.01)


def test_a_known_normal_keeps_the_height_of_a_noisy_floor_far_ahead():
    # a free plane's tilt error is multiplied by the 4-7 m it extrapolates over; the offset alone is not
    free, known = [], []
    for seed in range(20):
        P, n = _floor_ahead(np.random.default_rng(seed))
        free.append(ground_plane(P)[1] / 1.5 - 1)
        known.append(height_along(P, n) / 1.5 - 1)
    assert np.max(np.abs(known)) < 0.01
    assert np.sqrt(np.mean(np.square(known))) < 0.3 * np.sqrt(np.mean(np.square(free)))


def test_height_along_scales_with_the_points_and_needs_a_floor():
    P, n = _floor_ahead(np.random.default_rng(5))
    assert height_along(3.0 * P, n) == pytest.approx(3.0 * height_along(P, n), rel=1e-9)
    assert height_along(P[100:], n) is None  # the wall alone is no floor below the camera


def _far_wall_over_a_weak_floor(rng, h=1.5, n_wall=1000):
    """A few floor points 3-6 m ahead and a textured wall 8 m ahead down to the floor, whose lowest band (seen
    8-10.6 degrees below the axis) lies within the floor's relative tolerance; 1% depth noise."""
    floor = np.c_[rng.uniform(-2, 2, 40), np.full(40, h), rng.uniform(3, 6, 40)]
    wall = np.c_[rng.uniform(-6, 6, n_wall), rng.uniform(-2, h, n_wall), np.full(n_wall, 8.0)]
    P = np.concatenate([floor, wall])
    return P * (1 + 0.01 * rng.standard_normal((len(P), 1)))


def _rescale_across_a_break(rng, options):
    """HeightPrior's factor for a break whose new map (twice the units) is a weak floor under a far wall."""
    from vo.height import HeightPrior

    hp = HeightPrior(options)
    floor = np.c_[rng.uniform(-4, 4, 400), np.full(400, 1.5), rng.uniform(2.5, 12, 400)]
    for _ in range(3):
        assert hp.observe(np.eye(4), floor) is None  # references before the break
    assert hp.start_break()
    P = 2.0 * _far_wall_over_a_weak_floor(rng)
    return [hp.observe(np.eye(4), P) for _ in range(3)][-1]


def test_height_prior_takes_floor_candidates_well_below_the_horizon():
    # the far wall's band just above the floor line must not outvote the floor (with candidates from 8 degrees
    # below the axis, the band biases the height by 1-3 %)
    from vo.height import HeightOptions

    err = [abs(_rescale_across_a_break(np.random.default_rng(s), HeightOptions()) / 0.5 - 1) for s in range(10)]
    low = [abs(_rescale_across_a_break(np.random.default_rng(s), HeightOptions(min_elevation_deg=8.0)) / 0.5 - 1)
           for s in range(10)]
    assert max(err) < 0.006
    assert min(low) > 0.01
