"""Small timing helpers shared by the ``bench_*.py`` scripts (run them from the repository)."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any


def median_time(fn: Callable[[], object], repeats: int) -> float:
    """Median wall time of ``fn()`` over ``repeats`` runs after one warm-up (seconds)."""
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def run_preset(name: str, specs: list, args: Any, baseline: str,
               coverage_at: tuple[float, ...] = ()) -> int:
    """Run a benchmark preset's specs on the experiment harness and print its summary.

    ``args`` needs ``scheduler``, ``workers``, ``out``, ``seeds`` and ``time_limit``. Returns the
    exit status: 1 when a run errored or the planner's claim disagreed with the checker.
    """
    import os

    from planner.app import experiments as ex
    from planner.app.progress import ProgressBar
    from planner.app.records import is_error
    from planner.app.runners import make_runner

    load0, t0 = os.getloadavg()[0], time.perf_counter()
    with make_runner(args.scheduler, min(args.workers, len(specs))) as runner, ProgressBar(name) as bar:
        where = runner.description
        records = ex.run_experiments(specs, runner=runner, out_dir=args.out, progress=bar)
    if args.out is not None:
        ex.write_outputs(args.out, records, plots=False, write_runs=False, baseline=baseline)
    print(f"{args.seeds} seeds, time limit {args.time_limit:g} s, on {where}, "
          f"{time.perf_counter() - t0:.0f} s in all; load average {load0:.1f} at the start, "
          f"{os.getloadavg()[0]:.1f} at the end ({os.cpu_count()} cores)")
    print(ex.summary_table(ex.summarise(records, coverage_at=coverage_at), baseline=baseline), end="")
    return 1 if any(is_error(r) or not r["agrees"] for r in records) else 0
