"""``planner bench``: seeds x settings x problems in worker processes, re-checked and summarised."""

from __future__ import annotations

import argparse
import logging
import sys

from planner.app.cli.common import EXIT_OK
from planner.files.errors import InputError
from planner.files.problem_file import load_problem

log = logging.getLogger("planner")


def run(args: argparse.Namespace) -> int:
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
    specs = ex.make_specs(args.problems, settings, seeds, budget, post=args.post)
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


def add_parser(sub: argparse._SubParsersAction) -> None:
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
    p.add_argument("--post", choices=["shortcut", "nlp", "all"], default=None,
                   help="post-process every path as `planner plan` does (default: judge the planner's own path)")
    p.add_argument("--workers", type=int, metavar="W", help="worker processes (default: all cores)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created if needed)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.set_defaults(func=run)


