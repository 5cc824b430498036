#!/usr/bin/env python
"""VO benchmark: our pipeline (our RANSAC) per scale mode vs an OpenCV-only pipeline, in one run.

Sequences: the synthetic presets (rendered once into datasets/synthetic/bench_<preset>_<frames>_s<seed>/,
git-ignored, with depth) and ../shared/data/kitti_excerpt_seq1 when present. Per sequence:

- ours, scale gt / triangulation / depth (when the sequence has depth) / none (ATE of "none" is only
  shown for completeness: unit steps are not a trajectory);
- opencv: the same front end and loop, but cv2.findEssentialMat (RANSAC, same threshold, confidence and
  iteration cap) + cv2.recoverPose for the pose, GT scale.

Columns: ATE rmse after Sim(3) alignment (m), RPE per frame (m, deg), KITTI t_err (%) / r_err (deg/100 m)
(segment lengths scaled to the sequence when it is shorter than 100 m, see metrics.json notes), fps end to
end (image loading, front end, estimation, trajectory files; no recording, no plot; best of --repeat), and
cpu_ms: process CPU time per frame of the whole run (all threads, incl. evaluation; best of --repeat), which
is steadier than fps on a shared machine.
Goals checked at the end: ours-gt ATE <= 0.5 x opencv-gt ATE; triangulation (window backend) ATE <= 1.5 x
gt ATE (the frame-to-frame loop's ratio beside it, row "triangulation/none"); >= 30 fps and >= the OpenCV
pipeline's fps on 1241x376 frames; the window's bundle-adjustment time per call (median, p95) and per
keyframe.

    .venv/bin/python scripts/bench_vo.py                     # all sequences
    .venv/bin/python scripts/bench_vo.py --sequences kitti --repeat 3
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from vo import pipeline as _pipeline  # noqa: E402
from vo.frontend import FRONTENDS  # noqa: E402

SYNTHETIC = ("drive", "handheld", "rotation")
KITTI = ROOT.parent / "shared" / "data" / "kitti_excerpt_seq1"


def synthetic_sequence(preset: str, frames: int | None, seed: int) -> Path:
    """Render (once, cached) a synthetic preset with depth; returns its folder."""
    import vo.synthetic as syn

    n = frames or syn.PRESETS[preset]["frames"]
    target = ROOT / "datasets" / "synthetic" / f"bench_{preset}_{n}_s{seed}"
    try:
        done = syn.is_complete(target, preset, n, seed)
    except Exception:
        done = False
    if not done:
        t0 = time.perf_counter()
        print(f"rendering {preset} ({n} frames) into {target} ...", file=sys.stderr, flush=True)
        syn.render_sequence(target, preset, n, seed, depth=True)
        print(f"  {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)
    return target


def run_one(seq, estimator: str, scale: str, frontend: str, seed: int, overrides=None) -> dict:
    """Run the loop once; the row's metrics, fps and process CPU ms per frame (repeats: :func:`merge_repeat`).

    ``overrides``: VOConfig fields to set (dict fields such as engine_options are updated, not replaced)."""
    from vo.runner import run_sequence
    from vo.pipeline import VOConfig

    cfg = VOConfig(frontend=frontend, scale=scale, estimator=estimator, seed=seed)
    for k, v in (overrides or {}).items():
        if isinstance(getattr(cfg, k), dict):
            getattr(cfg, k).update(v)
        else:
            setattr(cfg, k, v)
    c0 = time.process_time()
    with tempfile.TemporaryDirectory(prefix="bench_vo_") as tmp:
        s = run_sequence(seq, cfg, Path(tmp), rerun=False, progress=False, write_plot=False)
    m = s.metrics
    ev = m.get("evaluation") or {}
    rpe = ev.get("rpe", {})
    kit = ev.get("kitti", {})
    return {
        "estimator": estimator, "scale": scale, "frames": m["frames"],
        "ate": ev.get("ate", {}).get("rmse"), "rpe_t": rpe.get("trans", {}).get("rmse"),
        "rpe_r": rpe.get("rot", {}).get("rmse"), "t_err": kit.get("t_err_pct"),
        "r_err": kit.get("r_err_deg_per_100m"), "fps": m["fps"], "fps_runs": [m["fps"]],
        "cpu_ms": 1e3 * (time.process_time() - c0) / max(m["frames"], 1),
        "failed": m["counts"]["failed"], "low_parallax": m["counts"]["low_parallax"],
        "pure_rotation": m["counts"]["pure_rotation"], "path_m": ev.get("gt_path_length"),
        "backend": m["config"].get("backend"), "ba": m.get("backend"),
    }


def merge_repeat(row: dict, again: dict) -> None:
    """Fold a repeat into ``row``: metrics stay the first run's (runs are deterministic), fps the best, CPU
    the least."""
    row["fps_runs"] += again["fps_runs"]
    row["fps"] = max(row["fps_runs"])
    row["cpu_ms"] = min(row["cpu_ms"], again["cpu_ms"])


def warm_up(seq, frontend: str) -> None:
    """Compile the numba kernels (first call) outside the timed runs."""
    from vo.runner import run_sequence
    from vo.pipeline import VOConfig

    with tempfile.TemporaryDirectory(prefix="bench_vo_") as tmp:
        run_sequence(seq, VOConfig(frontend=frontend, scale="none"), Path(tmp), max_frames=min(8, len(seq)),
                     rerun=False, progress=False, write_plot=False)


def fmt(x, spec=".4f"):
    return "-" if x is None else format(x, spec)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sequences", default="drive,handheld,rotation,kitti",
                    help="comma list of synthetic presets and/or 'kitti' (default: all)")
    ap.add_argument("--frames", type=int, default=None, help="frames per synthetic sequence (default: preset's)")
    ap.add_argument("--seed", type=int, default=0, help="render and RANSAC seed (default: 0)")
    ap.add_argument("--frontend", default=_pipeline.VOConfig().frontend, choices=FRONTENDS,
                    help="front end of every run (default: vo run's)")
    ap.add_argument("--scales", default="gt,triangulation,depth", help="our scale modes to run")
    ap.add_argument("--repeat", type=int, default=1,
                    help="runs per configuration, interleaved across configurations; fps is the best (default 1)")
    ap.add_argument("--json", default=None, help="also write the rows to this JSON file")
    ap.add_argument("--config", default=None, metavar="JSON",
                    help='VOConfig fields for every run, e.g. \'{"prosac": false}\' or '
                         '\'{"engine_options": {"batch_size": 8}}\' (A/B: run twice, or see --ab)')
    ap.add_argument("--ab", default=None, metavar="JSON",
                    help="also run our pipeline with these VOConfig fields (on top of --config), interleaved "
                         "with the plain runs; rows marked 'ours+ab'")
    args = ap.parse_args(argv)

    import vo.io
    from vo.pipeline import VOConfig

    def _fields(text, flag):
        if text is None:
            return {}
        try:
            d = json.loads(text)
        except json.JSONDecodeError as exc:
            ap.error(f"{flag}: not JSON: {exc}")
        if not isinstance(d, dict):
            ap.error(f"{flag}: a JSON object of VOConfig fields expected")
        bad = [k for k in d if not hasattr(VOConfig(), k)]
        if bad:
            ap.error(f"{flag}: unknown VOConfig field(s): {', '.join(bad)}")
        return d

    base = _fields(args.config, "--config")
    ab = _fields(args.ab, "--ab")
    rows = []
    names = [s.strip() for s in args.sequences.split(",") if s.strip()]
    for name in names:
        if name == "kitti":
            if not KITTI.is_dir():
                print(f"skipping kitti: {KITTI} not present", file=sys.stderr)
                continue
            path = KITTI
        elif name in SYNTHETIC:
            path = synthetic_sequence(name, args.frames, args.seed)
        else:
            ap.error(f"unknown sequence {name!r}")
        seq = vo.io.open_sequence(path)
        has_depth = bool(seq.depth_paths) and any(p is not None for p in seq.depth_paths)
        warm_up(seq, args.frontend)
        runs = [("opencv", "gt")]
        for sc in [s.strip() for s in args.scales.split(",") if s.strip()]:
            if sc == "depth" and not has_depth:
                continue
            runs.append(("ours", sc))
            if sc == "triangulation":  # the frame-to-frame loop beside the default window backend
                runs.append(("ours", "triangulation/none"))
            if args.ab is not None:
                runs.append(("ours+ab", sc))
        # repeats are interleaved (all configurations once, then again, ...): the host's speed drifts, and
        # back-to-back blocks per configuration would hand that drift to one side of the comparison
        got = {}
        for rep in range(max(args.repeat, 1)):
            for est, sc in runs:
                over = {**base, **ab} if est == "ours+ab" else base
                scale, _, backend = sc.partition("/")
                if backend:
                    over = {**over, "backend": backend}
                r = run_one(seq, "ours" if est == "ours+ab" else est, scale, args.frontend, args.seed, over)
                r["scale"] = sc
                if (est, sc) in got:
                    merge_repeat(got[(est, sc)], r)
                else:
                    got[(est, sc)] = r
        for est, sc in runs:
            r = got[(est, sc)]
            r["estimator"] = est
            r["sequence"] = name
            r["size"] = f"{seq.image_size[0]}x{seq.image_size[1]}"
            rows.append(r)
            print(f"  {name:9s} {est:6s} {sc:13s} ATE {fmt(r['ate'])}  fps {r['fps']:.1f}", file=sys.stderr,
                  flush=True)

    hdr = (f"{'sequence':10s} {'size':9s} {'pipeline':8s} {'scale':13s} {'frames':>6s} {'ATE[m]':>8s} "
           f"{'RPE[m]':>8s} {'RPE[deg]':>8s} {'t_err%':>7s} {'r_err':>7s} {'fps':>6s} {'cpu_ms':>6s} {'failed':>6s}")
    print(hdr)
    print("-" * len(hdr))
    for r in rows:
        print(f"{r['sequence']:10s} {r['size']:9s} {r['estimator']:8s} {r['scale']:13s} {r['frames']:6d} "
              f"{fmt(r['ate']):>8s} {fmt(r['rpe_t']):>8s} {fmt(r['rpe_r'], '.3f'):>8s} {fmt(r['t_err'], '.2f'):>7s} "
              f"{fmt(r['r_err'], '.2f'):>7s} {r['fps']:6.1f} {r['cpu_ms']:6.1f} {r['failed']:6d}")
    print()
    print("goals (per sequence):")
    for name in dict.fromkeys(r["sequence"] for r in rows):
        by = {(r["estimator"], r["scale"]): r for r in rows if r["sequence"] == name}
        cv, gt, tri = by.get(("opencv", "gt")), by.get(("ours", "gt")), by.get(("ours", "triangulation"))
        parts = []
        if cv and gt and cv["ate"] and gt["ate"] is not None:
            q = gt["ate"] / cv["ate"]
            parts.append(f"ATE ours/opencv (gt scale) = {q:.2f} ({'ok' if q <= 0.5 else 'MISSED'} <= 0.5)")
        f2f = by.get(("ours", "triangulation/none"))
        if gt and tri and gt["ate"] and tri["ate"] is not None:
            q = tri["ate"] / gt["ate"]
            parts.append(f"ATE triangulation ({tri['backend']})/gt = {q:.2f} ({'ok' if q <= 1.5 else 'MISSED'} <= 1.5)")
            if f2f and f2f["ate"] is not None:
                parts.append(f"frame-to-frame/gt = {f2f['ate'] / gt['ate']:.2f}")
        if gt and cv:
            parts.append(f"fps ours-gt {gt['fps']:.1f} vs opencv {cv['fps']:.1f}; CPU ms/frame ours {gt['cpu_ms']:.1f} "
                         f"vs opencv {cv['cpu_ms']:.1f}")
        if tri and cv:
            ok = tri["fps"] >= 30 and tri["fps"] >= cv["fps"]
            parts.append(f"fps triangulation ({tri['backend']}) {tri['fps']:.1f} vs opencv {cv['fps']:.1f} "
                         f"({'ok' if ok else 'MISSED'} >= 30 and >= opencv)")
        if tri and tri.get("ba"):
            b = tri["ba"]
            parts.append(f"BA ms per call median {b['ba_ms_median']} p95 {b['ba_ms_p95']}, per keyframe "
                         f"{b['ba_ms_per_keyframe']} ({b['calls']} calls, {b['keyframes']} keyframes)")
        print(f"  {name}: " + "; ".join(parts))
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
