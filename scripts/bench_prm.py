"""The lazy batched PRM against RRT-Connect and OMPL's RRTConnect, and its multi-query speed.

Parts (all in one process, sequentially, so the timings share the machine's load):

* ``cluttered`` — on ``problems/cluttered_motion.json`` and the generated ``cluttered_pocket_*``
  maps (``scripts/make_cluttered.py``), for every seed: ``prm`` (the whole query, goal states and
  roadmap build included), ``rrt-connect`` and ``ompl:RRTConnect``, each one
  :func:`planner.app.pipeline.plan` call without post-processing, re-checked by the independent
  checker (a run counts as a success when ``Outcome.success``). Median and maximum planning time
  (``result.time_s``, wall clock), the same for the process CPU time of the planner call alone
  (robust to a loaded machine; the checker's re-check is left out), success count, median cost,
  and the median-time ratio (wall and CPU) of each baseline to ``prm``.
* ``room`` — ``prm`` and ``rrt-connect`` on ``problems/room_motion.json``.
* ``multi`` — one roadmap per map (built once, not timed), then ``--pairs`` random valid
  start/goal pairs each answered with :meth:`Roadmap.connect`: per-query median / 90th percentile
  / maximum time (wall, and the CPU median) and how many were connected; on the lazy roadmap
  (``cold``: its first queries; what the queries learn stays in it), on the same roadmap after
  ``--pairs`` other queries (``warm``), and on a roadmap certified offline
  (``planner roadmap build --certify``).
* ``--recall`` — the nearest-neighbour recall of the k-d tree search against brute force.

The last lines check issue 14's acceptance against the figures of this run (medians, wall
clock): on every cluttered map ``prm`` <= 0.1 s, every run <= 1 s, >= 5x faster than both
baselines; on the room ``prm`` no slower than ``rrt-connect``; multi-query median <= 5 ms.

Usage: ``python scripts/bench_prm.py [--seeds 50] [--pairs 100] [--parts cluttered room multi]
[--maps NAME ...] [--no-ompl] [--recall] [--json OUT.json]``
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np

from planner.app.pipeline import plan
from planner.app.registry import run_planner
from planner.core.metrics import distance
from planner.core.problem import Problem
from planner.files.atomic import write_json_atomic
from planner.files.problem_file import load_problem
from planner.motion.neighbours import MetricKeys, NeighbourIndex
from planner.motion.roadmap import Roadmap, RoadmapOptions

log = logging.getLogger("bench_prm")

REPO = Path(__file__).resolve().parent.parent
PROBLEMS = REPO / "problems"
#: Time cap of every run (seconds); the planners' count budgets are their defaults.
TIME_LIMIT = 10.0
#: Random draws from which the multi-query pairs' valid configurations are taken.
PAIR_DRAWS = 400_000
#: Seed of the multi-query roadmaps and of their query pairs.
MULTI_SEED = 0
#: Configurations and neighbours of the recall measurement.
RECALL_NODES, RECALL_K = 2000, 10
#: Issue 14's acceptance: median and largest single-query time (s), speed-up over each baseline,
#: multi-query median (ms).
GOAL_MEDIAN_S, GOAL_MAX_S, GOAL_SPEEDUP, GOAL_QUERY_MS = 0.1, 1.0, 5.0, 5.0


def cluttered_maps() -> list[Path]:
    """``cluttered_motion.json`` and every generated ``cluttered_pocket_*.json``."""
    return [PROBLEMS / "cluttered_motion.json", *sorted(PROBLEMS.glob("cluttered_pocket_*.json"))]


def run_setting(problem: Problem, kind: str, seeds: int) -> dict[str, Any]:
    """``seeds`` pipeline runs of ``kind``: time, success and cost figures."""
    times, cpu, costs, ok = [], [], [], 0

    def timed(*args: Any, **kw: Any) -> Any:
        c0 = time.process_time()
        try:
            return run_planner(*args, **kw)
        finally:
            cpu.append(time.process_time() - c0)

    for seed in range(seeds):
        out = plan(problem, kind, {"max_time_s": TIME_LIMIT}, seed=seed, post=None, planner_fn=timed)
        times.append(out.result.time_s)
        if out.success:
            ok += 1
            costs.append(out.check.cost)
    return {"kind": kind, "runs": seeds, "solved": ok, "median_s": statistics.median(times), "max_s": max(times),
            "cpu_median_s": statistics.median(cpu), "cpu_max_s": max(cpu),
            "median_cost": statistics.median(costs) if costs else None}


def compare(problem: Problem, kinds: list[str], seeds: int) -> list[dict[str, Any]]:
    rows = [run_setting(problem, kind, seeds) for kind in kinds]
    base, cpu_base = rows[0]["median_s"], rows[0]["cpu_median_s"]
    for row in rows:
        row["ratio_to_prm"] = row["median_s"] / base
        row["cpu_ratio_to_prm"] = row["cpu_median_s"] / cpu_base
        log.info("  %-16s %3d/%d solved  median %.3f s  max %.3f s  x%.1f of prm  (CPU median %.3f s, max %.3f s, "
                 "x%.1f)  cost %s", row["kind"], row["solved"], row["runs"], row["median_s"], row["max_s"],
                 row["ratio_to_prm"], row["cpu_median_s"], row["cpu_max_s"], row["cpu_ratio_to_prm"],
                 f"{row['median_cost']:.0f}" if row["median_cost"] is not None else "-")
    return rows


def valid_pairs(problem: Problem, count: int, seed: int) -> np.ndarray:
    """``count`` pairs ``(2, count, n)`` of valid configurations drawn uniformly."""
    q = np.random.default_rng(seed).uniform(-np.pi, np.pi, (PAIR_DRAWS, problem.arm.n_joints))
    q = q[problem.validity.is_valid(q)][: 2 * count]
    return np.stack((q[:count], q[count: 2 * count]))


def multi_query(problem: Problem, pairs: int) -> list[dict[str, Any]]:
    """Per-query times of :meth:`Roadmap.connect` on one lazy roadmap (its first ``pairs`` queries,
    then ``pairs`` more once it is warm) and on one certified offline."""
    starts, goals = valid_pairs(problem, 2 * pairs, MULTI_SEED + 1)
    t0 = time.perf_counter()
    lazy = Roadmap.build(problem, RoadmapOptions(metric=problem.cost_metric), np.random.default_rng(MULTI_SEED))
    lazy_s = time.perf_counter() - t0
    rows = [timed_queries(problem, lazy, "lazy cold", lazy_s, starts[:pairs], goals[:pairs]),
            timed_queries(problem, lazy, "lazy warm", lazy_s, starts[pairs:], goals[pairs:])]
    t0 = time.perf_counter()
    cert = Roadmap.build(problem, RoadmapOptions(metric=problem.cost_metric), np.random.default_rng(MULTI_SEED))
    cert.certify()
    rows.append(timed_queries(problem, cert, "certified", time.perf_counter() - t0, starts[:pairs], goals[:pairs]))
    return rows


def timed_queries(problem: Problem, roadmap: Roadmap, label: str, build_s: float, starts: np.ndarray,
                  goals: np.ndarray) -> dict[str, Any]:
    """Wall and CPU time of :meth:`Roadmap.connect` for every pair; paths re-checked."""
    times, cpu, found, certified = [], [], 0, 0
    for a, b in zip(starts, goals):
        t, c = time.perf_counter(), time.process_time()
        path = roadmap.connect(a, b)
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
        if path is not None:
            found += 1
            certified += bool(problem.motion.motions_valid(path[:-1], path[1:]).all())
    row = {"problem": problem.name, "roadmap": label, "nodes": len(roadmap), "edges": len(roadmap.pairs),
           "build_s": build_s, "queries": len(times), "connected": found, "paths_certified": certified,
           "median_ms": 1e3 * statistics.median(times), "p90_ms": 1e3 * float(np.percentile(times, 90)),
           "max_ms": 1e3 * max(times), "cpu_median_ms": 1e3 * statistics.median(cpu)}
    log.info("  %-18s %-10s roadmap %d nodes (%.2f s): %d/%d connected, median %.2f ms (CPU %.2f ms), p90 %.2f ms, "
             "max %.1f ms", problem.name, label, row["nodes"], build_s, found, len(times), row["median_ms"],
             row["cpu_median_ms"], row["p90_ms"], row["max_ms"])
    return row


def acceptance(report: dict[str, Any]) -> list[str]:
    """Issue 14's acceptance checks on this run's figures, one line each."""
    lines = []
    for name, rows in report.get("cluttered", {}).items():
        prm, others = rows[0], rows[1:]
        speed = min(r["ratio_to_prm"] for r in others) if others else math.inf
        cpu_speed = min(r["cpu_ratio_to_prm"] for r in others) if others else math.inf
        ok = (prm["median_s"] <= GOAL_MEDIAN_S and prm["max_s"] <= GOAL_MAX_S and speed >= GOAL_SPEEDUP
              and prm["solved"] == prm["runs"])
        lines.append(f"{'PASS' if ok else 'FAIL'} {name}: prm median {prm['median_s']:.3f} s, "
                     f"max {prm['max_s']:.3f} s, {prm['solved']}/{prm['runs']} solved, "
                     f"x{speed:.1f} over the faster baseline (CPU x{cpu_speed:.1f})")
    if "room" in report:
        prm, rrtc = report["room"][0], report["room"][1]
        lines.append(f"{'PASS' if prm['median_s'] <= rrtc['median_s'] else 'FAIL'} room: prm median "
                     f"{prm['median_s']:.3f} s vs rrt-connect {rrtc['median_s']:.3f} s (CPU {prm['cpu_median_s']:.3f} "
                     f"vs {rrtc['cpu_median_s']:.3f} s)")
    for row in report.get("multi", []):
        lines.append(f"{'PASS' if row['median_ms'] <= GOAL_QUERY_MS else 'FAIL'} multi-query {row['roadmap']}: "
                     f"median {row['median_ms']:.2f} ms (CPU {row['cpu_median_ms']:.2f} ms)")
    return lines


def recall(problem: Problem) -> dict[str, Any]:
    """Fraction of the true k nearest (brute force, planning metric) the k-d tree search returns."""
    roadmap = Roadmap.build(problem, RoadmapOptions(samples=RECALL_NODES, gaussian=0, bridge=0),
                            np.random.default_rng(MULTI_SEED))
    nodes = roadmap.nodes
    index = NeighbourIndex(MetricKeys(problem.arm, roadmap.metric), nodes)
    idx, _ = index.nearest(nodes, RECALL_K, self_rows=np.arange(len(nodes)))
    full = distance(problem.arm, nodes[:, None, :], nodes[None, :, :], roadmap.metric)
    np.fill_diagonal(full, np.inf)
    truth = np.argsort(full, axis=1)[:, :RECALL_K]
    hits = [len(set(a) & set(b)) for a, b in zip(idx.tolist(), truth.tolist())]
    value = float(np.sum(hits)) / (len(nodes) * RECALL_K)
    log.info("  recall of the %d nearest (%s) over %d nodes: %.4f", RECALL_K, roadmap.metric.value, len(nodes), value)
    return {"nodes": len(nodes), "k": RECALL_K, "metric": roadmap.metric.value, "recall": value}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=50)
    parser.add_argument("--pairs", type=int, default=100)
    parser.add_argument("--parts", nargs="+", default=["cluttered", "room", "multi"],
                        choices=["cluttered", "room", "multi"])
    parser.add_argument("--maps", nargs="+", default=None, help="cluttered map names (default: all bundled)")
    parser.add_argument("--no-ompl", action="store_true", help="leave out ompl:RRTConnect")
    parser.add_argument("--recall", action="store_true")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    report: dict[str, Any] = {"load_before": os.getloadavg(), "seeds": args.seeds}
    kinds = ["prm", "rrt-connect"] + ([] if args.no_ompl else ["ompl:RRTConnect"])
    if "cluttered" in args.parts:
        report["cluttered"] = {}
        maps = cluttered_maps() if args.maps is None else [PROBLEMS / f"{m}.json" for m in args.maps]
        for path in maps:
            log.info("%s (%d seeds)", path.name, args.seeds)
            report["cluttered"][path.stem] = compare(load_problem(path), kinds, args.seeds)
    if "room" in args.parts:
        log.info("room_motion.json (%d seeds)", args.seeds)
        report["room"] = compare(load_problem(PROBLEMS / "room_motion.json"), ["prm", "rrt-connect"], args.seeds)
    if "multi" in args.parts:
        log.info("multi-query (%d random valid pairs per roadmap)", args.pairs)
        report["multi"] = multi_query(load_problem(cluttered_maps()[0]), args.pairs)
    if args.recall:
        report["recall"] = recall(load_problem(PROBLEMS / "cluttered_motion.json"))
    report["load_after"] = os.getloadavg()
    log.info("load average before %s, after %s", report["load_before"], report["load_after"])
    report["acceptance"] = acceptance(report)
    for line in report["acceptance"]:
        log.info("%s", line)
    if args.json:
        write_json_atomic(args.json, report)


if __name__ == "__main__":
    main()
