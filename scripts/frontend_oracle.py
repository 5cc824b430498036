"""How much of the VO error is the front end's? Runs the loop on a rendered sequence with exact tracks.

For each mode of :class:`vo.synthetic.oracle.OracleKLT` and scale mode it prints the ATE (m, after Sim(3)
alignment) and how far the KLT positions were from the true projections of their corners (median / p90
px over clean tracks). ``klt`` is the normal front end (same ATE as a plain run), ``clean`` drops corners
on quad borders and object outlines, ``exact`` puts the clean tracks at their true projections plus
white noise (``--noise``, px per axis).

    .venv/bin/python scripts/frontend_oracle.py datasets/synthetic/bench_drive_150_s2 --noise 0,0.3
    .venv/bin/python scripts/frontend_oracle.py datasets/synthetic/bench_drive_150_s0 --modes exact --noise 0.3 \
        --seed 0 --noise-seed 1 --window '{"bundle.every": 1}'
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sequence", help="a rendered sequence folder (with synthetic.json)")
    ap.add_argument("--modes", default="klt,clean,exact", help="comma-separated oracle modes")
    ap.add_argument("--noise", default="0,0.3", help="comma-separated noise levels (px) for mode exact")
    ap.add_argument("--scales", default="gt,triangulation", help="comma-separated scale modes")
    ap.add_argument("--seed", type=int, default=None, help="RANSAC seed (default: the sequence's seed)")
    ap.add_argument("--noise-seed", type=int, default=None, help="seed of the exact mode's noise (default: --seed)")
    ap.add_argument("--window", default=None, metavar="JSON",
                    help="WindowOptions of the window backend, e.g. '{\"bundle.every\": 1}' (default: defaults)")
    args = ap.parse_args(argv)
    import json

    window = json.loads(args.window) if args.window else None

    import vo.io
    from vo.runner import run_sequence
    from vo.pipeline import VOConfig
    from vo.synthetic.oracle import OracleKLT, world_of

    seq = vo.io.open_sequence(args.sequence)
    world = world_of(args.sequence)
    if len(world.poses) != len(seq) or not np.allclose(world.poses, seq.gt_poses, atol=1e-6):
        print(f"error: {args.sequence}: its synthetic.json does not rebuild its poses", file=sys.stderr)
        return 2
    seed = args.seed if args.seed is not None else world.seed
    runs = []
    for mode in args.modes.split(","):
        for noise in ([float(x) for x in args.noise.split(",")] if mode == "exact" else [0.0]):
            runs.append((mode, noise))
    scales = args.scales.split(",")
    print(f"{seq.name}: {len(seq)} frames, RANSAC seed {seed}")
    print(f"{'mode':<8} {'noise px':>8} " + " ".join(f"{'ATE ' + s:>18}" for s in scales)
          + f" {'KLT err med / p90 px':>22} {'s':>6}")
    for mode, noise in runs:
        ates, errs = [], []
        t0 = time.perf_counter()
        for scale in scales:
            fe = OracleKLT(world, seq.K, seq.image_size, mode=mode, noise_px=noise,
                           seed=seed if args.noise_seed is None else args.noise_seed)
            with tempfile.TemporaryDirectory() as d:
                s = run_sequence(seq, VOConfig(scale=scale, seed=seed, window=window), Path(d), rerun=False,
                                 progress=False, frontend=fe, write_plot=False)
            ates.append(s.metrics["evaluation"]["ate"]["rmse"])
            errs.extend(fe.errors)
        e = np.concatenate(errs) if errs else np.zeros(1)
        print(f"{mode:<8} {noise:>8.2f} " + " ".join(f"{a:>18.4f}" for a in ates)
              + f" {np.median(e):>10.3f} / {np.percentile(e, 90):<9.3f} {time.perf_counter() - t0:>6.0f}",
              flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
