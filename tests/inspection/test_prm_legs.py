"""Tour legs on the motion roadmap (:mod:`planner.inspection.prm_legs`): valid legs, true costs,
reproducible, growth, a tour on them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from planner.core.budget import Deadline
from planner.core.metrics import Metric, distance
from planner.core.pathcheck import check_path
from planner.files.problem_file import load_problem
from planner.inspection.legs import LegPlanner
from planner.inspection.prm_legs import Estimate, PrmLegOptions, PrmLegs
from planner.inspection.tour import TourOptions, plan_viewpoint_tour
from planner.motion.roadmap import Roadmap, RoadmapOptions
from planner.motion.space import JointSpace

ROOT = Path(__file__).resolve().parents[2]
#: A small roadmap: the tests run on counts, and a few hundred nodes join most legs.
SMALL = RoadmapOptions(samples=300, gaussian=150, bridge=30)


@pytest.fixture(scope="module")
def cluttered():
    problem = load_problem(ROOT / "problems" / "cluttered_inspection.json")
    qs = JointSpace(problem.arm).sampler(np.random.default_rng(5)).uniform(6000)
    return problem, qs[problem.validity.is_valid(qs)]


def _legs(problem, seed: int = 0, **kw) -> PrmLegs:
    return PrmLegs(problem, PrmLegOptions(roadmap=SMALL, **kw), np.random.default_rng(seed))


def _joins(problem, path, a, b) -> bool:
    """``path`` runs from ``a`` to ``b`` exactly and the independent checker accepts it."""
    if not (np.array_equal(path[0], a) and np.array_equal(path[-1], b)):
        return False
    return check_path(problem.with_endpoints(path[0], None), path).valid


def test_options_are_checked():
    for bad in ({"attach": 0}, {"connect_searches": 0}, {"quick_searches": -1}, {"grow_batches": -1},
                {"grow_scale": 0.0}, {"attach": True}, {"roadmap": {"samples": 10}}, {"shortcut_rounds": -1},
                {"estimate": "exact"}):
        with pytest.raises(ValueError):
            PrmLegOptions(**bad)


def test_roadmap_of_another_metric_is_refused(cluttered):
    problem, _ = cluttered
    other = Roadmap(problem, RoadmapOptions(metric=Metric.CSPACE), np.random.default_rng(0))
    with pytest.raises(ValueError, match="cspace"):
        PrmLegs(problem, rng=np.random.default_rng(0), roadmap=other)


@pytest.mark.parametrize("hubs", [True, False])
def test_legs_are_valid_and_costs_are_their_true_costs(cluttered, hubs):
    problem, qs = cluttered
    legs = _legs(problem, hubs=hubs)
    assert isinstance(legs, LegPlanner)
    a, b = qs[:30], qs[30:60]
    direct_ok = problem.motion.motions_valid(a, b)
    assert not direct_ok.all()  # some legs need the roadmap
    joined = 0
    for k in range(len(a)):
        path = legs.connect(a[k], b[k], Deadline())
        if path is None:
            continue
        joined += 1
        assert _joins(problem, path, a[k], b[k])
        if direct_ok[k]:
            assert len(path) == 2
        cost = legs.costs(a[k][None], b[k][None])[0, 0]
        assert cost == pytest.approx(problem.path_cost(path), rel=1e-9)
    assert joined >= len(a) - 2
    assert legs.direct + legs.quick_joined + legs.searched == joined
    assert legs.direct == int(direct_ok.sum()) and legs.quick_joined + legs.searched > 0


@pytest.mark.parametrize("hubs", [True, False])
def test_costs_bound_straight_line_and_are_symmetric(cluttered, hubs):
    problem, qs = cluttered
    legs = _legs(problem, hubs=hubs)
    c = legs.costs(qs[:5], qs)
    straight = distance(problem.arm, qs[:5, None, :], qs[None, :, :], problem.cost_metric)
    finite = np.isfinite(c)
    assert finite.mean() > 0.9
    assert (c[finite] >= straight[finite] * (1 - 1e-12)).all()
    assert (c[np.arange(5), np.arange(5)] == 0).all()
    assert (c[finite] > straight[finite] * 1.01).any()  # roadmap detours, not straight lines
    for i, j in ((0, 7), (3, 11), (5, 2)):  # each direction on its own fresh legs (same roadmap seed)
        ij = _legs(problem, hubs=hubs).costs(qs[i:i + 1], qs[j:j + 1])[0, 0]
        ji = _legs(problem, hubs=hubs).costs(qs[j:j + 1], qs[i:i + 1])[0, 0]
        assert ij == pytest.approx(ji, rel=1e-9) or (np.isinf(ij) and np.isinf(ji))


def test_line_estimate_is_the_straight_line_until_a_leg_is_joined(cluttered):
    problem, qs = cluttered
    legs = _legs(problem, estimate=Estimate.LINE)
    straight = distance(problem.arm, qs[:3, None, :], qs[None, 3:40, :], problem.cost_metric)
    np.testing.assert_allclose(legs.costs(qs[:3], qs[3:40]), straight)
    k = 3 + int(np.flatnonzero(~problem.motion.motions_valid(np.repeat(qs[:1], 37, axis=0), qs[3:40]))[0])
    path = legs.connect(qs[0], qs[k], Deadline())
    assert path is not None and len(path) > 2
    assert legs.costs(qs[:1], qs[k][None])[0, 0] == pytest.approx(problem.path_cost(path))
    assert problem.path_cost(path) > straight[0, k - 3]


def test_quick_is_bounded_by_its_search_count(cluttered):
    problem, qs = cluttered
    a, b = qs[:40], qs[40:80]
    direct_ok = problem.motion.motions_valid(a, b)
    only_direct = _legs(problem, quick_searches=0).quick(a, b)
    assert [p is not None for p in only_direct] == list(direct_ok)
    legs = _legs(problem)
    quick = legs.quick(a, b)
    assert legs.grown == 0 and legs.stats.searches <= legs.options.quick_searches * int((~direct_ok).sum())
    assert sum(p is not None for p in quick) > int(direct_ok.sum())
    for k, path in enumerate(quick):
        if path is not None:
            assert _joins(problem, path, a[k], b[k])


def test_expired_deadline_makes_only_the_cheap_attempts(cluttered):
    problem, qs = cluttered
    legs = _legs(problem, quick_searches=0)
    k = int(np.flatnonzero(~problem.motion.motions_valid(qs[:40], qs[40:80]))[0])
    assert legs.connect(qs[k], qs[40 + k], Deadline.until(0.0)) is None
    deadline = Deadline()
    deadline.cancel()
    assert legs.connect(qs[k], qs[40 + k], deadline) is None
    assert legs.grown == 0 and legs.stats.searches == 0


def test_same_seed_same_legs(cluttered):
    problem, qs = cluttered
    runs = []
    for _ in range(2):
        legs = _legs(problem, seed=7, quick_searches=1)
        paths = [legs.connect(qs[k], qs[k + 50], Deadline()) for k in range(12)]
        runs.append((legs.roadmap.nodes.copy(), paths, legs.costs(qs[:4], qs[:200])))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    for p, q in zip(runs[0][1], runs[1][1]):
        assert (p is None and q is None) or np.array_equal(p, q)
    np.testing.assert_array_equal(runs[0][2], runs[1][2])
    other = _legs(problem, seed=8)
    assert not np.array_equal(other.roadmap.nodes, runs[0][0])


def test_a_sparse_roadmap_grows_for_a_leg(cluttered):
    problem, qs = cluttered
    tiny = RoadmapOptions(samples=20, gaussian=0, bridge=0, focus=100)
    legs = PrmLegs(problem, PrmLegOptions(roadmap=tiny, quick_searches=0, grow_batches=3, grow_scale=4.0),
                   np.random.default_rng(1))
    k = int(np.flatnonzero(~problem.motion.motions_valid(qs[:40], qs[40:80]))[0])
    before = len(legs.roadmap)
    path = legs.connect(qs[k], qs[40 + k], Deadline())
    assert legs.grown >= 1 and len(legs.roadmap) > before
    assert path is not None and _joins(problem, path, qs[k], qs[40 + k])


def test_an_added_path_prices_its_motions_and_carries_routes(cluttered):
    problem, qs = cluttered
    donor = _legs(problem, seed=3)
    k = int(np.flatnonzero(~problem.motion.motions_valid(qs[:40], qs[40:80]))[0])
    path = donor.connect(qs[k], qs[40 + k], Deadline())
    assert path is not None and len(path) > 2
    legs = _legs(problem, seed=4)
    before = legs.costs(path[:1], path[-1:])[0, 0]
    legs.add_path(path)
    steps = distance(problem.arm, path[:-1], path[1:], problem.cost_metric)
    np.testing.assert_allclose(legs.costs(path[:-1], path[1:]).diagonal(), steps)
    through = legs.costs(path[:1], path[-1:])[0, 0]
    assert through <= problem.path_cost(path) * (1 + 1e-9)
    assert through <= before
    assert legs.quick(path[:1], path[1:2])[0].shape == (2, problem.arm.n_joints)


def test_prebuilt_roadmap_is_shared(cluttered):
    problem, qs = cluttered
    roadmap = Roadmap.build(problem, SMALL, np.random.default_rng(2))
    nodes = len(roadmap)
    legs = PrmLegs(problem, PrmLegOptions(), np.random.default_rng(0), roadmap=roadmap)
    assert legs.roadmap is roadmap
    path = legs.connect(qs[0], qs[1], Deadline())
    assert path is not None and _joins(problem, path, qs[0], qs[1])
    assert (len(roadmap) > nodes) == bool(legs.grown)  # the legs grew the roadmap passed in, not their own


def _tour(problem, seed: int):
    rng = np.random.default_rng(seed)
    legs = PrmLegs(problem, PrmLegOptions(roadmap=SMALL), rng)
    return plan_viewpoint_tour(problem, TourOptions(max_iterations=6, max_time_s=120.0), rng, legs=legs), legs


def test_tour_on_roadmap_legs_reaches_checked_coverage(cluttered):
    problem, _ = cluttered
    result, legs = _tour(problem, 0)
    report = check_path(problem, result.path)
    assert report.valid, report.problems
    assert report.coverage == pytest.approx(result.coverage)
    assert report.coverage >= 0.9
    assert result.extra["progress"][-1][1] == pytest.approx(report.coverage)
    assert legs.direct > 0 and legs.quick_joined + legs.searched > 0  # the roadmap joined some legs
    again, _ = _tour(problem, 0)
    np.testing.assert_array_equal(again.path, result.path)
