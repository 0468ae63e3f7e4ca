"""Benchmark the inspection planners (issues 5 and 6): success, time and cost over seeds.

Every run is one :func:`planner.app.pipeline.plan` call without post-processing: the path is
re-checked with the independent checker and success is its verdict (``Outcome.success``: a
valid path whose coverage reaches the target). ``agree`` says whether every planner status
(solved or not) matched that verdict, ``cov agree`` whether every claimed coverage matched the
checker's. For ``viewpoint-tour`` the time to its first path at the
target coverage is reported beside its total time (it keeps improving for ``improve_rounds``).

Usage::

    python scripts/bench_inspection.py [--problems P.json ...] [--seeds 50] [--coverage 1.0 0.75 0.5]
        [--planners rrt-inspect viewpoint-tour] [--time-limit 30] [--workers 2] [--ablation]
        [--ablation-seeds 20] [--out results/inspection.jsonl]

``--ablation`` also runs ``rrt-inspect`` at coverage 1.0 with each competition option switched
from its default (dynamic goal bias, rounds, rewiring, stall reset, target heuristic).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
from pathlib import Path
from typing import Any

from planner.app.experiments import Stats

REPO = Path(__file__).resolve().parents[1]
COURSE_MAPS = REPO.parent / "shared" / "course-maps"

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


def _run(job: tuple[str, str, dict[str, Any], int]) -> dict[str, Any]:
    from planner.app.pipeline import plan
    from planner.files.problem_file import load_problem

    problem_path, kind, options, seed = job
    problem = load_problem(problem_path)
    out = plan(problem, kind, options, seed, post=None)
    res, rep = out.result, out.check
    first = res.extra.get("first_solution_s", res.time_s if res.solved else None)
    return {
        "problem": problem.name, "planner": kind, "options": options, "seed": seed,
        "success": out.success, "agrees": out.agrees, "valid": rep is not None and rep.valid,
        "target_coverage": out.target, "coverage": None if rep is None else rep.coverage,
        "claimed_coverage": res.coverage,
        "coverage_agrees": rep is not None and abs(rep.coverage - res.coverage) < 1e-12,
        "time_s": res.time_s, "first_solution_s": first, "cost": None if rep is None else rep.cost,
        "raw_cost": res.extra.get("raw_cost"), "iterations": res.iterations,
    }


def summarise(rows: list[dict[str, Any]], label: str) -> str:
    ok = [r for r in rows if r["success"]]
    first = Stats.of([r["first_solution_s"] for r in ok])
    return (f"{label:44s} {len(ok):3d}/{len(rows):<3d} {first.median:8.2f}"
            f" {Stats.of([r['time_s'] for r in rows]).median:8.2f}"
            f" {Stats.of([r['cost'] for r in ok]).median:8.0f}"
            f" {Stats.of([r['raw_cost'] for r in ok if r['raw_cost']]).median:8.0f} {first.max:8.2f}"
            f"  agree={all(r['agrees'] for r in rows)} cov agree={all(r['coverage_agrees'] for r in rows)}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--problems", nargs="+", type=Path,
                        default=[REPO / "problems" / "room_inspection.json", COURSE_MAPS / "map_ip.json"])
    parser.add_argument("--planners", nargs="+", default=["rrt-inspect", "viewpoint-tour"])
    parser.add_argument("--coverage", nargs="+", type=float, default=[1.0, 0.75, 0.5])
    parser.add_argument("--seeds", type=int, default=50)
    parser.add_argument("--time-limit", type=float, default=30.0)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--ablation", action="store_true")
    parser.add_argument("--only", nargs="*", default=None, help="ablation variants to run (default all)")
    parser.add_argument("--ablation-seeds", type=int, default=20)
    parser.add_argument("--out", type=Path, default=None, help="also write one JSON line per run here")
    args = parser.parse_args()

    problems = [p for p in args.problems if p.exists()]
    jobs: list[tuple[str, str, dict[str, Any], int]] = []
    labels: list[str] = []
    for p in problems:
        for kind in args.planners:
            for cov in args.coverage:
                for s in range(args.seeds):
                    jobs.append((str(p), kind, {"coverage": cov, "max_time_s": args.time_limit}, s))
                    labels.append(f"{p.stem} {kind} coverage {cov:g}")
        if args.ablation:
            for name, opts in ABLATION.items():
                if args.only is not None and name not in args.only:
                    continue
                for s in range(args.ablation_seeds):
                    jobs.append((str(p), "rrt-inspect", {"coverage": 1.0, "max_time_s": args.time_limit, **opts}, s))
                    labels.append(f"{p.stem} rrt-inspect [{name}]")
    os.environ["OMP_NUM_THREADS"] = "1"
    with mp.get_context("spawn").Pool(args.workers) as pool:
        rows = pool.map(_run, jobs, chunksize=1)
    if args.out is not None:
        from planner.files.atomic import write_text_atomic

        write_text_atomic(args.out, "".join(json.dumps(r) + "\n" for r in rows))
    print(f"{'setting':44s} {'success':>7s} {'first s':>8s} {'total s':>8s} {'cost':>8s} {'raw':>8s} {'max 1st':>8s}")
    order: dict[str, list[dict[str, Any]]] = {}
    for label, row in zip(labels, rows):
        order.setdefault(label, []).append(row)
    for label, group in order.items():
        print(summarise(group, label))


if __name__ == "__main__":
    main()
