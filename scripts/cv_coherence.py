#!/usr/bin/env python
"""Leave-one-scene-out cross-validation of find_fundamental's spatial-coherence mask parameters.

The mask (FundamentalOptions.coherence_lambda / _neighbours / _band, ransac.models._coherence) only removes rows
from the mask RANSAC returns, so RANSAC runs once per (scene, threshold, seed) with the mask off, and every grid
point (lambda, k, band), plus "off", is applied to that run's residuals. Each run is checked: the default grid
point must reproduce find_fundamental's default mask exactly (else the script stops).

F1 per (grid point, threshold, scene) is the mean over seeds, against the labels of the shared AdelaideRMF scenes
(scripts/bench_f_labelled.py's data, load and prf). Cross-validation: for each held-out scene the grid point of
best mean F1 on the other scenes is applied to it, per threshold ("per-t") and with one choice for all thresholds
together ("joint", best mean over thresholds and the other scenes). Ties of the best mean are resolved by
averaging the held-out F1 over the tied points (the expected F1 of a random pick among them). cv2 USAC_ACCURATE /
USAC_MAGSAC come from bench_f_labelled.evaluate (same seeds). Also printed: the in-sample grid (mean F1 per point
and threshold) and the spread over the default's grid neighbours (one step along one axis).

    PYTHONPATH=. .venv/bin/python scripts/cv_coherence.py [--thresholds 1,1.5,2,3] [--seeds 0-2]
        [--lambdas 0.05,0.1,0.15,0.2,0.3] [--neighbours 4,6,8,12] [--bands 1.25,1.5,2] [--no-cv2] [--json out.json]
"""
from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import itertools  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))

import bench_f_labelled as bench  # noqa: E402
import ransac  # noqa: E402
from ransac.models._coherence import coherent_mask  # noqa: E402
from ransac.models.fundamental import FundamentalModel  # noqa: E402

OFF = "off"


def base_runs(scenes, thresholds, seeds, check=True):
    """{(scene, t, seed): (data, residuals or None, mask without coherence)}; with ``check``, the default
    find_fundamental mask must equal the default coherence mask applied to the mask-off run."""
    d = ransac.FundamentalOptions()
    off = dataclasses.replace(d, coherence_lambda=None)
    out = {}
    for scene in scenes:
        p1, p2, _ = bench.load(scene)
        data = np.ascontiguousarray(np.column_stack([p1, p2]))
        for t in thresholds:
            model = FundamentalModel("7pt", oriented_threshold=t if d.oriented else None,
                                     oriented_radius=d.oriented_epipole_band * t)
            for seed in seeds:
                r = ransac.find_fundamental(p1, p2, threshold=t, seed=seed, options=off)
                inl = r.inliers if r.success else np.zeros(len(p1), bool)
                res = model.residuals(r.F[None], data)[0] if r.success else None
                out[scene, t, seed] = (data, res, inl)
                if check:
                    ref = ransac.find_fundamental(p1, p2, threshold=t, seed=seed)
                    ref = ref.inliers if ref.success else np.zeros(len(p1), bool)
                    mine = apply(out[scene, t, seed], t, (d.coherence_lambda, d.coherence_neighbours,
                                                          d.coherence_band))
                    if not np.array_equal(ref, mine):
                        raise SystemExit(f"default mask not reproduced: {scene} t={t} seed={seed} "
                                         f"({int(ref.sum())} vs {int(mine.sum())} inliers)")
    return out


def apply(run, t, g):
    data, res, inl = run
    if g == OFF or res is None or not inl.any():
        return inl
    lam, k, band = g
    return inl & coherent_mask(data, res, t, k, lam, band)


def f1_table(runs, grid, scenes, thresholds, seeds):
    """F1[g, t, scene], mean over seeds."""
    labels = {s: bench.load(s)[2] for s in scenes}
    F = np.zeros((len(grid), len(thresholds), len(scenes)))
    for gi, g in enumerate(grid):
        for ti, t in enumerate(thresholds):
            for si, s in enumerate(scenes):
                F[gi, ti, si] = np.mean([bench.prf(apply(runs[s, t, seed], t, g), labels[s])[2] for seed in seeds])
    return F


def loso(F, default_index):
    """Cross-validated held-out F1 (T, S) per threshold and scene: (per-t CV, joint CV, per-t stats, joint stats);
    stats count the folds where the default is among the best points and where it is the only best point."""
    G, T, S = F.shape
    per_t = np.zeros((T, S))
    joint = np.zeros((T, S))
    st_t = np.zeros((T, 2), int)
    st_j = np.zeros(2, int)
    for s in range(S):
        rest = np.delete(F, s, axis=2).mean(axis=2)               # (G, T)
        for t in range(T):
            best = np.flatnonzero(np.isclose(rest[:, t], rest[:, t].max(), rtol=0, atol=1e-12))
            per_t[t, s] = F[best, t, s].mean()
            st_t[t] += [default_index in best, list(best) == [default_index]]
        m = rest.mean(axis=1)
        best = np.flatnonzero(np.isclose(m, m.max(), rtol=0, atol=1e-12))
        joint[:, s] = F[best, :, s].mean(axis=0)
        st_j += [default_index in best, list(best) == [default_index]]
    return per_t, joint, st_t, st_j


def name(g):
    return OFF if g == OFF else f"lam={g[0]:g} k={g[1]} band={g[2]:g}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--thresholds", default="1,1.5,2,3")
    ap.add_argument("--seeds", default="0-2")
    ap.add_argument("--scenes", default=",".join(bench.SCENES))
    ap.add_argument("--lambdas", default="0.05,0.1,0.15,0.2,0.3")
    ap.add_argument("--neighbours", default="4,6,8,12")
    ap.add_argument("--bands", default="1.25,1.5,2")
    ap.add_argument("--no-cv2", action="store_true")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    if not bench.DATA.is_dir():
        print(f"# {bench.DATA} not found: nothing to do")
        return 0
    T = [float(x) for x in args.thresholds.split(",")]
    seeds = bench._seeds(args.seeds)
    scenes = args.scenes.split(",")
    lams = [float(x) for x in args.lambdas.split(",")]
    ks = [int(x) for x in args.neighbours.split(",")]
    bands = [float(x) for x in args.bands.split(",")]
    d = ransac.FundamentalOptions()
    dg = (d.coherence_lambda, d.coherence_neighbours, d.coherence_band)
    grid = list(itertools.product(lams, ks, bands))
    if dg not in grid:
        raise SystemExit(f"the default {name(dg)} is not in the grid")
    grid.append(OFF)
    di = grid.index(dg)
    t0 = time.perf_counter()
    runs = base_runs(scenes, T, seeds)
    F = f1_table(runs, grid, scenes, T, seeds)
    cv_t, cv_j, st_t, st_j = loso(F, di)
    per_t, joint = cv_t.mean(axis=1), cv_j.mean(axis=1)
    S = len(scenes)
    print(f"# seeds {seeds}; scenes {len(scenes)}; {len(grid) - 1} grid points + off; default {name(dg)}")

    cv = {}
    if not args.no_cv2:
        rows = bench.evaluate({k: v for k, v in bench.methods([], False).items()}, T, seeds, scenes)
        for r in rows:
            cv.setdefault(r["method"], np.zeros((len(T), S)))[T.index(r["threshold"]), scenes.index(r["scene"])] = \
                r["f1"]

    print("\n## mean F1 over scenes\n")
    print("| | " + " | ".join(f"{t:g} px" for t in T) + " |")
    print("|---|" + "---:|" * len(T))
    lines = [("default (in-sample)", F[di].mean(axis=1)), ("mask off", F[-1].mean(axis=1)),
             ("LOSO CV, per threshold", per_t), ("LOSO CV, one choice for all thresholds", joint),
             ("best grid point per threshold (in-sample)", F.mean(axis=2).max(axis=0))]
    lines += [(m, v.mean(axis=1)) for m, v in cv.items()]
    for lab, v in lines:
        print(f"| {lab} | " + " | ".join(f"{x:.4f}" for x in v) + " |")
    def diff(a, b):  # mean paired difference over scenes (standard error over scenes)
        d = a - b
        se = d.std(axis=1, ddof=1) / np.sqrt(S) if S > 1 else np.full(len(T), np.nan)
        return " | ".join(f"{x:+.4f} ({e:.4f})" for x, e in zip(d.mean(axis=1), se))

    print("\n## paired differences over scenes: mean (standard error)\n")
    print("| | " + " | ".join(f"{t:g} px" for t in T) + " |")
    print("|---|" + "---:|" * len(T))
    print(f"| CV per-t minus default | {diff(cv_t, F[di])} |")
    print(f"| CV joint minus default | {diff(cv_j, F[di])} |")
    for m, v in cv.items():
        print(f"| default minus {m} | {diff(F[di], v)} |")
        print(f"| CV per-t minus {m} | {diff(cv_t, v)} |")
        print(f"| CV joint minus {m} | {diff(cv_j, v)} |")

    print("\n## held-out F1 per scene: CV per-t minus default (0: same F1)\n")
    print("| scene | " + " | ".join(f"{t:g} px" for t in T) + " |")
    print("|---|" + "---:|" * len(T))
    for si, sc in enumerate(scenes):
        print(f"| {sc} | " + " | ".join(f"{x:+.4f}" for x in cv_t[:, si] - F[di, :, si]) + " |")

    print(f"\n## folds ({S}) where the default is among the best points / the only best point\n")
    for ti, t in enumerate(T):
        print(f"- {t:g} px: {st_t[ti, 0]} / {st_t[ti, 1]}")
    print(f"- joint: {st_j[0]} / {st_j[1]}")

    print("\n## CV choices per held-out scene (per threshold: the best points on the other scenes)\n")
    for si, s in enumerate(scenes):
        rest = np.delete(F, si, axis=2).mean(axis=2)
        parts = []
        for ti, t in enumerate(T):
            best = np.flatnonzero(np.isclose(rest[:, ti], rest[:, ti].max(), rtol=0, atol=1e-12))
            parts.append(f"{t:g}: {name(grid[best[0]])}" + (f" (+{len(best) - 1} tied)" if len(best) > 1 else ""))
        m = rest.mean(axis=1)
        best = np.flatnonzero(np.isclose(m, m.max(), rtol=0, atol=1e-12))
        parts.append(f"joint: {name(grid[best[0]])}" + (f" (+{len(best) - 1} tied)" if len(best) > 1 else ""))
        print(f"- {s}: " + "; ".join(parts))

    print("\n## plateau: the default and its grid neighbours (one step along one axis), mean F1\n")
    idx = {g: i for i, g in enumerate(grid)}
    axes = (lams, ks, bands)
    nb = [di]
    for a in range(3):
        pos = axes[a].index(dg[a])
        for q in (pos - 1, pos + 1):
            if 0 <= q < len(axes[a]):
                g = list(dg)
                g[a] = axes[a][q]
                nb.append(idx[tuple(g)])
    print("| point | " + " | ".join(f"{t:g} px" for t in T) + " |")
    print("|---|" + "---:|" * len(T))
    for i in nb:
        print(f"| {name(grid[i])} | " + " | ".join(f"{x:.4f}" for x in F[i].mean(axis=1)) + " |")
    mn = F[nb].mean(axis=2)
    print("| neighbourhood max - min | " + " | ".join(f"{x:.4f}" for x in mn.max(0) - mn.min(0)) + " |")
    full = F[:-1].mean(axis=2)
    print("| whole grid max - min | " + " | ".join(f"{x:.4f}" for x in full.max(0) - full.min(0)) + " |")
    rank = [int((full[:, ti] > full[di, ti] + 1e-12).sum()) + 1 for ti in range(len(T))]
    print("| default's rank in the grid | " + " | ".join(f"{r} / {len(grid) - 1}" for r in rank) + " |")

    print("\n## in-sample grid, mean F1 (sorted by the mean over thresholds)\n")
    print("| point | " + " | ".join(f"{t:g} px" for t in T) + " | mean |")
    print("|---|" + "---:|" * (len(T) + 1))
    order = np.argsort(-F.mean(axis=2).mean(axis=1), kind="stable")
    for i in order:
        v = F[i].mean(axis=1)
        print(f"| {name(grid[i])}{' (default)' if i == di else ''} | " + " | ".join(f"{x:.4f}" for x in v) +
              f" | {v.mean():.4f} |")
    print(f"\n# total {time.perf_counter() - t0:.1f} s")
    if args.json:
        args.json.write_text(json.dumps({
            "seeds": seeds, "scenes": scenes, "thresholds": T, "grid": [name(g) for g in grid],
            "f1": F.tolist(), "cv_per_t": cv_t.tolist(), "cv_joint": cv_j.tolist(),
            "cv2": {m: v.tolist() for m, v in cv.items()}}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
