"""``planner smooth PROBLEM PATH -o OUT``: shorten and smooth an existing path."""

from __future__ import annotations

import argparse
import logging
import math

import numpy as np

from planner.app.cli.common import EXIT_INVALID, EXIT_OK, check_writable, same_file
from planner.core.pathcheck import check_path
from planner.files.errors import InputError
from planner.files.path_file import read_path
from planner.files.problem_file import load_problem

log = logging.getLogger("planner")


def run(args: argparse.Namespace) -> int:
    """``planner smooth PROBLEM PATH -o OUT.json``: shorten a path, print one line, write it."""
    from planner.files.atomic import json_ready, write_json_atomic
    from planner.post.smoothing import SmoothMethod, SmoothOptions, smooth

    for what, other in (("the input path file", args.path), ("the problem file", args.problem)):
        if same_file(args.output, other):
            raise InputError(args.output, "-o", f"refusing to overwrite {what}")
    check_writable(args.output, "-o")
    if args.seed < 0:
        raise InputError("command line", "--seed", f"must be >= 0, got {args.seed}")
    if not (args.time_limit > 0.0 and math.isfinite(args.time_limit)):
        raise InputError("command line", "--time-limit", f"must be a positive number of seconds, got {args.time_limit}")
    problem = load_problem(args.problem)
    configs = read_path(args.path, problem.arm.n_joints)
    options = SmoothOptions(method=SmoothMethod(args.method), max_time_s=args.time_limit)
    try:
        out, report = smooth(problem, configs, options, np.random.default_rng(args.seed))
    except ValueError as exc:
        raise InputError(args.path, "", str(exc)) from None
    check = check_path(problem, out)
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
    }))
    parts = [f"smooth ({report.method.value}): cost {report.cost_before:.1f} -> {report.cost_after:.1f} "
             f"(-{100.0 * report.reduction:.0f} %)",
             f"{report.waypoints_before} -> {report.waypoints_after} waypoints"]
    if check.coverage is not None:
        parts.append(f"coverage {report.coverage_before:.3f} -> {check.coverage:.3f}")
    if check.goal_reached is not None:
        parts.append("goal reached" if check.goal_reached else "goal NOT reached")
    parts.append(f"{report.time_s:.2f} s -> {args.output}")
    print(", ".join(parts))
    return EXIT_OK if check.valid else EXIT_INVALID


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
    p.add_argument("--time-limit", type=float, default=default.max_time_s, metavar="S",
                   help=f"overall time budget, seconds (default {default.max_time_s:g})")
    p.set_defaults(func=run)


