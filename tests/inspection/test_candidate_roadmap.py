"""The tour's candidate roadmap: nearest-neighbour edges, blended leg estimates, paths adopted as
edges; and the pool's index lookup."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from planner.core.metrics import distance
from planner.files.problem_file import load_problem
from planner.inspection.candidate_roadmap import RoadmapLegs
from planner.inspection.cover import ViewpointPool
from planner.inspection.legs import DirectOrConnect, LegOptions
from planner.motion.space import JointSpace

ROOT = Path(__file__).resolve().parents[2]
#: Nearest neighbours compared against brute force.
K = 7


@pytest.fixture(scope="module")
def iris():
    problem = load_problem(ROOT / "problems" / "iris_like.json")
    qs = JointSpace(problem.arm).sampler(np.random.default_rng(5)).uniform(600)
    return problem, qs[problem.validity.is_valid(qs)]


def test_roadmap_edges_join_nearest_neighbours(iris):
    """Every node added to a cspace roadmap is checked against its nearest nodes (the first node
    against more), each pair once."""
    problem, qs = iris
    legs = RoadmapLegs(problem, DirectOrConnect(problem, LegOptions(), np.random.default_rng(0)), neighbours=4)
    legs.node_ids(qs[:200])
    assert 0 < legs.edges_added <= legs.edges_checked
    graph = legs.graph()
    pairs = set(zip(*graph.nonzero()))
    assert not any((j, i) in pairs for i, j in pairs)  # one direction per edge
    assert legs.edges_checked <= 40 + 4 * 200 + 3 * 200  # first node, neighbours, bridges


def test_nodes_added_after_use_neighbours_join_more_neighbours(iris):
    """``use_neighbours`` raises the count for the nodes added from then on: each new node is
    checked against at least its 12 nearest nodes (more when a bridge between components is
    tried too); with 2 neighbours it was 2."""
    problem, qs = iris
    legs = RoadmapLegs(problem, DirectOrConnect(problem, LegOptions(), np.random.default_rng(0)), neighbours=2)
    legs.node_ids(qs[:150])
    legs.use_neighbours(12)
    for q in qs[150:160]:
        before = legs.edges_checked
        legs.node_ids(q[None])
        assert legs.edges_checked - before >= 12  # its 12 nearest (plus any bridge tries)
    with pytest.raises(ValueError, match="neighbours"):
        legs.use_neighbours(0)


def test_blended_estimates_lie_between_straight_and_shortest(iris):
    """``blend`` puts a leg's estimate between its straight-line length (0) and its shortest
    roadmap path (1); legs between components stay ``inf``."""
    problem, qs = iris
    fallback = DirectOrConnect(problem, LegOptions(), np.random.default_rng(0))
    full, half = RoadmapLegs(problem, fallback), RoadmapLegs(problem, fallback, blend=0.5)
    r, b = full.costs(qs[:8], qs[:150]), half.costs(qs[:8], qs[:150])
    straight = distance(problem.arm, qs[:8, None, :], qs[None, :150, :], problem.cost_metric)
    finite = np.isfinite(r)
    assert finite.sum() > 8 and (~np.isfinite(b) == ~finite).all()
    np.testing.assert_allclose(b[finite], 0.5 * (straight[finite] + r[finite]))
    assert (r[finite] >= straight[finite] - 1e-12).all()
    with pytest.raises(ValueError, match="blend"):
        RoadmapLegs(problem, fallback, blend=1.5)


def test_an_added_path_becomes_the_shortest_way(iris):
    """After ``add_path`` the roadmap prices a path's ends at the path's cost (here one long valid
    motion the nearest-neighbour edges did not have) and answers with it; its edges already in
    the roadmap keep their weight (a duplicate edge would count twice)."""
    problem, qs = iris
    legs = RoadmapLegs(problem, DirectOrConnect(problem, LegOptions(), np.random.default_rng(0)))
    nodes = qs[:300]
    legs.node_ids(nodes)
    i, j = np.triu_indices(len(nodes), k=1)
    straight = distance(problem.arm, nodes[i], nodes[j], problem.cost_metric)
    before = legs.costs(nodes, nodes)[i, j]
    far = np.flatnonzero(np.isfinite(before) & (before > straight + 1e-6))
    ok = problem.motion.motions_valid(nodes[i[far]], nodes[j[far]])
    assert ok.any()
    k = far[int(np.argmax(ok))]
    a, b = nodes[i[k]], nodes[j[k]]
    legs.add_path(np.vstack((a, b)))
    assert legs.costs(a[None], b[None])[0, 0] == pytest.approx(straight[k])
    path = legs.quick(a[None], b[None])[0]
    np.testing.assert_array_equal(path, np.vstack((a, b)))
    edge = legs.quick(nodes[:1], nodes[1:2])[0]  # any existing roadmap path, adopted again
    if edge is not None:
        cost = problem.path_cost(edge)
        legs.add_path(edge)
        assert legs.costs(nodes[:1], nodes[1:2])[0, 0] == pytest.approx(cost)


def test_pool_indices_find_or_add():
    """Known configurations give their index, new ones that see something are added, new ones
    that see nothing give -1 and are not added."""
    start = np.zeros(3)
    pool = ViewpointPool(start, np.array([True, False]))
    pool.add(np.array([[1.0, 0.0, 0.0]]), np.array([[False, True]]))
    qs = np.array([[1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [3.0, 0.0, 0.0], [0.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    seen = np.array([[False, True], [True, True], [False, False], [True, False], [True, True]])
    idx = pool.indices(qs, seen)
    assert idx.tolist() == [1, 2, -1, 0, 2]
    assert len(pool) == 3
    np.testing.assert_array_equal(pool.configs[2], qs[1])
    np.testing.assert_array_equal(pool.seen[2], seen[1])


def test_a_path_repeating_a_motion_adds_its_edge_once(iris):
    """A motion that appears twice in an adopted path (there and back) is one edge at its own
    weight, not the sum of the two."""
    problem, qs = iris
    legs = RoadmapLegs(problem, DirectOrConnect(problem, LegOptions(), np.random.default_rng(0)))
    ok = problem.motion.motions_valid(np.repeat(qs[:1], len(qs) - 1, axis=0), qs[1:])
    far = distance(problem.arm, qs[:1], qs[1:], problem.cost_metric) * ok
    a, b = qs[0], qs[1 + int(np.argmax(far))]  # a long valid motion: not a nearest-neighbour edge
    assert problem.motion.motions_valid(a[None], b[None])[0]
    legs.node_ids(qs[:300])  # a populated roadmap: a and b are not each other's nearest
    legs.add_path(np.vstack((a, b, a, b)))
    ids = legs.node_ids(np.vstack((a, b)))
    weight = legs.graph()[ids[0], ids[1]] + legs.graph()[ids[1], ids[0]]
    assert weight == pytest.approx(distance(problem.arm, a, b, problem.cost_metric))
