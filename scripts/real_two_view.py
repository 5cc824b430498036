#!/usr/bin/env python
"""Real-data two-view report: our estimators vs OpenCV / PoseLib / pycolmap on identical inputs.

1. strecha_herzjesu_P8: all 28 pairs (``--pairs short``: 0-1 .. 6-7, 2-4, 0-2) at each ``--scales`` image
   scale (default quarter and half resolution); SIFT (nfeatures 3000, ratio 0.8) on the resized images, K
   scaled as in tests/test_two_view_real.py.  Methods: ours ``estimate_relative_pose(seed=0,
   scores=-ratio)``; cv2 ``findEssentialMat`` (RANSAC, USAC_MAGSAC; 1 px, prob 0.999, setRNGSeed(0)) +
   ``recoverPose``; PoseLib and pycolmap (1 px) where importable.  Per pair: rotation error and
   translation-direction error (deg) vs the ground-truth cameras (GT rotations projected onto SO(3), angle by
   atan2, see rot_err), inliers (ours: num_inliers; cv2: the
   recoverPose count, i.e. E inliers in front of both cameras; PoseLib / pycolmap: their inlier masks), ms.
   A failed estimate counts as 180 deg.  Then the median per method and scale.
2. adelaidermf_F_labelled: 10 scenes; ours ``find_fundamental(solver="7pt" / "8pt", threshold=1.0, seed=0)``
   and cv2 ``findFundamentalMat`` (USAC_MAGSAC, FM_RANSAC; 1 px, 0.999): precision / recall of the inlier
   mask vs the labels (label >= 1 inlier), ms.  Then the mean per method.

Single-threaded (cv2.setNumThreads(1), BLAS/numba threads 1); every method is warmed up once (numba
compilation) before timing; ms = median wall time of --repeat calls (the results are seeded, so identical).

    .venv/bin/python scripts/real_two_view.py [--repeat 3] [--scales 0.25 0.5] [--pairs all|short]
        [--no-adelaide] [--json real_two_view.json]
"""
from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import itertools  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import ransac  # noqa: E402
from scripts.bench_two_view import versions  # noqa: E402
from tests.conftest import SHARED_DATA  # noqa: E402
from tests.test_two_view_real import ADELAIDE, SCALE, _camera, _dir_err, _matches  # noqa: E402

SHORT_PAIRS = [(i, i + 1) for i in range(7)] + [(2, 4), (0, 2)]
ALL_PAIRS = list(itertools.combinations(range(8), 2))
PAIRS = SHORT_PAIRS
THRESHOLD, CONF = 1.0, 0.999


def scaled_K(K, scale=SCALE):
    """K for the cv2.resize(fx=fy=scale) image (pixel-centre convention, as in the test)."""
    Ks = K.copy()
    Ks[0, 0] *= scale
    Ks[1, 1] *= scale
    Ks[0, 2] = (K[0, 2] + 0.5) * scale - 0.5
    Ks[1, 2] = (K[1, 2] + 0.5) * scale - 0.5
    return Ks


def _nearest_rotation(R):
    U, _, Vt = np.linalg.svd(R)
    return U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt


def rot_err(R, R_gt):
    """Angle of R R_gt^T (deg) by atan2(sin, cos): the GT rotations are orthonormal only to ~1e-6, which through
    the test's arccos((tr - 1) / 2) alone gives a floor of up to 0.057 deg (0 after clipping on pair 2-3)."""
    M = np.asarray(R) @ R_gt.T
    s = np.linalg.norm([M[2, 1] - M[1, 2], M[0, 2] - M[2, 0], M[1, 0] - M[0, 1]]) / 2
    return float(np.degrees(np.arctan2(s, (np.trace(M) - 1) / 2)))


# --------------------------------------------------------------------------- relative pose (calibrated)
# each: (p1, p2, K, ratio, wh) -> (R, t, n_inliers) or None
def _ours_E(p1, p2, K, ratio, wh):
    r = ransac.estimate_relative_pose(p1, p2, K, seed=0, scores=-ratio)
    return (r.R, r.t, r.num_inliers) if r.success else None


def _cv2_E(method):
    def run(p1, p2, K, ratio, wh):
        cv2.setRNGSeed(0)
        try:  # a few wide-baseline pairs (0-7: 67 matches) make OpenCV's five-point polynomial solver assert
            E, mask = cv2.findEssentialMat(p1, p2, K, method=method, prob=CONF, threshold=THRESHOLD)
        except cv2.error:
            return None
        if E is None or E.shape[0] < 3:
            return None
        n, R, t, _ = cv2.recoverPose(E[:3], p1, p2, K, mask=mask.copy())
        return R, t.ravel(), int(n)
    return run


def _poselib_E():
    import poselib

    def run(p1, p2, K, ratio, wh):
        cam = {"model": "PINHOLE", "width": wh[0], "height": wh[1],
               "params": [K[0, 0], K[1, 1], K[0, 2], K[1, 2]]}
        pose, info = poselib.estimate_relative_pose(
            p1, p2, cam, cam, {"max_epipolar_error": THRESHOLD, "success_prob": CONF, "seed": 0}, {})
        return np.asarray(pose.R), np.asarray(pose.t), int(np.sum(info["inliers"]))
    return run


def _pycolmap_E():
    import pycolmap

    def run(p1, p2, K, ratio, wh):
        cam = pycolmap.Camera(model="PINHOLE", width=wh[0], height=wh[1],
                              params=[K[0, 0], K[1, 1], K[0, 2], K[1, 2]])
        opt = pycolmap.RANSACOptions()
        opt.max_error, opt.confidence, opt.random_seed = THRESHOLD, CONF, 0
        r = pycolmap.estimate_relative_pose(cam, p1, cam, p2, opt)
        if r is None:
            return None
        mask = np.asarray(r["inlier_mask"], bool).ravel()
        rr = pycolmap.refine_relative_pose(r["cam2_from_cam1"], cam, p1, cam, p2, mask)
        pose = (rr or r)["cam2_from_cam1"]
        return pose.rotation.matrix(), np.asarray(pose.translation), int(mask.sum())
    return run


def e_methods():
    out = {"ours-5pt": _ours_E, "cv2-RANSAC": _cv2_E(cv2.RANSAC), "cv2-MAGSAC": _cv2_E(cv2.USAC_MAGSAC)}
    for name, make in (("poselib", _poselib_E), ("pycolmap", _pycolmap_E)):
        try:
            out[name] = make()
        except ImportError as exc:
            print(f"# {name}: not importable ({exc}), skipped")
    return out


# ------------------------------------------------------------------------------ fundamental (uncalibrated)
def _ours_F(solver):
    def run(p1, p2):
        r = ransac.find_fundamental(p1, p2, threshold=THRESHOLD, solver=solver, seed=0)
        return r.inliers if r.success else None
    return run


def _cv2_F(method):
    def run(p1, p2):
        cv2.setRNGSeed(0)
        F, mask = cv2.findFundamentalMat(p1, p2, method, THRESHOLD, CONF)
        return None if F is None or mask is None else mask.ravel() > 0
    return run


F_METHODS = {"ours-7pt": _ours_F("7pt"), "ours-8pt": _ours_F("8pt"),
             "cv2-MAGSAC": _cv2_F(cv2.USAC_MAGSAC), "cv2-RANSAC": _cv2_F(cv2.FM_RANSAC)}


def timed(fn, args, repeat):
    ms, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn(*args)
        ms.append((time.perf_counter() - t0) * 1e3)
    return out, float(np.median(ms))


# ----------------------------------------------------------------------------------------------- runs
def run_herzjesu(repeat, scale=SCALE, pairs=PAIRS, warm=True):
    root = SHARED_DATA / "strecha_herzjesu_P8"
    sift = cv2.SIFT_create(nfeatures=3000)
    feats, wh = {}, None
    for i in sorted({k for p in pairs for k in p}):
        im = cv2.imread(str(root / "images" / f"{i:04d}.jpg"), cv2.IMREAD_GRAYSCALE)
        im = cv2.resize(im, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
        wh = (im.shape[1], im.shape[0])
        feats[i] = sift.detectAndCompute(im, None)
    methods = e_methods()
    rows = []
    for i, j in pairs:
        p1, p2, ratio = _matches(feats, i, j)
        K, Ri, Ci = _camera(root, i)
        _, Rj, Cj = _camera(root, j)
        Ks = scaled_K(K, scale)
        Ri, Rj = _nearest_rotation(Ri), _nearest_rotation(Rj)
        R_gt, t_gt = Rj.T @ Ri, Rj.T @ (Ci - Cj)
        for name, fn in methods.items():
            if warm:
                fn(p1, p2, Ks, ratio, wh)  # numba compilation / first-call costs, not timed
            out, ms = timed(fn, (p1, p2, Ks, ratio, wh), repeat)
            R, t, n = out if out is not None else (None, None, 0)
            rows.append({"scale": scale, "pair": f"{i}-{j}", "matches": len(p1), "method": name,
                         "rot_deg": rot_err(R, R_gt) if R is not None else 180.0,
                         "t_deg": _dir_err(np.asarray(t, float).ravel(), t_gt) if R is not None else 180.0,
                         "inliers": n, "ms": ms, "success": out is not None})
        warm = False
    summary = {m: {k: float(np.median([r[k] for r in rows if r["method"] == m]))
                   for k in ("rot_deg", "t_deg", "inliers", "ms")} for m in methods}
    return rows, summary


def run_adelaide(repeat):
    root = SHARED_DATA / "adelaidermf_F_labelled"
    rows, warm = [], True
    for scene in ADELAIDE:
        a = np.loadtxt(root / f"{scene}_pts.txt")
        p1, p2, labels = np.ascontiguousarray(a[:, 0:2]), np.ascontiguousarray(a[:, 3:5]), a[:, 6] > 0
        for name, fn in F_METHODS.items():
            if warm:
                fn(p1, p2)
            inl, ms = timed(fn, (p1, p2), repeat)
            inl = np.zeros(len(labels), bool) if inl is None else np.asarray(inl, bool)
            tp = int((inl & labels).sum())
            rows.append({"scene": scene, "n": len(labels), "labelled_inliers": int(labels.sum()), "method": name,
                         "precision": tp / max(int(inl.sum()), 1), "recall": tp / int(labels.sum()),
                         "inliers": int(inl.sum()), "ms": ms, "success": bool(inl.any())})
        warm = False
    summary = {m: {k: float(np.mean([r[k] for r in rows if r["method"] == m]))
                   for k in ("precision", "recall", "inliers", "ms")} for m in F_METHODS}
    return rows, summary


# ------------------------------------------------------------------------------------------------ report
def print_table(columns, rows, summary, summary_label):
    """A Markdown table: one row per result, then one ``summary_label`` row per method.

    ``columns``: (title, key, format) with format None for text (left-aligned) else a format spec; the
    summary rows fill the columns their method's summary has (and "method") and leave the others empty.
    """
    print("| " + " | ".join(c[0] for c in columns) + " |")
    print("| " + " | ".join("---" if c[2] is None else "---:" for c in columns) + " |")

    def cell(value, spec):
        return str(value) if spec is None else format(value, spec)

    for r in rows:
        print("| " + " | ".join(cell(r[k], f) for _, k, f in columns) + " |")
    for m, sm in summary.items():
        vals = [summary_label]
        for _, k, f in columns[1:]:
            if k == "method":
                vals.append(m)
            elif k in sm:  # summaries are means / medians: counts get no decimals
                vals.append(cell(sm[k], ".0f" if f == "d" else f))
            else:
                vals.append("")
        print("| " + " | ".join(vals) + " |")


def print_herzjesu(rows, summary):
    print_table([("pair", "pair", None), ("matches", "matches", "d"), ("method", "method", None),
                 ("R err (deg)", "rot_deg", ".3f"), ("t dir err (deg)", "t_deg", ".3f"),
                 ("inliers", "inliers", "d"), ("ms", "ms", ".1f")], rows, summary, "**median**")


def print_adelaide(rows, summary):
    print_table([("scene", "scene", None), ("N", "n", "d"), ("labelled inliers", "labelled_inliers", "d"),
                 ("method", "method", None), ("precision", "precision", ".3f"), ("recall", "recall", ".3f"),
                 ("inliers", "inliers", "d"), ("ms", "ms", ".1f")], rows, summary, "**mean**")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="timed calls per method and input (median ms)")
    ap.add_argument("--scales", type=float, nargs="+", default=[0.25, 0.5],
                    help="Herz-Jesu image scales (default 0.25 0.5)")
    ap.add_argument("--pairs", choices=["all", "short"], default="all",
                    help="Herz-Jesu pairs: all 28 (default) or the 9 short ones (consecutive, 2-4, 0-2)")
    ap.add_argument("--no-adelaide", action="store_true", help="skip the fundamental-matrix part")
    ap.add_argument("--json", type=Path, default=None, help="also write the results here")
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    vers = versions()
    pairs = ALL_PAIRS if args.pairs == "all" else SHORT_PAIRS
    print("# versions: " + ", ".join(f"{k}={v}" for k, v in vers.items()))
    print(f"# single-threaded; threshold {THRESHOLD} px, confidence {CONF}; ms = median of {args.repeat} calls "
          "after one warm-up call (includes recoverPose / refinement)")
    t0 = time.perf_counter()
    hz = {}
    for k, scale in enumerate(args.scales):
        print(f"\n## strecha_herzjesu_P8: relative pose vs ground truth (scale {scale:g}, SIFT, "
              f"{len(pairs)} pairs)\n")
        hz_rows, hz_sum = run_herzjesu(args.repeat, scale, pairs, warm=k == 0)
        print_herzjesu(hz_rows, hz_sum)
        hz[str(scale)] = {"rows": hz_rows, "median": hz_sum}
    print("\n## strecha_herzjesu_P8 medians (R err / t dir err, deg)\n")
    methods = list(next(iter(hz.values()))["median"]) if hz else []
    print("| method | " + " | ".join(f"scale {s}" for s in hz) + " |")
    print("| --- | " + " | ".join("---:" for _ in hz) + " |")
    for m in methods:
        print(f"| {m} | " + " | ".join(f"{v['median'][m]['rot_deg']:.4f} / {v['median'][m]['t_deg']:.4f}"
                                       for v in hz.values()) + " |")
    out = {"versions": vers, "threshold": THRESHOLD, "confidence": CONF, "repeat": args.repeat,
           "pairs": args.pairs, "herzjesu": hz}
    if not args.no_adelaide:
        print("\n## adelaidermf_F_labelled: fundamental-matrix inliers vs labels (label >= 1 = inlier)\n")
        ad_rows, ad_sum = run_adelaide(args.repeat)
        print_adelaide(ad_rows, ad_sum)
        out["adelaide"] = {"rows": ad_rows, "mean": ad_sum}
    print(f"\n# total {time.perf_counter() - t0:.1f} s")
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
