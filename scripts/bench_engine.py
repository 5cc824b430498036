#!/usr/bin/env python
"""Benchmark the RANSAC engine against what users would pick instead, on identical seeded data.

    python scripts/bench_engine.py            # full grid: 3 tasks x {50, 80}% outliers x {1k, 10k, 100k} points
    python scripts/bench_engine.py --quick    # 1k and 10k points, two problem instances per cell

Tasks and competitors (same threshold and confidence for everyone):

* 2-D line: ``ransac.fit_line`` vs ``skimage.measure.ransac(..., LineModelND)``; scikit-image
  stops adaptively with ``stop_probability=confidence``, given ``max_trials=100000``.
* 3-D plane: ``ransac.fit_plane`` vs ``pyransac3d.Plane().fit``; pyransac3d has no adaptive
  stopping, so it gets ``maxIteration = required_iterations(true inlier ratio, 3, confidence)``,
  exactly the number of samples that reaches the confidence (its best case).
* homography: ``ransac.find_homography`` vs ``cv2.findHomography`` with ``cv2.RANSAC`` and
  ``cv2.USAC_MAGSAC``, ``maxIters=100000``, ``confidence=confidence`` (both stop adaptively).

A yardstick whose package is not installed is skipped with one line naming it; the rest runs.

Per cell: parameter error (RMS distance in data units between the true and the estimated model:
line and plane over the true inlier patch, homography as the transfer distance over an image
grid; its standard error over the instances is printed as "(se)": differences smaller than a
few se are noise), inlier precision / recall against the generating labels (all averaged over the
repeats: each repeat is a fresh seeded problem instance, the same for every method), median wall
and CPU (process) time per call, and the time ratios ours/theirs. The CPU time is the steadier
number on a shared machine; every method here runs on one thread except where noted.
Peak traced memory (tracemalloc) of our calls is measured in a separate, untimed call on the
largest N. Library versions are printed first.
"""
from __future__ import annotations

import argparse
import importlib
import os
import platform
import random
import resource
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import ransac  # noqa: E402
from ransac.engine import required_iterations  # noqa: E402

CONFIDENCE = 0.999
MAX_ITERS = 100_000


# --------------------------------------------------------------------------- data
def line_problem(rng, n, outlier_ratio):
    """Line through the middle of a 1000 x 1000 box; noise sigma 1; outliers uniform in the box."""
    a = rng.uniform(0, np.pi)
    d = np.array([np.cos(a), np.sin(a)])
    c0 = np.array([500.0, 500.0])
    k = int(round(outlier_ratio * n))
    s = rng.uniform(-450, 450, n)
    pts = c0 + s[:, None] * d + rng.normal(0, 1.0, (n, 2))
    pts[:k] = rng.uniform(0, 1000, (k, 2))
    truth = np.ones(n, bool)
    truth[:k] = False
    ends = c0 + np.array([-450.0, 0.0, 450.0])[:, None] * d      # where the error is measured
    normal = np.array([-d[1], d[0]])
    return dict(points=pts, truth=truth, threshold=3.0, normal=normal, c=-(normal @ c0), probe=ends)


def plane_problem(rng, n, outlier_ratio):
    """Plane through a 10 x 10 patch; noise sigma 0.02; outliers uniform in the 10^3 cube around it."""
    nrm = rng.normal(size=3)
    nrm /= np.linalg.norm(nrm)
    c0 = rng.uniform(-5, 5, 3)
    u = np.cross(nrm, [1.0, 0, 0] if abs(nrm[0]) < 0.9 else [0, 1.0, 0])
    u /= np.linalg.norm(u)
    v = np.cross(nrm, u)
    k = int(round(outlier_ratio * n))
    ab = rng.uniform(-5, 5, (n, 2))
    pts = c0 + ab[:, :1] * u + ab[:, 1:] * v + rng.normal(0, 0.02, (n, 3))
    pts[:k] = c0 + rng.uniform(-5, 5, (k, 3))
    truth = np.ones(n, bool)
    truth[:k] = False
    g = np.stack(np.meshgrid(np.linspace(-5, 5, 5), np.linspace(-5, 5, 5)), -1).reshape(-1, 2)
    probe = c0 + g[:, :1] * u + g[:, 1:] * v
    return dict(points=pts, truth=truth, threshold=0.06, normal=nrm, d=-(nrm @ c0), probe=probe)


def homography_problem(rng, n, outlier_ratio):
    """640 x 480 images, a mild perspective homography, noise sigma 0.7 px in both images; outliers uniform."""
    a = np.deg2rad(rng.uniform(-15, 15))
    s = rng.uniform(0.85, 1.2)
    H = np.eye(3)
    H[:2, :2] = s * np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]) + rng.normal(0, 0.03, (2, 2))
    H[:2, 2] = rng.uniform(-40, 40, 2)
    H[2, :2] = rng.uniform(-3e-4, 3e-4, 2)
    x1 = rng.uniform([0, 0], [640, 480], (n, 2))
    x2 = _apply(H, x1) + rng.normal(0, 0.7, (n, 2))
    x1 = x1 + rng.normal(0, 0.7, (n, 2))
    k = int(round(outlier_ratio * n))
    x2[:k] = rng.uniform([0, 0], [640, 480], (k, 2))
    truth = np.ones(n, bool)
    truth[:k] = False
    grid = np.stack(np.meshgrid(np.linspace(0, 640, 9), np.linspace(0, 480, 7)), -1).reshape(-1, 2)
    return dict(x1=x1, x2=x2, truth=truth, threshold=3.0, H=H, probe=grid)


def _apply(H, x):
    y = np.column_stack([x, np.ones(len(x))]) @ H.T
    return y[:, :2] / y[:, 2:]


# --------------------------------------------------------------------------- errors
def line_error(prob, normal, c):
    """RMS distance of the true segment's probe points to the estimated line n . x + c = 0."""
    if normal is None:
        return np.inf
    nn = np.linalg.norm(normal)
    return float(np.sqrt(np.mean(((prob["probe"] @ normal + c) / nn) ** 2)))


def plane_error(prob, normal, d):
    if normal is None:
        return np.inf
    nn = np.linalg.norm(normal)
    return float(np.sqrt(np.mean(((prob["probe"] @ normal + d) / nn) ** 2)))


def homography_error(prob, H):
    if H is None or not np.isfinite(H).all():
        return np.inf
    diff = _apply(H, prob["probe"]) - _apply(prob["H"], prob["probe"])
    return float(np.sqrt((diff ** 2).sum(axis=1).mean()))


# --------------------------------------------------------------------------- methods
def ours_line(prob, seed):
    r = ransac.fit_line(prob["points"], prob["threshold"], confidence=CONFIDENCE, max_iterations=MAX_ITERS,
                        seed=seed)
    err = line_error(prob, r.normal, r.offset) if r.success else np.inf
    return err, r.inliers, r.num_iterations


def skimage_line(prob, seed):
    from skimage.measure import LineModelND
    from skimage.measure import ransac as sk_ransac
    model, inl = sk_ransac(prob["points"], LineModelND, min_samples=2, residual_threshold=prob["threshold"],
                           max_trials=MAX_ITERS, stop_probability=CONFIDENCE, rng=seed)
    if model is None:
        return np.inf, np.zeros(len(prob["points"]), bool), None
    origin, direction = np.asarray(model.origin), np.asarray(model.direction)
    normal = np.array([-direction[1], direction[0]])
    return line_error(prob, normal, -(normal @ origin)), np.asarray(inl, bool), None


def ours_plane(prob, seed):
    r = ransac.fit_plane(prob["points"], prob["threshold"], confidence=CONFIDENCE, max_iterations=MAX_ITERS,
                         seed=seed)
    err = plane_error(prob, r.normal, r.offset) if r.success else np.inf
    return err, r.inliers, r.num_iterations


def pyransac3d_plane(prob, seed):
    import pyransac3d
    random.seed(seed)                     # pyransac3d samples with the stdlib random module
    w = prob["truth"].mean()
    iters = required_iterations(float(w), 3, CONFIDENCE)
    eq, inl = pyransac3d.Plane().fit(prob["points"], thresh=prob["threshold"], maxIteration=iters)
    mask = np.zeros(len(prob["points"]), bool)
    mask[np.asarray(inl, dtype=np.int64)] = True
    if len(eq) != 4:
        return np.inf, mask, iters
    eq = np.asarray(eq, dtype=np.float64)
    return plane_error(prob, eq[:3], eq[3]), mask, iters


def ours_homography(prob, seed):
    r = ransac.find_homography(prob["x1"], prob["x2"], prob["threshold"], confidence=CONFIDENCE,
                               max_iterations=MAX_ITERS, seed=seed)
    return homography_error(prob, r.H if r.success else None), r.inliers, r.num_iterations


def _cv2(method_name):
    def run(prob, seed):
        import cv2
        cv2.setRNGSeed(int(seed))
        H, mask = cv2.findHomography(prob["x1"], prob["x2"], getattr(cv2, method_name), prob["threshold"],
                                     maxIters=MAX_ITERS, confidence=CONFIDENCE)
        if H is None:
            return np.inf, np.zeros(len(prob["x1"]), bool), None
        return homography_error(prob, H), mask.ravel().astype(bool), None
    return run


#: task -> (problem maker, ours, yardsticks (name, function, module it needs, distribution))
TASKS = {
    "line": (line_problem, ours_line, [("skimage", skimage_line, "skimage", "scikit-image")]),
    "plane": (plane_problem, ours_plane, [("pyransac3d", pyransac3d_plane, "pyransac3d", "pyransac3d")]),
    "homography": (homography_problem, ours_homography,
                   [("cv2.RANSAC", _cv2("RANSAC"), "cv2", "opencv-python"),
                    ("cv2.MAGSAC", _cv2("USAC_MAGSAC"), "cv2", "opencv-python")]),
}


def yardsticks(tasks):
    """{task: [(name, function)]} of the yardsticks whose module imports; one printed line per skipped one."""
    out = {}
    for task in tasks:
        out[task] = []
        for name, fn, module, dist in TASKS[task][2]:
            try:
                importlib.import_module(module)
            except ImportError:
                print(f"# yardstick {name} ({task}) skipped: {module} not importable (pip install {dist})")
                continue
            out[task].append((name, fn))
    return out


def measure(fn, probs, base_seed):
    """Mean error / precision / recall and median wall and CPU time of ``fn`` over the problems."""
    errs, precs, recs, walls, cpus, iters = [], [], [], [], [], []
    for r, prob in enumerate(probs):
        truth = prob["truth"]
        t0, c0 = time.perf_counter(), time.process_time()
        err, inl, it = fn(prob, base_seed + r)
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
        errs.append(err)
        tp = int((inl & truth).sum())
        precs.append(tp / max(int(inl.sum()), 1))
        recs.append(tp / max(int(truth.sum()), 1))
        iters.append(it)
    it = None if iters[0] is None else int(np.median(iters))
    se = float(np.std(errs, ddof=1) / np.sqrt(len(errs))) if len(errs) > 1 else float("nan")
    return dict(err=float(np.mean(errs)), err_se=se, prec=float(np.mean(precs)), rec=float(np.mean(recs)),
                time=float(np.median(walls)), cpu=float(np.median(cpus)), iters=it)


def problem_rng(seed, task, n, out, repeat):
    """The generator of one problem instance: fixed by (seed, task, N, outlier ratio, repeat)."""
    return np.random.default_rng([seed, list(TASKS).index(task), n, int(round(out * 100)), repeat])


def versions():
    out = {"python": platform.python_version(), "machine": f"{platform.machine()} {os.cpu_count()} cpus",
           "ransac": ransac.__version__}
    from importlib import metadata
    for name, dist in (("numpy", "numpy"), ("scipy", "scipy"), ("numba", "numba"), ("cv2", None),
                       ("skimage", "scikit-image"), ("pyransac3d", "pyransac3d")):
        try:
            mod = __import__(name)
        except ImportError:
            out[name] = "missing"
            continue
        version = getattr(mod, "__version__", None)
        if version is None and dist is not None:
            try:
                version = metadata.version(dist)
            except metadata.PackageNotFoundError:
                version = "?"
        out[name] = version
    try:
        import cv2
        out["cv2 threads"] = cv2.getNumThreads()
    except ImportError:
        pass
    return out


def warm_up(theirs_by_task):
    """Compile the numba kernels and import everything once, outside the timings (the given tasks and
    yardsticks)."""
    rng = np.random.default_rng(0)
    for task, theirs in theirs_by_task.items():
        make, ours, _ = TASKS[task]
        prob = make(rng, 300, 0.5)
        ours(prob, 0)
        for _, fn in theirs:
            fn(prob, 0)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument("--quick", action="store_true", help="only 1k and 10k points, two instances per cell")
    ap.add_argument("--repeats", type=int, default=None,
                    help="problem instances (one call each) per method and cell (default 5, quick 2)")
    ap.add_argument("--sizes", type=int, nargs="+", default=None, help="numbers of points")
    ap.add_argument("--tasks", nargs="+", choices=sorted(TASKS), default=list(TASKS))
    ap.add_argument("--seed", type=int, default=2024)
    args = ap.parse_args(argv)
    sizes = args.sizes or ([1000, 10000] if args.quick else [1000, 10000, 100000])
    repeats = args.repeats or (2 if args.quick else 5)
    outliers = [0.5, 0.8]

    print("versions: " + ", ".join(f"{k} {v}" for k, v in versions().items()))
    print(f"confidence {CONFIDENCE}, max iterations {MAX_ITERS} (pyransac3d: required_iterations(true w)); "
          f"{repeats} problem instance(s) per cell (each method sees the same ones, RNG seed {args.seed} + i); "
          f"err/prec/rec: mean, times: median; ratio = ours / theirs")
    available = yardsticks(args.tasks)
    warm_up(available)

    header = (f"{'task':<10} {'out':>4} {'N':>7} {'method':<11} {'err':>9} {'(se)':>8} {'prec':>6} {'rec':>6} "
              f"{'iters':>6} {'wall ms':>9} {'cpu ms':>9} {'ratio wall':>10} {'ratio cpu':>9}")
    print()
    print(header)
    print("-" * len(header))
    rows = []
    for task in args.tasks:
        make, ours, _ = TASKS[task]
        theirs = available[task]
        for out in outliers:
            for n in sizes:
                probs = [make(problem_rng(args.seed, task, n, out, r), n, out) for r in range(repeats)]
                mine = measure(ours, probs, args.seed)
                results = [("ours", mine)] + [(name, measure(fn, probs, args.seed)) for name, fn in theirs]
                for name, m in results:
                    rw = "" if name == "ours" else f"{mine['time'] / m['time']:.3f}"
                    rc = "" if name == "ours" else f"{mine['cpu'] / m['cpu']:.3f}"
                    it = "" if m["iters"] is None else str(m["iters"])
                    print(f"{task:<10} {int(out * 100):>3}% {n:>7} {name:<11} {m['err']:>9.4f} {m['err_se']:>8.4f} "
                          f"{m['prec']:>6.3f} {m['rec']:>6.3f} {it:>6} {m['time'] * 1e3:>9.2f} {m['cpu'] * 1e3:>9.2f} {rw:>10} {rc:>9}",
                          flush=True)
                    rows.append(dict(task=task, out=out, n=n, method=name, **m))

    # linearity: time ratio between consecutive sizes (10x points -> ideally ~10x time)
    if len(sizes) > 1:
        print("\nCPU time growth per 10x points (ours; 10x = linear):")
        for task in args.tasks:
            for out in outliers:
                ts = [r["cpu"] for r in rows if r["task"] == task and r["out"] == out and r["method"] == "ours"]
                steps = ", ".join(f"{b / a:.1f}x" for a, b in zip(ts, ts[1:]))
                print(f"  {task:<10} {int(out * 100)}%: {steps}")

    # memory: peak traced allocations of one untimed call of ours on the largest N
    n = max(sizes)
    print(f"\npeak traced memory of one call of ours at N = {n} (tracemalloc):")
    for task in args.tasks:
        make, ours, _ = TASKS[task]
        for out in outliers:
            prob = make(problem_rng(args.seed, task, n, out, 0), n, out)
            data_mb = sum(v.nbytes for v in prob.values() if isinstance(v, np.ndarray)) / 2 ** 20
            tracemalloc.start()
            ours(prob, args.seed)
            peak = tracemalloc.get_traced_memory()[1] / 2 ** 20
            tracemalloc.stop()
            print(f"  {task:<10} {int(out * 100)}%: {peak:7.1f} MiB (input arrays {data_mb:.1f} MiB)")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"max RSS of the benchmark process: {rss:.0f} MiB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
