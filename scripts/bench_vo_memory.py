#!/usr/bin/env python
"""VO memory over sequence length: resident memory of one long `vo run` sampled as it goes.

Renders (once, cached and git-ignored like bench_vo.py's) a long drive sequence, runs the loop on it in
this process with every output on (trajectory files, metrics, Rerun recording, plot), and samples the
process's resident set size (VmRSS) every ``--every`` seconds together with the number of frames the
trajectory file holds at that moment. Prints RSS at 10/25/50/75/100 % of the frames and the slope of a
least-squares line through the samples of the second half (KiB per frame): flat memory means a slope
near zero, i.e. nothing is kept per frame beyond a few numbers.

    .venv/bin/python scripts/bench_vo_memory.py                 # drive, 600 frames, triangulation scale
    .venv/bin/python scripts/bench_vo_memory.py --frames 1200 --scale gt --no-align-tracks --backend none
    .venv/bin/python scripts/bench_vo_memory.py --frames 1200 --video FFV1 --no-rerun   # decoded from one video file
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT.parent))

import numpy as np  # noqa: E402

from bench_vo import synthetic_sequence  # noqa: E402


def rss_mib() -> float:
    """Resident set size of this process now (MiB), from /proc (Linux)."""
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmRSS in /proc/self/status")


def count_lines(path: Path) -> int:
    """Poses in a TUM trajectory file so far (comment lines not counted)."""
    try:
        with open(path, "rb") as fh:
            return sum(1 for line in fh if line.strip() and not line.startswith(b"#"))
    except OSError:
        return 0


def write_video(folder: Path, out: Path, fourcc: str) -> Path:
    """The sequence's frames as one video file in ``out`` (calibration ``<clip>.txt`` beside it, fx fy cx cy)."""
    import cv2

    out.mkdir(parents=True, exist_ok=True)
    frames = sorted((folder / "image_0").glob("*.png"))
    h, w = cv2.imread(str(frames[0]), cv2.IMREAD_GRAYSCALE).shape
    path = out / ("clip.mkv" if fourcc == "FFV1" else "clip.avi")
    api = cv2.CAP_OPENCV_MJPEG if fourcc == "MJPG" else cv2.CAP_FFMPEG
    wr = cv2.VideoWriter(str(path), api, cv2.VideoWriter_fourcc(*fourcc), 10.0, (w, h), True)
    if not wr.isOpened():
        raise SystemExit(f"error: this OpenCV cannot write {fourcc}")
    wr.set(cv2.VIDEOWRITER_PROP_QUALITY, 100)
    for f in frames:
        wr.write(cv2.cvtColor(cv2.imread(str(f), cv2.IMREAD_GRAYSCALE), cv2.COLOR_GRAY2BGR))
    wr.release()
    P = [float(x) for x in (folder / "calib.txt").read_text().split()[1:]]
    path.with_suffix(".txt").write_text(f"{P[0]} {P[5]} {P[2]} {P[6]}\n")
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=600, help="frames of the drive sequence (default 600)")
    ap.add_argument("--seed", type=int, default=0, help="render seed (default 0)")
    ap.add_argument("--scale", default="triangulation", help="scale mode (default triangulation)")
    ap.add_argument("--align-tracks", action=argparse.BooleanOptionalAction, default=True,
                    help="KLT with template-anchored alignment (default, as vo run)")
    ap.add_argument("--backend", default="auto", help="VO backend: auto (default), window or none")
    ap.add_argument("--no-rerun", action="store_true", help="without the Rerun recording")
    ap.add_argument("--every", type=float, default=0.25, help="sampling period (s)")
    ap.add_argument("--video", choices=("FFV1", "MJPG"), default=None,
                    help="run on the frames written as one video file (FFV1 .mkv or MJPG .avi, quality 100, its "
                         "calibration beside it) instead of the PNG folder: the reader decodes as the run goes")
    args = ap.parse_args(argv)
    if not Path("/proc/self/status").exists():
        print("error: this benchmark reads /proc/self/status (Linux only)", file=sys.stderr)
        return 2

    import vo.io
    from vo.runner import run_sequence
    from vo.pipeline import VOConfig

    folder = synthetic_sequence("drive", args.frames, args.seed)
    cfg = VOConfig(scale=args.scale, seed=0)
    cfg.frontend_options.update({"align": bool(args.align_tracks)})
    cfg.backend = args.backend
    samples = []  # (frames written, rss MiB)
    stop = threading.Event()
    with tempfile.TemporaryDirectory(prefix="bench_vo_memory_") as tmp:
        if args.video:
            if args.scale == "gt":
                print("error: --video has no ground truth: use --scale triangulation or none", file=sys.stderr)
                return 2
            seq = vo.io.open_sequence(write_video(folder, Path(tmp) / "video", args.video))
        else:
            seq = vo.io.open_sequence(folder)
        traj = Path(tmp) / "trajectory_tum.txt"

        def sample():
            while not stop.is_set():
                samples.append((count_lines(traj), rss_mib()))
                stop.wait(args.every)

        rss0 = rss_mib()
        th = threading.Thread(target=sample, daemon=True)
        t0 = time.perf_counter()
        th.start()
        try:
            s = run_sequence(seq, cfg, Path(tmp), rerun=not args.no_rerun, progress=False)
        finally:
            stop.set()
            th.join()
        wall = time.perf_counter() - t0
        samples.append((count_lines(traj), rss_mib()))
        rrd = Path(tmp) / "recording.rrd"
        rrd_mib = rrd.stat().st_size / 2 ** 20 if rrd.exists() else 0.0
    n = s.metrics["frames"]
    f = np.array([a for a, _ in samples], dtype=float)
    r = np.array([b for _, b in samples])
    print(f"drive {args.frames} frames (seed {args.seed}{', ' + args.video + ' video' if args.video else ''}), "
          f"scale {args.scale}, backend {args.backend}, "
          f"align {args.align_tracks}, "
          f"rerun {not args.no_rerun}: {n} frames in {wall:.0f} s, recording {rrd_mib:.0f} MiB on disk")
    print(f"RSS before the run {rss0:.0f} MiB; peak during it {r.max():.0f} MiB")
    print(f"{'frames written':>15} {'RSS MiB':>8}")
    for q in (0.1, 0.25, 0.5, 0.75, 1.0):
        k = int(np.argmax(f >= q * n)) if np.any(f >= q * n) else len(f) - 1
        print(f"{int(f[k]):>15} {r[k]:>8.0f}")
    half = f >= 0.5 * n
    if half.sum() >= 3 and np.ptp(f[half]) > 0:
        slope = np.polyfit(f[half], r[half], 1)[0] * 1024.0
        print(f"slope over the second half: {slope:.1f} KiB/frame "
              f"({slope * n / 1024.0:.1f} MiB if it held over all {n} frames)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
