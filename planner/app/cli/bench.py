"""``planner bench``: seeds x settings x problems on local processes or a Dask cluster, re-checked,
streamed to ``runs.jsonl`` (resumable) and summarised."""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import signal
import sys
from collections.abc import Iterator
from typing import Any

from planner.app.cli.common import EXIT_OK, check_writable_folder
from planner.app.cli.session import SIGNAL_EXIT_BASE, STOP_SIGNALS
from planner.files.errors import InputError
from planner.files.problem_file import load_problem

log = logging.getLogger("planner")
#: What bad flags are reported against.
WHERE = "command line"


#: Exit status after a grid stopped by Ctrl-C (as a shell reports SIGINT).
EXIT_INTERRUPTED = SIGNAL_EXIT_BASE + signal.SIGINT


def _problems(args: argparse.Namespace) -> list:
    """The problems of the grid; two files with one problem name are refused (outputs are named after it)."""
    problems = [load_problem(f) for f in args.problems]
    names: dict[str, str] = {}
    for f, prob in zip(args.problems, problems):
        if prob.name in names:
            raise InputError(f, "name", f"another problem file ({names[prob.name]}) has the same "
                             f"name {prob.name!r}; outputs are named after it")
        names[prob.name] = f
    return problems


def _settings(args: argparse.Namespace, budget: dict) -> list:
    """The settings of the grid, every one checked against its planner's options."""
    from planner.app import experiments as ex
    from planner.app.registry import DEFAULT_MOTION_PLANNER, make_options

    kinds = list(dict.fromkeys(args.planners or [DEFAULT_MOTION_PLANNER.value]))
    axes: dict[str, list] = {}
    for name in ("extend", "step", "goal_bias", "coverage"):
        if getattr(args, name):
            axes[name] = list(dict.fromkeys(getattr(args, name)))
    for text in args.option or []:
        try:
            name, values = ex.parse_option_axis(text)
        except ValueError as exc:
            raise InputError(WHERE, "--option", str(exc)) from None
        axes[name] = values
    unused = ex.unused_axes(kinds, axes)
    if unused:
        raise InputError(WHERE, unused[0], f"no planner among {', '.join(kinds)} has this option")
    settings = ex.make_grid(kinds, axes)
    for setting in settings:
        try:
            make_options(setting.planner, setting.options_with(budget))
        except ValueError as exc:
            raise InputError(WHERE, setting.label, str(exc)) from None
    if args.baseline is not None and args.baseline not in [s.label for s in settings]:
        raise InputError(WHERE, "--baseline", f"no setting {args.baseline!r}; the settings are "
                         + ", ".join(s.label for s in settings))
    return settings


def _check_args(args: argparse.Namespace) -> None:
    """Counts, the output folder and the scheduler, before any work."""
    from planner.app.runners import parse_local

    for flag, value in (("--seeds", args.seeds), ("--workers", args.workers)):
        if value is not None and value < 1:
            raise InputError(WHERE, flag, f"must be >= 1, got {value}")
    if args.examples < 0:
        raise InputError(WHERE, "--examples", f"must be >= 0, got {args.examples}")
    check_writable_folder(args.out, "--out")
    if args.scheduler is None:
        return
    try:
        parse_local(args.scheduler)
    except ValueError as exc:
        raise InputError(WHERE, "--scheduler", str(exc)) from None
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise InputError(WHERE, "--scheduler", "needs Dask: pip install -e '.[dask]'") from None


@contextlib.contextmanager
def _ctrl_c_stops(stop: Any) -> Iterator[None]:
    """First Ctrl-C (or SIGTERM): ``stop`` the grid, finished runs are kept; a second quits at once.

    The second signal raises :class:`KeyboardInterrupt`: no run is waited for, but the worker
    processes (or the local Dask cluster) are still ended on the way out.
    """
    def handler(signum: int, frame: Any) -> None:
        if stop.requested:
            raise KeyboardInterrupt
        stop.request()
        os.write(2, b"\nbench: stopping; finished runs are kept and summarised (again to quit at once)\n")

    saved = {s: signal.signal(s, handler) for s in STOP_SIGNALS}
    try:
        yield
    finally:
        for s, previous in saved.items():
            signal.signal(s, previous)


def _start_runner(args: argparse.Namespace, n_runs: int) -> Any:
    """The started runner: Dask with ``--scheduler``, else local processes."""
    from planner.app import experiments as ex
    from planner.app.runners import make_runner

    runner = make_runner(args.scheduler, min(args.workers or ex.default_workers(), n_runs))
    if args.scheduler is not None:
        try:
            runner.start()
        except (OSError, TimeoutError) as exc:
            runner.close()
            raise InputError(WHERE, "--scheduler", f"cannot use the Dask scheduler {args.scheduler}: "
                             f"{exc}") from None
    return runner


def run(args: argparse.Namespace) -> int:
    """``planner bench PROBLEM... [--planner K ...] [grid axes] --seeds N --out DIR [--scheduler A]``."""
    from planner.app import experiments as ex
    from planner.app.progress import ProgressBar
    from planner.app.runners import Stop

    _check_args(args)
    problems = _problems(args)
    budget: dict[str, float | int] = {"max_time_s": args.time_limit}
    if args.max_iterations is not None:
        budget["max_iterations"] = args.max_iterations
    settings = _settings(args, budget)
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    specs = ex.make_specs(args.problems, settings, seeds, budget, post=args.post,
                          examples=0 if args.no_plots else args.examples)
    stop = Stop()
    with _start_runner(args, len(specs)) as runner:
        print(f"bench: {len(problems)} problem(s) x {len(settings)} setting(s) x {len(seeds)} seed(s) "
              f"= {len(specs)} runs on {runner.description}", file=sys.stderr)
        try:
            with _ctrl_c_stops(stop), ProgressBar("bench") as bar:
                records = ex.run_experiments(specs, runner=runner, out_dir=args.out, stop=stop,
                                             progress=bar)
        except ValueError as exc:  # the folder holds runs of other options or problems
            raise InputError(args.out, "--out", str(exc)) from None
    return _report(args, records, len(specs), stop.requested)


def _report(args: argparse.Namespace, records: list, n_specs: int, stopped: bool) -> int:
    """Summaries and plots of the records, the table, warnings; the exit status."""
    from planner.app import experiments as ex
    from planner.app.records import RUNS_FILE, is_error

    written = ex.write_outputs(args.out, records, plots=not args.no_plots, write_runs=False,
                               baseline=args.baseline)
    print(ex.summary_table(ex.summarise(records), args.baseline), end="")
    disagree = sum(not r["agrees"] for r in records)
    if disagree:
        log.warning("%d run(s) where the planner's status differs from the checker's verdict "
                    "(field 'agrees' in %s)", disagree, RUNS_FILE)
    errors = sum(is_error(r) for r in records)
    if errors:
        log.warning("%d run(s) could not finish and are recorded with status 'error' (see 'reason' in %s)",
                    errors, RUNS_FILE)
    print(f"wrote {len(written)} files to {args.out} ({RUNS_FILE}: {len(records)} of {n_specs} runs)")
    if stopped:
        print(f"bench: interrupted; run the same command again to do the {n_specs - len(records)} "
              "missing run(s)", file=sys.stderr)
        return EXIT_INTERRUPTED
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
        "<problem>_cost_vs_time.png and <problem>_time_vs_cost.png; for anytime inspection\n"
        "planners <problem>_coverage_over_time.png and <problem>_cost_over_time.png (median and\n"
        "inter-quartile band over seeds); per setting <problem>_<setting>_trees.png (the trees\n"
        "and paths of the first --examples seeds, kept in DIR/examples/). Other files are left alone.\n\n"
        "Records stream to runs.jsonl as runs finish. Running the same command again with the\n"
        "same --out skips the runs already recorded (and re-runs those recorded as 'error').\n"
        "Ctrl-C stops the grid and summarises the finished runs; Ctrl-C again quits at once.\n"
        "With --scheduler the runs go to a Dask cluster, the problems by content (workers need\n"
        "no shared files); a run whose worker dies is run once more, then recorded as 'error'.")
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
    p.add_argument("--workers", type=int, metavar="W",
                   help="local worker processes without --scheduler (default: all cores)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on a Dask cluster: a scheduler address (tcp://host:8786; start it with "
                   "'dask scheduler' and 'dask worker ADDRESS --nthreads 1') or local:N for a local "
                   "cluster of N worker processes; needs pip install -e '.[dask]'")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="output folder (created if needed); runs already recorded in it are skipped")
    p.add_argument("--baseline", metavar="SETTING",
                   help="add a column to summary.txt: median time over this setting's (e.g. rrt,goal_bias=0.05)")
    p.add_argument("--examples", type=int, default=3, metavar="K",
                   help="example-tree figures: keep the path and trees of the first K seeds per setting (default 3)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.set_defaults(func=run)


