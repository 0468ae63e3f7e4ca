"""The ``planner`` command line.

Every subcommand turns bad input into one line on stderr naming the file and field, and exit
status 2. Modes given as strings are converted to their ``Enum`` here, once. One module per
subcommand: it adds its parser and runs the command.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from collections.abc import Sequence

from planner.app.cli import bench, check, info, plan, smooth, viewpoint
from planner.app.cli.common import EXIT_INPUT, Parser
from planner.files.errors import InputError


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``planner`` command."""
    parser = Parser(prog="planner", description="Motion and inspection planning for planar arms.")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv: debug)")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)

    for command in (info, check, plan, bench, smooth, viewpoint):
        command.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``planner`` console script; returns the exit status."""
    # IPOPT's bundled OpenMP runs two threads, which is slower here for our small NLPs
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    parser = build_parser()
    args = parser.parse_args(argv)
    level = logging.WARNING - 10 * min(args.verbose, 2)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(args.func(args))
    except InputError as exc:
        print(f"planner: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("planner: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
