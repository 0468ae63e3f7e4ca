"""The ``planner`` command line.

Every subcommand turns bad input into one line on stderr naming the file and field, and exit
status 2. Modes given as strings are converted to their ``Enum`` here, once.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from collections.abc import Sequence

import numpy as np

from planner.errors import InputError
from planner.pathcheck import check_path
from planner.pathio import read_path
from planner.problem import load_problem

log = logging.getLogger("planner")

EXIT_OK, EXIT_INVALID, EXIT_INPUT = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    """argparse that exits with status 2 and one line on bad usage (its default, made explicit)."""

    def error(self, message: str) -> None:  # pragma: no cover - exercised through main()
        self.exit(EXIT_INPUT, f"{self.prog}: error: {message}\n")


def _fmt_point(p: np.ndarray) -> str:
    return f"({p[0]:.1f}, {p[1]:.1f})"


def _short_list(items: list[int], limit: int = 12) -> str:
    """``[a, b, ...]`` with at most ``limit`` items shown."""
    shown = ", ".join(str(v) for v in items[:limit])
    return f"[{shown}{', ...' if len(items) > limit else ''}]"


def cmd_info(args: argparse.Namespace) -> int:
    """``planner info PROBLEM``."""
    problem = load_problem(args.problem)
    arm, world = problem.arm, problem.world
    xmin, ymin, xmax, ymax = world.bounds
    lines = [
        f"problem   {problem.name} ({problem.format} format, {problem.source})",
        f"world     bounds [{xmin:g}, {xmax:g}] x [{ymin:g}, {ymax:g}], "
        f"{len(world.obstacles)} obstacle(s), {world.n_edges} edges",
        f"robot     {arm.n_joints} links {list(arm.links)}, base {arm.base}, base angle {arm.base_angle:g} rad, "
        f"reach {arm.reach:g}",
        f"camera    fov {math.degrees(arm.fov):.1f} deg, range "
        f"{'unlimited' if arm.range is None else f'{arm.range:g}'}"
        f"{', self-occlusion' if arm.self_occlusion else ''}",
    ]
    if arm.joint_limits is not None:
        lines.append("limits    " + ", ".join(
            "free" if lim is None else f"[{lim[0]:.3f}, {lim[1]:.3f}]" for lim in arm.joint_limits))
    ee = arm.end_effector(problem.start)
    lines.append(f"start     {problem.start.tolist()} valid, end effector {_fmt_point(ee)}")
    if problem.goal is not None:
        g = problem.goal
        if g.config is not None:
            status = "valid" if problem.validity.is_valid(g.config) else "INVALID"
            lines.append(f"goal      config {g.config.tolist()} {status}, end effector "
                         f"{_fmt_point(g.position)}, tolerance {g.tolerance:g}")
        else:
            dist = float(np.hypot(*(g.position - np.asarray(arm.base))))
            reach = "within reach" if dist <= arm.reach + g.tolerance else "OUT OF REACH"
            lines.append(f"goal      position {_fmt_point(g.position)} ({reach}), tolerance {g.tolerance:g}")
    else:
        lines.append("goal      none")
    if problem.inspection is not None:
        seen = np.nonzero(problem.visibility.seen(problem.start))[0]
        lines.append(f"inspect   {problem.n_points} points, target coverage {problem.inspection.coverage:g}; "
                     f"the start sees {len(seen)}{' ' + _short_list(seen.tolist()) if len(seen) else ''}")
    else:
        lines.append("inspect   none")
    print("\n".join(lines))
    return EXIT_OK


def cmd_check(args: argparse.Namespace) -> int:
    """``planner check PROBLEM PATH``."""
    problem = load_problem(args.problem)
    configs = read_path(args.path, problem.arm.n_joints)
    report = check_path(problem, configs)
    if args.json:
        print(json.dumps(report.to_dict()))
    else:
        head = "valid" if report.valid else f"INVALID: {report.problems[0]}"
        parts = [head, f"{report.n_waypoints} waypoints", f"cost {report.cost:.1f} (joints)",
                 f"{report.cost_cspace:.3f} rad (cspace)"]
        if report.goal_reached is not None:
            parts.append("goal reached" if report.goal_reached else "goal NOT reached")
        if report.coverage is not None:
            parts.append(f"coverage {report.coverage:.3f} ({len(report.seen)}/{problem.n_points})")
        print(", ".join(parts))
        for extra in report.problems[1:]:
            print(f"  also: {extra}")
    return EXIT_OK if report.valid else EXIT_INVALID


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``planner`` command."""
    parser = _Parser(prog="planner", description="Motion and inspection planning for planar arms.")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv: debug)")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("info", help="describe a problem file")
    p.add_argument("problem", help="problem file (native or course JSON)")
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("check", help="validate a path against a problem")
    p.add_argument("problem", help="problem file (native or course JSON)")
    p.add_argument("path", help="path file (JSON, .npy or course text)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_check)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``planner`` console script; returns the exit status."""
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
