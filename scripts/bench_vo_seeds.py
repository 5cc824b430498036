#!/usr/bin/env python
"""Accuracy over render seeds: one synthetic preset rendered with several seeds, the VO goals per seed.

Per seed: ours with gt and triangulation scale, and the OpenCV-only pipeline with gt scale (same front
end and loop, cv2.findEssentialMat + cv2.recoverPose), ATE (m) after Sim(3) alignment, and the two accuracy
goals of the VO issue (ours/OpenCV <= 0.5 at gt scale; triangulation <= 2 x gt). The RANSAC seed is the
same for every render seed (``--ransac-seed``), so rows differ only by the scene. Accuracy only: timings
belong to scripts/bench_vo.py. Sequences are rendered once (git-ignored, like bench_vo.py's).

    .venv/bin/python scripts/bench_vo_seeds.py --preset drive --seeds 0-7
    .venv/bin/python scripts/bench_vo_seeds.py --seeds 0-7 --config '{"frontend_options": {"align": true}}'
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT.parent))

from bench_vo import run_one, synthetic_sequence  # noqa: E402


def seed_list(text: str) -> list[int]:
    """'0-3,7' -> [0, 1, 2, 3, 7]."""
    out = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out.extend(range(int(a), int(b) + 1) if b else [int(a)])
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="drive", choices=("drive", "handheld", "rotation"))
    ap.add_argument("--frontend", default=None, help="front end of every run (default: vo run's, VOConfig().frontend)")
    ap.add_argument("--seeds", default="0-7", help="render seeds, e.g. 0-7 or 1,3,5 (default 0-7)")
    ap.add_argument("--frames", type=int, default=None, help="frames per sequence (default: the preset's)")
    ap.add_argument("--ransac-seed", type=int, default=0, help="seed of the loop's RANSAC (default 0)")
    ap.add_argument("--config", default=None, metavar="JSON", help="VOConfig fields for every run (both pipelines)")
    ap.add_argument("--window", default=None, metavar="JSON",
                    help="WindowOptions of the window-backend run, e.g. '{\"bundle.window\": 25}' (default: defaults)")
    ap.add_argument("--json", default=None, help="also write the rows to this JSON file")
    args = ap.parse_args(argv)
    try:
        over = json.loads(args.config) if args.config else {}
        seeds = seed_list(args.seeds)
    except ValueError as exc:
        print(f"error: bad --config or --seeds: {exc}", file=sys.stderr)
        return 2
    import vo.io
    from vo.pipeline import VOConfig

    fe = args.frontend or VOConfig().frontend
    rows = []
    win = {**over, "backend": "window", "window": json.loads(args.window) if args.window else None}
    print(f"{args.preset}, front end {fe}, RANSAC seed {args.ransac_seed}, config {over or 'default'}, "
          f"window {args.window or 'default'}")
    print(f"{'seed':>4} {'opencv gt':>10} {'ours gt':>9} {'ours/cv':>8} {'tri none':>9} {'tri/gt':>7} "
          f"{'tri window':>10} {'win/gt':>7}")
    for s in seeds:
        seq = vo.io.open_sequence(synthetic_sequence(args.preset, args.frames, s))
        cv = run_one(seq, "opencv", "gt", fe, args.ransac_seed, over)["ate"]
        gt = run_one(seq, "ours", "gt", fe, args.ransac_seed, over)["ate"]
        tri = run_one(seq, "ours", "triangulation", fe, args.ransac_seed, {**over, "backend": "none"})["ate"]
        tw = run_one(seq, "ours", "triangulation", fe, args.ransac_seed, win)["ate"]
        rows.append({"seed": s, "opencv_gt": cv, "ours_gt": gt, "ours_tri": tri, "ours_tri_window": tw})
        print(f"{s:>4} {cv:>10.4f} {gt:>9.4f} {gt / cv:>8.2f} {tri:>9.4f} {tri / gt:>7.2f} {tw:>10.4f} {tw / gt:>7.2f}",
              flush=True)
    mean = {k: sum(r[k] for r in rows) / len(rows) for k in ("opencv_gt", "ours_gt", "ours_tri", "ours_tri_window")}
    print(f"{'mean':>4} {mean['opencv_gt']:>10.4f} {mean['ours_gt']:>9.4f} {'':>8} {mean['ours_tri']:>9.4f} {'':>7} "
          f"{mean['ours_tri_window']:>10.4f}")
    ok_cv = sum(r["ours_gt"] <= 0.5 * r["opencv_gt"] for r in rows)
    ok_tri = sum(r["ours_tri"] <= 2.0 * r["ours_gt"] for r in rows)
    ok_win = sum(r["ours_tri_window"] <= 1.5 * r["ours_gt"] for r in rows)
    print(f"goals met on {ok_cv}/{len(rows)} seeds (ours/OpenCV <= 0.5), {ok_tri}/{len(rows)} (tri none/gt <= 2), "
          f"{ok_win}/{len(rows)} (tri window/gt <= 1.5)")
    if args.json:
        Path(args.json).write_text(json.dumps({"preset": args.preset, "config": over, "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
