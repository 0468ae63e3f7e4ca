"""The ``planner`` command line.

Every subcommand turns bad input into one line on stderr naming the file and field, and exit
status 2. Modes given as strings are converted to their ``Enum`` here, once. One module per
subcommand: it adds its parser and runs the command.
"""

from __future__ import annotations

import argparse
import gc
import logging
import os
import signal
import sys
import traceback
from collections.abc import Sequence
from typing import NoReturn

from planner.app.cli import bench, check, info, plan, roadmap, show, smooth, viewpoint
from planner.app.cli.common import EXIT_INPUT, EXIT_INVALID, Parser
from planner.app.cli.session import SIGNAL_EXIT_BASE
from planner.files.errors import InputError

#: ``-v`` count from which errors show their traceback.
DEBUG_VERBOSITY = 2


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``planner`` command."""
    parser = Parser(prog="planner", description="Motion and inspection planning for planar arms.")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv: debug)")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)

    for command in (info, check, plan, bench, roadmap, show, smooth, viewpoint):
        command.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``planner`` console script; returns the exit status.

    Bad input is one line naming the file and field (exit 2). Any other error is a bug: one line
    naming the command, exit 1; ``-vv`` shows the traceback.
    """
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
        return SIGNAL_EXIT_BASE + signal.SIGINT
    except Exception as exc:  # a bug: say so in one line, the traceback only when asked
        if args.verbose >= DEBUG_VERBOSITY:
            traceback.print_exc()
        print(f"planner {args.command}: internal error: {type(exc).__name__}: {exc} "
              f"(please report this; -vv shows the traceback)", file=sys.stderr)
        return EXIT_INVALID


def console() -> NoReturn:
    """The ``planner`` console script and ``python -m planner``: :func:`main`, then exit with its status.

    Every object still alive is frozen out of the garbage collector first (:func:`gc.freeze`),
    so the interpreter's shutdown does not collect the solvers and roadmaps one by one: that
    took 0.12 s of a 1.5 s ``planner plan problems/room_inspection.json`` (0.15 s of shutdown
    against 0.04 s, 2026-12-25). The outputs are written by then, and exit handlers still run.
    """
    status = main()
    gc.freeze()
    sys.exit(status)


if __name__ == "__main__":  # pragma: no cover
    console()
