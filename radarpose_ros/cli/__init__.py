"""The ``radarpose`` command: one entry point for the project's tools, one module per command group
(bags, offline, training, graph); every error of a command is one line, reported by ``main``."""
from __future__ import annotations

import argparse
import sys

from radarpose_ros.cli import bags, graph, offline, training
from radarpose_ros.cli.common import CliError
from radarpose_ros.core.errors import RadarposeError

__all__ = ["CliError", "build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="radarpose",
        description="Human pose estimation from TI AWR1843 mmWave radar on ROS 2 Jazzy.")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    for group in (bags, graph, offline, training):
        group.add_commands(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except RadarposeError as error:  # CliError, and any input error a command did not report itself
        print(f"radarpose {args.command}: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # Ctrl-C outside a command's own handling (while starting, say): no traceback
        print("radarpose: interrupted", file=sys.stderr)
        return 130

