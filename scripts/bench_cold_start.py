#!/usr/bin/env python
"""Cold start of the ransac library: ``import ransac`` + the first ``estimate_relative_pose``, in fresh processes.

Each measurement runs in a new Python process. "cold": an empty numba cache (a fresh ``NUMBA_CACHE_DIR``, so
every ``cache=True`` kernel compiles); "warm": the same process run again on the cache the cold run filled.
Reported: seconds for ``import ransac``, for the first call (a 300-point synthetic two-view problem, 30%
outliers, 1 px noise) and for a second call on another problem (the steady state).

    python scripts/bench_cold_start.py                 # cold, then warm, one of each
    python scripts/bench_cold_start.py --warm 3        # cold once, three warm runs
    python scripts/bench_cold_start.py --profile       # plus per-kernel compile time (cold run)
    python scripts/bench_cold_start.py --vo            # also `python -m vo run --max-frames 5 --no-rerun -q`:
                                                       # seconds (wall; CPU from /proc) until its first pose is
                                                       # written, cold and warm
    python scripts/bench_cold_start.py --only-vo --vo-frames 30   # past the first pose (after frame 12 of the
                                                       # default sequence; with 5 frames it is written at the end),
                                                       # so that the warm-up's second stage runs; plus the run's
                                                       # warmup_s and elapsed_s (metrics.json)

Per-kernel compile time comes from numba's ``numba:compile`` events (fired on a cache miss only): "self" is
a kernel's own time, without the kernels it compiled while typing its callers' calls. The count of
specialisations is ``len(dispatcher.signatures)`` after the run.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _problem(seed: int, n: int = 300, outliers: float = 0.3):
    import numpy as np

    rng = np.random.default_rng(seed)
    K = np.array([[800.0, 0.0, 320.0], [0.0, 800.0, 240.0], [0.0, 0.0, 1.0]])
    X = np.c_[rng.uniform(-4, 4, n), rng.uniform(-3, 3, n), rng.uniform(4, 20, n)]
    a = 0.05
    R = np.array([[np.cos(a), 0.0, np.sin(a)], [0.0, 1.0, 0.0], [-np.sin(a), 0.0, np.cos(a)]])
    t = np.array([0.4, 0.05, 0.2])
    x1 = X @ K.T
    x2 = (X @ R.T + t) @ K.T
    p1 = x1[:, :2] / x1[:, 2:] + rng.normal(0, 0.5, (n, 2))
    p2 = x2[:, :2] / x2[:, 2:] + rng.normal(0, 0.5, (n, 2))
    bad = rng.random(n) < outliers
    p2[bad] = rng.uniform([0, 0], [640, 480], (int(bad.sum()), 2))
    return p1, p2, K


def child(profile: bool) -> dict:
    """One measurement in this (fresh) process; returns its numbers."""
    t0 = time.perf_counter()
    import numpy as np  # noqa: F401  (numpy's import is not ransac's)
    t_np = time.perf_counter() - t0
    events = []
    if profile:
        from numba.core import event

        stack = []

        class _L(event.Listener):
            def on_start(self, ev):
                stack.append([time.perf_counter(), 0.0])

            def on_end(self, ev):
                start, child_s = stack.pop()
                total = time.perf_counter() - start
                if stack:
                    stack[-1][1] += total
                d = ev.data["dispatcher"]
                events.append((f"{d.py_func.__module__}.{d.py_func.__qualname__}", total - child_s, total,
                               str(ev.data["args"])))

        event.register("numba:compile", _L())
    import logging

    logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(message)s")
    t1 = time.perf_counter()
    import ransac
    t_import = time.perf_counter() - t1
    p1, p2, K = _problem(1)
    t2 = time.perf_counter()
    c2 = time.process_time()
    r = ransac.estimate_relative_pose(p1, p2, K, seed=0)
    t_first = time.perf_counter() - t2
    cpu_first = time.process_time() - c2
    q1, q2, K = _problem(2)
    t3 = time.perf_counter()
    r2 = ransac.estimate_relative_pose(q1, q2, K, seed=0)
    t_second = time.perf_counter() - t3
    out = {"numpy_import_s": t_np, "import_s": t_import, "first_call_s": t_first, "first_call_cpu_s": cpu_first,
           "second_call_s": t_second,
           "success": bool(r.success and r2.success), "inliers": [int(r.num_inliers), int(r2.num_inliers)]}
    if profile:
        import numba.core.registry  # noqa: F401

        sigs = {}
        for mod_name, mod in list(sys.modules.items()):
            if not mod_name.startswith("ransac"):
                continue
            for name, obj in vars(mod).items():
                if hasattr(obj, "signatures") and hasattr(obj, "py_func"):
                    sigs[f"{obj.py_func.__module__}.{obj.py_func.__qualname__}"] = len(obj.signatures)
        out["events"] = events
        out["signatures"] = sigs
    return out


def run_child(cache_dir: str, profile: bool) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir, PYTHONPATH=str(ROOT))
    cmd = [sys.executable, __file__, "--child"] + (["--profile"] if profile else [])
    t0 = time.perf_counter()
    p = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"child failed ({p.returncode}):\n{p.stderr}")
    out = json.loads(p.stdout.strip().splitlines()[-1])
    out["process_s"] = wall
    out["stderr"] = p.stderr
    return out


def run_vo(cache_dir: str, out_dir: str, frames: int = 5) -> dict:
    """Seconds from the command's start until the first pose line is in trajectory_tum.txt, and the whole run."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir, PYTHONPATH=str(ROOT))
    traj = Path(out_dir) / "trajectory_tum.txt"
    if traj.exists():
        traj.unlink()
    cmd = [sys.executable, "-m", "vo", "run", "--max-frames", str(frames), "--no-rerun", "-q", "--out", out_dir]
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, env=env, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = first_cpu = None
    while p.poll() is None:
        if first is None and traj.exists() and traj.stat().st_size > 0:
            with open(traj) as f:
                if any(line.strip() and not line.startswith("#") for line in f):
                    first = time.perf_counter() - t0
                    first_cpu = _cpu_s(p.pid)
        time.sleep(0.05)
    total = time.perf_counter() - t0
    out, err = p.communicate()
    if first is None and traj.exists():
        first = total  # written (and closed) at the end only
    try:
        metrics = json.loads((Path(out_dir) / "metrics.json").read_text())
    except (OSError, ValueError):
        metrics = {}
    return {"first_pose_s": first, "first_pose_cpu_s": first_cpu, "total_s": total, "rc": p.returncode,
            "warmup_s": metrics.get("warmup_s"), "elapsed_s": metrics.get("elapsed_s"), "stderr": err.strip()}


def _cpu_s(pid: int):
    """CPU seconds (user + system) the process ``pid`` used so far, its threads included; None where
    /proc cannot tell."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None


def library(args, report):
    """Cold and warm first calls of the library (fills report)."""
    with tempfile.TemporaryDirectory(prefix="numba-cold-") as cache:
        cold = run_child(cache, args.profile)
        warm = [run_child(cache, False) for _ in range(args.warm)]
    report["cold"] = {k: v for k, v in cold.items() if k not in ("events", "signatures")}
    report["warm"] = warm
    print(f"{'':6} {'import s':>9} {'1st call s':>11} {'(cpu s)':>8} {'2nd call s':>11} {'process s':>10}")
    for name, r in [("cold", cold)] + [("warm", w) for w in warm]:
        print(f"{name:6} {r['import_s']:9.2f} {r['first_call_s']:11.2f} {r['first_call_cpu_s']:8.2f} "
              f"{r['second_call_s']:11.3f} "
              f"{r['process_s']:10.2f}   ok={r['success']}")
    for name, r in [("cold", cold)] + [("warm", w) for w in warm]:
        lines = [line for line in r["stderr"].splitlines() if "compiling numba kernels" in line]
        print(f"  {name}: {len(lines)} notice line(s) on the 'ransac' logger {lines[:1]}")
    if args.profile:
        ev = cold["events"]
        by = {}
        for name, self_s, total, sig in ev:
            b = by.setdefault(name, [0.0, 0, []])
            b[0] += self_s
            b[1] += 1
            b[2].append(sig)
        total_self = sum(v[0] for v in by.values())
        print(f"\ncompiled {len(ev)} specialisations of {len(by)} kernels, {total_self:.1f} s of compile "
              f"events (self time)")
        print(f"{'self s':>7} {'n':>3}  kernel")
        for name, (s, k, sg) in sorted(by.items(), key=lambda kv: -kv[1][0])[:args.top]:
            print(f"{s:7.2f} {k:3d}  {name}")
        multi = {n: v for n, v in by.items() if v[1] > 1}
        if multi:
            print("\nkernels compiled for more than one signature:")
            for name, (s, k, sg) in sorted(multi.items(), key=lambda kv: -kv[1][0]):
                print(f"  {name} ({s:.2f} s):")
                for one in sg:
                    print(f"      {one}")
        report["profile"] = {n: {"self_s": v[0], "count": v[1], "signatures": v[2]} for n, v in by.items()}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--profile", action="store_true", help="per-kernel compile time of the cold run")
    ap.add_argument("--warm", type=int, default=1, help="warm runs after the cold one (default 1)")
    ap.add_argument("--vo", action="store_true", help="also time `vo run` cold and warm (its own empty cache)")
    ap.add_argument("--only-vo", action="store_true", help="only the `vo run` timing")
    ap.add_argument("--vo-frames", type=int, default=5, help="--max-frames of the `vo run` timing (default 5)")
    ap.add_argument("--top", type=int, default=25, help="kernels listed with --profile (default 25)")
    ap.add_argument("--json", default=None, help="write all numbers here")
    args = ap.parse_args()
    if args.child:
        print(json.dumps(child(args.profile)))
        return
    report = {}
    if args.only_vo:
        args.vo = True
    else:
        library(args, report)
    if args.vo:
        with tempfile.TemporaryDirectory(prefix="numba-cold-vo-") as cache, \
                tempfile.TemporaryDirectory(prefix="vo-out-") as out_dir:
            vc = run_vo(cache, out_dir, args.vo_frames)
            vw = run_vo(cache, out_dir, args.vo_frames)
        report["vo"] = {"cold": vc, "warm": vw}
        cpu = [f" ({v['first_pose_cpu_s']:.1f} s CPU)" if v["first_pose_cpu_s"] is not None else ""
               for v in (vc, vw)]
        print(f"\nvo run --max-frames {args.vo_frames} --no-rerun -q: first pose cold {vc['first_pose_s']:.1f} s"
              f"{cpu[0]} (whole run {vc['total_s']:.1f} s, rc {vc['rc']}), warm {vw['first_pose_s']:.1f} s{cpu[1]} "
              f"(whole run {vw['total_s']:.1f} s)")
        for name, v in (("cold", vc), ("warm", vw)):
            if v["warmup_s"] is not None:
                print(f"  {name}: metrics.json warmup_s {v['warmup_s']:.1f}, elapsed_s (frame loop) "
                      f"{v['elapsed_s']:.2f}")
        if vc["stderr"]:
            print("  vo run stderr (cold):", vc["stderr"].replace("\n", "\n    "))
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
