"""``planner viewpoint PROBLEM``: configurations whose camera sees given points."""

from __future__ import annotations

import argparse
import logging
from typing import TYPE_CHECKING

import numpy as np

from planner.app.cli.common import EXIT_INVALID, EXIT_OK, check_writable, fmt_point, same_file
from planner.files.atomic import json_ready, write_json_atomic
from planner.files.errors import InputError
from planner.files.problem_file import load_problem

if TYPE_CHECKING:
    from planner.core.problem import Problem
    from planner.inspection.viewpoint import ViewpointResult

log = logging.getLogger("planner")


def _reference(args: argparse.Namespace, n: int) -> np.ndarray | None:
    """The ``--near`` configuration (radians), checked."""
    if args.near is None:
        return None
    if len(args.near) != n:
        raise InputError("command line", "--near", f"expected {n} joint angles, got {len(args.near)}")
    q_ref = np.array(args.near, dtype=float)
    if not np.isfinite(q_ref).all():
        raise InputError("command line", "--near", "joint angles must be finite")
    return q_ref


def _targets(args: argparse.Namespace, problem: Problem) -> np.ndarray:
    """The points to see: every inspection point (``--all``) or ``--target``."""
    if args.all:
        if problem.n_points == 0:
            raise InputError(args.problem, "inspection.points", "the problem has no inspection points (--all)")
        return problem.inspection.points
    targets = np.array([args.target], dtype=float)
    if not np.isfinite(targets).all():
        raise InputError("command line", "--target", "coordinates must be finite")
    return targets


def _print_table(targets: np.ndarray, results: list[ViewpointResult]) -> None:
    print(f"{'point':>5} {'x':>8} {'y':>8}  {'seen':4} {'J':>6} {'ms':>7} {'starts':>6}")
    for i, (t, r) in enumerate(zip(targets, results)):
        j = f"{r.J:6.3f}" if r.success else f"{'-':>6}"
        print(f"{i:5d} {t[0]:8.2f} {t[1]:8.2f}  {'yes' if r.success else 'NO':4} {j} "
              f"{1e3 * r.solve_time_s:7.1f} {r.starts_used:6d}"
              + ("" if r.success else f"  {r.reason}"))
    times = [r.solve_time_s for r in results]
    print(f"{sum(r.success for r in results)}/{len(results)} points seen, median "
          f"{1e3 * float(np.median(times)):.1f} ms, total {sum(times):.2f} s")


def _print_one(target: np.ndarray, r: ViewpointResult) -> None:
    if r.success:
        print(f"target {fmt_point(target)} seen from {np.round(r.config, 4).tolist()}: J {r.J:.3f}, "
              f"{1e3 * r.solve_time_s:.1f} ms, {r.starts_used} start(s), {r.iterations} iterations")
    else:
        print(f"target {fmt_point(target)} NOT seen: {r.reason} ({1e3 * r.solve_time_s:.1f} ms)")


def run(args: argparse.Namespace) -> int:
    """``planner viewpoint PROBLEM (--target X Y | --all)``: configurations that see points."""
    from planner.inspection.viewpoint import ViewpointMode, ViewpointOptions, get_solver

    if args.output is not None and same_file(args.output, args.problem):
        raise InputError(args.output, "-o", "refusing to overwrite the problem file")
    check_writable(args.output, "-o")
    if args.seed < 0:
        raise InputError("command line", "--seed", f"must be >= 0, got {args.seed}")
    if args.max_starts < 1:
        raise InputError("command line", "--max-starts", f"must be >= 1, got {args.max_starts}")
    if not 0.0 <= args.margin < 1.0:
        raise InputError("command line", "--margin", f"must be in [0, 1), got {args.margin:g}")
    problem = load_problem(args.problem)
    q_ref = _reference(args, problem.arm.n_joints)
    targets = _targets(args, problem)
    options = ViewpointOptions(mode=ViewpointMode(args.mode), margin=args.margin, max_starts=args.max_starts)
    solver = get_solver(problem.arm, problem.world, options)
    rng = np.random.default_rng(args.seed)
    results = [solver.solve(t, q_ref=q_ref, rng=rng) for t in targets]
    if args.all:
        _print_table(targets, results)
    else:
        _print_one(targets[0], results[0])
    if args.output is not None:
        write_json_atomic(args.output, json_ready({
            "configs": [r.config for r in results],
            "targets": targets,
            "success": [r.success for r in results],
            "J": [r.J for r in results],
            "solve_time_s": [r.solve_time_s for r in results],
            "reasons": [r.reason for r in results],
            "near": q_ref,
            "seed": args.seed,
            "viewpoint": {"mode": options.mode.value, "margin": options.margin,
                          "max_starts": options.max_starts},
        }))
    return EXIT_OK if all(r.success for r in results) else EXIT_INVALID


def add_parser(sub: argparse._SubParsersAction) -> None:
    from planner.inspection.viewpoint import ViewpointMode, ViewpointOptions

    default = ViewpointOptions()
    p = sub.add_parser("viewpoint", help="find configurations whose camera sees given points",
                       description="Viewpoint IK (CasADi/IPOPT): a valid configuration whose camera "
                       "sees the target, verified with the exact checker. Exit 0 when every target "
                       "is seen, 1 when some is not, 2 on bad input.")
    p.add_argument("problem", help="problem file (native or course JSON)")
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--target", nargs=2, type=float, metavar=("X", "Y"), help="the point to see")
    what.add_argument("--all", action="store_true",
                      help="solve every inspection point of the problem and print a table")
    p.add_argument("--near", nargs="+", type=float, metavar="C",
                   help="reference configuration (radians, one per joint) to stay close to")
    p.add_argument("--mode", choices=[m.value for m in ViewpointMode], default=default.mode.value,
                   help="constraint: closest to --near with J <= 1 - margin; objective: minimise J; "
                   f"gradient: the seed's gradient descent (default {default.mode.value})")
    p.add_argument("--margin", type=float, default=default.margin,
                   help=f"viewing margin, J <= 1 - margin (default {default.margin:g})")
    p.add_argument("--max-starts", type=int, default=default.max_starts, metavar="N",
                   help=f"starts tried per point (default {default.max_starts})")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("-o", "--output", metavar="OUT.json",
                   help='write {"configs": [config or null per target], ...} here (atomically)')
    p.set_defaults(func=run)


