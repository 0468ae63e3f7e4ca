"""Rewiring of the inspection tree on a small hand-built tree: every figure known in advance.

The world is empty, so every motion is valid; the seen sets are given by hand (bit ``i`` = point
``i``), so the test pins the bookkeeping, not the visibility code. Nearest-vertex and cost
metrics are both ``cspace``, so the distances are the plain norms of the joint differences.

Tree (only joints 0 and 1 move; radians), each vertex with the points it sees itself::

    r (0, 0) {}  ->  a (0, .5) {0}  ->  b (.5, .5) {1}  ->  u (.5, 0) {2}  ->  c (.5, -.3) {3}
    r            ->  v (.25, 0) {0, 1}                         (added last, then rewired)

The path through ``v`` reaches ``u`` for 0.5 instead of 1.5 and sees as many points (0, 1, 2),
so V1 hangs ``u`` — with its child ``c`` — from ``v``; ``c`` itself is not re-parented (through
``v`` directly it would lose point 2).
"""

from __future__ import annotations

import numpy as np
import pytest

from planner.core.metrics import Metric, path_cost
from planner.files.problem_file import problem_from_dict
from planner.inspection.inspection_tree import InspectionTree, Rewire
from planner.motion.space_information import SpaceInformation

EMPTY_WORLD = {
    "name": "empty",
    "world": {"bounds": [-300.0, -300.0, 300.0, 300.0], "obstacles": []},
    "robot": {"links": [80.0, 70.0, 40.0, 40.0], "base": [0.0, 0.0], "base_angle": 0.0,
              "fov": 1.0471975511965976, "range": 60.0},
    "start": [0.0, 0.0, 0.0, 0.0],
    "inspection": {"points": [[250.0, 0.0], [250.0, 10.0], [250.0, 20.0], [250.0, 30.0]]},
}
#: (name, joints 0 and 1, parent name, own seen bits), in the order the vertices are added.
VERTICES = (
    ("a", (0.0, 0.5), "r", 0b0001),
    ("b", (0.5, 0.5), "a", 0b0010),
    ("u", (0.5, 0.0), "b", 0b0100),
    ("c", (0.5, -0.3), "u", 0b1000),
    ("v", (0.25, 0.0), "r", 0b0011),
)


def _config(q01):
    return np.array([q01[0], q01[1], 0.0, 0.0])


def _build(variant, cost_metric=Metric.CSPACE):
    problem = problem_from_dict(EMPTY_WORLD)
    si = SpaceInformation(problem, np.random.default_rng(0))
    tree = InspectionTree(si, Metric.CSPACE, problem.start, 0, cost_metric=cost_metric)
    ids, seen_of = {"r": 0}, {0: 0}
    for name, q01, parent, bits in VERTICES:
        (i,) = tree.add_chain(_config(q01)[None], ids[parent], [bits])
        ids[name], seen_of[i] = i, bits
    moved = tree.rewire(ids["v"], variant, seen_of)
    return tree, ids, seen_of, moved


@pytest.mark.parametrize("variant", [Rewire.V1, Rewire.V2])
def test_reparented_subtree_keeps_its_own_seen_points(variant):
    tree, ids, seen_of, moved = _build(variant)
    u, c, v = ids["u"], ids["c"], ids["v"]
    assert moved == 1
    assert tree.tree.parents[u] == v and tree.tree.parents[c] == u
    assert u in tree.children[v] and u not in tree.children[ids["b"]]
    assert tree.bits[u] == 0b0111 and tree.count[u] == 3  # v's {0, 1} plus u's own {2}
    assert tree.bits[c] == 0b1111 and tree.count[c] == 4  # ... plus c's own {3}
    assert tree.cost[u] == pytest.approx(0.5)
    assert tree.cost[c] == pytest.approx(0.8)
    assert tree.best == c
    for w in range(len(tree)):  # every vertex: its set is the union of its tree path's own sets
        expect, i = 0, w
        while i >= 0:
            expect |= seen_of[i]
            i = int(tree.tree.parents[i])
        assert tree.bits[w] == expect


def test_rewire_never_reparents_to_fewer_points():
    """Through ``v`` directly, ``c`` would cost less (0.64 < 0.8) but see 3 points instead of 4."""
    tree, ids, _, _ = _build(Rewire.V1)
    assert tree.tree.parents[ids["c"]] == ids["u"]


@pytest.mark.parametrize("cost_metric", [Metric.JOINTS, Metric.EE])
def test_rewired_costs_are_in_the_cost_metric(cost_metric):
    """Neighbours by cspace, costs in another metric: after the rewire every cost-to-come is the
    length of its tree path in the cost metric (not in the neighbour metric)."""
    tree, ids, _, moved = _build(Rewire.V1, cost_metric)
    assert moved == 1 and tree.tree.parents[ids["u"]] == ids["v"]
    for w in range(len(tree)):
        assert tree.cost[w] == pytest.approx(path_cost(tree.si.arm, tree.path_to(w), cost_metric))


def test_cost_to_come_is_in_the_cost_metric():
    """Joints metric for the cost, cspace for the neighbours: the costs are joint travel."""
    problem = problem_from_dict(EMPTY_WORLD)
    si = SpaceInformation(problem, np.random.default_rng(0))
    tree = InspectionTree(si, Metric.CSPACE, problem.start, 0, cost_metric=Metric.JOINTS)
    q = _config((0.5, 0.0))
    (i,) = tree.add_chain(q[None], 0, [0])
    pts = problem.arm.joint_positions(np.vstack((problem.start, q)))
    expect = np.linalg.norm(pts[1, 1:] - pts[0, 1:], axis=-1).sum()
    assert tree.cost[i] == pytest.approx(expect)
    assert tree.cost[i] != pytest.approx(0.5)
