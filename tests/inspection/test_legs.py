"""Leg planners of the viewpoint tour: the protocol, direct/via/RRT-Connect, the candidate roadmap."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from planner.core.budget import Deadline
from planner.core.metrics import distance
from planner.files.problem_file import load_problem
from planner.inspection.candidate_roadmap import RoadmapLegs
from planner.inspection.legs import DirectOrConnect, LegOptions, LegPlanner
from planner.motion.space import JointSpace

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def iris():
    problem = load_problem(ROOT / "problems" / "iris_like.json")
    qs = JointSpace(problem.arm).sampler(np.random.default_rng(3)).uniform(600)
    return problem, qs[problem.validity.is_valid(qs)]


def _valid_path(problem, path, a, b) -> bool:
    return (np.array_equal(path[0], a) and np.array_equal(path[-1], b)
            and bool(problem.motion.motions_valid(path[:-1], path[1:]).all()))


def test_direct_or_connect(iris):
    problem, qs = iris
    legs = DirectOrConnect(problem, LegOptions(connect_iterations=50), np.random.default_rng(0))
    assert isinstance(legs, LegPlanner)
    a, b = qs[:40], qs[1:41]
    quick = legs.quick(a, b)
    direct = problem.motion.motions_valid(a, b)
    assert [q is not None for q in quick] == list(direct)
    c = legs.costs(a[:3], b[:5])
    assert c.shape == (3, 5)
    np.testing.assert_allclose(c[1, 1], distance(problem.arm, a[1], b[1], problem.cost_metric))
    k = int(np.flatnonzero(~direct)[0])
    expired = Deadline.until(0.0)
    seg = legs.connect(a[k], b[k], expired)  # cheap attempts only: a via detour or nothing
    assert seg is None or (len(seg) == 3 and _valid_path(problem, seg, a[k], b[k]))


def test_roadmap_costs_are_true_path_costs(iris):
    problem, qs = iris
    legs = RoadmapLegs(problem, DirectOrConnect(problem, LegOptions(), np.random.default_rng(0)))
    assert isinstance(legs, LegPlanner)
    nodes = qs[:150]
    c = legs.costs(nodes[:10], nodes)
    assert len(legs) == 150
    np.testing.assert_allclose(c, legs.costs(nodes, nodes[:10]).T)
    assert (c[np.arange(10), np.arange(10)] == 0).all()
    finite = np.argwhere(np.isfinite(c) & (c > 0))
    assert len(finite)
    paths = legs.quick(nodes[finite[:, 0]], nodes[finite[:, 1]])
    for (i, j), path in zip(finite[:20], paths):
        assert path is not None and _valid_path(problem, path, nodes[i], nodes[j])
        assert problem.path_cost(path) == pytest.approx(c[i, j])
    none = np.argwhere(~np.isfinite(c))
    if len(none):
        i, j = none[0]
        assert legs.quick(nodes[i][None], nodes[j][None])[0] is None
