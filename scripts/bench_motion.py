"""Benchmark the motion planners: N seeds x settings x problems, every path re-checked.

Settings: the default planner (rrt-connect) and the seed's RRT in three variants (E2 with goal
bias 0.05 and 0.2, E1 with goal bias 0.05). Each run gets the same wall-clock limit and is one
:func:`planner.app.pipeline.plan` call without post-processing: a run counts as a success when
the independent checker accepts its path (valid and reaching the goal, ``Outcome.success``);
runs whose planner status disagrees with the checker are flagged in the table. Times are
wall-clock planning times (``time_s``) plus the CPU time of the worker for the run (planning
and re-check), so a loaded machine shows up as wall >> CPU; the load average is printed with
the table. ``ratio`` is the median time over that of the seed's RRT (E2, goal
bias 0.05) on the same problem, measured in the same run.

Usage::

    python scripts/bench_motion.py [--seeds 100] [--time-limit 10] [--workers 1]
        [--problems problems/room_motion.json ../shared/course-maps/map_mp.json] [--out runs.jsonl]
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import sys
import time
from collections.abc import Iterable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from planner.app.experiments import Stats
from planner.app.pipeline import plan
from planner.core.problem import Problem
from planner.files.problem_file import load_problem

REPO = Path(__file__).resolve().parents[1]
DEFAULT_PROBLEMS = (REPO / "problems" / "room_motion.json", REPO.parent / "shared" / "course-maps" / "map_mp.json")

#: ``label -> (planner kind, options)``; the time limit is added per run.
SETTINGS: dict[str, tuple[str, dict[str, Any]]] = {
    "rrt-connect (default)": ("rrt-connect", {}),
    "rrt E2 gb 0.05": ("rrt", {"extend": "e2", "goal_bias": 0.05}),
    "rrt E2 gb 0.2": ("rrt", {"extend": "e2", "goal_bias": 0.2}),
    "rrt E1 gb 0.05": ("rrt", {"extend": "e1", "goal_bias": 0.05}),
}
#: The seed's RRT: the baseline of the ``ratio`` column.
BASELINE = "rrt E2 gb 0.05"
#: The issue's target for the default planner: every run within this many seconds.
DEFAULT_TARGET_S = 1.0


@functools.cache
def _problem(path: str) -> Problem:
    return load_problem(path)


def run_one(task: tuple[str, str, int, float]) -> dict[str, Any]:
    """Plan one (problem, setting, seed) and re-check the path; a JSON-ready record."""
    path, label, seed, limit = task
    problem = _problem(path)
    kind, options = SETTINGS[label]
    cpu0 = time.process_time()
    out = plan(problem, kind, {**options, "max_time_s": limit}, seed, post=None)
    cpu = time.process_time() - cpu0
    result, report = out.result, out.check
    return {"problem": problem.name, "file": path, "setting": label, "seed": seed,
            "status": result.status.value, "time_s": result.time_s, "cpu_s": cpu,
            "iterations": result.iterations, "tree_size": result.tree_size,
            "cost": None if report is None else report.cost,
            "valid": None if report is None else report.valid,
            "goal_reached": None if report is None else report.goal_reached,
            "success": out.success, "agrees": out.agrees}


def summarise(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (problem file, setting)."""
    rows = []
    keys = sorted({(r["file"], r["setting"]) for r in records},
                  key=lambda k: (k[0], list(SETTINGS).index(k[1])))
    for file, label in keys:
        rs = [r for r in records if r["file"] == file and r["setting"] == label]
        ok = [r for r in rs if r["success"]]
        times = Stats.of([r["time_s"] for r in ok])
        costs = Stats.of([r["cost"] for r in ok])
        rows.append({
            "problem": Path(file).name, "setting": label, "runs": len(rs), "success": len(ok),
            "invalid": sum(r["valid"] is False or r["goal_reached"] is False for r in rs),
            "disagree": sum(not r["agrees"] for r in rs),
            "under_1s": sum(r["success"] and r["time_s"] < DEFAULT_TARGET_S for r in rs),
            "median_s": times.median, "mean_s": times.mean, "max_s": times.max,
            "median_cpu_s": Stats.of([r["cpu_s"] for r in ok]).median,
            "median_cost": costs.median, "mean_cost": costs.mean,
            "median_iterations": Stats.of([r["iterations"] for r in rs]).median,
        })
    for row in rows:
        base = next((b for b in rows if b["problem"] == row["problem"] and b["setting"] == BASELINE), None)
        row["ratio"] = row["median_s"] / base["median_s"] if base and base["median_s"] > 0 else float("nan")
    return rows


def table(rows: Iterable[dict[str, Any]], limit: float) -> str:
    """A Markdown table of :func:`summarise` rows."""
    head = (f"| problem | setting | success ≤ {limit:g} s | < 1 s | median s | mean s | max s | "
            "median CPU s | ratio | median cost | mean cost | median iters |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in rows:
        lines.append(
            f"| {r['problem']} | {r['setting']} | {r['success']}/{r['runs']}"
            f"{' (' + str(r['invalid']) + ' INVALID)' if r['invalid'] else ''}"
            f"{' (' + str(r['disagree']) + ' disagree)' if r['disagree'] else ''} | {r['under_1s']} | "
            f"{r['median_s']:.3f} | {r['mean_s']:.3f} | {r['max_s']:.2f} | {r['median_cpu_s']:.3f} | "
            f"{r['ratio']:.2f} | {r['median_cost']:.0f} | {r['mean_cost']:.0f} | {r['median_iterations']:.0f} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=100, help="seeds 0..N-1 per setting (default 100)")
    parser.add_argument("--time-limit", type=float, default=10.0, help="seconds per run (default 10)")
    parser.add_argument("--workers", type=int, default=1,
                        help="worker processes (default 1: timings are not shared with a second worker)")
    parser.add_argument("--problems", nargs="+", default=[str(p) for p in DEFAULT_PROBLEMS])
    parser.add_argument("--settings", nargs="+", choices=list(SETTINGS), default=list(SETTINGS))
    parser.add_argument("--out", type=Path, help="also write one JSON line per run here")
    args = parser.parse_args(argv)
    problems = [p for p in args.problems if Path(p).is_file()]
    for missing in set(args.problems) - set(problems):
        print(f"skipping missing problem file {missing}", file=sys.stderr)
    tasks = [(p, label, seed, args.time_limit) for p in problems for label in args.settings
             for seed in range(args.seeds)]
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    records = []
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        for i, rec in enumerate(pool.map(run_one, tasks, chunksize=4), start=1):
            records.append(rec)
            print(f"\r{i}/{len(tasks)} runs", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text("".join(json.dumps(r) + "\n" for r in records))
    load1 = os.getloadavg()
    print(f"{args.seeds} seeds, time limit {args.time_limit:g} s, {args.workers} worker(s), "
          f"{time.perf_counter() - t0:.0f} s in all; load average {load0[0]:.1f} at the start, "
          f"{load1[0]:.1f} at the end ({os.cpu_count()} cores)")
    print(table(summarise(records), args.time_limit))
    bad = [r for r in records if r["valid"] is False or r["goal_reached"] is False]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
