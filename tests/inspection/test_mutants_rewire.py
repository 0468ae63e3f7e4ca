"""Rewiring keeps every vertex's seen set exact, checked against the independent path checker.

A small tree grown with fixed seeds in the snake inspection problem (six links, points on five
obstacles: re-parented subtrees often hold vertices that see points their new ancestors do
not) and rewired after every addition. For every vertex, the points its bitset claims must be exactly the points
:func:`check_path` sees along its tree path — the planner's bookkeeping against the checker,
never against itself. Catches a rewire that drops the re-parented subtree's own seen bits.
"""

from __future__ import annotations

import numpy as np
import pytest

from planner.core.metrics import Metric
from planner.core.pathcheck import check_path
from planner.core.problem import Problem
from planner.inspection.inspection_tree import InspectionTree, Rewire, bits_of, indices_of
from planner.motion.space_information import SpaceInformation

#: Vertices of the tree (small: the test runs in the fast suite).
TREE_SIZE = 60
#: Steering step (radians).
STEP = 1.0


def _grow(problem: Problem, variant: Rewire, seed: int) -> tuple[InspectionTree, int, int]:
    """Grow and rewire a tree; returns it, the number of re-parentings and of re-parented
    vertices that had children at the time."""
    si = SpaceInformation(problem, np.random.default_rng(seed))
    vis = problem.visibility
    root_bits = bits_of(vis.seen(problem.start))
    tree = InspectionTree(si, Metric.CSPACE, problem.start, root_bits, cost_metric=problem.cost_metric)
    seen_of = {0: root_bits}
    moved = moved_with_children = 0
    while len(tree) < TREE_SIZE:
        q = si.sampler.uniform(1)[0]
        near, _ = tree.tree.nearest(q)
        q_new = si.space.steer(tree.tree.configs[near], q, STEP)
        if not si.motions_valid(tree.tree.configs[near][None], q_new[None])[0]:
            continue
        (v,) = tree.add_chain(q_new[None], near, [bits_of(vis.seen(q_new))])
        seen_of[v] = bits_of(vis.seen(q_new))
        parents_before = tree.tree.parents[: len(tree)].copy()
        with_children = {u for u in range(len(tree)) if tree.children[u]}
        moved += tree.rewire(v, variant, seen_of)
        changed = np.nonzero(tree.tree.parents[: len(tree)] != parents_before)[0]
        moved_with_children += sum(1 for u in changed if u in with_children)
    return tree, moved, moved_with_children


@pytest.mark.parametrize("variant", [Rewire.V1, Rewire.V2])
@pytest.mark.parametrize("seed", [2, 4, 5])
def test_every_vertex_sees_what_the_checker_sees_on_its_tree_path(snake_inspection: Problem, variant: Rewire,
                                                                   seed: int) -> None:
    tree, moved, moved_with_children = _grow(snake_inspection, variant, seed)
    assert moved >= moved_with_children > 0  # a re-parented vertex carried a subtree: the case under test
    for v in range(len(tree)):
        report = check_path(snake_inspection, tree.path_to(v))
        assert report.valid, report.problems
        assert indices_of(tree.bits[v]) == report.seen, v
        assert tree.count[v] == len(report.seen)
    assert tree.count[tree.best] == max(len(check_path(snake_inspection, tree.path_to(v)).seen)
                                        for v in range(len(tree)))
