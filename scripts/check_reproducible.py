"""Does the seed alone decide the result? Default ``planner plan`` twice per seed, under a CPU hog.

Usage::

    python scripts/check_reproducible.py [--seeds 5] [--hogs 2] [PROBLEM ...]

Every problem x seed runs ``python -m planner plan PROBLEM --seed S -o OUT`` twice in fresh
interpreters with different ``PYTHONHASHSEED`` values while ``--hogs`` busy processes compete for
the CPU, and the two path files are compared without their wall-clock fields. Exit status 1 when
any pair differs (a run whose path file says ``budget_hit`` is reported as such: a time cap
decided it).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from planner.files.path_file import without_timing

REPO = Path(__file__).resolve().parents[1]
#: Hang guard for one run (seconds).
HANG_GUARD_S = 600.0


def plan_once(problem: str, seed: int, out: Path, hash_seed: int) -> dict[str, Any]:
    """One default ``planner plan`` in a fresh interpreter; its path file without timing fields."""
    env = {**os.environ, "PYTHONHASHSEED": str(hash_seed)}
    subprocess.run([sys.executable, "-m", "planner", "plan", problem, "--seed", str(seed), "-o", str(out)],
                   cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=HANG_GUARD_S)
    return without_timing(json.loads(out.read_text()))


def _hog() -> None:  # pragma: no cover - a busy loop in a child process
    while True:
        pass


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("problems", nargs="*", default=sorted(str(p) for p in (REPO / "problems").glob("*.json")))
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--hogs", type=int, default=2, help="busy processes competing for the CPU")
    args = parser.parse_args()
    hogs = [mp.Process(target=_hog, daemon=True) for _ in range(args.hogs)]
    for h in hogs:
        h.start()
    differ = 0
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for problem in args.problems:
                same = 0
                for seed in range(args.seeds):
                    a = plan_once(problem, seed, Path(tmp) / "a.json", hash_seed=seed + 1)
                    b = plan_once(problem, seed, Path(tmp) / "b.json", hash_seed=seed + 1001)
                    if a == b:
                        same += 1
                    else:
                        differ += 1
                        hit = a.get("budget_hit") or b.get("budget_hit")
                        print(f"  {Path(problem).stem} seed {seed}: differ" + (f" (budget_hit: {hit})" if hit else ""))
                print(f"{Path(problem).stem:22s} identical {same}/{args.seeds}")
    finally:
        for h in hogs:
            h.terminate()
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
