"""Benchmark of path post-processing (issue 7): shortcut, NLP, both, and OMPL's simplifier.

Motion part: seed-style RRT paths (E2, goal bias 0.05) on each motion problem; every method
smooths the same paths in the same run. Inspection part: long full-coverage paths (a random-order
tour of viewpoints joined by RRT-Connect, or ``rrt-inspect`` paths) smoothed by the coverage-keeping
methods. The input paths come from :func:`planner.app.pipeline.plan` without post-processing
(the tour through its ``planner_fn``) and are kept only when the independent checker accepts
them (``Outcome.success``); every method then smooths those same raw paths by calling
:func:`planner.post.smoothing.smooth` directly, and every output is re-checked with
:func:`planner.core.pathcheck.check_path`.

Run from the repository root::

    python scripts/bench_smoothing.py                # 20 paths per problem, all methods
    python scripts/bench_smoothing.py --paths 5 --methods shortcut all
    python scripts/bench_smoothing.py --commands 20     # wall time of whole `planner plan` commands

``--commands K`` times the command line itself (interpreter start included): ``python -m planner
plan PROBLEM --seed s`` for seeds ``0..K-1`` in fresh processes, one after the other, on
``problems/room_motion.json`` (K seeds) and the README quick start ``problems/room_inspection.json``
(K/2 seeds); it prints the median wall time, the median smoothing time and the median cost.

Times are wall-clock and CPU seconds per path (the machine may be shared: CPU time is the fairer
figure). Prints one table per part; ``--jsonl FILE`` also writes one JSON line per run.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")  # IPOPT's OpenMP threads only contend here

import numpy as np

from planner.app.pipeline import Outcome, plan
from planner.core.metrics import path_cost
from planner.core.pathcheck import check_path
from planner.core.problem import Goal, Problem
from planner.core.result import PlanResult, Status
from planner.files.problem_file import load_problem
from planner.inspection.viewpoint import solve_viewpoint
from planner.motion.connect import ConnectOptions, plan_connect
from planner.motion.goals import GoalMode
from planner.post.smoothing import SmoothMethod, SmoothOptions, smooth

ROOT = Path(__file__).resolve().parents[1]
COURSE = ROOT.parent / "shared" / "course-maps"
DEFAULT_MOTION = [ROOT / "problems" / "room_motion.json", COURSE / "map_mp.json"]
DEFAULT_INSPECTION = [ROOT / "problems" / "room_inspection.json"]
#: The seed-style RRT of the issue: E2 steps, goal bias 0.05.
SEED_RRT = {"extend": "e2", "goal_bias": 0.05}


# ---------------------------------------------------------------------- input paths
def rrt_paths(problem: Problem, count: int, first_seed: int, time_limit: float) -> list[Outcome]:
    """``count`` accepted seed-style RRT runs (seeds from ``first_seed`` on; rejected seeds skipped)."""
    out = []
    seed = first_seed
    while len(out) < count:
        run = plan(problem, "rrt", {**SEED_RRT, "max_time_s": time_limit}, seed, post=None)
        if run.success:
            out.append(run)
        else:
            print(f"  rrt seed {seed}: {run.result.status.value}, not accepted by the checker, skipped",
                  file=sys.stderr)
        seed += 1
    return out


def tour_path(problem: Problem, rng: np.random.Generator, time_limit: float) -> np.ndarray | None:
    """A long full-coverage path: viewpoints of the points in random order, joined by RRT-Connect.

    Returns ``None`` when some point gets no viewpoint or connection.
    """
    vis = problem.visibility
    q = np.asarray(problem.start, dtype=float)
    pieces = [q[None]]
    seen = vis.seen(q).copy()
    for p in rng.permutation(problem.n_points):
        if seen[p]:
            continue
        vp = solve_viewpoint(problem, problem.inspection.points[p], q_ref=q, rng=rng)
        if not vp.success:
            return None
        goal = Goal(position=problem.arm.end_effector(vp.config), config=np.asarray(vp.config))
        leg = dataclasses.replace(problem, start=q, goal=goal, inspection=None)
        result = plan_connect(leg, ConnectOptions(goal_mode=GoalMode.CONFIG, max_time_s=time_limit), rng)
        if not result.solved:
            return None
        pieces.append(result.path[1:])
        seen |= vis.seen(result.path).any(axis=0)
        q = result.path[-1]
    return np.concatenate(pieces)


def tour_planner(problem: Problem, kind: str, options: dict, seed: int) -> PlanResult:
    """:func:`tour_path` as a ``planner_fn`` of :func:`planner.app.pipeline.plan` (``max_time_s``: per leg)."""
    t0 = time.perf_counter()
    path = tour_path(problem, np.random.default_rng(seed), options["max_time_s"])
    time_s = time.perf_counter() - t0
    if path is None:
        return PlanResult(path=np.empty((0, problem.arm.n_joints)), status=Status.FAILED, cost=float("inf"),
                          iterations=0, time_s=time_s, tree_size=0, reason="a point got no viewpoint or leg",
                          coverage=0.0, planner=kind)
    first = problem.visibility.first_seen(path)
    return PlanResult(path=path, status=Status.SOLVED, cost=path_cost(problem.arm, path), iterations=0,
                      time_s=time_s, tree_size=0, reason="tour of every point", coverage=float((first >= 0).mean()),
                      seen=tuple(int(i) for i in np.nonzero(first >= 0)[0]), planner=kind)


def inspection_paths(problem: Problem, count: int, first_seed: int, source: str,
                     time_limit: float) -> list[Outcome]:
    """``count`` accepted full-coverage runs of ``source`` (seeds from ``first_seed`` on)."""
    out = []
    seed = first_seed
    options = {"max_time_s": time_limit, "coverage": 1.0}
    while len(out) < count:
        if source == "tour":
            run = plan(problem, source, options, seed, post=None, planner_fn=tour_planner)
        else:
            run = plan(problem, source, options, seed, post=None)
        if run.success:
            out.append(run)
        else:
            print(f"  {source} seed {seed}: no full-coverage path, skipped", file=sys.stderr)
        seed += 1
    return out


# ---------------------------------------------------------------------- measuring
def run_method(problem: Problem, raw: Outcome, method: SmoothMethod) -> dict:
    """Smooth the raw path of ``raw`` by ``method`` (seeded by its seed) and re-check the output."""
    seed, before = raw.seed, raw.check
    t0, c0 = time.perf_counter(), time.process_time()
    out, report = smooth(problem, raw.result.path, SmoothOptions(method=method), np.random.default_rng(seed))
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    after = check_path(problem, out)
    return {
        "problem": problem.name, "seed": seed, "method": method.value,
        "cost_before": before.cost, "cost_after": after.cost,
        "reduction": 1.0 - after.cost / before.cost,
        "valid": after.valid, "goal_reached": after.goal_reached,
        "coverage_before": before.coverage, "coverage_after": after.coverage,
        "coverage_kept": before.coverage is None or set(before.seen) <= set(after.seen),
        "wall_s": wall, "cpu_s": cpu, "waypoints": len(out),
        "shares": report.gain_shares(),
    }


def table(rows: list[dict], methods: list[SmoothMethod], inspection: bool) -> str:
    head = (f"{'problem':<18} {'method':<9} {'paths':>5} {'valid':>5} {'mean red.':>9} {'mean cost':>9} "
            f"{'med wall':>8} {'med cpu':>8}")
    head += f" {'cov kept':>8} {'shares (shortcut/nlp/polish)':>30}" if inspection else f" {'< ompl':>7}"
    lines = [head, "-" * len(head)]
    for name in dict.fromkeys(r["problem"] for r in rows):
        ompl = {r["seed"]: r["cost_after"] for r in rows if r["problem"] == name and r["method"] == "ompl"}
        for m in methods:
            rs = [r for r in rows if r["problem"] == name and r["method"] == m.value]
            if not rs:
                continue
            ok = sum(r["valid"] and r["goal_reached"] is not False and r["coverage_kept"] for r in rs)
            line = (f"{name:<18} {m.value:<9} {len(rs):>5} {ok:>5} {np.mean([r['reduction'] for r in rs]):>9.1%} "
                    f"{np.mean([r['cost_after'] for r in rs]):>9.1f} {np.median([r['wall_s'] for r in rs]):>8.2f} "
                    f"{np.median([r['cpu_s'] for r in rs]):>8.2f}")
            if inspection:
                kept = sum(r["coverage_kept"] for r in rs)
                shares = [np.mean([r["shares"].get(s, 0.0) for r in rs]) for s in ("shortcut", "nlp", "polish")]
                line += f" {kept:>8} {'/'.join(f'{s:.0%}' for s in shares):>30}"
            else:
                lower = sum(r["cost_after"] < ompl[r["seed"]] for r in rs if r["seed"] in ompl)
                line += f" {f'{lower}/{len(rs)}' if ompl and m.value != 'ompl' else '':>7}"
            lines.append(line)
    return "\n".join(lines)


# ---------------------------------------------------------------------- whole commands
def command_runs(problem: Path, seeds: range) -> list[dict]:
    """Wall time (interpreter start included), smoothing time and cost of ``planner plan problem
    --seed s`` for every seed, each in a fresh process."""
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "path.json"
        for seed in seeds:
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "planner", "plan", str(problem), "--seed", str(seed),
                            "-o", str(out)], check=True, capture_output=True, cwd=ROOT)
            wall = time.perf_counter() - t0
            data = json.loads(out.read_text())
            rows.append({"problem": problem.stem, "seed": seed, "wall_s": wall,
                         "smooth_s": data.get("smooth_time_s", 0.0), "cost": data["cost"],
                         "metric": data.get("cost_metric", "joints")})
    return rows


def command_table(rows: list[dict]) -> str:
    """Medians per problem of :func:`command_runs` rows."""
    head = f"{'problem':<18} {'runs':>4} {'med wall':>8} {'max wall':>8} {'med smooth':>10} {'med cost':>9} metric"
    lines = [head, "-" * len(head)]
    for name in dict.fromkeys(r["problem"] for r in rows):
        rs = [r for r in rows if r["problem"] == name]
        lines.append(f"{name:<18} {len(rs):>4} {np.median([r['wall_s'] for r in rs]):>8.2f} "
                     f"{max(r['wall_s'] for r in rs):>8.2f} {np.median([r['smooth_s'] for r in rs]):>10.2f} "
                     f"{np.median([r['cost'] for r in rs]):>9.1f} {rs[0]['metric']}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--motion", nargs="*", type=Path, default=DEFAULT_MOTION, help="motion problems")
    ap.add_argument("--inspection", nargs="*", type=Path, default=DEFAULT_INSPECTION,
                    help="inspection problems")
    ap.add_argument("--paths", type=int, default=20, help="paths per problem (default 20)")
    ap.add_argument("--first-seed", type=int, default=0, help="first seed (default 0)")
    ap.add_argument("--methods", nargs="+", choices=[m.value for m in SmoothMethod],
                    default=[m.value for m in SmoothMethod], help="methods on motion paths")
    ap.add_argument("--inspection-methods", nargs="+", choices=[m.value for m in SmoothMethod],
                    default=["shortcut", "nlp", "all"], help="methods on inspection paths")
    ap.add_argument("--inspection-source", default="tour",
                    help="'tour' (viewpoints in random order + RRT-Connect) or a planner name, "
                    "e.g. rrt-inspect (default tour)")
    ap.add_argument("--plan-time", type=float, default=30.0, help="planning budget per input path, s")
    ap.add_argument("--jsonl", type=Path, help="also write one JSON line per run here")
    ap.add_argument("--commands", type=int, metavar="K",
                    help="only time whole `planner plan` commands: K seeds of room_motion, K/2 of room_inspection")
    args = ap.parse_args(argv)
    if args.commands:
        rows = command_runs(ROOT / "problems" / "room_motion.json", range(args.commands))
        rows += command_runs(ROOT / "problems" / "room_inspection.json", range(max(args.commands // 2, 1)))
        print(command_table(rows))
        return 0

    parts = [(p, False) for p in args.motion] + [(p, True) for p in args.inspection]
    rows_by_part: dict[bool, list[dict]] = {False: [], True: []}
    sink = args.jsonl.open("w") if args.jsonl else None
    try:
        for file, inspect in parts:
            if not file.exists():
                print(f"skipping {file}: not found", file=sys.stderr)
                continue
            problem = load_problem(file)
            methods = [SmoothMethod(m) for m in (args.inspection_methods if inspect else args.methods)]
            t0 = time.perf_counter()
            if inspect:
                inputs = inspection_paths(problem, args.paths, args.first_seed, args.inspection_source,
                                          args.plan_time)
            else:
                inputs = rrt_paths(problem, args.paths, args.first_seed, args.plan_time)
            print(f"{problem.name}: {len(inputs)} input paths in {time.perf_counter() - t0:.1f} s, "
                  f"mean cost {np.mean([run.check.cost for run in inputs]):.1f}", file=sys.stderr)
            for run in inputs:
                for m in methods:
                    row = run_method(problem, run, m)
                    rows_by_part[inspect].append(row)
                    if sink:
                        sink.write(json.dumps(row) + "\n")
    finally:
        if sink:
            sink.close()
    for inspect, rows in rows_by_part.items():
        if rows:
            methods = [SmoothMethod(m) for m in (args.inspection_methods if inspect else args.methods)]
            print(("Inspection" if inspect else "Motion") + " paths")
            print(table(rows, methods, inspect))
            print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
