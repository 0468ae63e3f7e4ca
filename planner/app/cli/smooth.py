"""``planner smooth PROBLEM PATH -o OUT``: shorten and smooth an existing path."""

from __future__ import annotations

import argparse
import logging
import math
from typing import TYPE_CHECKING

import numpy as np

from planner.app.cli.common import EXIT_INVALID, EXIT_OK, check_writable, same_file
from planner.app.cli.session import PATH_FILE_RESERVE_S, StopOnSignal, command_deadline
from planner.core.pathcheck import PathReport, check_path
from planner.files.errors import InputError
from planner.files.path_file import read_path
from planner.files.problem_file import load_problem

if TYPE_CHECKING:
    from planner.post.smoothing import SmoothReport

log = logging.getLogger("planner")


def run(args: argparse.Namespace) -> int:
    """``planner smooth PROBLEM PATH -o OUT.json``: shorten a path, print one line, write it."""
    from planner.post.smoothing import SmoothMethod, SmoothOptions, smooth

    for what, other in (("the input path file", args.path), ("the problem file", args.problem)):
        if same_file(args.output, other):
            raise InputError(args.output, "-o", f"refusing to overwrite {what}")
    check_writable(args.output, "-o")
    if args.seed < 0:
        raise InputError("command line", "--seed", f"must be >= 0, got {args.seed}")
    if args.time_limit is not None and not (args.time_limit > 0.0 and math.isfinite(args.time_limit)):
        raise InputError("command line", "--time-limit", f"must be a positive number of seconds, got {args.time_limit}")
    problem = load_problem(args.problem)
    configs = read_path(args.path, problem.arm.n_joints)
    options = SmoothOptions(method=SmoothMethod(args.method))
    deadline = command_deadline(args.time_limit, PATH_FILE_RESERVE_S)
    with StopOnSignal(deadline) as stop:
        try:
            out, report = smooth(problem, configs, options, np.random.default_rng(args.seed), deadline=deadline)
        except ValueError as exc:
            raise InputError(args.path, "", str(exc)) from None
        check = check_path(problem, out)
        _write(args, check, report, out, interrupted=stop.signum is not None)
        print(", ".join(_summary(args, check, report)))
    if stop.exit_status is not None:
        return stop.exit_status
    return EXIT_OK if check.valid else EXIT_INVALID


def _write(args: argparse.Namespace, check: PathReport, report: SmoothReport, out: np.ndarray,
           interrupted: bool) -> None:
    """Write the smoothed path file (atomically)."""
    from planner.files.atomic import json_ready, write_json_atomic

    write_json_atomic(args.output, json_ready({
        "configs": out,
        "cost": check.cost,
        "cost_metric": check.cost_metric.value,
        "raw_cost": report.cost_before,
        "coverage": check.coverage,
        "seen": check.seen,
        "goal_reached": check.goal_reached,
        "seed": args.seed,
        "smoothed_from": str(args.path),
        "smoothing": report.to_dict(),
        **({"status": "interrupted"} if interrupted else {}),
    }))


def _summary(args: argparse.Namespace, check: PathReport, report: SmoothReport) -> list[str]:
    """The parts of the one-line summary."""
    parts = [f"smooth ({report.method.value}): cost {report.cost_before:.1f} -> {report.cost_after:.1f} "
             f"(-{100.0 * report.reduction:.0f} %)",
             f"{report.waypoints_before} -> {report.waypoints_after} waypoints"]
    if check.coverage is not None:
        parts.append(f"coverage {report.coverage_before:.3f} -> {check.coverage:.3f}")
    if check.goal_reached is not None:
        parts.append("goal reached" if check.goal_reached else "goal NOT reached")
    parts.append(f"{report.time_s:.2f} s -> {args.output}")
    return parts


def add_parser(sub: argparse._SubParsersAction) -> None:
    from planner.post.smoothing import SmoothMethod, SmoothOptions

    default = SmoothOptions()
    p = sub.add_parser("smooth", help="shorten and smooth an existing path",
                       description="Shorten a valid path without losing validity, the goal or any "
                       "inspection point it sees; write the new path file and print one line. "
                       "Exit 0 when the result checks valid, 2 on bad input.")
    p.add_argument("problem", help="problem file (native or course JSON)")
    p.add_argument("path", help="path file (JSON, .npy or course text)")
    p.add_argument("-o", "--output", required=True, metavar="OUT.json",
                   help="write the smoothed path file here (atomically; never the input)")
    p.add_argument("--method", choices=[m.value for m in SmoothMethod], default=default.method.value,
                   help="shortcut: coverage-keeping shortcuts; nlp: CasADi/IPOPT smoothing; all: "
                   "shortcut + nlp + polish; ompl: OMPL's PathSimplifier (ignores coverage) "
                   f"(default {default.method.value})")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--time-limit", type=float, metavar="S",
                   help="time limit of the whole command, interpreter start included, seconds (default: "
                   f"the smoother's own counts, with a {default.max_time_s:g} s safety cap); Ctrl-C writes the best "
                   "path so far")
    p.set_defaults(func=run)


