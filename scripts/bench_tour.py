"""Benchmark the viewpoint tour (issue 12): anytime coverage on iris-like scenes, the room, routers.

Three parts, each one function; every path is re-checked with :func:`planner.core.pathcheck.check_path`.

``iris``
    For every scene (default ``problems/iris_like.json``, priced in cspace) and seed: one run
    capped at ``--iris-time`` seconds with large counts (the anytime regime). From
    ``extra["progress"]`` the coverage of the best path at 1, 5 and 10 s as a percentage of the
    *viewable* points (the points some configuration sees: the union of a dense uniform sample
    and of every run's seen points), its cost then, and the final cost; and the cost of the
    final paths' shortest prefixes seeing 81, 83 and 99 % of the viewable points.
    The runs take ``--seeds`` seeds from ``--first-seed`` on. Seeds 0-9 tuned the tour's
    defaults, so seeds from 10 on are the held-out measure (on iris_like their final cost median
    was 14.2 rad against 13.6-13.8 for seeds 0-9 before the view swaps, 13.2-13.5 with them; on
    the slower machine of 2026-12-22, 14.9 before the diversified rounds, 13.0 with them).
    The runs aim at the scene's own target coverage (iris_like: 390 points, 99 % of the 393
    viewable; 10.2-11.8 rad on 2026-12-25), or at ``--coverage C`` (1.0 there: 13.3 rad).
``room``
    ``problems/room_inspection.json`` (joints metric) with the default options over
    ``--room-seeds`` seeds: full-coverage count, median planning time and cost; with
    ``--baseline FILE`` (an older ``tour.py`` saved out of git, e.g. ``git show
    deb52cc~1:planner/inspection/tour.py > /tmp/tour_old.py``) the same seeds through it in the
    same process, and the ratios.
``routers``
    Greedy cover + 2-opt against the covering-tour search on the same candidates (uniform valid
    samples of each scene, ``--router-seeds`` seeds): estimated tour length in the scene's metric,
    coverage, time.

Usage::

    python scripts/bench_tour.py [--parts iris room routers] [--scenes P.json ...] [--seeds 10]
        [--first-seed 0] [--iris-time 10] [--coverage C] [--room-seeds 50] [--baseline FILE]
        [--router-seeds 10]
"""

from __future__ import annotations

import argparse
import importlib.util
import logging
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from planner.core.metrics import distance
from planner.core.pathcheck import check_path
from planner.core.problem import Problem
from planner.files.problem_file import load_problem
from planner.inspection.cover import ViewpointPool
from planner.inspection.routing import open_length, route_cover_search, route_greedy
from planner.inspection.tour import TourOptions, plan_viewpoint_tour
from planner.motion.space import JointSpace

log = logging.getLogger("bench_tour")

REPO = Path(__file__).resolve().parents[1]
#: Uniform samples used to estimate which points are viewable at all.
VIEWABLE_SAMPLES = 60_000
#: Seconds into a run at which the anytime coverage is read.
CHECKPOINTS = (1.0, 5.0, 10.0)
#: Counts large enough that only the time cap binds in the anytime runs.
ANYTIME = {"max_iterations": 1000, "improve_rounds": 1000}
#: Coverages (fractions of the viewable points) at which the final paths' prefixes are priced:
#: the research reference reaches 81-83 % on IRIS-style scenes.
PREFIX_FRACTIONS = (0.81, 0.83, 0.99)
#: Uniform samples of a router-comparison instance.
ROUTER_SAMPLES = 3000


def viewable(problem: Problem, rng: np.random.Generator) -> np.ndarray:
    """Points ``(P,)`` some valid uniform sample sees (an under-estimate of the viewable set)."""
    qs = JointSpace(problem.arm).sampler(rng).uniform(VIEWABLE_SAMPLES)
    qs = qs[problem.validity.is_valid(qs)]
    seen = np.zeros(problem.n_points, dtype=bool)
    for chunk in np.array_split(qs, max(1, len(qs) // 2000)):
        seen |= problem.visibility.seen(chunk).any(axis=0)
    return seen | problem.visibility.seen(problem.start)


def prefix_cost(problem: Problem, path: np.ndarray, n_view: int, fraction: float) -> float:
    """Cost of the shortest prefix of ``path`` whose waypoints see ``fraction`` of the ``n_view``
    viewable points (``inf`` when the whole path sees fewer): the figure at a research
    reference's coverage."""
    first = problem.visibility.first_seen(path)
    seen_by = np.cumsum(np.bincount(first[first >= 0], minlength=len(path)))
    reached = np.nonzero(seen_by >= fraction * n_view)[0]
    if not len(reached):
        return float("inf")
    return problem.path_cost(path[: int(reached[0]) + 1])


def at(progress: list[list[float]], t: float) -> tuple[float, float]:
    """Coverage fraction and cost of the best path ``t`` seconds into a run."""
    before = [e for e in progress if e[0] <= t]
    return (before[-1][1], before[-1][2]) if before else (0.0, float("inf"))


def iris_part(scenes: list[Path], seeds: range, cap: float, coverage: float | None = None) -> None:
    """Anytime coverage and cost on every scene, one run per seed in ``seeds``, aiming at the
    target ``coverage`` (``None``: each scene's own)."""
    for path in scenes:
        problem = load_problem(path)
        view = viewable(problem, np.random.default_rng(12345))
        runs: list[dict[str, Any]] = []
        for seed in seeds:
            options = TourOptions(max_time_s=cap, coverage=coverage, **ANYTIME)
            res = plan_viewpoint_tour(problem, options, np.random.default_rng(seed))
            rep = check_path(problem, res.path)
            view |= np.isin(np.arange(problem.n_points), rep.seen)
            runs.append({"seed": seed, "res": res, "rep": rep})
        n_view = int(view.sum())
        log.info("%s (%s metric): %d of %d points viewable", problem.name, problem.cost_metric.value, n_view,
                 problem.n_points)
        for run in runs:
            res, rep = run["res"], run["rep"]
            marks = [at(res.extra["progress"], t) for t in CHECKPOINTS]
            log.info("  seed %d: valid %s legs %s | %s | final %.1f %% cost %.2f", run["seed"], rep.valid,
                     res.extra.get("legs"),
                     "  ".join(f"{t:g}s {100 * c * problem.n_points / n_view:5.1f} % {k_:.2f}"
                               for t, (c, k_) in zip(CHECKPOINTS, marks)),
                     100 * rep.coverage * problem.n_points / n_view, rep.cost)
        for t in CHECKPOINTS:
            cov = [100 * at(r["res"].extra["progress"], t)[0] * problem.n_points / n_view for r in runs]
            cost = [at(r["res"].extra["progress"], t)[1] for r in runs]
            log.info("  median at %g s: %.1f %% of viewable (min %.1f), cost %.2f", t, statistics.median(cov),
                     min(cov), statistics.median(cost))
        log.info("  final cost median %.2f; all valid: %s", statistics.median(r["rep"].cost for r in runs),
                 all(r["rep"].valid for r in runs))
        prefixes = [statistics.median(prefix_cost(problem, np.asarray(r["res"].path), n_view, f) for r in runs)
                    for f in PREFIX_FRACTIONS]
        log.info("  shortest prefixes of the final paths seeing %s of the viewable points: cost median %s",
                 " / ".join(f"{100 * f:g} %" for f in PREFIX_FRACTIONS), " / ".join(f"{c:.2f}" for c in prefixes))


def _load_baseline(path: Path) -> Any:
    """The module of an older ``tour.py`` (its ``plan_viewpoint_tour`` and ``TourOptions``)."""
    spec = importlib.util.spec_from_file_location("tour_baseline", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def _room_runs(problem: Problem, plan: Any, options: Any, seeds: int) -> list[tuple[float, float, bool]]:
    """(time, cost, full and valid) per seed."""
    out = []
    for seed in range(seeds):
        t0 = time.perf_counter()
        res = plan(problem, options, np.random.default_rng(seed))
        dt = time.perf_counter() - t0
        rep = check_path(problem, res.path)
        out.append((dt, rep.cost, rep.valid and rep.coverage == 1.0))
    return out


def room_part(seeds: int, baseline: Path | None) -> None:
    """Room: full coverage, time and cost, against a baseline in the same process."""
    problem = load_problem(REPO / "problems" / "room_inspection.json")
    rows = {"new": _room_runs(problem, plan_viewpoint_tour, TourOptions(), seeds)}
    if baseline is not None:
        old = _load_baseline(baseline)
        rows["baseline"] = _room_runs(problem, old.plan_viewpoint_tour, old.TourOptions(), seeds)
    for name, runs in rows.items():
        log.info("room %-8s: full coverage %d/%d, time median %.2f s (max %.2f), cost median %.1f", name,
                 sum(r[2] for r in runs), len(runs), statistics.median(r[0] for r in runs),
                 max(r[0] for r in runs), statistics.median(r[1] for r in runs))
    if "baseline" in rows:
        new, old = rows["new"], rows["baseline"]
        log.info("room new/baseline: time %.2f, cost %.3f (medians of per-seed ratios)",
                 statistics.median(a[0] / b[0] for a, b in zip(new, old)),
                 statistics.median(a[1] / b[1] for a, b in zip(new, old)))


class _Instance:
    """A router-comparison instance: the pool of one seed's uniform valid samples and its costs."""

    def __init__(self, problem: Problem, seed: int) -> None:
        self.problem = problem
        qs = JointSpace(problem.arm).sampler(np.random.default_rng(seed)).uniform(ROUTER_SAMPLES)
        qs = qs[problem.validity.is_valid(qs)]
        self.pool = ViewpointPool(problem.start, problem.visibility.seen(problem.start))
        self.pool.add(qs, problem.visibility.seen(qs))
        self.needed = int(self.pool.seen_by_any().sum())
        self.fixed = 0.2 * float(np.median(self.costs(np.array([0]), self.pool.allowed()[1:])))

    def costs(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """Straight-line leg costs between pool indices in the scene's metric."""
        c = self.pool.configs
        return distance(self.problem.arm, c[rows][:, None], c[cols][None], self.problem.cost_metric)

    def run(self, method: str) -> tuple[float, int, float]:
        """(estimated length, points covered, seconds) of one router."""
        pool = self.pool
        t0 = time.perf_counter()
        if method == "greedy":
            order = route_greedy(pool.seen, self.costs, pool.allowed(), self.needed, self.fixed, 20)
        else:
            order = route_cover_search(pool.seen, self.costs, pool.allowed(), self.needed, self.fixed, 20, 50)
        dt = time.perf_counter() - t0
        o = np.array(order)
        return open_length(self.costs(o, o), list(range(len(o)))), int(pool.seen[o].any(axis=0).sum()), dt


def router_part(scenes: list[Path], seeds: int) -> None:
    """Greedy + 2-opt against the covering-tour search on the same candidates."""
    for path in scenes:
        problem = load_problem(path)
        stats: dict[str, list[tuple[float, int, float]]] = {"greedy": [], "cover-search": []}
        for seed in range(seeds):
            instance = _Instance(problem, seed)
            for name, rows in stats.items():
                rows.append(instance.run(name))
        for name, rows in stats.items():
            log.info("%s %-12s: estimated length median %.2f, covered median %d, time median %.3f s", problem.name,
                     name, statistics.median(r[0] for r in rows), int(statistics.median(r[1] for r in rows)),
                     statistics.median(r[2] for r in rows))
        ratio = [a[0] / b[0] for a, b in zip(stats["cover-search"], stats["greedy"])]
        log.info("%s cover-search/greedy length: median %.3f, max %.3f", problem.name, statistics.median(ratio),
                 max(ratio))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--parts", nargs="+", default=["iris", "room", "routers"], choices=["iris", "room", "routers"])
    parser.add_argument("--scenes", nargs="+", type=Path, default=[REPO / "problems" / "iris_like.json"])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--first-seed", type=int, default=0,
                        help="first seed of the iris part (seeds 0-9 tuned the tour's defaults; 10 on are held out)")
    parser.add_argument("--iris-time", type=float, default=10.0)
    parser.add_argument("--coverage", type=float, default=None,
                        help="target coverage of the iris part's runs (default: each scene's own)")
    parser.add_argument("--room-seeds", type=int, default=50)
    parser.add_argument("--baseline", type=Path, default=None)
    parser.add_argument("--router-seeds", type=int, default=10)
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    if "routers" in args.parts:
        router_part([*args.scenes, REPO / "problems" / "room_inspection.json"], args.router_seeds)
    if "room" in args.parts:
        room_part(args.room_seeds, args.baseline)
    if "iris" in args.parts:
        iris_part(args.scenes, range(args.first_seed, args.first_seed + args.seeds), args.iris_time, args.coverage)


if __name__ == "__main__":
    main()
