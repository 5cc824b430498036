#!/usr/bin/env python
"""Fundamental-matrix inlier masks vs hand labels on the shared AdelaideRMF scenes, per threshold.

For each threshold (px) and scene of ``../shared/data/adelaidermf_F_labelled`` (label >= 1 = inlier, see its
PROVENANCE.md): precision, recall and F1 of the returned inlier mask against the labels, for
ours ``find_fundamental(threshold=t, seed=S)`` (``--scoring msac`` default, ``magsac``, ``ransac``) and cv2
``findFundamentalMat`` with USAC_ACCURATE and USAC_MAGSAC (threshold t, confidence 0.999, 10000 iterations,
``cv2.setRNGSeed(S)``). Per threshold a table (one row per scene, then the mean), and at the end a summary
of mean F1 per method and threshold. ``--seeds 0-2`` averages every cell over seeds (same seeds for all).

    .venv/bin/python scripts/bench_f_labelled.py [--thresholds 1,1.5,2,3] [--seeds 0] [--scoring msac,magsac]
        [--ours-only] [--json out.json]

Single-threaded (cv2.setNumThreads(1), BLAS / numba threads 1); one warm-up call per method (numba).
ms = mean wall time per call.
"""
from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import ransac  # noqa: E402

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "adelaidermf_F_labelled"
SCENES = ["bonhall", "elderhallb", "glasscasea", "johnssonb", "ladysymon", "napierb", "nese",
          "oldclassicswing", "sene", "unihouse"]
CONF, MAX_ITERS = 0.999, 10000


def load(scene, root=DATA):
    a = np.loadtxt(root / f"{scene}_pts.txt")
    return np.ascontiguousarray(a[:, 0:2]), np.ascontiguousarray(a[:, 3:5]), a[:, 6] > 0


def prf(mask, labels):
    """(precision, recall, F1) of a boolean mask against boolean labels (0 for an empty mask)."""
    tp = int((mask & labels).sum())
    p = tp / max(int(mask.sum()), 1)
    r = tp / max(int(labels.sum()), 1)
    return p, r, (2 * p * r / (p + r) if p + r > 0 else 0.0)


def ours(scoring, **kw):
    def run(p1, p2, thr, seed):
        r = ransac.find_fundamental(p1, p2, threshold=thr, seed=seed, scoring=scoring, **kw)
        return r.inliers if r.success else None
    return run


def cv2_method(flag):
    import cv2

    def run(p1, p2, thr, seed):
        cv2.setRNGSeed(seed)
        F, mask = cv2.findFundamentalMat(p1, p2, flag, thr, CONF, MAX_ITERS)
        return None if F is None or mask is None else mask.ravel() > 0
    return run


def methods(scorings, ours_only=False):
    out = {f"ours-{s}": ours(s) for s in scorings}
    if not ours_only:
        import cv2

        cv2.setNumThreads(1)
        out["cv2-ACCURATE"] = cv2_method(cv2.USAC_ACCURATE)
        out["cv2-MAGSAC"] = cv2_method(cv2.USAC_MAGSAC)
    return out


def evaluate(meths, thresholds, seeds, scenes=SCENES, root=DATA):
    """rows: one dict per (threshold, scene, method), each cell the mean over seeds."""
    data = {s: load(s, root) for s in scenes}
    p1, p2, _ = data[scenes[0]]
    for fn in meths.values():  # warm-up (numba compilation), not timed
        fn(p1, p2, 1.0, 0)
    rows = []
    for thr in thresholds:
        for scene in scenes:
            p1, p2, labels = data[scene]
            for name, fn in meths.items():
                vals, ms = [], []
                for seed in seeds:
                    t0 = time.perf_counter()
                    m = fn(p1, p2, thr, seed)
                    ms.append((time.perf_counter() - t0) * 1e3)
                    m = np.zeros(len(labels), bool) if m is None else np.asarray(m, bool)
                    vals.append(prf(m, labels) + (int(m.sum()),))
                v = np.mean(vals, axis=0)
                rows.append({"threshold": thr, "scene": scene, "method": name, "n": len(labels),
                             "labelled_inliers": int(labels.sum()), "precision": float(v[0]),
                             "recall": float(v[1]), "f1": float(v[2]), "inliers": float(v[3]),
                             "ms": float(np.mean(ms))})
    return rows


def summary(rows):
    out = {}
    for r in rows:
        out.setdefault((r["threshold"], r["method"]), []).append(r)
    return {k: {m: float(np.mean([r[m] for r in v])) for m in ("precision", "recall", "f1", "ms")}
            for k, v in out.items()}


def print_tables(rows, meths, thresholds):
    sm = summary(rows)
    for thr in thresholds:
        print(f"\n## threshold {thr:g} px\n")
        print("| scene | N | labelled | " + " | ".join(f"{m} P / R / F1" for m in meths) + " |")
        print("|---|---:|---:|" + "---:|" * len(meths))
        for scene in dict.fromkeys(r["scene"] for r in rows):
            rs = {r["method"]: r for r in rows if r["threshold"] == thr and r["scene"] == scene}
            r0 = next(iter(rs.values()))
            print(f"| {scene} | {r0['n']} | {r0['labelled_inliers']} | " + " | ".join(
                f"{rs[m]['precision']:.3f} / {rs[m]['recall']:.3f} / {rs[m]['f1']:.3f}" for m in meths) + " |")
        print("| **mean** | | | " + " | ".join(
            f"{sm[thr, m]['precision']:.3f} / {sm[thr, m]['recall']:.3f} / **{sm[thr, m]['f1']:.3f}**"
            for m in meths) + " |")
    print("\n## mean F1 (ms per call)\n")
    print("| method | " + " | ".join(f"{t:g} px" for t in thresholds) + " |")
    print("|---|" + "---:|" * len(thresholds))
    for m in meths:
        print(f"| {m} | " + " | ".join(f"{sm[t, m]['f1']:.4f} ({sm[t, m]['ms']:.0f})" for t in thresholds) + " |")


def _seeds(text):
    if "-" in text:
        a, b = text.split("-")
        return list(range(int(a), int(b) + 1))
    return [int(x) for x in text.split(",")]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--thresholds", default="1,1.5,2,3")
    ap.add_argument("--seeds", default="0", help="e.g. 0 or 0-2 or 0,5")
    ap.add_argument("--scoring", default="msac", help="our scorings, comma-separated (msac, magsac, ransac)")
    ap.add_argument("--scenes", default=",".join(SCENES))
    ap.add_argument("--ours-only", action="store_true", help="skip cv2")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    if not DATA.is_dir():
        print(f"# {DATA} not found: nothing to do")
        return 0
    thresholds = [float(t) for t in args.thresholds.split(",")]
    seeds = _seeds(args.seeds)
    meths = methods(args.scoring.split(","), args.ours_only)
    t0 = time.perf_counter()
    rows = evaluate(meths, thresholds, seeds, args.scenes.split(","))
    print(f"# seeds {seeds}; confidence {CONF}, max {MAX_ITERS} iterations; single-threaded")
    print_tables(rows, meths, thresholds)
    print(f"\n# total {time.perf_counter() - t0:.1f} s")
    if args.json:
        args.json.write_text(json.dumps({"seeds": seeds, "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
