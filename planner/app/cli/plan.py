"""``planner plan PROBLEM``: plan, post-process, re-check, write the path file and pictures."""

from __future__ import annotations

import argparse
import logging
import math
from typing import Any

from planner.app.cli.common import COST_DIGITS, COST_UNIT, EXIT_INVALID, EXIT_OK, check_writable, same_file
from planner.app.cli.session import PATH_FILE_RESERVE_S, StopOnSignal, command_deadline
from planner.app.pipeline import Outcome, PlannerFn, default_kind, plan
from planner.app.registry import PlannerKind, make_options, option_names, planner_with, run_planner
from planner.core.metrics import Metric
from planner.core.problem import Problem
from planner.core.result import PlanResult
from planner.files.atomic import write_json_atomic
from planner.files.errors import InputError
from planner.files.problem_file import load_problem
from planner.motion.goals import GoalMode
from planner.motion.rrt import Extension

log = logging.getLogger("planner")


#: ``planner plan`` flags and the planner option each sets (OMPL planners call the step "range").
_PLAN_FLAGS = {"time_limit": "max_time_s", "max_iterations": "max_iterations", "extend": "extend",
               "step": "step", "goal_bias": "goal_bias", "metric": "metric", "goal_mode": "goal_mode",
               "coverage": "coverage"}


#: Planners that can plan on a ``--roadmap`` file.
ROADMAP_PLANNERS = (PlannerKind.PRM, PlannerKind.VIEWPOINT_TOUR)
#: Seconds of a ``--time-limit`` kept for writing a picture, an animation (the path file:
#: :data:`~planner.app.cli.session.PATH_FILE_RESERVE_S`).
PLOT_RESERVE_S = 1.0
GIF_RESERVE_S = 2.0


def _check_arguments(args: argparse.Namespace) -> None:
    """Refuse, before any work: outputs that would overwrite the problem file or cannot be
    written, a negative seed, a time limit that is not a positive number of seconds."""
    for flag, out in (("-o", args.output), ("--plot", args.plot), ("--gif", args.gif)):
        if out is not None and same_file(out, args.problem):
            raise InputError(out, flag, "refusing to overwrite the problem file")
        check_writable(out, flag)
    if args.seed < 0:
        raise InputError("command line", "--seed", f"must be >= 0, got {args.seed}")
    if args.time_limit is not None and not (args.time_limit > 0.0 and math.isfinite(args.time_limit)):
        raise InputError("command line", "--time-limit", f"must be a positive number of seconds, got {args.time_limit}")


def _reserve_s(args: argparse.Namespace) -> float:
    """Seconds of the time limit kept for writing the outputs asked for."""
    return (PATH_FILE_RESERVE_S + PLOT_RESERVE_S * (args.plot is not None)
            + GIF_RESERVE_S * (args.gif is not None))


def _planner(args: argparse.Namespace, problem: Problem) -> PlannerKind:
    """The planner asked for, or the default for the problem; refused when it does not fit."""
    kind = PlannerKind(args.planner) if args.planner is not None else default_kind(problem, args.coverage is not None)
    if kind.is_inspection and not problem.n_points:
        raise InputError(problem.source, "inspection", f"the problem has no inspection points for {kind.value}")
    if not kind.is_inspection and problem.goal is None:
        raise InputError(problem.source, "goal", f"the problem has no motion goal for {kind.value}")
    return kind


def _options(args: argparse.Namespace, kind: PlannerKind) -> dict[str, Any]:
    """The planner options the flags set, checked against the planner's options dataclass."""
    enums = {"extend": Extension, "metric": Metric, "goal_mode": GoalMode}
    accepted = option_names(kind)
    options = {}
    for attr, key in _PLAN_FLAGS.items():
        value = getattr(args, attr)
        if value is None:
            continue
        if kind.is_ompl and key == "step":
            key = "range"
        if key not in accepted:
            raise InputError("command line", "--" + attr.replace("_", "-"), f"does not apply to planner {kind.value}")
        options[key] = enums[key](value) if key in enums else value
    try:
        make_options(kind, options)
    except ValueError as exc:
        raise InputError("command line", "", str(exc)) from None
    return options


def _roadmap_planner(args: argparse.Namespace, problem: Problem, kind: PlannerKind,
                     options: dict[str, Any]) -> PlannerFn:
    """The planner call: the registry's, or the PRM or the tour on the ``--roadmap`` file (refused
    when stale)."""
    if args.roadmap is None:
        return run_planner
    if kind not in ROADMAP_PLANNERS:
        raise InputError("command line", "--roadmap", f"only {' and '.join(k.value for k in ROADMAP_PLANNERS)} "
                         f"plan on a roadmap, not {kind.value}")
    from planner.motion.roadmap import load_roadmap

    metric = options.get("metric") or problem.cost_metric
    roadmap = load_roadmap(args.roadmap, problem, metric)
    if kind is PlannerKind.PRM:
        from planner.motion.prm import runner_with
    else:
        from planner.inspection.tour import runner_with
    return planner_with(runner_with(roadmap))


def _summary(kind: PlannerKind, out: Outcome) -> list[str]:
    """The parts of the one-line summary."""
    result = out.result
    parts = [f"{kind.value}: {result.status.value} in {result.time_s:.3f} s",
             f"{result.iterations} iterations", f"{result.tree_size} vertices"]
    if not len(result.path):
        return [*parts, result.reason]
    metric = result.cost_metric
    digits, unit = COST_DIGITS[metric], COST_UNIT[metric]
    parts.append(f"{len(result.path)} waypoints")
    if result.coverage is not None:
        parts.append(f"coverage {result.coverage:.3f}")
    parts.append(f"cost {result.cost:.{digits}f}{unit} ({metric.value})")
    if out.smoothing is not None:
        parts.append(f"raw cost {out.raw_cost:.{digits}f}{unit}, smoothed in {out.smoothing.time_s:.2f} s")
    return parts


def _pictures(args: argparse.Namespace, problem: Problem, result: PlanResult) -> None:
    from planner.app import viz

    if args.plot is not None:
        viz.save_plan_png(problem, result, args.plot)
    if args.gif is not None:
        if len(result.path):
            viz.save_animation(problem, result.path, args.gif)
        else:
            log.warning("no path found: no animation written to %s", args.gif)


def run(args: argparse.Namespace) -> int:
    """``planner plan PROBLEM``: plan, post-process and re-check (:func:`planner.app.pipeline.plan`),
    print one line, write the path file and pictures."""
    _check_arguments(args)
    problem = load_problem(args.problem)
    if args.cost is not None:
        problem = problem.with_cost(args.cost)
    kind = _planner(args, problem)
    options = _options(args, kind)
    planner_fn = _roadmap_planner(args, problem, kind, options)
    deadline = command_deadline(args.time_limit, _reserve_s(args))
    with StopOnSignal(deadline) as stop:
        out = plan(problem, kind, options, args.seed, post=None if args.no_smooth else args.smooth_method,
                   planner_fn=planner_fn, deadline=deadline)
        parts = _summary(kind, out)
        if args.output is not None:
            write_json_atomic(args.output, out.path_file())
            parts.append(f"-> {args.output}")
        print(", ".join(parts))
        if out.budget_hit is not None:
            log.warning("the %s limit cut the work short: another run with the same seed may differ "
                        "(give iteration budgets, or a longer --time-limit, for a reproducible result)",
                        out.budget_hit)
        if stop.signum is None and (args.plot is not None or args.gif is not None):
            _pictures(args, problem, out.result)
    if stop.exit_status is not None:
        return stop.exit_status
    return EXIT_OK if out.result.solved else EXIT_INVALID


def add_parser(sub: argparse._SubParsersAction) -> None:
    from planner.app.registry import DEFAULT_INSPECTION_PLANNER, DEFAULT_MOTION_PLANNER

    p = sub.add_parser("plan", help="plan a motion to the goal, or an inspection path, of a problem",
                       description="Plan a motion to the problem's goal, or a path that inspects its points, "
                       "and print a one-line summary. Exit 0 when solved, 1 when not, 2 on bad input.")
    p.add_argument("problem", help="problem file (native or course JSON)")
    p.add_argument("--planner", choices=[k.value for k in PlannerKind], default=None,
                   help=f"planner (default {DEFAULT_MOTION_PLANNER.value} for motion problems, "
                   f"{DEFAULT_INSPECTION_PLANNER.value} for problems with inspection points and no goal, "
                   "or when --coverage is given)")
    p.add_argument("--coverage", type=float, metavar="C",
                   help="inspection: target fraction of the points in (0, 1] (default: the problem's)")
    p.add_argument("--extend", choices=[e.value for e in Extension],
                   help="rrt extension: e1 all the way to the sample, e2 at most --step (default e2)")
    p.add_argument("--step", type=float, metavar="RAD",
                   help="largest extension step, radians (cspace norm of the joint difference; for "
                   "ompl:* planners OMPL's range, the sum of absolute joint differences)")
    p.add_argument("--goal-bias", type=float, metavar="P", help="probability of sampling the goal (rrt, ompl)")
    p.add_argument("--metric", choices=[m.value for m in Metric], help="nearest-vertex metric (default joints)")
    p.add_argument("--goal-mode", choices=[g.value for g in GoalMode],
                   help="position: end effector within tolerance (default); config: the goal configuration")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0); the same seed gives the same path")
    p.add_argument("--time-limit", type=float, metavar="S",
                   help="time budget of the whole command, seconds: planning, post-processing and writing "
                   "(default: the planner's own budget, 10 s for most, and no cap on the rest)")
    p.add_argument("--cost", choices=[m.value for m in Metric],
                   help="the cost every stage optimises and reports (default: the problem's `cost`, else joints)")
    p.add_argument("--max-iterations", type=int, metavar="N", help="planning iteration budget")
    p.add_argument("--roadmap", metavar="ROADMAP.npz",
                   help="prm, viewpoint-tour: plan on this roadmap (from `planner roadmap build`; the tour joins "
                   "its legs on it; refused if built for another world, arm or metric)")
    p.add_argument("-o", "--output", metavar="PATH.json", help="write the path file here (atomically)")
    p.add_argument("--no-smooth", action="store_true",
                   help="skip the post-processing (by default the path is shortened by `planner smooth`'s "
                   "default method; the path file keeps the planner's cost as raw_cost)")
    p.add_argument("--smooth-method", choices=["shortcut", "nlp", "all"], default="all",
                   help="post-processing method (see planner smooth; default all)")
    p.add_argument("--plot", metavar="PNG", help="write a picture of the world, tree(s) and path")
    p.add_argument("--gif", metavar="GIF", help="write an animation of the motion (.gif, or .mp4 with ffmpeg)")
    p.set_defaults(func=run)


