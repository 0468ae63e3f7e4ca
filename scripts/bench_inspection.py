"""Benchmark the inspection planners (issues 5 and 6): success, time, cost and coverage over seeds.

The grid is every ``--planners`` x target ``--coverage`` x seed on every problem, run by
:func:`planner.app.experiments.run_experiments`; each run is one
:func:`planner.app.pipeline.plan` call without post-processing, re-checked by the independent
checker: success is its verdict (a valid path whose coverage reaches the target), cost and
coverage are its figures, ``disagree`` counts runs whose planner status differs. The table
(:func:`planner.app.experiments.summary_table`, baseline ``rrt-inspect`` at full coverage) adds
for the anytime ``viewpoint-tour`` the time to its first path at the target coverage
(``median 1st``, ``max 1st``; it keeps improving for ``improve_rounds``; other planners show
their planning time there) and the median coverage of the runs' best paths ``--coverage-at``
seconds into the run.

Usage::

    python scripts/bench_inspection.py [--problems P.json ...] [--seeds 50] [--coverage 1.0 0.75 0.5]
        [--planners rrt-inspect viewpoint-tour] [--time-limit 30] [--workers 2]
        [--scheduler local:2 | tcp://HOST:8786] [--coverage-at 0.5 1 2] [--ablation]
        [--only NAME ...] [--ablation-seeds 20] [--out DIR]

``--ablation`` also runs ``rrt-inspect`` at coverage 1.0 with each competition option switched
from its default (dynamic goal bias, rounds, rewiring, stall reset, target heuristic) over
``--ablation-seeds`` seeds; its default setting is the main grid's (run once). ``--out DIR``
streams the records to ``DIR/runs.jsonl`` and writes the summaries there; a second call with
the same folder skips the runs already recorded.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path
from typing import Any

from benchlib import run_preset

from planner.app import experiments as ex

log = logging.getLogger("bench_inspection")

REPO = Path(__file__).resolve().parents[1]
COURSE_MAPS = REPO.parent / "shared" / "course-maps"
DEFAULT_PROBLEMS = (REPO / "problems" / "room_inspection.json", COURSE_MAPS / "map_ip.json")
#: The planner and target coverage of the ablation (and of the time ratios).
ABLATION_BASE = ex.Setting("rrt-inspect", (("coverage", 1.0),))

#: rrt-inspect variants of the ablation: one option changed from the defaults each.
ABLATION: dict[str, dict[str, Any]] = {
    "defaults": {},
    "static goal bias 0.2": {"dynamic_goal_bias": False, "goal_bias": 0.2},
    "no rounds": {"round_iterations": None},
    "rounds of 50": {"round_iterations": 50},
    "rounds of 20": {"round_iterations": 20},
    "rounds of 200": {"round_iterations": 200},
    "rewire v1": {"rewire": "v1"},
    "rewire v2": {"rewire": "v2"},
    "no stall reset": {"stall_reset_iterations": None},
    "target random": {"target": "random"},
    "target random-unseen": {"target": "random-unseen"},
}


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--problems", nargs="+", type=Path, default=list(DEFAULT_PROBLEMS))
    parser.add_argument("--planners", nargs="+", default=["rrt-inspect", "viewpoint-tour"])
    parser.add_argument("--coverage", nargs="+", type=float, default=[1.0, 0.75, 0.5])
    parser.add_argument("--seeds", type=int, default=50, help="seeds 0..N-1 per setting (default 50)")
    parser.add_argument("--time-limit", type=float, default=30.0, help="seconds per run (default 30)")
    parser.add_argument("--workers", type=int, default=ex.default_workers(),
                        help="local worker processes (default: all cores)")
    parser.add_argument("--scheduler", help="run on Dask: local:N or a scheduler address (tcp://host:8786)")
    parser.add_argument("--coverage-at", nargs="*", type=float, default=[0.5, 1.0, 2.0], metavar="T",
                        help="columns: median coverage of the best path T seconds into a run")
    parser.add_argument("--ablation", action="store_true")
    parser.add_argument("--only", nargs="*", choices=list(ABLATION), default=None,
                        help="ablation variants to run (default all)")
    parser.add_argument("--ablation-seeds", type=int, default=20)
    parser.add_argument("--out", type=Path, help="output folder: runs.jsonl (resumable) and summaries")
    args = parser.parse_args(argv)
    if min(args.seeds, args.ablation_seeds, args.workers) < 1 or not args.time_limit > 0:
        parser.error("--seeds, --ablation-seeds, --workers and --time-limit must be positive")
    return args


def grid_specs(args: argparse.Namespace, problems: list[Path]) -> list[ex.RunSpec]:
    """The main grid, then the ablation's runs that the main grid does not already hold."""
    budget = {"max_time_s": args.time_limit}
    main = ex.make_specs(problems, ex.make_grid(args.planners, {"coverage": args.coverage}),
                         range(args.seeds), budget)
    if not args.ablation:
        return main
    variants = [ex.Setting(ABLATION_BASE.planner, ABLATION_BASE.options + tuple(opts.items()))
                for name, opts in ABLATION.items() if args.only is None or name in args.only]
    return ex.combine_specs(main, ex.make_specs(problems, variants, range(args.ablation_seeds), budget))


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.WARNING, format="%(name)s: %(message)s")
    args = parse_args(argv)
    problems = [p for p in args.problems if p.is_file()]
    for missing in sorted(set(args.problems) - set(problems)):
        log.warning("skipping missing problem file %s", missing)
    specs = grid_specs(args, problems)
    return run_preset("bench_inspection", specs, args, ABLATION_BASE.label, coverage_at=args.coverage_at)


if __name__ == "__main__":
    sys.exit(main())
