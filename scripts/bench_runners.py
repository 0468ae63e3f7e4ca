"""Overhead of the Dask runner against the local process pool (issue 13).

The same grid of short runs (``--runs`` in all: RRT-Connect on the room with an iteration
budget, many seeds) runs alternately on a local pool of ``--workers`` processes and on a Dask
``LocalCluster`` of as many single-threaded workers, ``--repeats`` times each. Wall times
include starting and stopping the pool or cluster. The records are checked to be the same
(apart from timing and place fields). Prints the median wall time of each and Dask's overhead,
``(dask - pool) / dask``, with the load average.

Usage: ``python scripts/bench_runners.py [--runs 200] [--workers 2] [--repeats 3]``
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

from planner.app import experiments as ex
from planner.app import records as rec
from planner.app.runners import DaskRunner, PoolRunner

REPO = Path(__file__).resolve().parents[1]
#: Iteration budget of each run: short runs, so that per-run overhead shows.
ITERATIONS = 300


def timed(make_runner, specs: list[ex.RunSpec]) -> tuple[float, list[dict]]:
    """Wall time of starting the runner, running every spec and closing it."""
    t0 = time.perf_counter()
    with make_runner() as runner:
        records = ex.run_experiments(specs, runner=runner)
    return time.perf_counter() - t0, records


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=200)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    specs = ex.make_specs([REPO / "problems" / "room_motion.json"], [ex.Setting("rrt-connect")],
                          range(args.runs), {"max_iterations": ITERATIONS, "max_time_s": 60.0})
    load0 = os.getloadavg()[0]
    pool_t, dask_t = [], []
    reference = None
    for _ in range(args.repeats):
        for name, make, times in (("pool", lambda: PoolRunner(args.workers), pool_t),
                                  ("dask", lambda: DaskRunner(f"local:{args.workers}"), dask_t)):
            wall, records = timed(make, specs)
            times.append(wall)
            same = [rec.comparable(r) for r in records]
            reference = reference or same
            print(f"{name}: {wall:.2f} s, same records: {same == reference}", file=sys.stderr)
    pool, dask = statistics.median(pool_t), statistics.median(dask_t)
    print(f"{args.runs} runs, {args.workers} workers, {args.repeats} repeats; load average "
          f"{load0:.1f} -> {os.getloadavg()[0]:.1f} ({os.cpu_count()} cores)")
    print(f"median wall: pool {pool:.2f} s, dask {dask:.2f} s; dask overhead {(dask - pool) / dask:+.1%}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
