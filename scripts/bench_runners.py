"""Overhead of the Dask runner against the local process pool (issue 13).

The same grid of short runs (``--runs`` in all: RRT-Connect on ``problems/cluttered_motion.json``,
seeds 0..N-1, iteration-bounded so that records do not depend on the runner; about 0.2 s of CPU
a run) runs on a local pool of ``--workers`` processes and on a Dask ``local:N`` cluster of as
many single-threaded workers. Each measurement is a fresh Python process (as a command would
be: no forkserver, imports or cluster left from an earlier measurement) that

(a) starts the runner, runs the grid and closes the runner: the whole command, cluster start
    and close included (the pool starts its processes with its first runs);
(b) before closing, runs the same grid again on the runner that is up: a user running many
    grids on a standing cluster.

Both are timed on the wall clock and in CPU seconds of the process tree (the measuring process
with its scheduler, the workers, the forkserver: ``psutil``); CPU time is what a loaded machine
does not distort much. Pool and Dask alternate, ``--repeats`` times each (the order swaps
every repeat); the load average is recorded with every measurement. The records of every
grid are checked to be the same (apart from timing and place fields). Prints every
measurement, then the medians and Dask's overhead, ``(dask - pool) / dask``, of (a) and (b).

Usage: ``python scripts/bench_runners.py [--runs 200] [--workers 2] [--repeats 3]``
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
PROBLEM = REPO / "problems" / "cluttered_motion.json"
#: Iteration cap of each run (a count budget: the seed alone decides the record); the time
#: cap is a safety net that never binds.
BUDGET = {"max_iterations": 20000, "max_time_s": 60.0}
RUNNERS = ("pool", "dask")


def tree_cpu() -> float:
    """CPU seconds (user + system) of this process and all its live descendants."""
    import psutil

    me = psutil.Process()
    total = 0.0
    for proc in [me, *me.children(recursive=True)]:
        try:
            t = proc.cpu_times()
        except psutil.NoSuchProcess:
            continue
        total += t.user + t.system
    return total


def digest(records: Sequence[dict[str, Any]]) -> str:
    """SHA-256 of the records without their timing and place fields."""
    from planner.app import records as rec

    text = json.dumps([rec.comparable(r) for r in records], sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def measure(kind: str, runs: int, workers: int) -> dict[str, Any]:
    """One measurement (in a fresh process): (a) start, grid, close; (b) the grid on the runner up."""
    load = os.getloadavg()[0]
    cpu0, t0 = tree_cpu(), time.perf_counter()
    from planner.app import experiments as ex
    from planner.app.runners import DaskRunner, PoolRunner

    specs = ex.make_specs([PROBLEM], [ex.Setting("rrt-connect")], range(runs), BUDGET)
    runner = PoolRunner(workers) if kind == "pool" else DaskRunner(f"local:{workers}")
    runner.__enter__()
    t_up = time.perf_counter()
    cold = ex.run_experiments(specs, runner=runner)
    t_cold, cpu_cold, main_cold = time.perf_counter(), tree_cpu(), time.process_time()
    warm = ex.run_experiments(specs, runner=runner)
    t_warm, cpu_warm, main_warm = time.perf_counter(), tree_cpu(), time.process_time()
    cpu_self = time.process_time()
    runner.close()
    close_s = time.perf_counter() - t_warm
    close_cpu = time.process_time() - cpu_self  # the children are gone: this process's share only
    return {"runner": kind, "load": load, "start_s": t_up - t0,
            "whole_s": t_cold - t0 + close_s, "whole_cpu_s": cpu_cold - cpu0 + close_cpu,
            "warm_s": t_warm - t_cold, "warm_cpu_s": cpu_warm - cpu_cold, "close_s": close_s,
            "warm_main_cpu_s": main_warm - main_cold, "warm_run_cpu_s": sum(r["cpu_s"] for r in warm),
            "errors": sum(r["status"] == "error" for r in cold + warm),
            "cold_digest": digest(cold), "warm_digest": digest(warm)}


def child(kind: str, runs: int, workers: int) -> dict[str, Any]:
    """Run :func:`measure` in a fresh interpreter; its JSON result."""
    cmd = [sys.executable, __file__, "--measure", kind, "--runs", str(runs), "--workers", str(workers)]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True, cwd=REPO)
    return json.loads(out.stdout.strip().splitlines()[-1])


def overhead(dask: float, pool: float) -> str:
    return f"{(dask - pool) / dask:+.1%}"


def report(results: list[dict[str, Any]], args: argparse.Namespace) -> bool:
    """Print the medians and overheads; whether every grid gave the same records."""
    digests = {r[k] for r in results for k in ("cold_digest", "warm_digest")}
    med = {kind: {k: statistics.median(r[k] for r in results if r["runner"] == kind)
                  for k in ("whole_s", "whole_cpu_s", "warm_s", "warm_cpu_s", "start_s", "close_s", "load")}
           for kind in RUNNERS}
    p, d = med["pool"], med["dask"]
    loads = [r["load"] for r in results]
    print(f"{args.runs} runs (rrt-connect, {PROBLEM.name}), {args.workers} workers, {args.repeats} repeats "
          f"alternated; load average {min(loads):.1f}..{max(loads):.1f} ({os.cpu_count()} cores); "
          f"same records in every grid: {len(digests) == 1}; errors: {sum(r['errors'] for r in results)}")
    print(f"(a) whole command  wall: pool {p['whole_s']:.2f} s, dask {d['whole_s']:.2f} s "
          f"(start {d['start_s']:.2f} s, close {d['close_s']:.2f} s): overhead {overhead(d['whole_s'], p['whole_s'])}"
          f"; cpu: pool {p['whole_cpu_s']:.1f} s, dask {d['whole_cpu_s']:.1f} s: "
          f"{overhead(d['whole_cpu_s'], p['whole_cpu_s'])}")
    print(f"(b) grid, runner up wall: pool {p['warm_s']:.2f} s, dask {d['warm_s']:.2f} s: "
          f"overhead {overhead(d['warm_s'], p['warm_s'])}; cpu: pool {p['warm_cpu_s']:.1f} s, "
          f"dask {d['warm_cpu_s']:.1f} s: {overhead(d['warm_cpu_s'], p['warm_cpu_s'])}")
    return len(digests) == 1


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=200)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--measure", choices=RUNNERS, help=argparse.SUPPRESS)  # one measurement (internal)
    args = parser.parse_args(argv)
    if args.measure is not None:
        print(json.dumps(measure(args.measure, args.runs, args.workers)))
        return 0
    results = []
    for repeat in range(args.repeats):
        for kind in RUNNERS if repeat % 2 == 0 else RUNNERS[::-1]:
            r = child(kind, args.runs, args.workers)
            results.append(r)
            print(f"{kind}: load {r['load']:.1f}; (a) {r['whole_s']:.2f} s wall, {r['whole_cpu_s']:.1f} s cpu "
                  f"(start {r['start_s']:.2f} s, close {r['close_s']:.2f} s); (b) {r['warm_s']:.2f} s wall, "
                  f"{r['warm_cpu_s']:.1f} s cpu ({r['warm_main_cpu_s']:.1f} s in this process, "
                  f"{r['warm_run_cpu_s']:.1f} s in the runs)", file=sys.stderr, flush=True)
    return 0 if report(results, args) else 1


if __name__ == "__main__":
    sys.exit(main())
