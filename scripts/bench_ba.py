"""Window bundle adjustment: our numba solver (vo.bundle_lm) vs pycolmap's Ceres (vo.bundle_ceres), same windows.

The windows are the VO loop's own: the drive preset (and the KITTI excerpt when ../shared is there) is run
with the default window backend, and after every keyframe whose count is a multiple of ``--every`` the
map's current window is taken as a job (:meth:`vo.backend.LocalBundleAdjuster.snapshot`). Each job is then
solved by both solvers from the same start (``solve_job``: solve, drop outliers, solve again, default
BundleOptions), interleaved, ``--repeat`` times; per sequence the median ms per job of each, their ratio,
and how close the answers are (final RMS reprojection error of each, the largest keyframe-position
difference relative to the window's extent, observations removed).

    .venv/bin/python scripts/bench_ba.py
    .venv/bin/python scripts/bench_ba.py --sequences drive --repeat 5
"""
from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))

from bench_vo import KITTI, synthetic_sequence  # noqa: E402


def window_jobs(seq_path: Path, every: int, max_frames: int | None):
    """(K, image size, jobs) of the default windowed loop on ``seq_path``."""
    from vo.backend import LocalBundleAdjuster
    from vo.io import open_sequence
    from vo.pipeline import VOConfig, make_vo

    seq = open_sequence(seq_path)
    vo = make_vo(seq.K, seq.image_size, seq.dist, VOConfig())
    snap = LocalBundleAdjuster(seq.K, seq.image_size, vo.opt.bundle)
    n = len(seq.image_paths) if max_frames is None else min(max_frames, len(seq.image_paths))
    jobs, kfs = [], 0
    for i in range(n):
        r = vo.process(i, float(seq.timestamps[i]), seq.load_image(i))
        vo.take_released()
        if r.keyframe:
            kfs += 1
            if kfs % every == 0:
                job = snap.snapshot(vo.map)
                if job is not None:
                    jobs.append(job)
    return seq.K, seq.image_size, jobs


def compare(K, size, jobs, repeat: int) -> dict:
    from vo.backend import BundleOptions, LocalBundleAdjuster

    base = BundleOptions()
    ba = {s: LocalBundleAdjuster(K, size, replace(base, solver=s)) for s in ("numba", "ceres")}
    ba["numba"].solve_job(jobs[0])  # compile / load the kernels outside the timing
    times = {s: np.full((repeat, len(jobs)), np.nan) for s in ba}
    res = {}
    for r in range(repeat):
        order = ("numba", "ceres") if r % 2 == 0 else ("ceres", "numba")  # interleaved, alternating first
        for j, job in enumerate(jobs):
            for s in order:
                t0 = time.perf_counter()
                out = ba[s].solve_job(job)
                times[s][r, j] = time.perf_counter() - t0
                res[s, j] = out
    rows = []
    for j, job in enumerate(jobs):
        a, b = res["numba", j], res["ceres", j]
        c = job.T_world_cam[:, :3, 3]
        extent = max(float(np.ptp(c, axis=0).max()), 1e-9)
        dpos = float(np.abs(a.T_world_cam[:, :3, 3] - b.T_world_cam[:, :3, 3]).max()) / extent
        rows.append((job.ki.size, a.report.final_rms_px, b.report.final_rms_px, dpos,
                     a.report.removed, b.report.removed))
    rows = np.array(rows, dtype=np.float64)
    med = {s: float(np.median(np.min(times[s], axis=0))) * 1e3 for s in ba}  # best of repeats per job
    return {"jobs": len(jobs), "obs_median": float(np.median(rows[:, 0])), "ms": med,
            "ratio": med["numba"] / med["ceres"], "rms_numba": float(np.median(rows[:, 1])),
            "rms_ceres": float(np.median(rows[:, 2])), "dpos_max": float(rows[:, 3].max()),
            "dpos_median": float(np.median(rows[:, 3])), "removed": (int(rows[:, 4].sum()), int(rows[:, 5].sum()))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sequences", default="drive,kitti", help="comma list: drive, handheld, rotation, kitti")
    ap.add_argument("--every", type=int, default=3, help="take a window every N keyframes (default 3, "
                                                       "the backend's cadence)")
    ap.add_argument("--repeat", type=int, default=3, help="solves per job and solver, interleaved (best kept)")
    ap.add_argument("--max-frames", type=int, default=None)
    a = ap.parse_args(argv)
    print(f"{'sequence':9s} {'jobs':>4s} {'obs':>6s} {'numba ms':>9s} {'ceres ms':>9s} {'ratio':>6s} "
          f"{'rms numba':>9s} {'rms ceres':>9s} {'dpos max':>9s} {'removed n/c':>12s}")
    for name in [s.strip() for s in a.sequences.split(",") if s.strip()]:
        if name == "kitti":
            if not KITTI.is_dir():
                print(f"{name:9s} skipped: {KITTI} not found")
                continue
            path = KITTI
        else:
            path = synthetic_sequence(name, None, 0)
        K, size, jobs = window_jobs(path, a.every, a.max_frames)
        if not jobs:
            print(f"{name:9s} no window to solve")
            continue
        r = compare(K, size, jobs, a.repeat)
        print(f"{name:9s} {r['jobs']:4d} {r['obs_median']:6.0f} {r['ms']['numba']:9.1f} {r['ms']['ceres']:9.1f} "
              f"{r['ratio']:6.2f} {r['rms_numba']:9.4f} {r['rms_ceres']:9.4f} {r['dpos_max']:9.1e} "
              f"{r['removed'][0]:>5d}/{r['removed'][1]:<5d}", flush=True)
    print("ms: median over jobs of the best of --repeat solves (solve_job: solve, outliers out, solve again); "
          "obs: median observations per window; dpos: largest keyframe-position difference between the two "
          "answers / window extent")
    return 0


if __name__ == "__main__":
    sys.exit(main())
