"""Benchmark of the viewpoint IK (issues 4 and 12): variants on the same (point, start) pairs.

For every problem, every inspection point (or ``--max-points`` of them, evenly spaced) and
``--starts`` random valid starting configurations (``q_ref`` of the solve), every variant solves
the same (point, start) pairs; variants take turns per pair so machine load hits them alike.
Success is re-checked here with the exact checker (:meth:`ArmValidity.is_valid` and
:meth:`Visibility.seen`), not taken from the solver.

Variants (``--variants``):

``new``          the default solver: SQP (CasADi sqpmethod, L-BFGS, DAQP), fallback to the best
                 verified start
``old``          the issue-4 settings in today's search: IPOPT, 100 iterations per start, no
                 fallback (but the per-target cache and the reference shortcut)
``issue4``       the solver of another git revision (``--old-from REV``), its default options
``ipopt``        IPOPT with the new search (fallback, reference shortcut)
``sqp-8``        the SQP with at most 8 iterations per start
``sqp-12``       the SQP with at most 12 iterations per start
``sqp-15``       the SQP with at most 15 iterations per start
``sqp-50``       the SQP with at most 50 iterations per start
``no-fallback``  the SQP without the fallback to a verified start
``no-rescue``    the SQP without IPOPT's rescue of a failed start
``rescue-3``     IPOPT rescues up to 3 failed starts per solve instead of 1
``sqp-tight``    the SQP with a dual tolerance of 1e-3 instead of 1e-2
``sqp-30``       the SQP with at most 30 iterations per start
``ours-1``       the default formulation, one start only
``gradient``     the seed's baseline: one gradient descent on J from the start, accept J < 1
``gradient-10``  the baseline with up to 9 random restarts
``objective``    J as the objective instead of a constraint
``monotone``     IPOPT's monotone barrier update instead of the adaptive one
``mx-expand``    NLP built with MX and expanded to SX (``expand=True``)
``mx``           NLP built with MX, not expanded
``jit``          NLP functions compiled by CasADi's JIT (gcc, -O2)

Run from the repository root::

    python scripts/bench_viewpoint.py                       # room, course map_ip, iris_like: new vs old
    python scripts/bench_viewpoint.py --starts 5 --variants new gradient
    python scripts/bench_viewpoint.py --variants new issue4 --old-from bc4a4eb   # against the code before

Times are per solve, wall-clock and CPU (``time.process_time``); on a shared machine the CPU
time is the fairer figure. ``seeable`` is the success rate over the points some variant saw
from some start (points no run can see, e.g. the base itself, do not count there). ``moved`` is
the median joint-space distance (radians) from the start ``q_ref`` to the answer. The last
column is the ratio of the wall median to the first variant's. ``--json FILE`` also writes every
solve as JSON.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")  # IPOPT's OpenMP threads only contend here

import numpy as np

from planner.core.metrics import Metric, distance
from planner.core.problem import Problem
from planner.core.visibility import Visibility
from planner.files.atomic import json_ready, write_json_atomic
from planner.files.problem_file import load_problem
from planner.inspection.viewpoint import (
    NlpMethod,
    Symbolics,
    ViewpointMode,
    ViewpointOptions,
    ViewpointSolver,
)

ROOT = Path(__file__).resolve().parents[1]
COURSE = ROOT.parent / "shared" / "course-maps"
DEFAULT_PROBLEMS = (ROOT / "problems" / "room_inspection.json", COURSE / "map_ip.json",
                    ROOT / "problems" / "iris_like.json")
#: The variant that runs another revision's solver (``--old-from``) with its default options.
ISSUE4 = "issue4"
#: The issue-4 defaults: IPOPT, 100 iterations per start, no fallback to a verified start.
OLD = ViewpointOptions(method=NlpMethod.IPOPT, max_iter=100, fallback=False)

VARIANTS: dict[str, ViewpointOptions] = {
    "new": ViewpointOptions(),
    "old": OLD,
    "ipopt": ViewpointOptions(method=NlpMethod.IPOPT, max_iter=100),
    "sqp-8": ViewpointOptions(max_iter=8),
    "sqp-12": ViewpointOptions(max_iter=12),
    "sqp-15": ViewpointOptions(max_iter=15),
    "sqp-50": ViewpointOptions(max_iter=50),
    "no-fallback": ViewpointOptions(fallback=False),
    "no-rescue": ViewpointOptions(rescues=0),
    "rescue-3": ViewpointOptions(rescues=3),
    "sqp-tight": ViewpointOptions(dual_tol=1e-3),
    "sqp-30": ViewpointOptions(max_iter=30),
    "ours-1": ViewpointOptions(max_starts=1),
    "gradient": ViewpointOptions(mode=ViewpointMode.GRADIENT, max_starts=1),
    "gradient-10": ViewpointOptions(mode=ViewpointMode.GRADIENT),
    "objective": ViewpointOptions(mode=ViewpointMode.OBJECTIVE),
    "monotone": ViewpointOptions(method=NlpMethod.IPOPT, max_iter=100, mu_strategy="monotone"),
    "mx-expand": ViewpointOptions(symbolics=Symbolics.MX_EXPAND),
    "mx": ViewpointOptions(symbolics=Symbolics.MX),
    "jit": ViewpointOptions(jit=True),
}


def random_starts(problem: Problem, count: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` uniformly random valid configurations of the problem's arm."""
    out: list[np.ndarray] = []
    while sum(len(o) for o in out) < count:
        q = rng.uniform(-np.pi, np.pi, size=(1024, problem.arm.n_joints))
        out.append(q[problem.validity.is_valid(q)])
    return np.concatenate(out)[:count]


def load_old_solver(revision: str) -> type:
    """The ``ViewpointSolver`` class of ``planner/inspection/viewpoint.py`` at a git revision
    (imported from a temporary copy), for the ``issue4`` variant."""
    source = subprocess.run(["git", "show", f"{revision}:planner/inspection/viewpoint.py"], cwd=ROOT,
                            check=True, capture_output=True, text=True).stdout
    path = Path(tempfile.mkdtemp()) / "viewpoint_old.py"
    path.write_text(source)
    spec = importlib.util.spec_from_file_location("viewpoint_old", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module.ViewpointSolver


def make_solver(problem: Problem, name: str, old_solver: type | None) -> Any:
    """The solver of variant ``name`` (``issue4``: the old revision's class, default options)."""
    if name == ISSUE4:
        if old_solver is None:
            raise SystemExit("the issue4 variant needs --old-from REVISION")
        return old_solver(problem.arm, problem.world)
    return ViewpointSolver(problem.arm, problem.world, VARIANTS[name])


def bench_problem(path: Path, variants: list[str], n_starts: int, seed: int,
                  max_points: int | None, old_solver: type | None = None) -> list[dict[str, Any]]:
    """Every variant on every (point, start) pair of one problem; one record per solve."""
    problem = load_problem(path)
    points = problem.inspection.points
    chosen = np.arange(len(points))
    if max_points is not None and len(points) > max_points:
        chosen = np.unique(np.linspace(0, len(points) - 1, max_points).round().astype(int))
    starts = random_starts(problem, n_starts, np.random.default_rng(seed))
    solvers: dict[str, Any] = {}
    for name in variants:
        solvers[name] = make_solver(problem, name, old_solver)
        print(f"  built {name:12s} in {solvers[name].build_time_s:6.2f} s "
              f"({solvers[name].n_variables} variables, {solvers[name].n_constraints} constraints)")
    records = []
    turn = 0
    for i in chosen.tolist():
        target = points[i]
        check = Visibility(problem.arm, problem.world, target[None])
        for k, q_ref in enumerate(starts):
            turn += 1
            order = variants[turn % len(variants):] + variants[: turn % len(variants)]
            for name in order:
                rng = np.random.default_rng([seed, i, k])
                c0, t0 = time.process_time(), time.perf_counter()
                r = solvers[name].solve(target, q_ref=q_ref, rng=rng)
                wall, cpu = time.perf_counter() - t0, time.process_time() - c0
                ok = (r.config is not None and bool(problem.validity.is_valid(r.config))
                      and bool(check.seen(r.config)[0]))
                moved = float(distance(problem.arm, q_ref, r.config, Metric.CSPACE)) if ok else None
                records.append({"problem": problem.name, "variant": name, "point": i, "start": k,
                                "success": ok, "claimed": r.success, "wall_s": wall, "cpu_s": cpu,
                                "moved_rad": moved, "origin": getattr(r, "origin", "nlp") if r.success else None,
                                "iterations": r.iterations, "starts_used": r.starts_used,
                                "build_s": solvers[name].build_time_s})
    return records


def summarise(records: list[dict[str, Any]], variants: list[str]) -> None:
    """Print one row per variant."""
    head = (f"{'variant':12s} {'success':>8s} {'seeable':>8s} {'1st start':>9s} {'starts':>6s} "
            f"{'wall med':>8s} {'wall p90':>8s} {'cpu med':>7s} {'cpu p90':>7s} {'its med':>7s} "
            f"{'moved':>6s} {'fallback':>8s} {'build s':>7s} {'wall/' + variants[0]:>9s}")
    print(head)
    seeable = {r["point"] for r in records if r["success"]}
    base_wall = None
    for name in variants:
        rows = [r for r in records if r["variant"] == name]
        if not rows:
            continue
        ok = np.array([r["success"] for r in rows])
        ok_seeable = np.array([r["success"] for r in rows if r["point"] in seeable])
        first = np.array([r["success"] and r["starts_used"] == 1 for r in rows])
        wall = 1e3 * np.array([r["wall_s"] for r in rows])
        cpu = 1e3 * np.array([r["cpu_s"] for r in rows])
        its = np.array([r["iterations"] for r in rows])
        mismatch = sum(r["success"] != r["claimed"] for r in rows)
        moved = [r["moved_rad"] for r in rows if r["moved_rad"] is not None]
        fallback = np.mean([r["origin"] == "start" for r in rows])
        base_wall = np.median(wall) if base_wall is None else base_wall
        print(f"{name:12s} {100 * ok.mean():7.2f}% {100 * ok_seeable.mean():7.2f}% {100 * first.mean():8.1f}% "
              f"{np.mean([r['starts_used'] for r in rows]):6.2f} {np.median(wall):8.2f} "
              f"{np.percentile(wall, 90):8.2f} {np.median(cpu):7.2f} {np.percentile(cpu, 90):7.2f} "
              f"{np.median(its):7.0f} {np.median(moved) if moved else math.nan:6.2f} {100 * fallback:7.1f}% "
              f"{rows[0]['build_s']:7.2f} {np.median(wall) / base_wall:9.2f}"
              + (f"  ({mismatch} claims differ from the re-check!)" if mismatch else ""))
        failed = sorted({r["point"] for r in rows if not r["success"]})
        if failed and name in ("new", "old", ISSUE4):
            print(f"{'':12s} failed points: {failed}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--problems", nargs="+", type=Path, default=list(DEFAULT_PROBLEMS),
                        help="problem files with inspection points (default: room, course map_ip, iris_like)")
    parser.add_argument("--starts", type=int, default=20, help="random valid starts per point (default 20)")
    parser.add_argument("--max-points", type=int, default=100,
                        help="at most this many points per problem, evenly spaced (default 100; 0: all)")
    parser.add_argument("--old-from", metavar="REVISION",
                        help="git revision whose viewpoint.py the issue4 variant runs (e.g. bc4a4eb)")
    parser.add_argument("--variants", nargs="+", choices=[*VARIANTS, ISSUE4], default=["new", "old"],
                        help="variants to run, the first is the ratio's baseline (default: new old)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the starts (default 0)")
    parser.add_argument("--json", type=Path, help="also write every solve as JSON here")
    args = parser.parse_args()
    if args.starts < 1 or args.max_points < 0:
        parser.error("--starts must be >= 1 and --max-points >= 0")
    old_solver = load_old_solver(args.old_from) if args.old_from else None
    all_records = []
    print("load average (1, 5, 15 min): " + " ".join(f"{v:.2f}" for v in os.getloadavg()))
    for path in args.problems:
        if not path.is_file():
            print(f"skipping {path}: not found")
            continue
        print(f"{path.name}: {args.starts} starts per point, OMP_NUM_THREADS={os.environ['OMP_NUM_THREADS']}")
        records = bench_problem(path, args.variants, args.starts, args.seed, args.max_points or None,
                                old_solver)
        summarise(records, args.variants)
        all_records += records
    print("load average (1, 5, 15 min): " + " ".join(f"{v:.2f}" for v in os.getloadavg()))
    if args.json is not None:
        write_json_atomic(args.json, json_ready({"records": all_records, "seed": args.seed,
                                                  "starts": args.starts}))


if __name__ == "__main__":
    main()
