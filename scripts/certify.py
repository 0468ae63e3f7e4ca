"""Certification campaign: plan many paths with every planner, re-check each in reference mode.

Every planner of the registry runs on every bundled problem it applies to (motion planners on
problems with a goal, inspection planners on problems with points; the OMPL backend included),
seed after seed, with iteration budgets (time limits are only caps), in worker processes. Each
path (after the chosen post-processing) is re-checked with ``check_path(..., reference=True)``:
the plain shapely predicates, motions sampled 4x finer than the motion checker and certified
step by step, and the analytic fold test — code shared with neither the planners nor the fast
checker. The campaign reports invalid / total (it must be 0), the smallest clearance seen, and
how often the reference and the fast checker disagree on validity, goal or coverage.

Usage::

    python scripts/certify.py [--runs 1100] [--workers 2] [--post none|shortcut|nlp|all]
        [--inspection-seeds 10] [--first-seed 0] [--problems problems/*.json] [--out runs.jsonl]

Exit status 0 when no path is invalid and no run raised, 1 otherwise.
"""

from __future__ import annotations

import argparse
import functools
import json
import logging
import math
import os
import sys
import time
from collections.abc import Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DEFAULT_PROBLEMS = tuple(sorted((REPO / "problems").glob("*.json")))

#: Iteration budgets per planner family (the seed alone decides the result); the time limit is a cap.
BUDGETS: dict[str, dict[str, Any]] = {
    "rrt-connect": {"max_iterations": 20_000},
    "rrt": {"max_iterations": 20_000},
    "ompl": {"max_iterations": 10_000},
    "ompl:RRTstar": {"max_iterations": 2_000},  # asymptotically optimal: it uses its whole budget
    "rrt-inspect": {"max_iterations": 2_000},
    "viewpoint-tour": {"max_iterations": 1},
}
#: Iteration budget of a planner missing from :data:`BUDGETS` (a new row of the registry).
DEFAULT_ITERATIONS = 10_000
#: Cap on any one planner run (seconds).
TIME_CAP_S = 10.0
#: Seeds per inspection (problem, planner) pair by default: inspection runs cost about ten motion
#: runs, so the motion pairs get the remaining runs.
INSPECTION_SEEDS = 10

log = logging.getLogger("certify")


@dataclass(frozen=True)
class Job:
    """One planner run: problem file, planner kind, seed, post-processing method."""

    problem: str
    kind: str
    seed: int
    post: str | None


@dataclass(frozen=True)
class Record:
    """The outcome of one :class:`Job` and its reference re-check."""

    problem: str
    kind: str
    seed: int
    has_path: bool
    fast_valid: bool | None = None
    ref_valid: bool | None = None
    ref_problems: tuple[str, ...] = ()
    min_clearance: float | None = None
    goal_agrees: bool | None = None
    seen_agrees: bool | None = None
    n_waypoints: int = 0
    plan_s: float = 0.0
    check_s: float = 0.0
    error: str | None = None


def applicable(problem_paths: Sequence[Path]) -> list[tuple[str, str]]:
    """Every (problem file, planner kind) pair where the planner applies to the problem."""
    from planner.app.registry import REGISTRY
    from planner.files.problem_file import load_problem

    pairs = []
    for path in problem_paths:
        problem = load_problem(path)
        for name, entry in REGISTRY.items():
            if (problem.n_points > 0) if entry.inspection else (problem.goal is not None):
                pairs.append((str(path), name))
    return pairs


def make_jobs(pairs: Sequence[tuple[str, str]], n_runs: int, post: str | None,
              inspection_seeds: int = INSPECTION_SEEDS, first_seed: int = 0) -> list[Job]:
    """At least ``n_runs`` jobs: seeds ``first_seed``, ``first_seed + 1``, ... for every pair,
    ``inspection_seeds`` for each inspection pair and the rest spread evenly over the motion
    pairs."""
    from planner.app.registry import REGISTRY

    inspection = [pair for pair in pairs if REGISTRY[pair[1]].inspection]
    motion = [pair for pair in pairs if not REGISTRY[pair[1]].inspection]
    if not motion:
        inspection_seeds = max(inspection_seeds, math.ceil(n_runs / max(len(inspection), 1)))
    rest = max(n_runs - inspection_seeds * len(inspection), 0)
    motion_seeds = math.ceil(rest / len(motion)) if motion else 0
    jobs = [Job(p, k, first_seed + s, post) for s in range(motion_seeds) for p, k in motion]
    return jobs + [Job(p, k, first_seed + s, post) for s in range(inspection_seeds) for p, k in inspection]


def options_for(kind: str) -> dict[str, Any]:
    """The iteration budget (and time cap) of planner ``kind`` (a planner without an entry in
    :data:`BUDGETS` gets :data:`DEFAULT_ITERATIONS`)."""
    from planner.app.registry import option_names

    family = kind if kind in BUDGETS else "ompl" if kind.startswith("ompl:") else kind
    names = option_names(kind)
    budget = BUDGETS.get(family, {"max_iterations": DEFAULT_ITERATIONS})
    out = {k: v for k, v in budget.items() if k in names}
    if "max_time_s" in names:
        out["max_time_s"] = TIME_CAP_S
    return out


@functools.cache
def _problem(path: str) -> Any:
    from planner.files.problem_file import load_problem

    return load_problem(path)


def run_job(job: Job) -> Record:
    """Plan (in a worker process) and re-check the path in reference mode; an exception is
    recorded (and counted), not raised."""
    try:
        return _run_job(job)
    except Exception as exc:  # a crashing planner is a finding of the campaign, not its end
        log.exception("%s %s seed %d failed", job.problem, job.kind, job.seed)
        return Record(Path(job.problem).stem, job.kind, job.seed, has_path=False,
                      error=f"{type(exc).__name__}: {exc}")


def _run_job(job: Job) -> Record:
    from planner.app.pipeline import plan
    from planner.core.pathcheck import check_path

    problem = _problem(job.problem)
    t0 = time.perf_counter()
    out = plan(problem, job.kind, options_for(job.kind), seed=job.seed, post=job.post)
    t1 = time.perf_counter()
    path = np.asarray(out.result.path, dtype=float)
    name = Path(job.problem).stem
    if len(path) == 0:
        return Record(name, job.kind, job.seed, has_path=False, plan_s=t1 - t0)
    ref = check_path(problem, path, reference=True)
    fast = out.check
    return Record(
        name, job.kind, job.seed, has_path=True, fast_valid=fast.valid, ref_valid=ref.valid,
        ref_problems=tuple(ref.problems), min_clearance=ref.min_clearance,
        goal_agrees=ref.goal_reached == fast.goal_reached, seen_agrees=ref.seen == fast.seen,
        n_waypoints=len(path), plan_s=t1 - t0, check_s=time.perf_counter() - t1,
    )


def run_all(jobs: Sequence[Job], workers: int) -> Iterable[Record]:
    """The records of ``jobs``, in order, from ``workers`` processes.

    A worker that dies (a native crash in a planner library) breaks the pool: the first job
    without a result is then rerun alone in a fresh process, recorded as crashed if it kills
    that one too, and the pool restarts with the jobs after it.
    """
    rest = list(jobs)
    while rest:
        done = 0
        with ProcessPoolExecutor(max_workers=max(workers, 1)) as pool:
            futures = [pool.submit(run_job, job) for job in rest]
            try:
                for fut in futures:
                    record = fut.result()
                    done += 1
                    yield record
            except BrokenProcessPool:
                pass
        if done == len(rest):
            return
        yield _isolated(rest[done])
        rest = rest[done + 1:]


def _isolated(job: Job) -> Record:
    """Run ``job`` alone in a fresh worker process; a crash of that process is recorded."""
    with ProcessPoolExecutor(max_workers=1) as pool:
        try:
            return pool.submit(run_job, job).result()
        except BrokenProcessPool:
            log.error("%s %s seed %d: the worker process crashed", job.problem, job.kind, job.seed)
            return Record(Path(job.problem).stem, job.kind, job.seed, has_path=False,
                          error="the worker process crashed (native fault)")


def summarise(records: Sequence[Record]) -> dict[str, Any]:
    """Totals: paths, invalid (reference), fast/reference disagreements, smallest clearance."""
    checked = [r for r in records if r.has_path]
    invalid = [r for r in checked if not r.ref_valid]
    clearances = [r.min_clearance for r in checked if r.min_clearance is not None]
    tightest = min(checked, key=lambda r: r.min_clearance if r.min_clearance is not None else math.inf,
                   default=None)
    return {
        "runs": len(records),
        "paths": len(checked),
        "no_path": sum(1 for r in records if not r.has_path and r.error is None),
        "errors": [f"{r.problem} {r.kind} seed {r.seed}: {r.error}" for r in records if r.error is not None],
        "invalid": len(invalid),
        "fast_invalid": sum(1 for r in checked if not r.fast_valid),
        "validity_disagreements": sum(1 for r in checked if r.fast_valid != r.ref_valid),
        "goal_disagreements": sum(1 for r in checked if r.goal_agrees is False),
        "seen_disagreements": sum(1 for r in checked if r.seen_agrees is False),
        "min_clearance": min(clearances) if clearances else None,
        "tightest": None if tightest is None else f"{tightest.problem} {tightest.kind} seed {tightest.seed}",
        "planners": sorted({r.kind for r in records}),
        "problems": sorted({r.problem for r in records}),
        "invalid_runs": [f"{r.problem} {r.kind} seed {r.seed}: {r.ref_problems[0]}" for r in invalid],
        "median_check_s": float(np.median([r.check_s for r in checked])) if checked else None,
    }


def campaign(problems: Sequence[Path], n_runs: int, workers: int, post: str | None,
             out: Path | None = None, inspection_seeds: int = INSPECTION_SEEDS,
             first_seed: int = 0) -> dict[str, Any]:
    """Run the campaign and return :func:`summarise`'s totals (plus the wall time)."""
    jobs = make_jobs(applicable(problems), n_runs, post, inspection_seeds, first_seed)
    t0 = time.perf_counter()
    records = []
    sink = out.open("w") if out is not None else None
    try:
        for i, rec in enumerate(run_all(jobs, workers), start=1):
            records.append(rec)
            if sink is not None:
                sink.write(json.dumps(asdict(rec)) + "\n")
            if not rec.has_path or rec.ref_valid is False or i % 100 == 0:
                log.info("%d/%d %s %s seed %d: %s", i, len(jobs), rec.problem, rec.kind, rec.seed,
                         rec.error or ("no path" if not rec.has_path else "valid" if rec.ref_valid
                                       else rec.ref_problems[0]))
    finally:
        if sink is not None:
            sink.close()
    return {**summarise(records), "wall_s": time.perf_counter() - t0, "workers": workers, "post": post}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1100, help="number of planner runs (at least)")
    parser.add_argument("--inspection-seeds", type=int, default=INSPECTION_SEEDS,
                        help="seeds per inspection planner and problem")
    parser.add_argument("--first-seed", type=int, default=0, help="seeds start here (to extend a campaign)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--post", choices=["none", "shortcut", "nlp", "all"], default="none",
                        help="post-processing of every path before the re-check")
    parser.add_argument("--problems", nargs="+", type=Path, default=list(DEFAULT_PROBLEMS))
    parser.add_argument("--out", type=Path, default=None, help="write one JSON record per run")
    args = parser.parse_args(argv)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    summary = campaign(args.problems, args.runs, args.workers, None if args.post == "none" else args.post,
                       args.out, args.inspection_seeds, args.first_seed)
    print(json.dumps(summary, indent=2))
    return 0 if summary["invalid"] == 0 and not summary["errors"] else 1


if __name__ == "__main__":
    sys.exit(main())
