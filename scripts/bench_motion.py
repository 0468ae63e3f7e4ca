"""Benchmark the motion planners (issue 3): seeds x settings x problems on the experiment harness.

Settings: the default planner (rrt-connect) and the seed's RRT in three variants (E2 with goal
bias 0.05 and 0.2, E1 with goal bias 0.05), each with the same wall-clock limit. Every run is
one :func:`planner.app.pipeline.plan` call without post-processing, made by
:func:`planner.app.experiments.run_experiments` and re-checked by the independent checker:
success, validity and cost are the checker's (``disagree`` counts runs whose planner status
differs). The table is :func:`planner.app.experiments.summary_table`: success, median/mean/max
planning time of all runs, median CPU time of the worker (planning and re-check: a loaded
machine shows up as wall >> CPU), ``t/<baseline>`` the median time over that of the seed's RRT
(E2, goal bias 0.05) on the same problem in the same grid, and cost. The load average is
printed with it.

Usage::

    python scripts/bench_motion.py [--seeds 100] [--time-limit 10] [--workers 1]
        [--scheduler local:2 | tcp://HOST:8786] [--problems P.json ...] [--settings LABEL ...]
        [--out DIR]

``--out DIR`` streams the records to ``DIR/runs.jsonl`` and writes the summaries there; a
second call with the same folder skips the runs already recorded (their timings are kept).
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from benchlib import run_preset

from planner.app import experiments as ex

log = logging.getLogger("bench_motion")

REPO = Path(__file__).resolve().parents[1]
DEFAULT_PROBLEMS = (REPO / "problems" / "room_motion.json",
                    REPO.parent / "shared" / "course-maps" / "map_mp.json")
#: The seed's RRT (E2, goal bias 0.05): the baseline of the time ratios.
BASELINE = ex.Setting("rrt", (("extend", "e2"), ("goal_bias", 0.05)))
#: The compared settings: the default planner, then the seed's RRT variants.
SETTINGS = (ex.Setting("rrt-connect"), BASELINE,
            *ex.make_grid(["rrt"], {"extend": ["e2"], "goal_bias": [0.2]}),
            *ex.make_grid(["rrt"], {"extend": ["e1"], "goal_bias": [0.05]}))


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=100, help="seeds 0..N-1 per setting (default 100)")
    parser.add_argument("--time-limit", type=float, default=10.0, help="seconds per run (default 10)")
    parser.add_argument("--workers", type=int, default=1,
                        help="local worker processes (default 1: timings are not shared with a second worker)")
    parser.add_argument("--scheduler", help="run on Dask: local:N or a scheduler address (tcp://host:8786)")
    parser.add_argument("--problems", nargs="+", default=[str(p) for p in DEFAULT_PROBLEMS])
    parser.add_argument("--settings", nargs="+", choices=[s.label for s in SETTINGS],
                        default=[s.label for s in SETTINGS])
    parser.add_argument("--out", type=Path, help="output folder: runs.jsonl (resumable) and summaries")
    args = parser.parse_args(argv)
    if args.seeds < 1 or args.workers < 1 or not args.time_limit > 0:
        parser.error("--seeds, --workers and --time-limit must be positive")
    return args


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.WARNING, format="%(name)s: %(message)s")
    args = parse_args(argv)
    problems = [p for p in args.problems if Path(p).is_file()]
    for missing in sorted(set(args.problems) - set(problems)):
        log.warning("skipping missing problem file %s", missing)
    settings = [s for s in SETTINGS if s.label in args.settings]
    specs = ex.make_specs(problems, settings, range(args.seeds), {"max_time_s": args.time_limit})
    return run_preset("bench_motion", specs, args, BASELINE.label)


if __name__ == "__main__":
    sys.exit(main())
