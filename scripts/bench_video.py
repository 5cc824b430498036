#!/usr/bin/env python
"""Video input vs the same frames as PNG files: `vo run` on a sequence's frames written as a plain PNG folder
(frame0.png, frame1.png, ...: natural order) and as videos (MJPG at quality 100 with OpenCV's own encoder,
FFV1 lossless in .avi and .mkv), with a control for the lossy one (the frames the MJPG file decodes to,
written as PNG files: the video reader must give what they give), ATE of each against the sequence's ground truth (sim3-aligned, frames
paired by index) and its difference to the PNG run. OpenCV's FFmpeg writer makes odd widths even (KITTI's
1241 becomes 1240), so frames of an odd width are cropped by their last column for every input alike.

    .venv/bin/python scripts/bench_video.py ../shared/data/kitti_excerpt_seq1
    .venv/bin/python scripts/bench_video.py datasets/synthetic/bench_drive_150_s0 --scale gt --stride 2

The videos are written to a temporary folder (with a <stem>.txt calibration beside each) and removed after.
"""
from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

VIDEOS = (("mjpg_q100.avi", "MJPG", "CAP_OPENCV_MJPEG"), ("ffv1.avi", "FFV1", "CAP_FFMPEG"),
          ("ffv1.mkv", "FFV1", "CAP_FFMPEG"))


def write_inputs(seq, folder: Path) -> list[Path]:
    """The PNG folder and the videos of ``seq``'s frames (cropped to an even width), each with its calibration."""
    import cv2

    w, h = seq.image_size
    w -= w % 2
    calib = " ".join(f"{v:.10g}" for v in (seq.K[0, 0], seq.K[1, 1], seq.K[0, 2], seq.K[1, 2]))
    png = folder / "png"
    png.mkdir()
    for i in range(len(seq)):
        cv2.imwrite(str(png / f"frame{i}.png"), seq.load_image(i)[:, :w])
    (png / "calib.txt").write_text(calib + "\n")
    paths = [png]
    for name, fourcc, api in VIDEOS:
        path = folder / name
        wr = cv2.VideoWriter(str(path), getattr(cv2, api), cv2.VideoWriter_fourcc(*fourcc), 10.0, (w, h), True)
        if not wr.isOpened():
            print(f"{name}: this OpenCV cannot write {fourcc}; skipped")
            continue
        wr.set(cv2.VIDEOWRITER_PROP_QUALITY, 100)
        for i in range(len(seq)):
            wr.write(cv2.cvtColor(np.ascontiguousarray(seq.load_image(i)[:, :w]), cv2.COLOR_GRAY2BGR))
        wr.release()
        path.with_suffix(".txt").write_text(calib + "\n")
        paths.append(path)
        if fourcc == "MJPG":  # control: the frames this lossy video decodes to (plain OpenCV), as PNG files
            dec = folder / "mjpg_decoded_png"
            dec.mkdir()
            cap = cv2.VideoCapture(str(path))
            k = 0
            while True:
                ok, img = cap.read()
                if not ok:
                    break
                cv2.imwrite(str(dec / f"{k:06d}.png"), cv2.cvtColor(img, cv2.COLOR_BGR2GRAY))
                k += 1
            (dec / "calib.txt").write_text(calib + "\n")
            paths.append(dec)
    return paths


def ate(gt: np.ndarray, kitti_file: Path) -> float:
    from vo.eval.metrics import evaluate_detailed
    from vo.trajectory import Trajectory, read_kitti

    est = read_kitti(kitti_file).poses
    n = len(est)
    t = np.arange(n, dtype=np.float64)
    ev = evaluate_detailed(Trajectory(t, gt[:n]), Trajectory(t, est), align="sim3", match="index")
    return float(ev.metrics["ate"]["rmse"])


def main() -> int:
    import vo.io
    from vo.cli import main as vo_main
    from vo.runner import slice_sequence

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sequence")
    ap.add_argument("--scale", default="triangulation", choices=("triangulation", "none"),
                    help="scale mode of every run (gt needs ground truth, which a video has not)")
    ap.add_argument("--stride", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    seq = vo.io.open_sequence(args.sequence)
    gt = np.asarray(slice_sequence(seq, 0, None, args.stride).gt_poses)
    tmp = Path(tempfile.mkdtemp(prefix="bench_video_"))
    try:
        inputs = write_inputs(seq, tmp)
        rows = []
        for inp in inputs:
            out = tmp / f"out_{inp.name}"
            rc = vo_main(["run", str(inp), "--out", str(out), "-q", "--no-rerun", "--scale", args.scale,
                          "--stride", str(args.stride), "--seed", str(args.seed)])
            if rc != 0:
                print(f"{inp.name}: vo run exit {rc}")
                continue
            label = {"png": "frame0.png .. (PNG folder)", "mjpg_decoded_png": "  its frames decoded, as PNG"}
            rows.append((label.get(inp.name, inp.name), ate(gt, out / "trajectory_kitti.txt")))
        base = rows[0][1]
        w, h = seq.image_size
        print(f"{Path(args.sequence).name}: {len(gt)} frames of {w - w % 2}x{h}, stride {args.stride}, "
              f"scale {args.scale}, seed {args.seed}")
        print(f"{'input':34s} {'ATE rmse [m]':>12s} {'vs PNG':>8s}")
        for name, a in rows:
            print(f"{name:34s} {a:12.5f} {100 * (a - base) / base:+7.2f}%")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
