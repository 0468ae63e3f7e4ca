"""Is ``--time-limit`` a promise about the whole command? Wall time of ``planner plan``, interpreter start included.

Usage::

    python scripts/bench_time_limit.py [--limits 1 3 10] [--seeds 3] [PROBLEM ...]
    python scripts/bench_time_limit.py --interrupt 2 --limit 60 problems/iris_like.json

For every problem x limit x seed it runs ``python -m planner plan PROBLEM --time-limit S -o OUT`` in a
fresh process, times it from before the process starts to after it ends, and re-checks the path
file with ``planner check``'s code. A run passes when its wall time is at most S + 1 s and its path
file is valid. ``--interrupt T`` instead sends SIGINT T seconds into each run and reports how long
the process took to exit after it and whether the partial path file is valid.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from planner.core.pathcheck import check_path
from planner.files.path_file import read_path
from planner.files.problem_file import load_problem

REPO = Path(__file__).resolve().parents[1]
DEFAULT_PROBLEMS = ("problems/room_inspection.json", "problems/iris_like.json",
                    "problems/cluttered_inspection.json")
#: The promise: the whole command ends within the limit plus this (seconds).
SLACK_S = 1.0
#: Hang guard for one run (seconds).
HANG_GUARD_S = 300.0


def _valid(problem_file: str, out: Path) -> tuple[bool, float | None]:
    problem = load_problem(problem_file)
    if not out.is_file():
        return False, None
    report = check_path(problem, read_path(out, problem.arm.n_joints))
    return report.valid, report.coverage


def _run(problem: str, limit: float, seed: int, out: Path, interrupt: float | None) -> tuple[float, int, float]:
    cmd = [sys.executable, "-m", "planner", "plan", problem, "--time-limit", f"{limit:g}", "--seed", str(seed),
           "-o", str(out)]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    after = 0.0
    if interrupt is not None:
        time.sleep(interrupt)
        proc.send_signal(signal.SIGINT)
        t_sig = time.perf_counter()
        proc.wait(timeout=HANG_GUARD_S)
        after = time.perf_counter() - t_sig
    else:
        proc.wait(timeout=HANG_GUARD_S)
    return time.perf_counter() - t0, proc.returncode, after


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("problems", nargs="*", default=list(DEFAULT_PROBLEMS))
    parser.add_argument("--limits", nargs="+", type=float, default=[1.0, 3.0, 10.0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--interrupt", type=float, metavar="T", help="send SIGINT T seconds into each run")
    parser.add_argument("--limit", type=float, default=60.0, help="the time limit of --interrupt runs")
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f}")
    limits = [args.limit] if args.interrupt is not None else args.limits
    failures = 0
    with tempfile.TemporaryDirectory() as tmp:
        for problem in args.problems:
            for limit in limits:
                walls, covs, afters, ok = [], [], [], 0
                for seed in range(args.seeds):
                    out = Path(tmp) / f"{Path(problem).stem}_{limit:g}_{seed}.json"
                    wall, _code, after = _run(problem, limit, seed, out, args.interrupt)
                    valid, cov = _valid(problem, out)
                    good = valid and (after <= 1.5 if args.interrupt is not None else wall <= limit + SLACK_S)
                    ok += good
                    walls.append(wall)
                    afters.append(after)
                    covs.append(np.nan if cov is None else cov)
                failures += args.seeds - ok
                extra = (f"exit after SIGINT median {np.median(afters):.2f} s max {max(afters):.2f} s"
                         if args.interrupt is not None else f"wall max {max(walls):.2f} s (limit + {SLACK_S:g})")
                print(f"{Path(problem).stem:22s} S={limit:<4g} pass {ok}/{args.seeds}  wall median "
                      f"{np.median(walls):.2f} s  {extra}  coverage median {np.nanmedian(covs):.3f}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
