"""Command line: ``python -m vo run|eval|synth|batch|compare|review``.

Each subcommand lives in ``vo/commands/<name>.py`` and provides
``HELP`` (one line), ``add_arguments(parser)`` and ``main(args) -> int``.
Heavy imports happen inside ``main`` so ``--help`` is instant.
"""
from __future__ import annotations

import argparse
import importlib
import sys

from vo.errors import VOError

COMMANDS = ("run", "eval", "synth", "batch", "compare", "review")

DESCRIPTION = """\
Monocular visual odometry on our own RANSAC (five-point essential matrix).

Conventions: poses are 4x4 T_world_cam (camera-to-world); relative motion is
X2 = R @ X1 + t; image points and RANSAC thresholds are in pixels; trajectory
files are TUM (timestamp tx ty tz qx qy qz qw) and KITTI (12 numbers per line).
"""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m vo", description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMANDS:
        module = importlib.import_module(f"vo.commands.{name}")
        p = sub.add_parser(name, help=module.HELP, description=getattr(module, "DESCRIPTION", module.HELP),
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        module.add_arguments(p)
        p.set_defaults(_module=module)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        rc = int(args._module.main(args) or 0)
    except VOError as exc:
        print(f"error: {exc}", file=sys.stderr)
        rc = 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        rc = 130
    _exit_if_writer_stuck(rc)
    return rc


def _exit_if_writer_stuck(rc: int) -> None:
    """End the process now when a Rerun file writer hung (full disk): a normal exit would wait for it forever."""
    viz = sys.modules.get("vo.viz")
    if viz is not None and viz.writer_stuck():
        import os

        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(rc)
