"""The ``radarpose`` command: one entry point for the project's tools."""
from __future__ import annotations

import argparse
import json
import sys

from radarpose_ros.core.radar_config import ConfigError, format_summary, load_cfg


def _inspect(args: argparse.Namespace) -> int:
    try:
        config = load_cfg(args.file)
    except ConfigError as error:
        print(f"radarpose inspect: {error}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(config.summary(), indent=2))
    else:
        print(format_summary(config))
    return 0


def _demo(args: argparse.Namespace) -> int:
    from radarpose_ros.demo import run_smoke_demo

    return run_smoke_demo(duration_s=args.duration)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="radarpose",
        description="Human pose estimation from TI AWR1843 mmWave radar on ROS 2 Jazzy.")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    inspect = commands.add_parser("inspect", help="print the derived radar parameters of a mmWave SDK .cfg",
                                  description="Parse a TI mmWave SDK .cfg and print its derived quantities "
                                              "(range and velocity resolution, timing, LVDS bytes per frame, "
                                              "virtual array).")
    inspect.add_argument("file", help="path to a .cfg file")
    inspect.add_argument("--json", action="store_true", help="print JSON instead of a table")
    inspect.set_defaults(func=_inspect)

    demo = commands.add_parser("demo", help="run the live demo graph (no radar needed)",
                               description="Start the demo node graph, one process per node over DDS, and "
                                           "print what it sees; stops after --duration or on Ctrl-C.")
    demo.add_argument("--duration", type=float, default=10.0, help="seconds to run (default 10; 0 = until Ctrl-C)")
    demo.set_defaults(func=_demo)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
