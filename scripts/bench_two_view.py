#!/usr/bin/env python
"""Two-view relative-pose benchmark: ours (5pt, 8pt) vs OpenCV, pycolmap and PoseLib, in one run.

Synthetic calibrated problems: 640x480 images, f = 800 px, depths 2-30 m, "forward" (driving-like) and
"random" motion, Gaussian noise sigma = 0.5 px on inliers, outliers uniform in both images, outlier ratios
0.1..0.8, N = 200 / 1000 / 4000 correspondences. Every method sees the identical inputs (fixed seeds), runs
single-threaded, threshold 1 px, confidence 0.999. Reported per cell and method: median and 90th-percentile
rotation error and translation-direction error (degrees, sign included), success rate (both < 5 deg), inlier
precision / recall against the generator's labels, median milliseconds per call, and time ratios against
cv2 USAC_MAGSAC and PoseLib.  Also µs per minimal five-point solve and per scored hypothesis.

    python scripts/bench_two_view.py --quick
    python scripts/bench_two_view.py --trials 10 --json bench.json
"""
from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS",
           "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

W, H, F = 640, 480, 800.0
K = np.array([[F, 0.0, W / 2], [0.0, F, H / 2], [0.0, 0.0, 1.0]])
SIGMA = 0.5
THRESHOLD = 1.0
CONFIDENCE = 0.999


# ----------------------------------------------------------------------------------------------- problems
def _rotation(axis_angle: np.ndarray) -> np.ndarray:
    theta = float(np.linalg.norm(axis_angle))
    if theta < 1e-12:
        return np.eye(3)
    k = axis_angle / theta
    Kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(theta) * Kx + (1 - np.cos(theta)) * Kx @ Kx


def make_motion(rng: np.random.Generator, motion: str) -> tuple[np.ndarray, np.ndarray]:
    """(R, t) with X2 = R @ X1 + t (camera 2 from camera 1); |t| = 1, or 0.05 for "small" (random motion
    with a 5 cm baseline: 2-30 m depths give 1-20 px of parallax, a weakly determined pose)."""
    if motion == "forward":
        # driving: ~1 m forward, small lateral/vertical drift, a few degrees of yaw, little pitch/roll
        R = _rotation(np.array([rng.uniform(-1, 1), rng.uniform(-5, 5), rng.uniform(-1, 1)]) * np.pi / 180)
        C = np.array([rng.normal(0, 0.1), rng.normal(0, 0.05), 1.0])
    elif motion in ("random", "small"):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        R = _rotation(axis * rng.uniform(2, 15) * np.pi / 180)
        C = rng.normal(size=3)
    else:
        raise ValueError(motion)
    C /= np.linalg.norm(C)
    if motion == "small":
        C *= 0.05
    return R, -R @ C


def make_problem(seed: int, n: int, outlier_ratio: float, motion: str) -> dict:
    """One problem: pixels p1, p2 (n, 2), inlier labels, true (R, t). Deterministic in ``seed``."""
    rng = np.random.default_rng(seed)
    R, t = make_motion(rng, motion)
    n_out = int(round(n * outlier_ratio))
    n_in = n - n_out
    Kinv = np.linalg.inv(K)
    pts1, pts2 = [], []
    have = 0
    while have < n_in:
        m = 4 * (n_in - have) + 16
        u = np.column_stack([rng.uniform(0, W, m), rng.uniform(0, H, m), np.ones(m)])
        depth = rng.uniform(2.0, 30.0, m)
        X1 = (u @ Kinv.T) * depth[:, None]
        X2 = X1 @ R.T + t
        ok = X2[:, 2] > 0.5
        x2 = (X2[ok] / X2[ok, 2:3]) @ K.T
        inside = (x2[:, 0] >= 0) & (x2[:, 0] < W) & (x2[:, 1] >= 0) & (x2[:, 1] < H)
        pts1.append(u[ok][inside, :2])
        pts2.append(x2[inside, :2])
        have += int(inside.sum())
    p1 = np.concatenate(pts1)[:n_in] + rng.normal(0, SIGMA, (n_in, 2))
    p2 = np.concatenate(pts2)[:n_in] + rng.normal(0, SIGMA, (n_in, 2))
    o1 = np.column_stack([rng.uniform(0, W, n_out), rng.uniform(0, H, n_out)])
    o2 = np.column_stack([rng.uniform(0, W, n_out), rng.uniform(0, H, n_out)])
    p1 = np.concatenate([p1, o1])
    p2 = np.concatenate([p2, o2])
    labels = np.concatenate([np.ones(n_in, bool), np.zeros(n_out, bool)])
    perm = rng.permutation(n)
    return {"p1": np.ascontiguousarray(p1[perm]), "p2": np.ascontiguousarray(p2[perm]),
            "labels": labels[perm], "R": R, "t": t / np.linalg.norm(t)}


# ------------------------------------------------------------------------------------------------ methods
def _ours(solver, max_iterations):
    import ransac

    def run(p1, p2, seed):
        res = ransac.estimate_relative_pose(p1, p2, K, threshold=THRESHOLD, confidence=CONFIDENCE,
                                            max_iterations=max_iterations, solver=solver, seed=seed)
        info = {"iters": res.num_iterations, "models": res.num_models}
        if not res.success:
            return None, None, res.inliers, info
        return res.R, res.t, res.inliers, info
    return run


def _cv2(method_name):
    import cv2

    method = getattr(cv2, method_name)

    def run(p1, p2, seed):
        cv2.setRNGSeed(int(seed))
        E, mask = cv2.findEssentialMat(p1, p2, K, method=method, prob=CONFIDENCE, threshold=THRESHOLD)
        if E is None or E.shape[0] < 3:
            return None, None, None, {}
        E = E[:3]
        _, R, t, mask2 = cv2.recoverPose(E, p1, p2, K, mask=mask.copy())
        inl = mask.ravel() > 0
        return R, t.ravel(), inl, {}
    return run


def _pycolmap():
    import pycolmap

    cam = pycolmap.Camera(model="PINHOLE", width=W, height=H, params=[F, F, W / 2, H / 2])

    def run(p1, p2, seed):
        opt = pycolmap.RANSACOptions()
        opt.max_error = THRESHOLD
        opt.confidence = CONFIDENCE
        opt.random_seed = int(seed)
        opt.num_threads = 1 if hasattr(opt, "num_threads") else None
        r = pycolmap.estimate_relative_pose(cam, p1, cam, p2, opt)
        if r is None:
            return None, None, None, {}
        mask = np.asarray(r["inlier_mask"], bool).ravel()
        rr = pycolmap.refine_relative_pose(r["cam2_from_cam1"], cam, p1, cam, p2, mask)
        pose = (rr or r)["cam2_from_cam1"]
        return pose.rotation.matrix(), np.asarray(pose.translation), mask, {}
    return run


def _poselib():
    import poselib

    cam = {"model": "PINHOLE", "width": W, "height": H, "params": [F, F, W / 2, H / 2]}

    def run(p1, p2, seed):
        pose, info = poselib.estimate_relative_pose(
            p1, p2, cam, cam, {"max_epipolar_error": THRESHOLD, "success_prob": CONFIDENCE, "seed": int(seed)}, {})
        mask = np.asarray(info["inliers"], bool)
        return np.asarray(pose.R), np.asarray(pose.t), mask, {"iters": info["iterations"]}
    return run


def available_methods(names) -> dict:
    makers = {
        # the 5pt cap matches PoseLib's and pycolmap's default (100000); 8pt keeps the API default 10000
        # (0.2^8 makes 80% outliers hopeless for an 8-point sampler at any affordable cap)
        "ours-5pt": lambda: _ours("5pt", 100000),
        "ours-8pt": lambda: _ours("8pt", 10000),
        "cv2-RANSAC": lambda: _cv2("RANSAC"),
        "cv2-MAGSAC": lambda: _cv2("USAC_MAGSAC"),
        "pycolmap": _pycolmap,
        "poselib": _poselib,
    }
    out = {}
    for name in names:
        try:
            out[name] = makers[name]()
        except Exception as exc:  # a yardstick not installed: skip it, say so
            print(f"# {name}: not available ({type(exc).__name__}: {exc})")
    return out


def versions() -> dict:
    v = {"python": platform.python_version(), "numpy": np.__version__, "machine": platform.machine(),
         "processor": platform.processor() or platform.machine()}
    for mod in ("numba", "cv2", "pycolmap", "poselib", "scipy"):
        try:
            m = __import__(mod)
            v[mod] = getattr(m, "__version__", "?")
        except Exception:
            v[mod] = "absent"
    try:
        import ransac
        v["ransac"] = ransac.__version__
    except Exception:
        pass
    return v


# -------------------------------------------------------------------------------------------------- scoring
def rot_err_deg(Ra, Rb) -> float:
    c = (np.trace(Ra @ Rb.T) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def dir_err_deg(ta, tb) -> float:
    na, nb = np.linalg.norm(ta), np.linalg.norm(tb)
    if na == 0 or nb == 0:
        return 180.0
    return float(np.degrees(np.arccos(np.clip(ta @ tb / (na * nb), -1.0, 1.0))))


def run_cell(methods, motion, n, ratio, trials, base_seed) -> dict:
    rows = {name: {"rot": [], "tra": [], "ms": [], "prec": [], "rec": [], "iters": [], "models": []}
            for name in methods}
    for k in range(trials):
        seed = base_seed + 1000 * k
        prob = make_problem(seed, n, ratio, motion)
        for name, fn in methods.items():
            t0 = time.perf_counter()
            try:
                R, t, inl, info = fn(prob["p1"], prob["p2"], seed)
            except Exception as exc:  # a failure is a failed trial, not a crashed benchmark
                print(f"# {name} raised {type(exc).__name__}: {exc}", file=sys.stderr)
                R, t, inl, info = None, None, None, {}
            dt = time.perf_counter() - t0
            r = rows[name]
            r["ms"].append(dt * 1e3)
            if R is None:
                r["rot"].append(180.0)
                r["tra"].append(180.0)
            else:
                r["rot"].append(rot_err_deg(np.asarray(R), prob["R"]))
                r["tra"].append(dir_err_deg(np.asarray(t, float).ravel(), prob["t"]))
            if inl is not None and len(inl) == n:
                inl = np.asarray(inl, bool)
                tp = float((inl & prob["labels"]).sum())
                r["prec"].append(tp / max(inl.sum(), 1))
                r["rec"].append(tp / max(prob["labels"].sum(), 1))
            if info.get("iters") is not None:
                r["iters"].append(info["iters"])
            if info.get("models") is not None:
                r["models"].append(info["models"])
    out = {}
    for name, r in rows.items():
        rot, tra = np.array(r["rot"]), np.array(r["tra"])
        out[name] = {
            "rot_med": float(np.median(rot)), "rot_p90": float(np.percentile(rot, 90)),
            "t_med": float(np.median(tra)), "t_p90": float(np.percentile(tra, 90)),
            "success": float(np.mean((rot < 5) & (tra < 5))),
            "precision": float(np.mean(r["prec"])) if r["prec"] else float("nan"),
            "recall": float(np.mean(r["rec"])) if r["rec"] else float("nan"),
            "ms_med": float(np.median(r["ms"])),
            "iters_med": float(np.median(r["iters"])) if r["iters"] else float("nan"),
            "models_med": float(np.median(r["models"])) if r["models"] else float("nan"),
        }
    return out


def micro_timings(repeats: int = 5) -> dict:
    """µs per minimal five-point solve and per scored hypothesis (our kernels, N = 1000, 50% outliers)."""
    out = {}
    try:
        from ransac.models.essential import EssentialModel
    except Exception as exc:
        return {"error": f"{type(exc).__name__}: {exc}"}
    prob = make_problem(7, 1000, 0.5, "forward")
    Kinv = np.linalg.inv(K)
    x1 = np.c_[prob["p1"], np.ones(1000)] @ Kinv.T
    x2 = np.c_[prob["p2"], np.ones(1000)] @ Kinv.T
    data = np.ascontiguousarray(np.c_[x1[:, :2], x2[:, :2]])
    rng = np.random.default_rng(0)
    for solver in ("5pt", "8pt"):
        model = EssentialModel(solver=solver)
        B = 2000
        samples = np.argsort(rng.random((B, 1000)), axis=1)[:, :model.sample_size]
        model.minimal_fit(data, samples[:10])  # compile / warm
        best = np.inf
        for _ in range(repeats):
            t0 = time.perf_counter()
            models, owner = model.minimal_fit(data, samples)
            best = min(best, time.perf_counter() - t0)
        out[f"{solver}_us_per_sample"] = best / B * 1e6
        out[f"{solver}_models_per_sample"] = len(models) / B
    model = EssentialModel(solver="5pt")
    models, _ = model.minimal_fit(data, samples[:200, :5])
    thr = THRESHOLD / F
    if hasattr(model, "score"):
        for M in (16, len(models)):
            sub = np.ascontiguousarray(models[:M])
            model.score(sub, data, thr, "msac")
            best = np.inf
            for _ in range(repeats):
                t0 = time.perf_counter()
                model.score(sub, data, thr, "msac")
                best = min(best, time.perf_counter() - t0)
            out[f"score_us_per_hypothesis_M{M}_N1000"] = best / M * 1e6
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        model.residuals(models[:16], data)
        best = min(best, time.perf_counter() - t0)
    out["residuals_us_per_hypothesis_M16_N1000"] = best / 16 * 1e6
    return out


def fmt(x, nd=2):
    return "  nan" if x != x else f"{x:.{nd}f}"


def print_table(results):
    hdr = (f"{'motion':8} {'N':>5} {'out':>4} {'method':11} {'R med':>6} {'R p90':>6} {'t med':>6} {'t p90':>6} "
           f"{'succ':>5} {'prec':>5} {'rec':>5} {'ms':>8} {'iters':>6} {'xMAGSAC':>7} {'xPoseLib':>8} {'R/PL':>5} {'t/PL':>5}")
    print(hdr)
    print("-" * len(hdr))
    for cell in results:
        ref_m = cell["methods"].get("cv2-MAGSAC", {}).get("ms_med", float("nan"))
        pl = cell["methods"].get("poselib", {})
        ref_p = pl.get("ms_med", float("nan"))
        for name, m in cell["methods"].items():
            rr = m["rot_med"] / pl["rot_med"] if pl and pl["rot_med"] > 0 else float("nan")
            tr = m["t_med"] / pl["t_med"] if pl and pl["t_med"] > 0 else float("nan")
            print(f"{cell['motion']:8} {cell['n']:5d} {cell['outliers']:4.1f} {name:11} {fmt(m['rot_med'], 3):>6} "
                  f"{fmt(m['rot_p90'], 3):>6} {fmt(m['t_med'], 3):>6} {fmt(m['t_p90'], 3):>6} {fmt(m['success']):>5} "
                  f"{fmt(m['precision']):>5} {fmt(m['recall']):>5} {fmt(m['ms_med'], 1):>8} "
                  f"{fmt(m['iters_med'], 0):>6} {fmt(m['ms_med'] / ref_m):>7} {fmt(m['ms_med'] / ref_p):>8} "
                  f"{fmt(rr):>5} {fmt(tr):>5}")
        print()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small subset: forward motion, N=1000, 50%% and 80%% outliers, 5 trials")
    ap.add_argument("--trials", type=int, default=10, help="problems per cell (default 10)")
    ap.add_argument("--motion", nargs="+", default=["forward", "random"], choices=["forward", "random", "small"],
                    help="forward (driving), random, small (random, 5 cm baseline; not in the default run)")
    ap.add_argument("--n", nargs="+", type=int, default=[200, 1000, 4000])
    ap.add_argument("--outliers", nargs="+", type=float, default=[0.1, 0.3, 0.5, 0.7, 0.8])
    ap.add_argument("--methods", nargs="+",
                    default=["ours-5pt", "ours-8pt", "cv2-RANSAC", "cv2-MAGSAC", "pycolmap", "poselib"])
    ap.add_argument("--seed", type=int, default=12345)
    ap.add_argument("--json", type=Path, default=None, help="also write the results here")
    ap.add_argument("--no-micro", action="store_true", help="skip the per-solve / per-hypothesis timings")
    args = ap.parse_args(argv)
    if args.quick:
        args.motion, args.n, args.outliers = ["forward"], [1000], [0.5, 0.8]
        args.trials = min(args.trials, 5)

    try:
        import cv2
        cv2.setNumThreads(1)
    except ImportError:
        pass
    vers = versions()
    print("# versions: " + ", ".join(f"{k}={v}" for k, v in vers.items()))
    print(f"# single-threaded; threshold {THRESHOLD} px, confidence {CONFIDENCE}, sigma {SIGMA} px, "
          f"{args.trials} trials per cell, base seed {args.seed}")
    print("# max iterations: ours-5pt 100000 (= PoseLib/pycolmap defaults), ours-8pt 10000, cv2 default (1000); "
          "errors in degrees (t: direction, sign included); ms = median wall time per call incl. recoverPose / "
          "refinement; xMAGSAC / xPoseLib = time ratios; R/PL, t/PL = median-error ratios vs PoseLib")
    methods = available_methods(args.methods)

    # warm-up (numba compilation, caches) on a throw-away problem, not timed
    warm = make_problem(1, 300, 0.3, "forward")
    for name, fn in methods.items():
        try:
            fn(warm["p1"], warm["p2"], 0)
        except Exception as exc:
            print(f"# warm-up of {name} raised {type(exc).__name__}: {exc}")

    results = []
    t_all = time.perf_counter()
    for motion in args.motion:
        for n in args.n:
            for ratio in args.outliers:
                base = args.seed + int(n) * 7 + int(round(ratio * 100)) * 13 + {"forward": 0, "random": 999, "small": 1998}[motion]
                cell = run_cell(methods, motion, n, ratio, args.trials, base)
                results.append({"motion": motion, "n": n, "outliers": ratio, "methods": cell})
                print(f"# done {motion} N={n} outliers={ratio} ({time.perf_counter() - t_all:.0f} s)",
                      file=sys.stderr)
    print_table(results)
    micro = {} if args.no_micro else micro_timings()
    if micro:
        print("# micro timings (best of 5, single thread): " +
              ", ".join(f"{k}={v:.2f}" if isinstance(v, float) else f"{k}={v}" for k, v in micro.items()))
    if args.json:
        args.json.write_text(json.dumps({"versions": vers, "trials": args.trials, "results": results,
                                         "micro": micro}, indent=1))
    print(f"# total {time.perf_counter() - t_all:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
