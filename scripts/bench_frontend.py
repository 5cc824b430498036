#!/usr/bin/env python
"""Front ends at low frame rates: ATE per front end and stride on the KITTI excerpt and the handheld preset.

Per sequence and ``--stride`` (every N-th frame): the OpenCV-only pipeline (today's KLT front end,
cv2.findEssentialMat + cv2.recoverPose, gt scale, as scripts/bench_vo.py runs it), then each ``--frontends``
entry with gt scale and with triangulation scale (the window backend). Columns: ATE rmse after Sim(3) (m),
failed frames, fps end to end (frame loop; best of ``--repeat`` interleaved runs), cpu_ms: process CPU time
per frame of the whole run (all threads, incl. start-up and evaluation; least of the repeats), steadier than fps
on a shared machine (30 fps on one core needs <= 33.3).

With stride 1 in the list also each front end alone (track, accept every 3rd image; images decoded
beforehand): CPU ms per frame, least of 2 x ``--repeat`` + 1 interleaved passes, and the share of the
``auto`` front end's time spent in its rescue passes, its only work beyond KLT's (KITTI also at stride 2).

Goals checked per (sequence, stride) for ``--default`` (the front end ``vo run`` uses):
gt-scale ATE <= 0.5 x the OpenCV pipeline's; <= 1.1 x ORB's where ORB beats KLT; triangulation ATE <= 2 x
gt ATE. Speed at stride 1 on the 1241x376 excerpt: the default's fps / KLT's fps in the same run (>= 0.95,
best of interleaved repeats) and >= 30 fps, triangulation scale (the default run).

    .venv/bin/python scripts/bench_frontend.py
    .venv/bin/python scripts/bench_frontend.py --sequences kitti --strides 1,5 --repeat 3
    .venv/bin/python scripts/bench_frontend.py --sequences handheld --strides 20,30   # beyond the goals
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))

import numpy as np  # noqa: E402
from bench_vo import KITTI, synthetic_sequence  # noqa: E402

STRIDES = {"kitti": (1, 2, 3, 5), "handheld": (1, 5, 10)}


def run_one(seq, frontend: str, scale: str, estimator: str, stride: int, seed: int) -> dict:
    from vo.pipeline import VOConfig
    from vo.runner import run_sequence

    cfg = VOConfig(frontend=frontend, scale=scale, estimator=estimator, seed=seed)
    c0 = time.process_time()
    with tempfile.TemporaryDirectory(prefix="bench_fe_") as tmp:
        s = run_sequence(seq, cfg, Path(tmp), rerun=False, progress=False, write_plot=False, stride=stride)
    m = s.metrics
    ate = ((m.get("evaluation") or {}).get("ate") or {}).get("rmse")
    cpu = 1e3 * (time.process_time() - c0) / max(m["frames"], 1)
    return {"ate": ate, "frames": m["frames"], "failed": m["counts"]["failed"], "fps": [m["fps"]], "cpu_ms": [cpu]}


def frontend_ms(seq, fronts, repeat: int) -> dict:
    """CPU ms per frame of each front end alone (track, then accept every 3rd frame, skip the others) over the
    whole sequence at stride 1: the least of ``repeat`` interleaved passes (images decoded once, beforehand)."""
    from vo.frontend import make_frontend

    images = [seq.load_image(i) for i in range(len(seq))]
    best = {f: float("inf") for f in fronts}
    share = {}
    for _ in range(max(repeat, 1)):
        for f in fronts:
            fe = make_frontend(f, seq.K, seq.image_size, seq.dist)
            c0, t0 = time.process_time(), time.perf_counter()
            for i, img in enumerate(images):
                fe.track(img)
                fe.accept(None) if i % 3 == 0 else fe.skip()
            best[f] = min(best[f], 1e3 * (time.process_time() - c0) / len(images))
            if hasattr(fe, "rescue_s"):  # the auto front end's work beyond KLT, as a share of its own run
                share.setdefault(f, []).append(fe.rescue_s / (time.perf_counter() - t0))
    return best, {f: float(np.median(v)) for f, v in share.items()}


def fmt(x, spec=".4f"):
    return "-" if x is None else format(x, spec)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sequences", default="kitti,handheld", help="comma list: kitti, handheld (default both)")
    ap.add_argument("--strides", default=None, help="comma list (default: kitti 1,2,3,5; handheld 1,5,10)")
    ap.add_argument("--frontends", default=None, help="comma list (default: klt, orb and the default)")
    ap.add_argument("--default", default=None, help="the front end the goals are checked for (default: VOConfig's)")
    ap.add_argument("--repeat", type=int, default=2, help="interleaved timing runs at stride 1 (default 2)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    import vo.io
    from vo.pipeline import VOConfig, warm_up
    from vo.runner import slice_sequence

    default = args.default or VOConfig().frontend
    fronts = [f.strip() for f in (args.frontends or ",".join(dict.fromkeys(["klt", "orb", default]))).split(",")]
    rows = []
    fe_ms = {}
    for name in [s.strip() for s in args.sequences.split(",") if s.strip()]:
        path = KITTI if name == "kitti" else synthetic_sequence(name, None, args.seed)
        seq = vo.io.open_sequence(path)
        strides = [int(s) for s in args.strides.split(",")] if args.strides else STRIDES.get(name, (1,))
        for f in fronts:
            warm_up(VOConfig(frontend=f))
        if 1 in strides:  # front-end timing only with the stride-1 runs
            fe_ms[name] = frontend_ms(seq, fronts, 2 * args.repeat + 1)
        if name == "kitti" and 1 in strides:
            fe_ms["kitti stride 2"] = frontend_ms(slice_sequence(seq, 0, None, 2), fronts, 2 * args.repeat + 1)
        for stride in strides:
            runs = [("opencv", "klt", "gt")] + [("ours", f, sc) for f in fronts for sc in ("gt", "triangulation")]
            got = {}
            for rep in range(max(args.repeat, 1) if stride == 1 else 1):
                for est, f, sc in runs:
                    t0 = time.perf_counter()
                    r = run_one(seq, f, sc, est, stride, args.seed)
                    if (est, f, sc) in got:
                        got[(est, f, sc)]["fps"] += r["fps"]
                        got[(est, f, sc)]["cpu_ms"] += r["cpu_ms"]
                    else:
                        got[(est, f, sc)] = r
                    print(f"  {name} /{stride} {est} {f} {sc}: ATE {fmt(r['ate'])} fps {r['fps'][0]:.1f} "
                          f"({time.perf_counter() - t0:.1f} s)", file=sys.stderr, flush=True)
            for (est, f, sc), r in got.items():
                rows.append({"sequence": name, "size": f"{seq.image_size[0]}x{seq.image_size[1]}", "stride": stride,
                             "pipeline": est, "frontend": f, "scale": sc, **r})

    hdr = f"{'sequence':9s} {'stride':>6s} {'pipeline':8s} {'frontend':9s} {'scale':13s} {'frames':>6s} " \
          f"{'ATE[m]':>8s} {'failed':>6s} {'fps':>6s} {'cpu_ms':>6s}"
    print(hdr)
    print("-" * len(hdr))
    for r in rows:
        print(f"{r['sequence']:9s} {r['stride']:6d} {r['pipeline']:8s} {r['frontend']:9s} {r['scale']:13s} "
              f"{r['frames']:6d} {fmt(r['ate']):>8s} {r['failed']:6d} {max(r['fps']):6.1f} {min(r['cpu_ms']):6.1f}")
    print()
    for name, (ms, share) in fe_ms.items():
        print(f"front end alone, {name if 'stride' in name else name + ' stride 1'}, CPU ms per frame (least of "
              f"{2 * args.repeat + 1} interleaved): " + ", ".join(f"{f} {v:.2f}" for f, v in ms.items())
              + (f"; klt/{default} speed ratio {ms['klt'] / ms[default]:.3f}" if "klt" in ms and default in ms else "")
              + "".join(f"; {f} rescue passes {100 * v:.1f}% of its wall time (median)" for f, v in share.items()))
    print()
    print(f"goals for the default front end ({default}):")
    for key in dict.fromkeys((r["sequence"], r["stride"]) for r in rows):
        by = {(r["pipeline"], r["frontend"], r["scale"]): r for r in rows if (r["sequence"], r["stride"]) == key}
        cv, d, dt = by.get(("opencv", "klt", "gt")), by.get(("ours", default, "gt")), \
            by.get(("ours", default, "triangulation"))
        klt, orb = by.get(("ours", "klt", "gt")), by.get(("ours", "orb", "gt"))
        parts = []
        ok = True
        if cv and d and cv["ate"] and d["ate"] is not None:
            q = d["ate"] / cv["ate"]
            ok &= q <= 0.5
            parts.append(f"gt ATE / opencv {q:.2f} (<= 0.5)")
        if orb and klt and d and orb["ate"] is not None and d["ate"] is not None:
            if klt["ate"] is None or orb["ate"] < klt["ate"]:
                q = d["ate"] / orb["ate"]
                ok &= q <= 1.1
                parts.append(f"/ orb {q:.2f} (<= 1.1, orb beats klt)")
            else:
                parts.append("klt beats orb")
        if d and dt and d["ate"] and dt["ate"] is not None:
            q = dt["ate"] / d["ate"]
            ok &= q <= 2.0
            parts.append(f"triangulation / gt {q:.2f} (<= 2)")
        k_t = by.get(("ours", "klt", "triangulation"))
        if key[1] == 1 and dt and k_t and default != "klt":
            q = max(dt["fps"]) / max(k_t["fps"])
            fast = q >= 0.95 and max(dt["fps"]) >= 30
            ok &= fast
            parts.append(f"fps {max(dt['fps']):.1f} vs klt {max(k_t['fps']):.1f}: ratio {q:.2f} (>= 0.95, >= 30 fps); "
                         f"CPU ms/frame {min(dt['cpu_ms']):.1f} vs klt {min(k_t['cpu_ms']):.1f}")
        print(f"  {key[0]} stride {key[1]}: {'ok    ' if ok else 'MISSED'} " + "; ".join(parts))
    return 0


if __name__ == "__main__":
    sys.exit(main())
