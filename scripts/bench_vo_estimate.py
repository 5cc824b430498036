#!/usr/bin/env python
"""The VO loop's two-view call on its own: ours vs cv2 on the matches a real run hands to the estimator.

Runs the loop once on a sequence (gt scale, default front end) and records every (keyframe, current)
match set it estimates; then times, single-threaded and side by side on identical inputs,
``ransac.estimate_relative_pose`` with the loop's settings against ``cv2.findEssentialMat`` (RANSAC, same
threshold, confidence and iteration cap) + ``cv2.recoverPose``, and prints the per-call CPU time of each
(best of --repeat passes), their ratio, and where our time goes (engine, final refit, the rest).

    .venv/bin/python scripts/bench_vo_estimate.py                      # the drive preset (bench_vo's)
    .venv/bin/python scripts/bench_vo_estimate.py --sequence ../shared/data/kitti_excerpt_seq1
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402


def capture(seq, cfg):
    """The (ref px, cur px, K, scores) of every estimate the loop makes on ``seq``."""
    import vo.pipeline as P

    calls = []
    orig = P.estimate_ours

    def spy(ref, cur, K, scores, c, rng):
        calls.append((ref.copy(), cur.copy(), K.copy(), None if scores is None else scores.copy()))
        return orig(ref, cur, K, scores, c, rng)

    P.estimate_ours = spy
    try:
        v = P.VisualOdometry(seq.K, seq.image_size, seq.dist, cfg, T_world_first=seq.gt_poses[0])
        for i in range(len(seq)):
            v.process(i, seq.timestamps[i], seq.load_image(i), gt_pose=seq.gt_poses[i])
    finally:
        P.estimate_ours = orig
    return calls


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sequence", default=None, help="sequence folder (default: bench_vo's drive preset)")
    ap.add_argument("--repeat", type=int, default=3, help="timed passes over all calls; best is shown")
    args = ap.parse_args(argv)

    import cv2

    import vo.io
    from ransac import estimate_relative_pose
    from vo.pipeline import VOConfig

    if args.sequence is None:
        sys.path.insert(0, str(ROOT / "scripts"))
        from bench_vo import synthetic_sequence

        path = synthetic_sequence("drive", None, 0)
    else:
        path = Path(args.sequence)
    seq = vo.io.open_sequence(path)
    cfg = VOConfig(scale="gt")
    calls = capture(seq, cfg)
    cv2.setNumThreads(1)

    def ours(c):
        ref, cur, K, sc = c
        return estimate_relative_pose(ref, cur, K, threshold=cfg.threshold, confidence=cfg.confidence,
                                      max_iterations=cfg.max_iterations, solver=cfg.solver, scores=sc,
                                      refine=cfg.refine, planar_check=False, seed=np.random.default_rng(0),
                                      **cfg.engine_options)

    def opencv(c):
        ref, cur, K, _ = c
        E, mask = cv2.findEssentialMat(ref, cur, K, method=cv2.RANSAC, prob=cfg.confidence,
                                       threshold=cfg.threshold, maxIters=cfg.max_iterations)
        if E is not None and E.shape == (3, 3):
            cv2.recoverPose(E, ref, cur, K, distanceThresh=1e6, mask=mask.copy())

    for c in calls[:5]:  # compile / warm caches
        ours(c)
        opencv(c)
    best = {"ours": np.inf, "cv2": np.inf}
    for _ in range(args.repeat):
        for name, fn in (("ours", ours), ("cv2", opencv)):
            t0 = time.process_time()
            for c in calls:
                fn(c)
            best[name] = min(best[name], (time.process_time() - t0) / len(calls))
    engine = [(ours(c).info or {}).get("ransac_time_s", np.nan) for c in calls]
    total = [ours(c).time_s for c in calls]
    n = np.array([len(c[0]) for c in calls])
    print(f"{seq.name}: {len(calls)} estimates, matches per call median {np.median(n):.0f} "
          f"(min {n.min()}, max {n.max()})")
    print(f"  ours  {1e3 * best['ours']:.2f} ms CPU per call   (engine {1e3 * np.nanmean(engine):.2f} ms of "
          f"{1e3 * np.mean(total):.2f} ms wall)")
    print(f"  cv2   {1e3 * best['cv2']:.2f} ms CPU per call   (findEssentialMat RANSAC + recoverPose)")
    print(f"  ours / cv2 = {best['ours'] / best['cv2']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
