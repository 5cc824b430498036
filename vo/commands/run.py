"""`python -m vo run [SEQUENCE/]`: monocular VO over a sequence, with trajectory files, metrics, plot, recording."""
from __future__ import annotations

HELP = "run monocular visual odometry on an image sequence or a video (default: the synthetic demo sequence)"

DESCRIPTION = """\
Run monocular visual odometry on SEQUENCE/ (KITTI, TUM RGB-D, EuRoC, synthetic or a plain image folder
with a calibration file; the layout is detected; a plain folder's images are taken in natural order,
frame2 before frame10) or on a video file (.mp4 .avi .mov .mkv ..., what OpenCV decodes; decoded as
the run goes; calibration from --intrinsics or a clip.txt / intrinsics.txt / camera.yaml beside it).
Without SEQUENCE the default synthetic sequence is rendered once (cached under datasets/synthetic/) and used.

Per frame: features (--frontend, KLT tracks aligned to their first patch) -> matches to the last keyframe
-> essential matrix and pose by our RANSAC (--solver, Sampson distance, --threshold 1 px, PROSAC ordered by
match quality) -> T_world_cam. With --backend window (the default for the triangulation and depth scales)
the length comes from a keyframe map and the pose is refined on its points; the newest --window-size
keyframes are bundle-adjusted every --ba-every keyframes, and a frame's pose is written once its keyframe
is final (a fixed lag). With --backend none each keyframe pair is scaled on its own (--scale). Every
input frame gets one pose, in order; frames that cannot be estimated are logged as degraded (low
parallax, pure rotation, failure: previous motion repeated).

Conventions: poses are camera-to-world T_world_cam; relative motion X_cur = R X_prev + t; pixels;
the first pose is the ground truth's first pose when there is ground truth, else the identity.

Outputs in --out (default runs/<sequence-name>/), written as the run goes:
  trajectory_tum.txt    timestamp tx ty tz qx qy qz qw (camera-to-world), readable by evo
  trajectory_kitti.txt  12 numbers per frame (top 3x4 of T_world_cam)
  metrics.json          scale mode, alignment (sim3), ATE/RPE/KITTI metrics when GT exists, per-frame
                        matches/inliers/RANSAC iterations/status, failures, fps
  trajectory.png        aligned estimate vs ground truth and error per frame
  recording.rrd         Rerun recording (images, keypoints inlier/outlier, camera, trajectories,
                        triangulated points, stats); open with `rerun recording.rrd`
Ctrl-C stops cleanly (exit 130) keeping everything for the frames done. Bad input: one line, exit 2.
"""

FRONTENDS = ("auto", "klt", "orb")
SOLVERS = ("5pt", "8pt")
SCALES = ("triangulation", "gt", "depth", "none")
BACKENDS = ("auto", "window", "none")


def add_arguments(parser):
    import argparse

    parser.add_argument("sequence", nargs="?", default=None, metavar="SEQUENCE/",
                        help="sequence folder or video file (default: the synthetic demo sequence, rendered on "
                             "first use)")
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="output folder (default: runs/<sequence-name>/)")
    parser.add_argument("--frontend", default="auto", choices=FRONTENDS,
                        help="auto (default): klt, and when fast motion (a low frame rate) loses most tracks, "
                             "those are tracked again from motion-predicted positions over more pyramid levels; "
                             "klt: FAST corners + pyramidal Lucas-Kanade tracking with forward-backward check; "
                             "orb: ORB descriptors, ratio test + mutual check")
    parser.add_argument("--align-tracks", action=argparse.BooleanOptionalAction, default=None,
                        help="klt only: anchor every track to the patch it was detected on (affine alignment "
                             "after each LK step, vo.patch_align), so tracks do not drift off their corners "
                             "(the window's bundle adjustment would fit that drift) and occlusion T-junctions "
                             "are dropped; on by default, --no-align-tracks for plain LK (faster)")
    parser.add_argument("--solver", default="5pt", choices=SOLVERS,
                        help="minimal solver inside RANSAC: 5pt (five-point essential matrix, default) or 8pt")
    parser.add_argument("--threshold", type=float, default=1.0, metavar="PX",
                        help="RANSAC inlier threshold in pixels (Sampson distance) (default: 1)")
    parser.add_argument("--scale", default="triangulation", choices=SCALES,
                        help="translation scale: triangulation (default; relative, the first keyframe pair "
                             "is the unit, each next pair is scaled to fit the points its tracks triangulated "
                             "before; across a break of every track, the camera's height above the ground "
                             "plane), gt (ground-truth step lengths), depth (metric, from depth images), "
                             "none (unit steps)")
    parser.add_argument("--backend", default="auto", choices=BACKENDS,
                        help="window: keyframe map with sliding-window bundle adjustment (poses written once "
                             "final, a fixed lag of about the window); none: frame-to-frame (each keyframe pair "
                             "scaled on its own); auto (default): window for --scale triangulation/depth, none "
                             "for gt/none")
    parser.add_argument("--window-size", type=int, default=None, metavar="N",
                        help="keyframes in the bundle-adjustment window, the oldest 10 held as the gauge (default: 35)")
    parser.add_argument("--ba-every", type=int, default=None, metavar="N",
                        help="bundle-adjust the window after every N keyframes (default: 3)")
    parser.add_argument("--intrinsics", default=None, metavar="CALIB",
                        help="camera intrinsics instead of the sequence's: 'fx,fy,cx,cy[,k1,k2,p1,p2[,k3]]' (pixels) "
                             "or a calibration file (calib.txt, intrinsics.txt, camera.yaml); for folders and "
                             "videos without one")
    parser.add_argument("--max-frames", type=int, default=None, metavar="N",
                        help="process at most N frames (default: all)")
    parser.add_argument("--start", type=int, default=0, metavar="N", help="first frame index (default: 0)")
    parser.add_argument("--stride", type=int, default=1, metavar="N",
                        help="use every N-th frame from --start (ground truth, timestamps and depth alike; "
                             "--max-frames counts the frames used) (default: 1)")
    parser.add_argument("--seed", type=int, default=0, metavar="S",
                        help="seed of every random choice (RANSAC sampling); same seed, same result (default: 0)")
    parser.add_argument("--no-rerun", action="store_true", help="do not write recording.rrd")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bar and no summary table")


def main(args) -> int:
    import math
    import sys
    import time

    from vo.runner import process_age_s

    t_command = time.perf_counter() - process_age_s()  # the wall clock starts with the process

    from vo.errors import VOError
    from vo.pipeline import VOConfig
    from vo.runner import prepare_output, run_sequence

    if args.max_frames is not None and args.max_frames < 1:
        raise VOError(f"--max-frames must be at least 1, got {args.max_frames}")
    if args.start < 0:
        raise VOError(f"--start must be >= 0, got {args.start}")
    if args.stride < 1:
        raise VOError(f"--stride must be at least 1, got {args.stride}")
    if not (math.isfinite(args.threshold) and args.threshold > 0):
        raise VOError(f"--threshold must be a positive number of pixels, got {args.threshold}")
    if args.align_tracks and args.frontend == "orb":
        raise VOError("--align-tracks needs --frontend klt or auto")
    window = {}
    for flag, key, value in (("--window-size", "bundle.window", args.window_size),
                             ("--ba-every", "bundle.every", args.ba_every)):
        if value is not None:
            if value < 1:
                raise VOError(f"{flag} must be at least 1, got {value}")
            window[key] = value
    if args.window_size is not None and args.window_size < 11:
        raise VOError(f"--window-size must be at least 11 (10 keyframes are the gauge), got {args.window_size}")
    if args.backend == "window" and args.scale not in ("triangulation", "depth"):
        raise VOError(f"--backend window needs --scale triangulation or depth (--scale {args.scale} runs frame "
                      "to frame: --backend none)")
    if window and args.backend == "none":
        raise VOError("--window-size and --ba-every need the window backend")
    seq = _open(args.sequence, args.intrinsics)
    for warning in seq.meta.get("warnings", []):
        print(f"warning: {warning}", file=sys.stderr)
    out = prepare_output(args.out, seq.name)
    cfg = VOConfig(frontend=args.frontend, solver=args.solver, scale=args.scale, seed=args.seed,
                   threshold=args.threshold, backend=args.backend, window=window or None)
    if args.frontend != "orb":
        cfg.frontend_options = {**cfg.frontend_options, "align": args.align_tracks is not False}
    summary = run_sequence(seq, cfg, out, start=args.start, max_frames=args.max_frames, stride=args.stride,
                           rerun=not args.no_rerun, progress=not args.quiet, t_command=t_command)
    if not args.quiet:
        print(summary.table())
    return 130 if summary.interrupted else 0


def _open(path, intrinsics=None):
    from pathlib import Path

    import vo.io
    from vo.errors import VOError

    if path is None:
        import vo.synthetic

        path = vo.synthetic.default_sequence_path()
    p = Path(path)
    if not p.exists():
        raise VOError(f"{p}: no such folder or file")
    return vo.io.open_sequence(p, intrinsics=intrinsics)  # a folder, or a file: a video
