"""``planner check PROBLEM PATH``: validate a path with the independent checker."""

from __future__ import annotations

import argparse
import json
import logging

from planner.app.cli.common import COST_DIGITS, COST_ORDER, COST_UNIT, EXIT_INVALID, EXIT_OK
from planner.core.pathcheck import check_path
from planner.files.path_file import read_path
from planner.files.problem_file import load_problem

log = logging.getLogger("planner")


def run(args: argparse.Namespace) -> int:
    """``planner check PROBLEM PATH``."""
    problem = load_problem(args.problem)
    configs = read_path(args.path, problem.arm.n_joints)
    report = check_path(problem, configs, reference=args.reference)
    if args.json:
        print(json.dumps(report.to_dict()))
    else:
        head = "valid" if report.valid else f"INVALID: {report.problems[0]}"
        order = (report.cost_metric, *(m for m in COST_ORDER if m is not report.cost_metric))
        costs = [f"{report.costs[m.value]:.{COST_DIGITS[m]}f}{COST_UNIT[m]} ({m.value})" for m in order]
        parts = [head, f"{report.n_waypoints} waypoints", f"cost {costs[0]}", *costs[1:]]
        if report.goal_reached is not None:
            parts.append("goal reached" if report.goal_reached else "goal NOT reached")
        if report.coverage is not None:
            parts.append(f"coverage {report.coverage:.3f} ({len(report.seen)}/{problem.n_points})")
        print(", ".join(parts))
        for extra in report.problems[1:]:
            print(f"  also: {extra}")
    return EXIT_OK if report.valid else EXIT_INVALID


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("check", help="validate a path against a problem")
    p.add_argument("problem", help="problem file (native or course JSON)")
    p.add_argument("path", help="path file (JSON, .npy or course text)")
    p.add_argument("--json", action="store_true",
                   help="print one JSON object (issues: kind, waypoint or motion, joint, obstacle, links, "
                        "clearance, text)")
    p.add_argument("--reference", action="store_true",
                   help="check with the plain shapely reference code (slow; motions sampled 4x finer)")
    p.set_defaults(func=run)
