"""Two-view estimators on real data (skipped where ../shared/data is absent).

- strecha_herzjesu_P8: SIFT matches on quarter-resolution images, relative pose vs the ground-truth
  cameras (R = camera-to-world, C = centre: R_ji = R_j^T R_i, t_ji = R_j^T (C_i - C_j); see PROVENANCE.md).
- adelaidermf_F_labelled: find_fundamental inliers vs the hand labels (label >= 1 inlier, 0 outlier).
"""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from ransac import estimate_relative_pose, find_fundamental
from tests.conftest import shared_data

SCALE = 0.25
PAIRS = [(0, 1), (3, 4), (5, 6), (2, 4)]


def _camera(root, i):
    v = np.array((root / "gt_dense_cameras" / f"{i:04d}.jpg.camera").read_text().split(), dtype=np.float64)
    return v[:9].reshape(3, 3), v[12:21].reshape(3, 3), v[21:24]


@pytest.fixture(scope="module")
def herzjesu():
    root = shared_data("strecha_herzjesu_P8")
    sift = cv2.SIFT_create(nfeatures=3000)
    feats = {}
    for i in sorted({k for p in PAIRS for k in p}):
        im = cv2.imread(str(root / "images" / f"{i:04d}.jpg"), cv2.IMREAD_GRAYSCALE)
        im = cv2.resize(im, None, fx=SCALE, fy=SCALE, interpolation=cv2.INTER_AREA)
        feats[i] = sift.detectAndCompute(im, None)
    return root, feats


def _matches(feats, i, j):
    (k1, d1), (k2, d2) = feats[i], feats[j]
    good = [(a, b) for a, b in cv2.BFMatcher().knnMatch(d1, d2, k=2) if a.distance < 0.8 * b.distance]
    p1 = np.array([k1[a.queryIdx].pt for a, _ in good])
    p2 = np.array([k2[a.trainIdx].pt for a, _ in good])
    ratio = np.array([a.distance / b.distance for a, b in good])
    return p1, p2, ratio


def _rot_err(Ra, Rb):
    return float(np.degrees(np.arccos(np.clip((np.trace(Ra @ Rb.T) - 1) / 2, -1, 1))))


def _dir_err(a, b):
    return float(np.degrees(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1))))


@pytest.mark.parametrize("pair", PAIRS)
def test_herzjesu_relative_pose_matches_the_ground_truth_cameras(herzjesu, pair):
    root, feats = herzjesu
    i, j = pair
    p1, p2, ratio = _matches(feats, i, j)
    K, Ri, Ci = _camera(root, i)
    _, Rj, Cj = _camera(root, j)
    Ks = K.copy()
    Ks[0, 0] *= SCALE
    Ks[1, 1] *= SCALE
    Ks[0, 2] = (K[0, 2] + 0.5) * SCALE - 0.5  # pixel-centre convention of cv2.resize
    Ks[1, 2] = (K[1, 2] + 0.5) * SCALE - 0.5
    R_gt = Rj.T @ Ri
    t_gt = Rj.T @ (Ci - Cj)
    r = estimate_relative_pose(p1, p2, Ks, seed=0, scores=-ratio)
    assert r.success
    # measured here: rotation 0.03-0.07 deg, translation direction 0.1-0.2 deg (cv2 RANSAC: 0.1-1.5 / 0.4-2.1)
    assert _rot_err(r.R, R_gt) < 0.3
    assert _dir_err(r.t, t_gt) < 1.0
    assert r.cheirality_count > 0.9 * r.num_inliers


ADELAIDE = ["bonhall", "elderhallb", "glasscasea", "johnssonb", "ladysymon", "napierb", "nese",
            "oldclassicswing", "sene", "unihouse"]


@pytest.fixture(scope="module")
def adelaide():
    return shared_data("adelaidermf_F_labelled")


@pytest.mark.parametrize("solver", ["7pt", "8pt"])
def test_adelaide_fundamental_inliers_match_the_labels(adelaide, solver):
    precision, recall = [], []
    for scene in ADELAIDE:
        a = np.loadtxt(adelaide / f"{scene}_pts.txt")
        labels = a[:, 6] > 0
        r = find_fundamental(a[:, 0:2], a[:, 3:5], threshold=1.0, solver=solver, seed=0)
        assert r.success, scene
        tp = (r.inliers & labels).sum()
        precision.append(tp / max(r.inliers.sum(), 1))
        recall.append(tp / labels.sum())
    precision, recall = np.array(precision), np.array(recall)
    # measured here (8pt): precision 0.97-1.00, recall 0.85-0.99 per scene; some label-0 points are
    # consistent with F (PROVENANCE.md), so precision cannot be exactly 1
    assert precision.min() > 0.9 and precision.mean() > 0.95
    assert recall.min() > 0.75 and recall.mean() > 0.85


def _mean_f1(root, threshold, **kw):
    f1 = []
    for scene in ADELAIDE:
        a = np.loadtxt(root / f"{scene}_pts.txt")
        labels = a[:, 6] > 0
        r = find_fundamental(a[:, 0:2], a[:, 3:5], threshold=threshold, seed=0, **kw)
        tp = (r.inliers & labels).sum()
        p, q = tp / max(r.inliers.sum(), 1), tp / labels.sum()
        f1.append(2 * p * q / (p + q))
    return float(np.mean(f1))


def test_adelaide_f1_with_the_sampson_polished_F():
    # measured here (seed 0): mean F1 0.9615 at 1 px, 0.9788 at 2 px (linear eight-point refits before:
    # 0.9550 / 0.9807 -- scripts/bench_f_labelled.py; cv2 USAC_ACCURATE 0.9621 / 0.9812)
    assert _mean_f1(adelaide_root(), 1.0) > 0.958


def test_adelaide_magsac_f1_holds_at_a_threshold_three_times_too_large():
    # measured here (seed 0 and seeds 0-2): best F1 at 3 px (0.9845 over seeds 0-2); at 9 px 0.979
    root = adelaide_root()
    assert _mean_f1(root, 9.0, scoring="magsac") > _mean_f1(root, 3.0, scoring="magsac") - 0.01


def adelaide_root():
    return shared_data("adelaidermf_F_labelled")
