"""Our planners against OMPL's through the adapter: same checkers, same seeds, same run.

For each problem and seed, runs

* ``rrt`` — our RRT (E2, step 0.5 rad, goal bias 0.05): the baseline of the time ratios;
* ``ompl:RRT`` — OMPL's RRT with OMPL's default range (a fifth of the space's extent),
  goal bias 0.05, and again with ``--ompl-range`` (default 0.5 rad, OMPL's sum-of-joints
  distance);
* ``rrt-connect`` — our RRT-Connect (the default planner);
* ``ompl:RRTConnect`` — OMPL's RRT-Connect with its default range.

Every planner uses the problem's validity and certified motion checks (``planner.motion.ompl_backend``
wraps them for OMPL) and gets the same seed; every run is one :func:`planner.app.pipeline.plan`
call without post-processing. Runs are sequential, so timings are not disturbed by each other.
Every path is re-checked with the independent checker; a run counts as a success when the
checker accepts it (valid and reaching the goal, ``Outcome.success``), and its cost is the
checker's. The table gives the success rate, the median and mean planning time
over all runs (an unsuccessful run counts with the time it took, at most the limit), the
median time relative to our RRT in the same run, and the median joints-metric cost of the
successful runs.

Usage: ``python scripts/bench_ompl.py [--problem FILE ...] [--seeds 50] [--time-limit 10]
[--ompl-range 0.5] [--json OUT.json]``
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from planner.app.experiments import Stats
from planner.app.pipeline import plan
from planner.core.problem import Problem
from planner.files.atomic import write_json_atomic
from planner.files.problem_file import load_problem

REPO = Path(__file__).resolve().parent.parent
DEFAULT_PROBLEMS = (REPO / "problems" / "room_motion.json",
                    REPO.parent / "shared" / "course-maps" / "map_mp.json")
#: The seed RRT's settings (issue 3): E2 with its default step, goal bias 0.05.
GOAL_BIAS = 0.05
BASELINE = "rrt"


@dataclass(frozen=True)
class Setting:
    """One row of the table: a planner kind and its options."""

    label: str
    kind: str
    options: dict[str, Any] = field(default_factory=dict)


def settings(ompl_range: float) -> list[Setting]:
    """The compared planners (the first is the baseline)."""
    return [
        Setting(BASELINE, "rrt", {"goal_bias": GOAL_BIAS}),
        Setting("ompl:RRT", "ompl:RRT", {"goal_bias": GOAL_BIAS}),
        Setting(f"ompl:RRT range={ompl_range:g}", "ompl:RRT", {"goal_bias": GOAL_BIAS, "range": ompl_range}),
        Setting("rrt-connect", "rrt-connect", {}),
        Setting("ompl:RRTConnect", "ompl:RRTConnect", {}),
    ]


def run(problem: Problem, setting: Setting, seed: int, time_limit: float) -> dict[str, Any]:
    """One planning run, re-checked independently."""
    options = dict(setting.options, max_time_s=time_limit)
    if setting.kind.startswith("ompl:"):
        options["record_tree"] = False
    out = plan(problem, setting.kind, options, seed, post=None)
    result = out.result
    return {"problem": problem.name, "setting": setting.label, "seed": seed,
            "status": result.status.value, "success": out.success, "agrees": out.agrees,
            "time_s": result.time_s, "cost": out.check.cost if out.success else None,
            "iterations": result.iterations}


def summary_rows(records: list[dict[str, Any]], labels: list[str]) -> list[list[str]]:
    """Table rows per (problem, setting)."""
    rows = []
    problems = list(dict.fromkeys(r["problem"] for r in records))
    for name in problems:
        mine = [r for r in records if r["problem"] == name]
        base = Stats.of([r["time_s"] for r in mine if r["setting"] == BASELINE]).median
        for label in labels:
            runs = [r for r in mine if r["setting"] == label]
            times = Stats.of([r["time_s"] for r in runs])
            costs = Stats.of([r["cost"] for r in runs if r["success"]])
            disagree = sum(not r["agrees"] for r in runs)
            rows.append([name, label, f"{sum(r['success'] for r in runs)}/{len(runs)}"
                         + (f" ({disagree} disagree)" if disagree else ""),
                         f"{times.median:.3f}", f"{times.mean:.3f}", f"{times.median / base:.2f}",
                         f"{costs.median:.0f}" if costs.n else "-"])
    return rows


def markdown(rows: list[list[str]]) -> str:
    """A markdown table of ``rows``."""
    head = ["problem", "planner", "success", "median time (s)", "mean time (s)",
            f"median time / {BASELINE}", "median cost (joints)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--problem", action="append", type=Path,
                        help="problem file (repeatable; default: the room and the course map_mp)")
    parser.add_argument("--seeds", type=int, default=50, help="seeds 0..N-1 per planner (default 50)")
    parser.add_argument("--time-limit", type=float, default=10.0, help="seconds per run (default 10)")
    parser.add_argument("--ompl-range", type=float, default=0.5,
                        help="range of the second ompl:RRT row, radians (sum of joint differences)")
    parser.add_argument("--json", type=Path, help="also write every run's record here")
    args = parser.parse_args(argv)
    if args.seeds < 1 or not args.time_limit > 0 or not args.ompl_range > 0:
        parser.error("--seeds, --time-limit and --ompl-range must be positive")
    paths = args.problem or [p for p in DEFAULT_PROBLEMS if p.is_file()]
    rows_of = settings(args.ompl_range)
    records = []
    for path in paths:
        problem = load_problem(path)
        for setting in rows_of:
            for seed in range(args.seeds):
                records.append(run(problem, setting, seed, args.time_limit))
            done = [r for r in records if r["problem"] == problem.name and r["setting"] == setting.label]
            print(f"{problem.name:14s} {setting.label:22s} {sum(r['success'] for r in done)}/{len(done)} solved",
                  file=sys.stderr, flush=True)
    print(f"{args.seeds} seeds, time limit {args.time_limit:g} s, runs in sequence\n")
    print(markdown(summary_rows(records, [s.label for s in rows_of])))
    if args.json is not None:
        write_json_atomic(args.json, records)
    return 0


if __name__ == "__main__":
    sys.exit(main())
