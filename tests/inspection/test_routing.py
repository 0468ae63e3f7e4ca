"""Routing of the viewpoint tour: open-tour heuristics, greedy cover, covering-tour search."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

from planner.core.metrics import Metric, distance
from planner.files.problem_file import load_problem
from planner.inspection.cover import ViewpointPool, greedy_cover
from planner.inspection.routing import (
    improve_tour,
    nearest_neighbour_tour,
    open_length,
    route_cover_search,
    route_greedy,
)
from planner.motion.space import JointSpace

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def iris_pool():
    """2000 uniform samples of the iris-like scene and its start: a fixed routing instance."""
    problem = load_problem(ROOT / "problems" / "iris_like.json")
    rng = np.random.default_rng(7)
    qs = JointSpace(problem.arm).sampler(rng).uniform(2000)
    qs = qs[problem.validity.is_valid(qs)]
    pool = ViewpointPool(problem.start, problem.visibility.seen(problem.start))
    pool.add(qs, problem.visibility.seen(qs))
    return problem, pool


def _costs(problem, pool, metric):
    def costs(rows, cols):
        return distance(problem.arm, pool.configs[rows][:, None], pool.configs[cols][None], metric)
    return costs


def test_tour_is_near_optimal_on_small_instances():
    rng = np.random.default_rng(0)
    for _ in range(20):
        pts = rng.uniform(0, 100, size=(7, 2))
        dist = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
        order = improve_tour(dist, nearest_neighbour_tour(dist), max_passes=20)
        assert order[0] == 0 and sorted(order) == list(range(7))
        brute = min(open_length(dist, [0, *p]) for p in itertools.permutations(range(1, 7)))
        assert open_length(dist, order) <= 1.05 * brute + 1e-9


def test_greedy_cover_reaches_the_needed_count(iris_pool):
    problem, pool = iris_pool
    costs = _costs(problem, pool, Metric.CSPACE)
    needed = int(pool.seen_by_any().sum())
    chosen = greedy_cover(pool.seen, costs, pool.allowed(), needed, fixed_cost=1.0)
    assert chosen[0] == 0
    assert pool.seen[chosen].any(axis=0).sum() == needed
    running = pool.seen[0].copy()
    for c in chosen[1:]:  # greedy never takes a candidate that adds nothing
        assert (pool.seen[c] & ~running).any()
        running |= pool.seen[c]


@pytest.mark.parametrize("metric", [Metric.CSPACE, Metric.JOINTS])
def test_cover_search_beats_or_matches_greedy(iris_pool, metric):
    problem, pool = iris_pool
    costs = _costs(problem, pool, metric)
    needed = int(pool.seen_by_any().sum())
    greedy = route_greedy(pool.seen, costs, pool.allowed(), needed, 1.0, max_passes=20)
    search = route_cover_search(pool.seen, costs, pool.allowed(), needed, 1.0, max_passes=20, max_moves=50)
    assert search[0] == 0 == greedy[0]
    assert pool.seen[search].any(axis=0).sum() == pool.seen[greedy].any(axis=0).sum() == needed

    def length(order):
        o = np.array(order)
        return open_length(costs(o, o), list(range(len(o))))

    assert length(search) <= length(greedy) + 1e-9
    # warm-started from its own answer it cannot get worse
    again = route_cover_search(pool.seen, costs, pool.allowed(), needed, 1.0, 20, 50, warm=search)
    assert length(again) <= length(search) + 1e-9


def test_each_metric_routes_shortest_in_itself(iris_pool):
    problem, pool = iris_pool
    needed = int(pool.seen_by_any().sum())
    routes = {m: route_cover_search(pool.seen, _costs(problem, pool, m), pool.allowed(), needed, 1.0, 20, 50)
              for m in (Metric.CSPACE, Metric.JOINTS)}

    def length(order, metric):
        o = np.array(order)
        return open_length(_costs(problem, pool, metric)(o, o), list(range(len(o))))

    assert length(routes[Metric.CSPACE], Metric.CSPACE) < length(routes[Metric.JOINTS], Metric.CSPACE)
    assert length(routes[Metric.JOINTS], Metric.JOINTS) < length(routes[Metric.CSPACE], Metric.JOINTS)
