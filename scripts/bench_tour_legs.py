"""Benchmark the viewpoint tour's leg planners (issue 14 point 3): RRT-Connect legs, the candidate
roadmap, and legs on the motion roadmap (:class:`planner.inspection.prm_legs.PrmLegs`).

Two parts; every path is re-checked with :func:`planner.core.pathcheck.check_path`.

``tours``
    For every problem (default ``problems/cluttered_inspection.json`` and
    ``problems/room_inspection.json``) and seed, the tour with each leg planner, in the same
    process and interleaved seed by seed (the machine's load hits all alike):

    * ``direct``: :attr:`LegMode.DIRECT` (straight-line estimates; direct, via, RRT-Connect);
    * ``roadmap``: :attr:`LegMode.ROADMAP` (the roadmap over the tour's candidates);
    * ``prm``: :class:`PrmLegs` on a roadmap built inside the run (the build is timed);
    * ``prm-file``: :class:`PrmLegs` on a roadmap loaded from an ``.npz`` built once per problem
      (another seed), as ``--roadmap`` would give it (the load is timed);
    * ``prm-line``: :class:`PrmLegs` legs with straight-line cost estimates
      (:attr:`Estimate.LINE`), to measure what the roadmap's estimates bring;
    * ``prm-adopt``: ``prm`` with the tour adopting its best path into the legs
      (:meth:`PrmLegs.add_path`), as it does for the candidate roadmap: the proposed wiring,
      emulated by letting the tour's ``isinstance(legs, RoadmapLegs)`` test accept
      :class:`PrmLegs` for the run (drop the emulation once ``tour.py`` does it).

    Per run: time to full coverage (the first ``extra["progress"]`` entry at coverage 1.0, plus
    the set-up before the tour's clock started), the whole run's wall time, the checker's coverage
    and cost. Per leg planner: runs reaching full coverage, medians, and the medians of the
    per-seed ratios to ``direct`` (a run that never reaches full coverage counts as the time cap:
    ratios against it are then lower bounds of the speed-up). Costs are compared on the seeds
    where both runs reached full coverage.
``costs``
    ``LegPlanner.costs`` from a few sources to a pool of uniform valid candidates: the
    straight-line estimate against the roadmap's true path costs (first call with the
    attachment, then with it cached), and how much the straight line underestimates.

Usage::

    python scripts/bench_tour_legs.py [--parts tours costs] [--problems P.json ...] [--seeds 10]
        [--rounds 40] [--time-cap 20] [--legs direct roadmap prm prm-file]
"""

from __future__ import annotations

import argparse
import logging
import statistics
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from benchlib import median_time

import planner.inspection.tour as tour_module
from planner.core.metrics import distance
from planner.core.pathcheck import check_path
from planner.core.problem import Problem
from planner.files.problem_file import load_problem
from planner.inspection.legs import DirectOrConnect, LegOptions, LegPlanner
from planner.inspection.prm_legs import TOUR_ROADMAP, Estimate, PrmLegOptions, PrmLegs
from planner.inspection.tour import LegMode, TourOptions, plan_viewpoint_tour
from planner.motion.roadmap import Roadmap, load_roadmap
from planner.motion.space import JointSpace

log = logging.getLogger("bench_tour_legs")

REPO = Path(__file__).resolve().parents[1]
DEFAULT_PROBLEMS = (REPO / "problems" / "cluttered_inspection.json", REPO / "problems" / "room_inspection.json")
LEG_PLANNERS = ("direct", "roadmap", "prm", "prm-adopt", "prm-file", "prm-line")
#: Seed of the roadmap file of ``prm-file`` (not one of the runs' seeds).
FILE_SEED = 10_000
#: The ``costs`` part: uniform samples for the candidate pool, sources, repeats.
COST_SAMPLES, COST_SOURCES, COST_REPEATS = 30_000, 5, 5


@dataclass
class Run:
    """One tour run: seconds to full coverage (``inf``: never), wall seconds, checker's figures."""

    full_s: float
    total_s: float
    coverage: float
    cost: float
    valid: bool
    searches: int | None


#: ``make(problem, rng, roadmap_file) -> (legs or None, tour options)``.
Factory = Callable[[Problem, np.random.Generator, Path | None], tuple[LegPlanner | None, TourOptions]]


def factories(base: TourOptions) -> dict[str, Factory]:
    """The leg planners compared, each with the tour options it runs with."""
    return {
        "direct": lambda p, rng, f: (None, replace(base, leg_mode=LegMode.DIRECT)),
        "roadmap": lambda p, rng, f: (None, replace(base, leg_mode=LegMode.ROADMAP)),
        "prm": lambda p, rng, f: (PrmLegs(p, PrmLegOptions(), rng), base),
        "prm-adopt": lambda p, rng, f: (PrmLegs(p, PrmLegOptions(), rng), base),
        "prm-file": lambda p, rng, f: (PrmLegs(p, PrmLegOptions(), rng, roadmap=load_roadmap(f, p)), base),
        "prm-line": lambda p, rng, f: (PrmLegs(p, PrmLegOptions(estimate=Estimate.LINE), rng), base),
    }


@contextmanager
def adopting(on: bool) -> Iterator[None]:
    """While active (``on``), the tour adopts its best path into :class:`PrmLegs` too."""
    if not on:
        yield
        return
    saved = tour_module.RoadmapLegs
    tour_module.RoadmapLegs = (saved, PrmLegs)
    try:
        yield
    finally:
        tour_module.RoadmapLegs = saved


def one_run(problem: Problem, make: Factory, seed: int, roadmap_file: Path | None, adopt: bool = False) -> Run:
    """The tour with one leg planner on one seed."""
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    legs, options = make(problem, rng, roadmap_file)
    t_tour = time.perf_counter()
    with adopting(adopt):
        res = plan_viewpoint_tour(problem, options, rng, legs=legs)
    total = time.perf_counter() - t0
    rep = check_path(problem, res.path)
    full = next((e[0] for e in res.extra["progress"] if e[1] >= 1.0), None)
    full_s = (t_tour - t0) + full if full is not None and rep.valid and rep.coverage == 1.0 else float("inf")
    return Run(full_s, total, float(rep.coverage), float(rep.cost), rep.valid, res.extra.get("rrt_connections"))


def _summary(name: str, runs: list[Run], base: list[Run], cap: float) -> None:
    full = [r.full_s for r in runs]
    reached = sum(np.isfinite(full))
    capped = [min(t, cap) for t in full]
    line = (f"  {name:9s}: full {reached}/{len(runs)}, to full median {statistics.median(full):.2f} s "
            f"(misses as cap {statistics.median(capped):.2f} s), "
            f"run median {statistics.median(r.total_s for r in runs):.2f} s, "
            f"coverage median {statistics.median(r.coverage for r in runs):.3f}, "
            f"cost median {statistics.median(r.cost for r in runs):.1f}, all valid {all(r.valid for r in runs)}")
    if runs is not base:
        pairs = [(r, b) for r, b in zip(runs, base) if np.isfinite(r.full_s) and np.isfinite(b.full_s)]
        capped_speed = [min(b.full_s, cap) / min(r.full_s, cap) for r, b in zip(runs, base)]
        run_speed = [b.total_s / r.total_s for r, b in zip(runs, base)]
        line += (f"\n             baseline/this: run time {statistics.median(run_speed):.2f}x"
                 f", to full with misses as cap {statistics.median(capped_speed):.2f}x")
        if pairs:
            speed = [b.full_s / r.full_s for r, b in pairs]
            cost = [r.cost / b.cost for r, b in pairs]
            line += (f"; on the {len(pairs)} seeds both reached full: to full {statistics.median(speed):.2f}x "
                     f"(min {min(speed):.2f}x), cost this/baseline {statistics.median(cost):.3f}")
    log.info(line)


def tours_part(problems: list[Path], seeds: int, options: TourOptions, names: list[str]) -> None:
    """Every leg planner on every problem and seed, interleaved."""
    makers = factories(options)
    with tempfile.TemporaryDirectory() as tmp:
        for path in problems:
            problem = load_problem(path)
            roadmap_file = None
            if "prm-file" in names:
                roadmap_file = Path(tmp) / f"{problem.name}.npz"
                t0 = time.perf_counter()
                Roadmap.build(problem, replace(TOUR_ROADMAP, metric=problem.cost_metric),
                              np.random.default_rng(FILE_SEED)).save(roadmap_file)
                log.info("%s: roadmap file built and saved in %.2f s", problem.name, time.perf_counter() - t0)
            runs: dict[str, list[Run]] = {n: [] for n in names}
            for seed in range(seeds):
                for name in names:
                    run = one_run(problem, makers[name], seed, roadmap_file, adopt=name == "prm-adopt")
                    runs[name].append(run)
                    log.debug("%s seed %d %s: %s", problem.name, seed, name, run)
                log.info("%s seed %d: %s", problem.name, seed, "  ".join(
                    f"{n} {runs[n][-1].full_s:.2f}/{runs[n][-1].total_s:.2f} s {runs[n][-1].cost:.0f}" for n in names))
            log.info("%s (%d points, %s metric), %d seeds, %d rounds, cap %g s:", problem.name, problem.n_points,
                     problem.cost_metric.value, seeds, options.max_iterations, options.max_time_s)
            base = runs[names[0]]
            for name in names:
                _summary(name, runs[name], base, options.max_time_s)


def costs_part(problems: list[Path]) -> None:
    """Straight-line estimates against roadmap path costs: time and values."""
    for path in problems:
        costs_one(load_problem(path))


def costs_one(problem: Problem) -> None:
    """The ``costs`` part on one problem."""
    rng = np.random.default_rng(0)
    qs = JointSpace(problem.arm).sampler(rng).uniform(COST_SAMPLES)
    pool = qs[problem.validity.is_valid(qs)]
    src = pool[:COST_SOURCES]
    straight = DirectOrConnect(problem, LegOptions(), rng)
    t_straight = median_time(lambda: straight.costs(src, pool), COST_REPEATS)
    t0 = time.perf_counter()
    legs = PrmLegs(problem, PrmLegOptions(), np.random.default_rng(1))
    legs.roadmap  # noqa: B018 (the build)
    t_build = time.perf_counter() - t0
    t0 = time.perf_counter()
    true = legs.costs(src, pool)
    t_cold = time.perf_counter() - t0
    t_warm = median_time(lambda: (legs._rows.clear(), legs.costs(src, pool)), COST_REPEATS)
    line = distance(problem.arm, src[:, None], pool[None], problem.cost_metric)
    finite = np.isfinite(true) & (line > 0)
    ratio = true[finite] / line[finite]
    log.info("%s costs (%d sources x %d candidates): straight line %.2f ms; roadmap build %.0f ms, first "
             "call %.1f ms (attachment), later calls %.1f ms; roadmap/straight median %.2f (90th pct %.2f), "
             "%.1f %% unreachable", problem.name, len(src), len(pool), 1e3 * t_straight, 1e3 * t_build,
             1e3 * t_cold, 1e3 * t_warm, float(np.median(ratio)), float(np.percentile(ratio, 90)),
             100 * float((~np.isfinite(true)).mean()))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--parts", nargs="+", default=["tours", "costs"], choices=["tours", "costs"])
    parser.add_argument("--problems", nargs="+", type=Path, default=list(DEFAULT_PROBLEMS))
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--rounds", type=int, default=40, help="tour rounds at most (max_iterations)")
    parser.add_argument("--time-cap", type=float, default=20.0, help="tour time cap (seconds)")
    parser.add_argument("--legs", nargs="+", default=list(LEG_PLANNERS), choices=LEG_PLANNERS,
                        help="leg planners; the first is the baseline of the ratios")
    parser.add_argument("-v", "--verbose", action="store_true")
    args = parser.parse_args()
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO, format="%(message)s")
    if "costs" in args.parts:
        costs_part(args.problems)
    if "tours" in args.parts:
        options = TourOptions(max_iterations=args.rounds, max_time_s=args.time_cap)
        tours_part(args.problems, args.seeds, options, args.legs)


if __name__ == "__main__":
    main()
