#!/usr/bin/env python
"""Same-run A/B of estimate_relative_pose settings on bench_two_view's problems, next to PoseLib / cv2.

Each "mode" is a ';'-separated list of settings applied before our call and undone after it:
``NAME=VALUE`` sets a field of ransac.two_view.RelativePoseOptions (``front_band=1.0``; the upper-case
names of the old module constants, ``FRONT_BAND=1.0``, still work), ``module:NAME=VALUE`` a constant of
another module, and
``kw:NAME=VALUE`` passes a keyword to estimate_relative_pose; ``base`` is the code as it is. Every mode and
yardstick sees the same problems (seed + 1000 k for trial k); times are process CPU ms (median), errors
median (mean) rotation / translation-direction degrees, success = both < 5 deg.

    .venv/bin/python scripts/ab_two_view.py --modes base "FRONT_BAND=1.0" --motion forward random \\
        --outliers 0.1 0.5 0.7 --trials 20 --seed 12345 --others poselib
"""
from __future__ import annotations

import argparse
import ast
import dataclasses
import importlib
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))

import numpy as np  # noqa: E402

import bench_two_view as B  # noqa: E402
import ransac  # noqa: E402
import ransac.two_view as tv  # noqa: E402


def parse_mode(mode: str):
    """[(module, name, value)] and the keyword dict of one mode string (options fields go into
    kw["options"], a RelativePoseOptions)."""
    sets, kw = [], {}
    if mode in ("", "base"):
        return sets, kw
    fields = {f.name for f in dataclasses.fields(tv.RelativePoseOptions)}
    changes = {}
    for item in mode.split(";"):
        key, value = item.split("=", 1)
        value = ast.literal_eval(value)
        if key.startswith("kw:"):
            kw[key[3:]] = value
        elif ":" in key:
            mod, name = key.split(":")
            sets.append((importlib.import_module(mod), name, value))
        elif key.lower() in fields:
            changes[key.lower()] = value
        else:
            raise SystemExit(f"RelativePoseOptions has no field {key.lower()}")
    if changes:
        kw["options"] = dataclasses.replace(tv.DEFAULT_RELATIVE_POSE_OPTIONS, **changes)
    for mod, name, _ in sets:
        if not hasattr(mod, name):
            raise SystemExit(f"{mod.__name__} has no setting {name}")
    return sets, kw


def run_ours(mode, p1, p2, seed):
    sets, kw = mode
    saved = [(mod, name, getattr(mod, name)) for mod, name, _ in sets]
    try:
        for mod, name, value in sets:
            setattr(mod, name, value)
        r = ransac.estimate_relative_pose(p1, p2, B.K, threshold=B.THRESHOLD, confidence=B.CONFIDENCE,
                                          max_iterations=100000, seed=seed, **kw)
    finally:
        for mod, name, value in saved:
            setattr(mod, name, value)
    return (r.R, r.t) if r.success else (None, None)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--modes", nargs="+", default=["base"])
    ap.add_argument("--motion", nargs="+", default=["forward"], choices=["forward", "random", "small"])
    ap.add_argument("--outliers", nargs="+", type=float, default=[0.1, 0.3, 0.5, 0.7])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--seed", type=int, default=12345)
    ap.add_argument("--others", nargs="*", default=["poselib", "cv2-MAGSAC"], help="bench_two_view method names")
    args = ap.parse_args(argv)
    modes = {m: parse_mode(m) for m in args.modes}
    others = B.available_methods(args.others)
    warm = B.make_problem(1, 300, 0.3, "forward")
    run_ours(modes[args.modes[0]], warm["p1"], warm["p2"], 1)  # compile outside the timings
    for motion in args.motion:
        for ratio in args.outliers:
            res = {name: ([], [], []) for name in list(modes) + list(others)}
            for k in range(args.trials):
                seed = args.seed + 1000 * k
                prob = B.make_problem(seed, args.n, ratio, motion)
                for name in res:
                    t0 = time.process_time()
                    if name in modes:
                        R, t = run_ours(modes[name], prob["p1"], prob["p2"], seed)
                    else:
                        R, t, _, _ = others[name](prob["p1"], prob["p2"], seed)
                    ms = (time.process_time() - t0) * 1e3
                    rot, tra, times = res[name]
                    rot.append(180.0 if R is None else B.rot_err_deg(np.asarray(R), prob["R"]))
                    tra.append(180.0 if R is None else B.dir_err_deg(np.asarray(t, float).ravel(), prob["t"]))
                    times.append(ms)
            line = f"{motion} N={args.n} {ratio:.0%} |"
            for name, (rot, tra, times) in res.items():
                rot, tra = np.array(rot), np.array(tra)
                line += (f" {name}: R {np.median(rot):.3f} t {np.median(tra):.3f} (mean {np.mean(np.minimum(tra, 5)):.3f})"
                         f" s {np.mean((rot < 5) & (tra < 5)):.2f} {np.median(times):.1f} ms |")
            print(line, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
