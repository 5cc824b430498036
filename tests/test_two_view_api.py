"""Public two-view API: estimate_relative_pose, find_essential, find_fundamental, recover_pose.

Synthetic calibrated scenes (640x480, f = 800 px, depths 2-30 m, sigma = 0.5 px, uniform outliers);
convention X2 = R @ X1 + t, |t| = 1, pixels at the API.
"""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from ransac import estimate_relative_pose, find_essential, find_fundamental, recover_pose
from ransac.geometry import sampson_distance

W, H, F = 640, 480, 800.0
K = np.array([[F, 0.0, W / 2], [0.0, F, H / 2], [0.0, 0.0, 1.0]])


def rotation(axis_angle) -> np.ndarray:
    aa = np.asarray(axis_angle, dtype=np.float64)
    th = np.linalg.norm(aa)
    if th == 0:
        return np.eye(3)
    k = aa / th
    S = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(th) * S + (1 - np.cos(th)) * S @ S


def rot_err(Ra, Rb) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(Ra @ Rb.T) - 1) / 2, -1, 1))))


def dir_err(a, b) -> float:
    return float(np.degrees(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1))))


def make_scene(seed, n=400, outlier_ratio=0.5, motion="random", sigma=0.5, planar=False, baseline=1.0):
    """Pixels p1, p2 (n, 2), inlier labels, true R, unit t, and the inliers' 3-D points X1 (camera 1)."""
    rng = np.random.default_rng(seed)
    if motion == "forward":
        R = rotation(np.radians([rng.uniform(-1, 1), rng.uniform(-5, 5), rng.uniform(-1, 1)]))
        C = np.array([rng.normal(0, 0.1), rng.normal(0, 0.05), 1.0])
    else:
        ax = rng.normal(size=3)
        R = rotation(ax / np.linalg.norm(ax) * np.radians(rng.uniform(3, 12)))
        C = rng.normal(size=3)
    C = C / np.linalg.norm(C) * baseline
    t = -R @ C
    n_in = n - int(round(n * outlier_ratio))
    Kinv = np.linalg.inv(K)
    P1, P2, XS = [], [], []
    have = 0
    while have < n_in:
        m = 4 * n_in
        u = np.column_stack([rng.uniform(0, W, m), rng.uniform(0, H, m), np.ones(m)])
        rays = u @ Kinv.T
        if planar:  # the plane 0.3 x + z = 8 (a tilted wall)
            depth = 8.0 / (0.3 * rays[:, 0] + 1.0)
        else:
            depth = rng.uniform(2.0, 30.0, m)
        X1 = rays * depth[:, None]
        X2 = X1 @ R.T + t
        ok = (X2[:, 2] > 0.5) & (depth > 0)
        x2 = (X2 / X2[:, 2:3]) @ K.T
        ok &= (x2[:, 0] >= 0) & (x2[:, 0] < W) & (x2[:, 1] >= 0) & (x2[:, 1] < H)
        P1.append(u[ok, :2])
        P2.append(x2[ok, :2])
        XS.append(X1[ok])
        have += int(ok.sum())
    p1 = np.concatenate(P1)[:n_in] + rng.normal(0, sigma, (n_in, 2))
    p2 = np.concatenate(P2)[:n_in] + rng.normal(0, sigma, (n_in, 2))
    X = np.concatenate(XS)[:n_in]
    n_out = n - n_in
    p1 = np.concatenate([p1, np.column_stack([rng.uniform(0, W, n_out), rng.uniform(0, H, n_out)])])
    p2 = np.concatenate([p2, np.column_stack([rng.uniform(0, W, n_out), rng.uniform(0, H, n_out)])])
    labels = np.arange(n) < n_in
    perm = rng.permutation(n)
    Xfull = np.full((n, 3), np.nan)
    Xfull[:n_in] = X
    tn = np.linalg.norm(t)
    return dict(p1=p1[perm], p2=p2[perm], labels=labels[perm], R=R, t=t / tn if tn > 0 else t,
                X1=Xfull[perm] / (tn if tn > 0 else 1.0))


# ------------------------------------------------------------------------------------------- accuracy
@pytest.mark.parametrize("seed,motion", [(1, "random"), (2, "forward"), (3, "random")])
def test_pose_is_within_half_a_degree_and_agrees_with_opencv_and_pycolmap(seed, motion):
    import pycolmap

    s = make_scene(seed, n=500, outlier_ratio=0.5, motion=motion)
    r = estimate_relative_pose(s["p1"], s["p2"], K, seed=seed)
    assert r.success and r.degenerate is None
    assert rot_err(r.R, s["R"]) < 0.5 and dir_err(r.t, s["t"]) < 0.5

    cv2.setRNGSeed(seed)
    E, mask = cv2.findEssentialMat(s["p1"], s["p2"], K, method=cv2.USAC_MAGSAC, prob=0.999, threshold=1.0)
    _, Rc, tc, _ = cv2.recoverPose(E[:3], s["p1"], s["p2"], K, mask=mask)
    assert rot_err(r.R, Rc) < 0.5 and dir_err(r.t, tc.ravel()) < 1.0

    cam = pycolmap.Camera(model="PINHOLE", width=W, height=H, params=[F, F, W / 2, H / 2])
    opt = pycolmap.RANSACOptions()
    opt.max_error = 1.0
    opt.random_seed = seed
    pc = pycolmap.estimate_relative_pose(cam, s["p1"], cam, s["p2"], opt)["cam2_from_cam1"]
    assert rot_err(r.R, pc.rotation.matrix()) < 0.5 and dir_err(r.t, np.asarray(pc.translation)) < 1.0


def test_result_fields_are_consistent():
    s = make_scene(4, n=300, outlier_ratio=0.3)
    r = estimate_relative_pose(s["p1"], s["p2"], K, seed=0)
    assert r.R.shape == (3, 3) and r.t.shape == (3,) and r.E.shape == (3, 3)
    assert np.allclose(r.R @ r.R.T, np.eye(3), atol=1e-9) and np.isclose(np.linalg.det(r.R), 1.0)
    assert np.isclose(np.linalg.norm(r.t), 1.0)
    tx = np.array([[0, -r.t[2], r.t[1]], [r.t[2], 0, -r.t[0]], [-r.t[1], r.t[0], 0]])
    assert np.allclose(r.E / np.linalg.norm(r.E), tx @ r.R / np.linalg.norm(tx @ r.R), atol=1e-9)
    assert r.inliers.dtype == bool and r.inliers.shape == (300,)
    assert r.num_inliers == r.inliers.sum() and np.isclose(r.inlier_ratio, r.inliers.mean())
    assert r.stop_reason in ("converged", "max_iterations") and r.time_s > 0 and r.num_iterations > 0
    # inliers against the generator's labels
    tp = (r.inliers & s["labels"]).sum()
    assert tp / r.inliers.sum() > 0.95 and tp / s["labels"].sum() > 0.9
    assert 0.0 <= r.homography_ratio <= 1.0


def test_points3d_are_the_inliers_triangulated_in_camera_1_for_unit_baseline():
    s = make_scene(5, n=300, outlier_ratio=0.2)
    r = estimate_relative_pose(s["p1"], s["p2"], K, seed=0)
    assert r.points3d.shape == (len(r.points3d_index), 3)
    assert r.cheirality_count == len(r.points3d_index) and r.cheirality_count > 0.9 * r.num_inliers
    assert r.inliers[r.points3d_index].all()
    true_in = s["labels"][r.points3d_index]
    X_true = s["X1"][r.points3d_index][true_in]
    rel = np.linalg.norm(r.points3d[true_in] - X_true, axis=1) / np.linalg.norm(X_true, axis=1)
    assert np.median(rel) < 0.05


# ----------------------------------------------------------------------------------------- behaviour
def test_same_seed_reproduces_bit_identically():
    s = make_scene(6, n=400, outlier_ratio=0.6)
    a = estimate_relative_pose(s["p1"], s["p2"], K, seed=123)
    b = estimate_relative_pose(s["p1"], s["p2"], K, seed=123)
    assert np.array_equal(a.R, b.R) and np.array_equal(a.t, b.t) and np.array_equal(a.inliers, b.inliers)
    assert a.num_iterations == b.num_iterations and np.array_equal(a.points3d, b.points3d)


def test_refinement_reduces_the_error_on_average():
    errs = {True: [], False: []}
    for seed in range(8):
        s = make_scene(100 + seed, n=300, outlier_ratio=0.4, motion="forward" if seed % 2 else "random")
        for refine in (True, False):
            r = estimate_relative_pose(s["p1"], s["p2"], K, seed=seed, refine=refine)
            errs[refine].append(rot_err(r.R, s["R"]) + dir_err(r.t, s["t"]))
    assert np.mean(errs[True]) < np.mean(errs[False])


def test_prosac_with_informative_scores_finds_the_model_sooner():
    s = make_scene(7, n=600, outlier_ratio=0.7)
    rng = np.random.default_rng(0)
    scores = s["labels"] + rng.normal(0, 0.5, len(s["labels"]))  # inliers tend to score higher
    a = estimate_relative_pose(s["p1"], s["p2"], K, seed=1, scores=scores)
    b = estimate_relative_pose(s["p1"], s["p2"], K, seed=1)
    assert a.success and rot_err(a.R, s["R"]) < 0.5 and dir_err(a.t, s["t"]) < 1.0
    assert a.info["engine"]["sampler"] == "prosac" and b.info["engine"]["sampler"] == "uniform"
    # the engine stops by the standard formula on the best inlier ratio, but the best model is found sooner
    assert a.info["engine"]["best_iteration"] < b.info["engine"]["best_iteration"]


def test_eight_point_solver_path():
    s = make_scene(8, n=400, outlier_ratio=0.3)
    r = estimate_relative_pose(s["p1"], s["p2"], K, seed=0, solver="8pt")
    assert r.success and rot_err(r.R, s["R"]) < 0.5 and dir_err(r.t, s["t"]) < 1.0


def test_different_intrinsics_per_view():
    s = make_scene(9, n=300, outlier_ratio=0.3)
    K2 = np.array([[600.0, 0, 300], [0, 610.0, 250], [0, 0, 1]])
    # re-image view 2 with K2: same normalised coordinates
    xn = np.column_stack([s["p2"], np.ones(300)]) @ np.linalg.inv(K).T
    p2 = (xn @ K2.T)[:, :2]
    r = estimate_relative_pose(s["p1"], p2, K, K2, seed=0)
    assert r.success and rot_err(r.R, s["R"]) < 0.5 and dir_err(r.t, s["t"]) < 1.0


# -------------------------------------------------------------------------------------------- degeneracy
def _rotation_only_views(rng, n=300):
    """(p1, p2, R): n pixels seen again after a rotation only, 0.5 px noise on both."""
    R = rotation(np.radians([2.0, -6.0, 1.0]))
    p1 = np.column_stack([rng.uniform(60, W - 60, n), rng.uniform(60, H - 60, n)])
    b = np.column_stack([p1, np.ones(n)]) @ np.linalg.inv(K).T
    q = (b @ R.T) @ K.T
    p2 = q[:, :2] / q[:, 2:3] + rng.normal(0, 0.5, (n, 2))
    return p1 + rng.normal(0, 0.5, (n, 2)), p2, R


def test_pure_rotation_is_reported_with_the_rotation_and_zero_translation():
    rng = np.random.default_rng(10)
    p1, p2, R = _rotation_only_views(rng)
    p2[:60] = np.column_stack([rng.uniform(0, W, 60), rng.uniform(0, H, 60)])  # 20% outliers
    r = estimate_relative_pose(p1, p2, K, seed=0)
    assert r.success and r.degenerate == "pure_rotation"
    assert np.array_equal(r.t, np.zeros(3)) and rot_err(r.R, R) < 0.2
    assert r.homography_ratio > 0.85 and r.inliers[60:].mean() > 0.9 and r.inliers[:60].mean() < 0.1


def test_pure_rotation_also_gives_the_pose_its_essential_matrix_decomposes_into():
    n = 300
    p1, p2, _ = _rotation_only_views(np.random.default_rng(10), n)
    r = estimate_relative_pose(p1, p2, K, seed=0)
    assert r.degenerate == "pure_rotation"
    assert r.essential_inliers.dtype == bool and r.essential_inliers.shape == (n,) and r.essential_inliers.sum() > 0.8 * n
    Ri, ti = r.essential_R, r.essential_t
    assert np.allclose(Ri @ Ri.T, np.eye(3), atol=1e-9) and np.isclose(np.linalg.det(Ri), 1.0)
    tx = np.array([[0, -ti[2], ti[1]], [ti[2], 0, -ti[0]], [-ti[1], ti[0], 0]])
    E = tx @ Ri
    E /= np.linalg.norm(E)
    assert min(np.abs(E - r.E).max(), np.abs(E + r.E).max()) < 1e-6  # [t]x R is the reported E
    assert 0 < r.essential_front <= min(r.essential_inliers.sum(), 256)


@pytest.mark.parametrize("seed", range(12))
def test_pure_rotation_is_detected_for_any_size_angle_and_outlier_share(seed):
    rng = np.random.default_rng(100 + seed)
    n = int(rng.integers(100, 1000))
    axis = rng.normal(size=3)
    R = rotation(np.radians(rng.uniform(0.5, 10.0)) * axis / np.linalg.norm(axis))
    p1 = np.column_stack([rng.uniform(0, W, n), rng.uniform(0, H, n)])
    q = (np.column_stack([p1, np.ones(n)]) @ np.linalg.inv(K).T @ R.T) @ K.T
    p2 = q[:, :2] / q[:, 2:3] + rng.normal(0, 0.5, (n, 2))
    p1 = p1 + rng.normal(0, 0.5, (n, 2))
    m = int(rng.uniform(0.0, 0.5) * n)
    p2[:m] = np.column_stack([rng.uniform(0, W, m), rng.uniform(0, H, m)])
    r = estimate_relative_pose(p1, p2, K, seed=seed)
    assert r.success and r.degenerate == "pure_rotation", (n, m, r.degenerate, r.info.get("rotation_ratio"))
    assert rot_err(r.R, R) < 0.2


def test_no_motion_is_reported_as_failure():
    rng = np.random.default_rng(11)
    p1 = np.column_stack([rng.uniform(0, W, 200), rng.uniform(0, H, 200)])
    p2 = p1 + rng.normal(0, 0.2, p1.shape)
    r = estimate_relative_pose(p1, p2, K, seed=0)
    assert not r.success and r.degenerate == "no_motion" and "motion" in r.message
    r = estimate_relative_pose(p1, p1.copy(), K, seed=0)  # identical points
    assert not r.success and r.degenerate == "no_motion"


def test_planar_scene_is_reported_but_the_pose_is_still_estimated():
    s = make_scene(12, n=400, outlier_ratio=0.2, planar=True)
    r = estimate_relative_pose(s["p1"], s["p2"], K, seed=0)
    assert r.success and r.degenerate == "planar" and r.homography_ratio > 0.85
    assert np.linalg.norm(r.t) > 0.99


def test_planar_check_can_be_skipped():
    s = make_scene(12, n=400, outlier_ratio=0.2, planar=True)
    r = estimate_relative_pose(s["p1"], s["p2"], K, seed=0, planar_check=False)
    assert r.success and r.degenerate is None and r.homography_ratio < 0.85
    full = estimate_relative_pose(s["p1"], s["p2"], K, seed=0)
    assert np.degrees(np.arccos(np.clip(r.t @ full.t, -1.0, 1.0))) < 1e-6  # same pose either way
    with pytest.raises(ValueError, match="planar_check"):
        estimate_relative_pose(s["p1"], s["p2"], K, planar_check="no")


def test_general_scene_is_not_reported_degenerate():
    for seed, motion in ((13, "forward"), (14, "random")):
        s = make_scene(seed, n=400, outlier_ratio=0.5, motion=motion)
        r = estimate_relative_pose(s["p1"], s["p2"], K, seed=0)
        assert r.degenerate is None and r.homography_ratio < 0.85


@pytest.mark.parametrize("solver,n", [("5pt", 4), ("8pt", 7)])
def test_too_few_points_is_reported(solver, n):
    s = make_scene(15, n=20, outlier_ratio=0.0)
    r = estimate_relative_pose(s["p1"][:n], s["p2"][:n], K, solver=solver)
    assert not r.success and r.degenerate == "too_few_points" and r.inliers.shape == (n,)


# --------------------------------------------------------------------------------------------- bad input
_P = np.random.default_rng(0).uniform(0, 400, (20, 2))


@pytest.mark.parametrize("kwargs,name", [
    (dict(pts1=np.where(np.arange(40).reshape(20, 2) == 3, np.nan, _P)), "pts1"),
    (dict(pts2=np.where(np.arange(40).reshape(20, 2) == 3, np.inf, _P)), "pts2"),
    (dict(pts2=_P[:19]), "pts1 and pts2"),
    (dict(pts1=np.zeros((20, 3))), "pts1"),
    (dict(pts1=np.zeros(20)), "pts1"),
    (dict(K1=np.zeros((3, 3))), "K1"),
    (dict(K1=np.eye(2)), "K1"),
    (dict(K2=np.diag([1.0, 0.0, 1.0])), "K2"),
    (dict(threshold=-1.0), "threshold"),
    (dict(confidence=1.5), "confidence"),
    (dict(max_iterations=0), "max_iterations"),
    (dict(solver="6pt"), "solver"),
    (dict(scores=np.ones(5)), "scores"),
    (dict(seed="x"), "seed"),
])
def test_bad_input_raises_value_error_naming_the_argument(kwargs, name):
    args = dict(pts1=_P, pts2=_P + 5.0, K1=K, K2=None)
    args.update(kwargs)
    with pytest.raises(ValueError, match=name):
        estimate_relative_pose(args.pop("pts1"), args.pop("pts2"), args.pop("K1"), args.pop("K2"), **args)


def test_bad_input_to_the_other_entry_points_raises():
    with pytest.raises(ValueError, match="pts2"):
        find_essential(_P, _P[:, :1], K)
    with pytest.raises(ValueError, match="K1"):
        find_essential(_P, _P, np.ones((3, 3)))
    with pytest.raises(ValueError, match="solver"):
        find_fundamental(_P, _P, solver="5pt")
    with pytest.raises(ValueError, match="E"):
        recover_pose(np.full((3, 3), np.nan), _P, _P, K)
    with pytest.raises(ValueError, match="mask"):
        recover_pose(np.eye(3), _P, _P, K, mask=np.ones(3, bool))


# ------------------------------------------------------------------------------------ other entry points
def test_recover_pose_returns_the_true_pose_with_the_right_sign():
    s = make_scene(16, n=200, outlier_ratio=0.0, sigma=0.0)
    R, t = s["R"], s["t"]
    E = np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]]) @ R
    for sign in (1.0, -1.0):  # the sign of E does not matter
        Rr, tr, front, count = recover_pose(sign * E, s["p1"], s["p2"], K)
        assert rot_err(Rr, R) < 1e-6 and dir_err(tr, t) < 1e-6
        assert count == 200 and front.all()
    mask = np.zeros(200, bool)
    mask[:50] = True
    _, _, front, count = recover_pose(E, s["p1"], s["p2"], K, mask=mask)
    assert count == 50 and not front[50:].any()


def test_find_essential_returns_an_essential_matrix_and_its_inliers():
    s = make_scene(17, n=400, outlier_ratio=0.5)
    r = find_essential(s["p1"], s["p2"], K, seed=0)
    assert r.success
    sv = np.linalg.svd(r.E, compute_uv=False)
    assert np.isclose(sv[0], sv[1], rtol=1e-6) and sv[2] < 1e-9 * sv[0]
    tp = (r.inliers & s["labels"]).sum()
    assert tp / r.inliers.sum() > 0.95 and tp / s["labels"].sum() > 0.9
    Rr, tr, _, _ = recover_pose(r.E, s["p1"], s["p2"], K, mask=r.inliers)
    assert rot_err(Rr, s["R"]) < 1.0


@pytest.mark.parametrize("solver", ["7pt", "8pt"])
def test_find_fundamental_recovers_F(solver):
    s = make_scene(18, n=400, outlier_ratio=0.4)
    R, t = s["R"], s["t"]
    E = np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]]) @ R
    Ftrue = np.linalg.inv(K).T @ E @ np.linalg.inv(K)
    r = find_fundamental(s["p1"], s["p2"], threshold=1.0, solver=solver, seed=0)
    assert r.success and np.isclose(np.linalg.norm(r.F), 1.0)
    assert abs(np.linalg.det(r.F)) < 1e-10
    tp = (r.inliers & s["labels"]).sum()
    # F is less constrained than E: at 1 px (2 sigma) ~90% of the true inliers are within the band
    assert tp / r.inliers.sum() > 0.95 and tp / s["labels"].sum() > 0.85
    # the true inliers are within noise of the estimated F (Sampson, pixels)
    d = sampson_distance(r.F, s["p1"][s["labels"]], s["p2"][s["labels"]])
    d_true = sampson_distance(Ftrue, s["p1"][s["labels"]], s["p2"][s["labels"]])
    assert np.median(d) < 1.5 * np.median(d_true) + 0.05


def test_find_fundamental_too_few_points_is_reported():
    r = find_fundamental(_P[:6], _P[:6] + 1.0)
    assert not r.success and r.degenerate == "too_few_points"


def test_options_dataclasses_default_to_the_keyword_api_and_change_only_what_they_name():
    import dataclasses

    from ransac import FundamentalOptions, RelativePoseOptions
    from ransac.two_view import DEFAULT_RELATIVE_POSE_OPTIONS

    s = make_scene(21, n=300, outlier_ratio=0.3)
    a = estimate_relative_pose(s["p1"], s["p2"], K, seed=0)
    b = estimate_relative_pose(s["p1"], s["p2"], K, seed=0, options=RelativePoseOptions())
    assert np.array_equal(a.R, b.R) and np.array_equal(a.t, b.t) and np.array_equal(a.inliers, b.inliers)
    c = estimate_relative_pose(s["p1"], s["p2"], K, seed=0,
                               options=dataclasses.replace(DEFAULT_RELATIVE_POSE_OPTIONS, no_motion_static_fraction=0.0))
    assert not c.success and c.degenerate == "no_motion"
    f0 = find_fundamental(s["p1"], s["p2"], seed=0)
    f1 = find_fundamental(s["p1"], s["p2"], seed=0, options=FundamentalOptions())
    assert np.array_equal(f0.F, f1.F)
    with pytest.raises(dataclasses.FrozenInstanceError):
        DEFAULT_RELATIVE_POSE_OPTIONS.front_band = 1.0
    with pytest.raises(ValueError, match="options must be a RelativePoseOptions"):
        estimate_relative_pose(s["p1"], s["p2"], K, options={"front_band": 1.0})
    with pytest.raises(ValueError, match="options must be a FundamentalOptions"):
        find_fundamental(s["p1"], s["p2"], options=RelativePoseOptions())
