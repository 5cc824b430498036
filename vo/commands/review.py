"""`python -m vo review RUN_DIR/ | RECORDING.rrd`: check a run's Rerun recording headlessly (logic: vo.review)."""
from __future__ import annotations

HELP = "check a run's Rerun recording as a reviewer would see it (exit 0 ok, 1 failed checks, 2 bad input)"

DESCRIPTION = """\
Check the Rerun recording of a `vo run` (RUN_DIR/recording.rrd, or a .rrd path) headlessly: one
camera pose per frame equal to RUN_DIR/trajectory_tum.txt (when present), the estimate and the ground
truth drawn in its frame (their RMSE x the alignment's scale equals RUN_DIR/metrics.json's ATE when
both are sim3-aligned), an image and labelled keypoints per frame, the pinhole, the time series, the
blueprint and the entities it names, and `rerun rrd verify`. Prints one line per check and a one-line verdict.

--screenshot PNG also renders the last frame with the headless Rerun viewer (no window; without a GPU
it needs a software Vulkan driver, Debian: mesa-vulkan-drivers) and fails when a view reports an error;
where the viewer cannot render at all (no Vulkan driver) it is one line on stderr and exit 2.

Exit status: 0 every check passed, 1 a check failed, 2 the input cannot be read (one line on stderr).
"""


def add_arguments(parser):
    parser.add_argument("target", metavar="RUN_DIR|RRD", help="a run folder (with recording.rrd) or a .rrd file")
    parser.add_argument("--trajectory", metavar="TUM", default=None,
                        help="TUM trajectory to compare the camera poses with (default: trajectory_tum.txt "
                             "next to the recording)")
    parser.add_argument("--no-trajectory", action="store_true", help="do not compare with a TUM file")
    parser.add_argument("--allow-interrupted", action="store_true",
                        help="accept a recording without footer (the run was interrupted)")
    parser.add_argument("--no-verify", action="store_true", help="skip `rerun rrd verify`")
    parser.add_argument("--json", action="store_true", help="print the report as JSON instead of the check lines")
    parser.add_argument("-q", "--quiet", action="store_true", help="print only the verdict line")
    parser.add_argument("--screenshot", metavar="PNG", default=None,
                        help="also render the last frame with the headless viewer into PNG")
    parser.add_argument("--window-size", default="1280x800", help="viewer size for --screenshot (default 1280x800)")


def verdict(rep, shot_ok: bool | None = None) -> str:
    """One line: OK / FAILED, what was checked and which checks failed."""
    n = len(rep.checks)
    failed = [c.name for c in rep.failed]
    if shot_ok is False:
        failed.append("screenshot")
    what = f"{rep.path}: {rep.frames} frames, {n} checks" + ("" if shot_ok is None else " + screenshot")
    if not failed:
        return f"review OK: {what} passed"
    return f"review FAILED: {what}; failed: {', '.join(failed)}"


def main(args) -> int:
    import json
    from pathlib import Path

    from vo.review import resolve_run_paths, review_recording

    rrd, tum = resolve_run_paths(args.target)  # RecordingReviewError (a VOError): exit 2, one line
    if args.screenshot is not None:
        from vo.review import ScreenshotUnavailable, screenshot_unavailable

        why = screenshot_unavailable()
        if why is not None:  # before the checks: the viewer cannot render on this machine
            raise ScreenshotUnavailable(why)
    if args.trajectory is not None:
        tum = Path(args.trajectory)
        if not tum.is_file():
            from vo.errors import VOError

            raise VOError(f"--trajectory {tum}: no such file")
    if args.no_trajectory:
        tum = None
    metrics = rrd.parent / "metrics.json"
    rep = review_recording(rrd, tum, allow_missing_footer=args.allow_interrupted, verify=not args.no_verify,
                           metrics_path=metrics if metrics.is_file() else None)
    if args.json:
        print(json.dumps(rep.to_dict(), indent=2))
    elif not args.quiet:
        if tum is None and not args.no_trajectory:
            print(f"(no trajectory_tum.txt next to {rrd}: poses not compared)")
        print(rep.summary())
    shot_ok = None
    if args.screenshot is not None:
        from vo.review import screenshot_lines

        shot_ok, lines = screenshot_lines(rrd, args.screenshot, args.window_size)
        if not args.json:
            for ln in lines:
                print(ln)
    ok = rep.ok and shot_ok is not False
    if not args.json:
        print(verdict(rep, shot_ok))
    return 0 if ok else 1
