#!/usr/bin/env python3
"""Review a VO run's Rerun recording headlessly, like a person opening it would.

    python scripts/review.py runs/<seq>/recording.rrd [runs/<seq>/trajectory_tum.txt]

The same checks as ``python -m vo review RUN_DIR/`` (vo/review/ holds both). Prints one line per check; exit 0 when every check passes, 1 when one fails, 2 when the files
cannot be read. Without the TUM path, ``trajectory_tum.txt`` next to the recording is used if present.

``--screenshot out.png`` also renders the recording with the Rerun viewer in headless mode (no window,
its server bound to 127.0.0.1 on a free port) at the last frame, and prints what the viewer itself
reports as failing to visualize. Without a GPU this needs a software Vulkan driver (Debian:
``apt-get install mesa-vulkan-drivers``, lavapipe); without any Vulkan driver it is one line and exit 2.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from vo.errors import VOError  # noqa: E402
from vo.review import review_recording, screenshot, screenshot_lines  # noqa: E402,F401 (screenshot: importable from here as before)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("recording", type=Path, help="the run's recording.rrd")
    p.add_argument("trajectory", type=Path, nargs="?", default=None,
                   help="the run's trajectory_tum.txt (camera-to-world); default: next to the recording")
    p.add_argument("--no-trajectory", action="store_true", help="do not compare with a TUM file")
    p.add_argument("--allow-interrupted", action="store_true",
                   help="accept a recording without footer (the run was interrupted)")
    p.add_argument("--no-verify", action="store_true", help="skip `rerun rrd verify`")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--screenshot", type=Path, metavar="PNG",
                   help="also render the recording with the headless viewer into PNG")
    p.add_argument("--window-size", default="1280x800", help="viewer size for --screenshot (default 1280x800)")
    args = p.parse_args(argv)

    tum = args.trajectory
    if tum is None and not args.no_trajectory:
        guess = args.recording.parent / "trajectory_tum.txt"
        tum = guess if guess.is_file() else None
    metrics = args.recording.parent / "metrics.json"
    try:
        if args.screenshot is not None:
            from vo.review import ScreenshotUnavailable, screenshot_unavailable

            why = screenshot_unavailable()
            if why is not None:
                raise ScreenshotUnavailable(why)
        rep = review_recording(args.recording, None if args.no_trajectory else tum,
                               allow_missing_footer=args.allow_interrupted, verify=not args.no_verify,
                               metrics_path=metrics if metrics.is_file() else None)
    except VOError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(rep.to_dict(), indent=2))
    else:
        if tum is None and not args.no_trajectory:
            print(f"(no trajectory_tum.txt next to {args.recording}: poses not compared)")
        print(rep.summary())
    shot_ok = True
    if args.screenshot is not None:
        try:
            shot_ok, lines = screenshot_lines(args.recording, args.screenshot, args.window_size)
        except VOError as exc:  # the viewer cannot render here
            print(f"error: {exc}", file=sys.stderr)
            return 2
        for ln in lines:
            print(ln, file=sys.stdout if shot_ok else sys.stderr)
    return 0 if rep.ok and shot_ok else 1


if __name__ == "__main__":
    sys.exit(main())
