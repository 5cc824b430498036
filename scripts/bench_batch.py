"""Benchmark of `vo batch`: a sweep of rendered sequences x settings, serial vs --workers 2 vs Ray local.

    python scripts/bench_batch.py [--sequences 8] [--frames 40] [--width 620 --height 188] [--no-ray]

Renders N drives (cached in --data), then runs the same plan (N sequences x scale=gt,triangulation) three
times with `python -m vo batch`: --workers 1 (serial), --workers 2, and --ray local with 2 CPUs. Reports
the wall clock of each, the serial / parallel ratio, the Ray instance's start-up and Ray's overhead per
run against --workers 2, the per-run process start-up (run wall time minus the VO loop's own time), and
checks that the three give identical ATEs. The Ray part runs inside a loopback-only network namespace
(unshare --net, as root; `ip link set lo up`), with RAY_USAGE_STATS_ENABLED=0 and a temporary HOME; it is
skipped with a note where unshare is not permitted.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _env(**extra):
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.update(extra)
    return env


def render(data: Path, n: int, frames: int, width: int, height: int) -> list[Path]:
    from vo.synthetic import render_sequence

    paths = []
    for i in range(n):
        p = data / f"drive{i:02d}"
        meta = p / "synthetic.json"
        ok = False
        if meta.is_file():
            m = json.loads(meta.read_text())
            ok = (m.get("frames"), m.get("width"), m.get("height"), m.get("seed")) == (frames, width, height, i)
        if not ok:
            if p.exists():
                shutil.rmtree(p)
            render_sequence(p, "drive", frames=frames, seed=i, width=width, height=height)
        paths.append(p)
    return paths


def batch(seqs, out: Path, *extra, wrap=None, env=None) -> dict:
    cmd = [sys.executable, "-m", "vo", "batch", "--sequences", *map(str, seqs), "--set", "scale=gt,triangulation",
           "--out", str(out), "-q", *extra]
    if wrap:
        cmd = wrap(cmd)
    t0 = time.perf_counter()
    p = subprocess.run(cmd, cwd=ROOT, env=env or _env(), capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(cmd[:6])} ... failed (exit {p.returncode}):\n{p.stderr[-2000:]}")
    info = json.loads((out / "batch.json").read_text())
    rows = json.loads((out / "summary.json").read_text())
    loop_s = [r["frames"] / r["fps"] for r in rows]  # the VO loop's own time (metrics.json elapsed)
    return {"wall_s": wall, "batch_wall_s": info["wall_s"], "start_s": info["executor_start_s"],
            "runs": len(rows), "ate": {r["run_dir"]: r["ate_sim3_m"] for r in rows},
            "run_wall_mean_s": statistics.fmean(r["wall_s"] for r in rows), "loop_mean_s": statistics.fmean(loop_s)}


def in_netns(cmd):
    """``cmd`` inside a new network namespace with only the loopback interface up."""
    return ["unshare", "--net", "sh", "-c", 'ip link set lo up && exec "$@"', "sh", *cmd]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sequences", type=int, default=8)
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--width", type=int, default=620)
    ap.add_argument("--height", type=int, default=188)
    ap.add_argument("--data", default=str(Path(tempfile.gettempdir()) / "vo-bench-batch-seqs"))
    ap.add_argument("--no-ray", action="store_true")
    a = ap.parse_args()
    seqs = render(Path(a.data), a.sequences, a.frames, a.width, a.height)
    print(f"{len(seqs)} sequences x 2 settings = {2 * len(seqs)} runs, {a.frames} frames at {a.width}x{a.height}; "
          f"{os.cpu_count()} cores, load average before {os.getloadavg()[0]:.2f}", flush=True)
    work = Path(tempfile.mkdtemp(prefix="vo-bench-batch-"))
    try:
        # one warm-up run so that no timed batch pays for numba compiling
        batch(seqs[:1], work / "warm", "--workers", "1", "--seeds", "0")
        res = {}
        res["serial"] = batch(seqs, work / "serial", "--workers", "1")
        res["workers2"] = batch(seqs, work / "w2", "--workers", "2")
        ray_note = ""
        if not a.no_ray:
            try:
                import ray  # noqa: F401
                ok = subprocess.run(["unshare", "--net", "sh", "-c", "ip link set lo up"], capture_output=True)
                if ok.returncode != 0:
                    ray_note = f"Ray skipped: unshare --net not permitted ({ok.stderr.decode().strip()[:60]})"
            except ImportError:
                ray_note = "Ray skipped: ray is not installed (pip install '.[cluster]')"
            except FileNotFoundError:
                ray_note = "Ray skipped: no unshare"
            if not ray_note:
                home = tempfile.mkdtemp(prefix="vo-bench-ray-home-")
                try:
                    res["ray"] = batch(seqs, work / "ray", "--ray", "local", "--ray-cpus", "2", wrap=in_netns,
                                       env=_env(HOME=home, RAY_USAGE_STATS_ENABLED="0"))
                finally:
                    shutil.rmtree(home, ignore_errors=True)
        print(f"load average after {os.getloadavg()[0]:.2f}")
        print(f"{'executor':10} {'wall s':>8} {'per run s':>10} {'run wall s':>11} {'VO loop s':>10}")
        for k, r in res.items():
            print(f"{k:10} {r['wall_s']:8.1f} {r['wall_s'] / r['runs']:10.2f} {r['run_wall_mean_s']:11.2f} "
                  f"{r['loop_mean_s']:10.2f}")
        s, w = res["serial"], res["workers2"]
        print(f"serial / --workers 2 wall ratio: {s['wall_s'] / w['wall_s']:.2f}x")
        print(f"per-run process start-up (run wall - VO loop, serial): {s['run_wall_mean_s'] - s['loop_mean_s']:.2f} s")
        same = all(r["ate"] == s["ate"] for r in res.values())
        print(f"identical ATE in every executor: {same}")
        if "ray" in res:
            r = res["ray"]
            per = (r["batch_wall_s"] - r["start_s"] - w["batch_wall_s"]) / r["runs"]
            print(f"Ray local: instance start {r['start_s']:.1f} s; overhead per run vs --workers 2 "
                  f"(batch wall minus start-up) {per * 1e3:+.0f} ms")
        elif ray_note:
            print(ray_note)
        return 0 if same else 1
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
