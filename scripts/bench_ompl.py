"""Our planners against OMPL's through the adapter: same checker, same seeds, same grid.

Settings, per problem and seed:

* ``rrt,goal_bias=0.05`` — our RRT (E2, step 0.5 rad, goal bias 0.05): the baseline of the
  time ratios;
* ``ompl:RRT`` — OMPL's RRT with OMPL's default range (a fifth of the space's extent), goal
  bias 0.05, and again with ``range=--ompl-range`` (default 0.5 rad, OMPL's sum-of-joints
  distance);
* ``rrt-connect`` — our RRT-Connect (the default planner);
* ``ompl:RRTConnect`` — OMPL's RRT-Connect with its default range.

OMPL settings do not record their trees (``record_tree=False``), so their times carry no
bookkeeping of ours. Every planner uses the problem's validity and certified motion checks
(``planner.motion.ompl_backend`` wraps them for OMPL). Every run is one
:func:`planner.app.pipeline.plan` call without post-processing, made by
:func:`planner.app.experiments.run_experiments` and re-checked by the independent checker; the
table (:func:`planner.app.experiments.summary_table`) gives the success rate, the median, mean
and max planning time over all runs (an unsuccessful run counts with the time it took, at most
the limit), the median CPU time, the median time over our RRT's on the same problem in the same
grid, and the cost (the problem's metric) of the successful runs. Runs are sequential by
default, so timings are not disturbed by each other.

Usage::

    python scripts/bench_ompl.py [--problems FILE ...] [--seeds 50] [--time-limit 10]
        [--ompl-range 0.5] [--workers 1] [--scheduler local:2 | tcp://HOST:8786] [--out DIR]
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from benchlib import run_preset

from planner.app import experiments as ex

log = logging.getLogger("bench_ompl")

REPO = Path(__file__).resolve().parent.parent
DEFAULT_PROBLEMS = (REPO / "problems" / "room_motion.json",
                    REPO.parent / "shared" / "course-maps" / "map_mp.json")
#: The seed RRT's goal bias (issue 3); OMPL's RRT gets the same.
GOAL_BIAS = 0.05
#: Our RRT: the baseline of the time ratios.
BASELINE = ex.Setting("rrt", (("goal_bias", GOAL_BIAS),))
#: OMPL settings leave out the tree recording (our bookkeeping, not OMPL's planning).
NO_TREE = ("record_tree", False)


def settings(ompl_range: float) -> list[ex.Setting]:
    """The compared planners (the first is the baseline)."""
    return [
        BASELINE,
        ex.Setting("ompl:RRT", (("goal_bias", GOAL_BIAS), NO_TREE)),
        ex.Setting("ompl:RRT", (("goal_bias", GOAL_BIAS), ("range", ompl_range), NO_TREE)),
        ex.Setting("rrt-connect"),
        ex.Setting("ompl:RRTConnect", (NO_TREE,)),
    ]


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--problems", "--problem", nargs="+", action="extend", dest="problems",
                        help="problem files (default: the room and the course map_mp)")
    parser.add_argument("--seeds", type=int, default=50, help="seeds 0..N-1 per planner (default 50)")
    parser.add_argument("--time-limit", type=float, default=10.0, help="seconds per run (default 10)")
    parser.add_argument("--ompl-range", type=float, default=0.5,
                        help="range of the second ompl:RRT row, radians (sum of joint differences)")
    parser.add_argument("--workers", type=int, default=1,
                        help="local worker processes (default 1: runs in sequence)")
    parser.add_argument("--scheduler", help="run on Dask: local:N or a scheduler address (tcp://host:8786)")
    parser.add_argument("--out", type=Path, help="output folder: runs.jsonl (resumable) and summaries")
    args = parser.parse_args(argv)
    if args.seeds < 1 or args.workers < 1 or not args.time_limit > 0 or not args.ompl_range > 0:
        parser.error("--seeds, --workers, --time-limit and --ompl-range must be positive")
    return args


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.WARNING, format="%(name)s: %(message)s")
    args = parse_args(argv)
    problems = args.problems or [str(p) for p in DEFAULT_PROBLEMS if p.is_file()]
    specs = ex.make_specs(problems, settings(args.ompl_range), range(args.seeds),
                          {"max_time_s": args.time_limit})
    return run_preset("bench_ompl", specs, args, BASELINE.label)


if __name__ == "__main__":
    sys.exit(main())
