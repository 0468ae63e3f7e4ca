"""The ``planner`` command line.

Every subcommand turns bad input into one line on stderr naming the file and field, and exit
status 2. Modes given as strings are converted to their ``Enum`` here, once.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from planner.core.pathcheck import check_path
from planner.files.errors import InputError
from planner.files.path_file import read_path
from planner.files.problem_file import load_problem

if TYPE_CHECKING:
    from planner.core.problem import Problem
    from planner.core.result import PlanResult
    from planner.post.smoothing import SmoothReport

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
        from planner.inspection.viewable import INFO_SEED, estimate_viewable

        est = estimate_viewable(problem, rng=np.random.default_rng(INFO_SEED))
        certain = f" ({len(est.reasons)} for certain)" if est.reasons else ""
        lines.append(f"viewable  ≈ {est.count} of {problem.n_points} (sampling + IK); "
                     f"unseeable: {_short_list(est.unseeable)}{certain}")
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


#: ``planner plan`` flags and the planner option each sets (OMPL planners call the step "range").
_PLAN_FLAGS = {"time_limit": "max_time_s", "max_iterations": "max_iterations", "extend": "extend",
               "step": "step", "goal_bias": "goal_bias", "metric": "metric", "goal_mode": "goal_mode",
               "coverage": "coverage"}


def _same_file(a: str, b: str) -> bool:
    """Whether two paths name the same file (also when neither exists yet)."""
    from pathlib import Path

    pa, pb = Path(a), Path(b)
    if pa.exists() and pb.exists():
        return pa.samefile(pb)
    return pa.resolve() == pb.resolve()


def cmd_plan(args: argparse.Namespace) -> int:
    """``planner plan PROBLEM``: plan a motion, print one line, write the path file and pictures."""
    from planner.app.registry import (
        DEFAULT_INSPECTION_PLANNER,
        DEFAULT_MOTION_PLANNER,
        PlannerKind,
        make_options,
        option_names,
        run_planner,
    )
    from planner.core.metrics import Metric
    from planner.files.atomic import write_json_atomic
    from planner.files.path_file import path_file_data
    from planner.motion.goals import GoalMode
    from planner.motion.rrt import Extension

    for flag, out in (("-o", args.output), ("--plot", args.plot), ("--gif", args.gif)):
        if out is not None and _same_file(out, args.problem):
            raise InputError(out, flag, "refusing to overwrite the problem file")
    if args.seed < 0:
        raise InputError("command line", "--seed", f"must be >= 0, got {args.seed}")
    problem = load_problem(args.problem)
    if args.planner is not None:
        kind = PlannerKind(args.planner)
    elif problem.n_points and (problem.goal is None or args.coverage is not None):
        kind = DEFAULT_INSPECTION_PLANNER
    else:
        kind = DEFAULT_MOTION_PLANNER
    if kind.is_inspection and not problem.n_points:
        raise InputError(problem.source, "inspection", f"the problem has no inspection points for {kind.value}")
    if not kind.is_inspection and problem.goal is None:
        raise InputError(problem.source, "goal", f"the problem has no motion goal for {kind.value}")
    enums = {"extend": Extension, "metric": Metric, "goal_mode": GoalMode}
    accepted = option_names(kind)
    options = {}
    for attr, key in _PLAN_FLAGS.items():
        value = getattr(args, attr)
        if value is None:
            continue
        if kind.is_ompl and key == "step":
            key = "range"
        flag = "--" + attr.replace("_", "-")
        if key not in accepted:
            raise InputError("command line", flag, f"does not apply to planner {kind.value}")
        options[key] = enums[key](value) if key in enums else value
    try:
        make_options(kind, options)
    except ValueError as exc:
        raise InputError("command line", "", str(exc)) from None
    result = run_planner(problem, kind, options, args.seed)
    raw_cost, smoothed = result.cost, None
    if not args.no_smooth and len(result.path) >= 2:
        result, smoothed = _smooth_result(problem, result, args.seed, args.smooth_method)
    parts = [f"{kind.value}: {result.status.value} in {result.time_s:.3f} s",
             f"{result.iterations} iterations", f"{result.tree_size} vertices"]
    if len(result.path):
        parts += [f"{len(result.path)} waypoints", f"cost {result.cost:.1f} (joints)"]
        if smoothed is not None:
            parts.append(f"raw cost {raw_cost:.1f}, smoothed in {smoothed.time_s:.2f} s")
    else:
        parts.append(result.reason)
    if args.output is not None:
        data = path_file_data(result, args.seed)
        if smoothed is not None:
            data.update(raw_cost=raw_cost, smooth_time_s=smoothed.time_s,
                        smoothing=smoothed.to_dict(timings=False))
        write_json_atomic(args.output, data)
        parts.append(f"-> {args.output}")
    print(", ".join(parts))
    if args.plot is not None or args.gif is not None:
        from planner.app import viz

        if args.plot is not None:
            viz.save_plan_png(problem, result, args.plot)
        if args.gif is not None:
            if len(result.path):
                viz.save_animation(problem, result.path, args.gif)
            else:
                log.warning("no path found: no animation written to %s", args.gif)
    return EXIT_OK if result.solved else EXIT_INVALID


def _add_plan_parser(sub: argparse._SubParsersAction) -> None:
    from planner.app.registry import DEFAULT_INSPECTION_PLANNER, DEFAULT_MOTION_PLANNER, PlannerKind
    from planner.core.metrics import Metric
    from planner.motion.goals import GoalMode
    from planner.motion.rrt import Extension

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
    p.add_argument("--time-limit", type=float, metavar="S", help="planning time budget, seconds (default 10)")
    p.add_argument("--max-iterations", type=int, metavar="N", help="planning iteration budget")
    p.add_argument("-o", "--output", metavar="PATH.json", help="write the path file here (atomically)")
    p.add_argument("--no-smooth", action="store_true",
                   help="skip the post-processing (by default the path is shortened by `planner smooth`'s "
                   "default method; the path file keeps the planner's cost as raw_cost)")
    p.add_argument("--smooth-method", choices=["shortcut", "nlp", "all"], default="all",
                   help="post-processing method (see planner smooth; default all)")
    p.add_argument("--plot", metavar="PNG", help="write a picture of the world, tree(s) and path")
    p.add_argument("--gif", metavar="GIF", help="write an animation of the motion (.gif, or .mp4 with ffmpeg)")
    p.set_defaults(func=cmd_plan)


def cmd_bench(args: argparse.Namespace) -> int:
    """``planner bench PROBLEM... [--planner K ...] [grid axes] --seeds N --out DIR``."""
    from pathlib import Path

    from planner.app import experiments as ex
    from planner.app.progress import ProgressBar
    from planner.app.registry import DEFAULT_MOTION_PLANNER, make_options

    where = "command line"
    problems = [load_problem(f) for f in args.problems]
    names: dict[str, str] = {}
    for f, prob in zip(args.problems, problems):
        if prob.name in names:
            raise InputError(f, "name", f"another problem file ({names[prob.name]}) has the same "
                             f"name {prob.name!r}; outputs are named after it")
        names[prob.name] = f
    for flag, value in (("--seeds", args.seeds), ("--workers", args.workers)):
        if value is not None and value < 1:
            raise InputError(where, flag, f"must be >= 1, got {value}")
    if Path(args.out).exists() and not Path(args.out).is_dir():
        raise InputError(args.out, "--out", "exists and is not a folder")
    kinds = list(dict.fromkeys(args.planners or [DEFAULT_MOTION_PLANNER.value]))
    axes: dict[str, list] = {}
    for name in ("extend", "step", "goal_bias", "coverage"):
        if getattr(args, name):
            axes[name] = list(dict.fromkeys(getattr(args, name)))
    for text in args.option or []:
        try:
            name, values = ex.parse_option_axis(text)
        except ValueError as exc:
            raise InputError(where, "--option", str(exc)) from None
        axes[name] = values
    unused = ex.unused_axes(kinds, axes)
    if unused:
        raise InputError(where, unused[0], f"no planner among {', '.join(kinds)} has this option")
    budget: dict[str, float | int] = {"max_time_s": args.time_limit}
    if args.max_iterations is not None:
        budget["max_iterations"] = args.max_iterations
    settings = ex.make_grid(kinds, axes)
    for setting in settings:
        try:
            make_options(setting.planner, setting.options_with(budget))
        except ValueError as exc:
            raise InputError(where, setting.label, str(exc)) from None
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    specs = ex.make_specs(args.problems, settings, seeds, budget)
    workers = min(args.workers or ex.default_workers(), len(specs))
    print(f"bench: {len(problems)} problem(s) x {len(settings)} setting(s) x {len(seeds)} seed(s) "
          f"= {len(specs)} runs on {workers} worker(s)", file=sys.stderr)
    with ProgressBar(len(specs), "bench") as bar:
        records = ex.run_experiments(specs, workers=workers, progress=bar)
    written = ex.write_outputs(args.out, records, plots=not args.no_plots)
    print(ex.summary_table(ex.summarise(records)), end="")
    disagree = sum(not r["agrees"] for r in records)
    if disagree:
        log.warning("%d run(s) where the planner's status differs from the checker's verdict "
                    "(field 'agrees' in %s)", disagree, ex.RUNS_FILE)
    print(f"wrote {len(written)} files to {args.out}")
    return EXIT_OK


def _add_bench_parser(sub: argparse._SubParsersAction) -> None:
    from planner.app.registry import DEFAULT_MOTION_PLANNER, PlannerKind
    from planner.motion.rrt import Extension

    p = sub.add_parser(
        "bench", help="run seeds x planner settings in parallel; write records, summaries, plots",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Run every PROBLEM x setting x seed in worker processes; every run's path is\n"
        "re-checked as by 'planner check' (success, validity and cost come from the checker).\n\n"
        "A setting is a planner plus option values. The settings form a grid: every --planner\n"
        "with every combination of the values of the option axes it has (--extend, --step,\n"
        "--goal-bias, --coverage, --option). An axis a planner lacks is not varied for it:\n"
        "  planner bench P.json --planner rrt-connect --planner rrt --extend e1 e2 \\\n"
        "      --goal-bias 0.05 0.2 --seeds 20 --time-limit 10 --out results/\n"
        "gives 5 settings (rrt-connect once, rrt 2 x 2) x 20 seeds. --time-limit and\n"
        "--max-iterations apply to every setting.\n\n"
        "DIR receives runs.jsonl (one JSON record per run), <problem>_<setting>_summary.txt per\n"
        "setting (success rate, mean +- sd and median of time and cost), summary.txt (all\n"
        "settings in one table) and per problem <problem>_success_vs_time.png,\n"
        "<problem>_cost_vs_time.png and <problem>_time_vs_cost.png. Other files are left alone.")
    p.add_argument("problems", nargs="+", metavar="PROBLEM", help="problem files (native or course JSON)")
    p.add_argument("--planner", action="append", dest="planners", metavar="KIND",
                   choices=[k.value for k in PlannerKind],
                   help=f"planner to run, repeat for several (default {DEFAULT_MOTION_PLANNER.value}); "
                   "one of: " + ", ".join(k.value for k in PlannerKind))
    p.add_argument("--extend", nargs="+", choices=[e.value for e in Extension],
                   help="extension modes to try (rrt)")
    p.add_argument("--step", nargs="+", type=float, metavar="RAD",
                   help="step sizes to try, radians (rrt, rrt-connect; ompl:* use --option range=...)")
    p.add_argument("--goal-bias", nargs="+", type=float, metavar="P", help="goal biases to try")
    p.add_argument("--coverage", nargs="+", type=float, metavar="C",
                   help="target coverages to try (inspection planners)")
    p.add_argument("--option", action="append", metavar="NAME=V1[,V2...]",
                   help="any other option axis, e.g. --option metric=joints,cspace (repeatable)")
    p.add_argument("--seeds", type=int, default=20, metavar="N", help="seeds per setting (default 20)")
    p.add_argument("--first-seed", type=int, default=0, metavar="S", help="first seed (default 0)")
    p.add_argument("--time-limit", type=float, default=10.0, metavar="S",
                   help="time budget per run, seconds (default 10)")
    p.add_argument("--max-iterations", type=int, metavar="N", help="iteration budget per run")
    p.add_argument("--workers", type=int, metavar="W", help="worker processes (default: all cores)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created if needed)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.set_defaults(func=cmd_bench)


def _smooth_result(problem: Problem, result: PlanResult, seed: int,
                   method: str) -> tuple[PlanResult, SmoothReport]:
    """``result`` with its path post-processed by ``method``, seeded by ``seed``."""
    import dataclasses

    from planner.post.smoothing import SmoothMethod, SmoothOptions, smooth

    path, report = smooth(problem, result.path, SmoothOptions(method=SmoothMethod(method)),
                          rng=np.random.default_rng(seed))
    if not problem.n_points:
        return dataclasses.replace(result, path=path, cost=report.cost_after), report
    first = problem.visibility.first_seen(path)
    extra = dict(result.extra)
    if "new_seen" in extra:  # the waypoints changed: recompute where each point is first seen
        extra["new_seen"] = problem.visibility.new_seen(path)
    return dataclasses.replace(
        result, path=path, cost=report.cost_after, coverage=float((first >= 0).mean()),
        seen=tuple(int(i) for i in np.nonzero(first >= 0)[0]), extra=extra,
    ), report


def cmd_smooth(args: argparse.Namespace) -> int:
    """``planner smooth PROBLEM PATH -o OUT.json``: shorten a path, print one line, write it."""
    from planner.files.atomic import json_ready, write_json_atomic
    from planner.post.smoothing import SmoothMethod, SmoothOptions, smooth

    for what, other in (("the input path file", args.path), ("the problem file", args.problem)):
        if _same_file(args.output, other):
            raise InputError(args.output, "-o", f"refusing to overwrite {what}")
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


def _add_smooth_parser(sub: argparse._SubParsersAction) -> None:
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
    p.set_defaults(func=cmd_smooth)


def cmd_viewpoint(args: argparse.Namespace) -> int:
    """``planner viewpoint PROBLEM (--target X Y | --all)``: configurations that see points."""
    from planner.files.atomic import json_ready, write_json_atomic
    from planner.inspection.viewpoint import ViewpointMode, ViewpointOptions, get_solver

    if args.output is not None and _same_file(args.output, args.problem):
        raise InputError(args.output, "-o", "refusing to overwrite the problem file")
    if args.seed < 0:
        raise InputError("command line", "--seed", f"must be >= 0, got {args.seed}")
    if args.max_starts < 1:
        raise InputError("command line", "--max-starts", f"must be >= 1, got {args.max_starts}")
    if not 0.0 <= args.margin < 1.0:
        raise InputError("command line", "--margin", f"must be in [0, 1), got {args.margin:g}")
    problem = load_problem(args.problem)
    n = problem.arm.n_joints
    q_ref = None
    if args.near is not None:
        if len(args.near) != n:
            raise InputError("command line", "--near", f"expected {n} joint angles, got {len(args.near)}")
        q_ref = np.array(args.near, dtype=float)
        if not np.isfinite(q_ref).all():
            raise InputError("command line", "--near", "joint angles must be finite")
    if args.all:
        if problem.n_points == 0:
            raise InputError(args.problem, "inspection.points", "the problem has no inspection points (--all)")
        targets = problem.inspection.points
    else:
        targets = np.array([args.target], dtype=float)
        if not np.isfinite(targets).all():
            raise InputError("command line", "--target", "coordinates must be finite")
    options = ViewpointOptions(mode=ViewpointMode(args.mode), margin=args.margin,
                               max_starts=args.max_starts)
    solver = get_solver(problem.arm, problem.world, options)
    rng = np.random.default_rng(args.seed)
    results = [solver.solve(t, q_ref=q_ref, rng=rng) for t in targets]
    if args.all:
        print(f"{'point':>5} {'x':>8} {'y':>8}  {'seen':4} {'J':>6} {'ms':>7} {'starts':>6}")
        for i, (t, r) in enumerate(zip(targets, results)):
            j = f"{r.J:6.3f}" if r.success else f"{'-':>6}"
            print(f"{i:5d} {t[0]:8.2f} {t[1]:8.2f}  {'yes' if r.success else 'NO':4} {j} "
                  f"{1e3 * r.solve_time_s:7.1f} {r.starts_used:6d}"
                  + ("" if r.success else f"  {r.reason}"))
        times = [r.solve_time_s for r in results]
        print(f"{sum(r.success for r in results)}/{len(results)} points seen, median "
              f"{1e3 * float(np.median(times)):.1f} ms, total {sum(times):.2f} s")
    else:
        r, t = results[0], targets[0]
        if r.success:
            print(f"target {_fmt_point(t)} seen from {np.round(r.config, 4).tolist()}: J {r.J:.3f}, "
                  f"{1e3 * r.solve_time_s:.1f} ms, {r.starts_used} start(s), {r.iterations} iterations")
        else:
            print(f"target {_fmt_point(t)} NOT seen: {r.reason} ({1e3 * r.solve_time_s:.1f} ms)")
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


def _add_viewpoint_parser(sub: argparse._SubParsersAction) -> None:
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
    p.set_defaults(func=cmd_viewpoint)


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

    _add_plan_parser(sub)
    _add_bench_parser(sub)
    _add_smooth_parser(sub)
    _add_viewpoint_parser(sub)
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
