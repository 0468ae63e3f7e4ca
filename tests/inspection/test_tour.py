"""Viewpoint-first inspection planner: the whole anytime pipeline re-checked independently."""

from __future__ import annotations

import dataclasses
import itertools
from pathlib import Path

import numpy as np
import pytest
from progress_checks import assert_ranked_progress

from planner.core.budget import Deadline
from planner.core.metrics import Metric
from planner.core.pathcheck import check_path
from planner.core.problem import Goal, Inspection
from planner.core.result import Status
from planner.files.problem_file import load_problem
from planner.inspection.legs import DirectOrConnect, LegPlanner
from planner.inspection.routing import RouteMethod
from planner.inspection.tour import LegMode, TourOptions, plan_viewpoint_tour

ROOT = Path(__file__).resolve().parents[2]

#: Caps generous enough that only the counts bind (reproducible runs).
SLOW_OK = {"max_time_s": 600.0, "connect_time_s": 60.0, "smooth_time_s": 60.0}
#: A small count budget: a few rounds on the room.
SMALL = {"max_iterations": 3, "first_samples": 1000, "random_samples": 500, "ik_per_round": 16, **SLOW_OK}


@pytest.fixture(scope="module")
def room():
    return load_problem(ROOT / "problems" / "room_inspection.json")


def test_full_coverage_room_checked_independently(room):
    res = plan_viewpoint_tour(room, TourOptions(**SMALL), np.random.default_rng(0))
    assert res.solved, res.reason
    rep = check_path(room, res.path, reference=True)  # shapely predicates, not the planner's Visibility
    assert rep.valid, rep.problems
    assert rep.coverage == 1.0 == res.coverage
    assert list(res.seen) == rep.seen
    assert "budget_hit" not in res.extra


def test_progress_is_monotone_and_ends_at_the_returned_path(room):
    res = plan_viewpoint_tour(room, TourOptions(**SMALL), np.random.default_rng(1))
    prog = res.extra["progress"]
    assert len(prog) >= 2
    assert_ranked_progress(prog)
    rep = check_path(room, res.path)
    assert prog[-1][1] == pytest.approx(rep.coverage)
    assert prog[-1][2] == pytest.approx(rep.cost)
    assert prog[0][1] == pytest.approx(check_path(room, room.start[None]).coverage)  # the start, at once


def test_past_a_target_below_full_coverage_only_cost_counts(room):
    """Coverage first up to the target, then cost alone: a cheaper path that still reaches the
    target replaces one that sees more (seed 2 does so: 248.9 at 14 of 28 points, where counting
    every point kept 307.9 at 16)."""
    target, dropped = 0.5, False
    for seed in (0, 1, 2):
        res = plan_viewpoint_tour(room, TourOptions(coverage=target, **SMALL), np.random.default_rng(seed))
        rep = check_path(room, res.path)
        assert res.solved and rep.valid, res.reason
        assert rep.coverage >= target
        prog = res.extra["progress"]
        reached = next(i for i, (_, c, _) in enumerate(prog) if c >= target)
        assert_ranked_progress(prog[:reached + 1])          # below the target: coverage first
        for (_, c0, k0), (_, c1, k1) in itertools.pairwise(prog[reached:]):
            assert c1 >= target and k1 < k0                 # past it: cheaper, whatever else it sees
            dropped = dropped or c1 < c0
        assert prog[-1][1] == pytest.approx(rep.coverage) and prog[-1][2] == pytest.approx(rep.cost)
    assert dropped, "no run traded points past the target for cost"


def test_same_seed_same_path(room):
    a = plan_viewpoint_tour(room, TourOptions(**SMALL), np.random.default_rng(2))
    b = plan_viewpoint_tour(room, TourOptions(**SMALL), np.random.default_rng(2))
    np.testing.assert_array_equal(a.path, b.path)


class _CancelAfter:
    """A leg planner that cancels the run's deadline after ``n`` legs (records them)."""

    def __init__(self, inner: LegPlanner, deadline: Deadline, n: int) -> None:
        self.inner, self.deadline, self.n, self.legs = inner, deadline, n, 0

    def costs(self, sources, targets):
        return self.inner.costs(sources, targets)

    def quick(self, sources, targets):
        return self.inner.quick(sources, targets)

    def add_path(self, path):
        return self.inner.add_path(path)

    @property
    def prices_planned_legs(self):
        return self.inner.prices_planned_legs

    @property
    def searched(self):
        return self.inner.searched

    @property
    def time_capped(self):
        return self.inner.time_capped

    def connect(self, a, b, deadline):
        self.legs += 1
        if self.legs >= self.n:
            self.deadline.cancel("test")
        return self.inner.connect(a, b, deadline)


def test_cancel_returns_the_best_valid_path(room):
    deadline = Deadline()
    rng = np.random.default_rng(3)
    opts = TourOptions(**SMALL)
    legs = _CancelAfter(DirectOrConnect(room, opts.legs, rng), deadline, n=3)
    assert isinstance(legs, LegPlanner)
    res = plan_viewpoint_tour(room, opts, rng, deadline=deadline, legs=legs)
    assert res.status is Status.TIMEOUT and "stopped: test" in res.reason
    assert res.extra["budget_hit"] == "time"
    rep = check_path(room, res.path)
    assert rep.valid, rep.problems
    start_cov = check_path(room, room.start[None]).coverage
    assert rep.coverage > start_cov  # the legs planned before the cancel are kept
    assert res.extra["progress"][-1][1] == pytest.approx(rep.coverage)


def test_an_expired_deadline_returns_the_start(room):
    deadline = Deadline()
    deadline.cancel()
    res = plan_viewpoint_tour(room, TourOptions(**SMALL), np.random.default_rng(0), deadline=deadline)
    assert res.status is Status.TIMEOUT and res.extra["budget_hit"] == "time"
    assert check_path(room, res.path).valid and len(res.path) == 1


@pytest.mark.slow
def test_a_cspace_scene_gets_cspace_short_paths(room):
    """Over three seeds, the tour of the cspace-priced scene is shorter in cspace than the tour
    of the joints-priced scene (the router's own metric test is in test_routing.py)."""
    opts = TourOptions(**SMALL)
    total = {Metric.JOINTS: 0.0, Metric.CSPACE: 0.0}
    for seed in range(3):
        for metric in total:
            res = plan_viewpoint_tour(room.with_cost(metric), opts, np.random.default_rng(seed))
            rep = check_path(room, res.path)
            assert rep.valid and rep.coverage == 1.0
            total[metric] += rep.costs["cspace"]
            if metric is Metric.CSPACE:
                assert res.cost == pytest.approx(rep.costs["cspace"])  # priced in the scene's metric
    assert total[Metric.CSPACE] < total[Metric.JOINTS]


@pytest.mark.parametrize("kwargs", [{"route": RouteMethod.GREEDY}, {"leg_mode": LegMode.ROADMAP},
                                    {"leg_mode": LegMode.PRM}])
def test_other_modes_give_valid_paths(room, kwargs):
    res = plan_viewpoint_tour(room, TourOptions(**{**SMALL, **kwargs}), np.random.default_rng(5))
    rep = check_path(room, res.path)
    assert rep.valid, rep.problems
    assert rep.coverage >= 0.9


@pytest.mark.slow
def test_partial_coverage(room):
    res = plan_viewpoint_tour(room, TourOptions(coverage=0.5, **SMALL), np.random.default_rng(2))
    assert res.solved
    rep = check_path(room, res.path)
    assert rep.valid and rep.coverage >= 0.5


def test_unseeable_points_are_reported(room):
    # a point inside the wall and one far beyond reach + range cannot be seen by any config
    pts = np.vstack((room.inspection.points[:3], [[90.0, 150.0], [298.0, 298.0]]))
    problem = dataclasses.replace(room, inspection=Inspection(points=pts))
    res = plan_viewpoint_tour(problem, TourOptions(**SMALL), np.random.default_rng(0))
    assert not res.solved
    assert 3 in res.extra["unseeable_points"]
    rep = check_path(problem, res.path)
    assert rep.valid and set(rep.seen) >= {0, 1, 2}
    assert "no viewpoint" in res.reason


def test_unseeable_points_are_reported_without_building_a_viewpoint_solver(room, monkeypatch):
    # one round and no IK (it starts after round 1): reporting what cannot be seen must not build
    # the viewpoint solver (a fraction of a second, spent after the run's deadline)
    pts = np.vstack((room.inspection.points[:3], [[90.0, 150.0]]))
    problem = dataclasses.replace(room, inspection=Inspection(points=pts))

    def no_solver(*args, **kwargs):
        raise AssertionError("a viewpoint solver was built")

    monkeypatch.setattr("planner.inspection.tour.get_solver", no_solver)
    res = plan_viewpoint_tour(problem, TourOptions(**{**SMALL, "max_iterations": 1}), np.random.default_rng(0))
    assert res.extra["unseeable_points"] == [3] and res.extra["viewpoint_solves"] == 0


@pytest.mark.parametrize("kwargs", [{"coverage": 0.0}, {"ik_per_point": 0}, {"connect_time_s": 0.0},
                                    {"max_iterations": 0}, {"random_samples": -1}, {"local_sigma": -1.0},
                                    {"min_improvement": 1.0}, {"route": "nope"}, {"leg_mode": "nope"},
                                    {"roadmap_connect_iterations": 0}, {"roadmap_final_neighbours": 0}])
def test_bad_options(kwargs):
    with pytest.raises(ValueError):
        TourOptions(**kwargs)


def test_roadmap_searches_use_their_own_iteration_budget(room):
    """The roadmap's fallback searches between components get ``roadmap_connect_iterations``;
    the direct leg planner keeps ``connect_iterations``."""
    from planner.inspection.tour import _TourRun

    options = TourOptions(connect_iterations=300, roadmap_connect_iterations=7)
    deadline = Deadline.until(float("inf"))
    direct = _TourRun(room, replace_mode(options, LegMode.DIRECT), np.random.default_rng(0), 0.0, deadline, None)
    direct._pick_legs(1.0)
    assert direct.legs.options.connect_iterations == 300
    roadmap = _TourRun(room, options, np.random.default_rng(0), 0.0, deadline, None)
    roadmap._pick_legs(1.0)
    assert roadmap.leg_mode is LegMode.ROADMAP
    assert roadmap.legs.fallback.options.connect_iterations == 7


def replace_mode(options: TourOptions, mode: LegMode) -> TourOptions:
    return dataclasses.replace(options, leg_mode=mode)


def test_no_inspection_points_is_a_failed_result():
    problem = load_problem(ROOT / "problems" / "room_motion.json")
    res = plan_viewpoint_tour(problem, TourOptions(), np.random.default_rng(0))
    assert res.status is Status.FAILED and "no inspection points" in res.reason
    assert len(res.path) == 0 and res.planner == "viewpoint-tour"


def test_a_run_without_valid_samples_returns(room, monkeypatch):
    """No valid random state: every round still ends, a result comes back."""
    problem = dataclasses.replace(room)  # its own checkers: the patch stays local
    calls: list[int] = []

    def is_valid(q):
        q = np.atleast_2d(q)
        calls.append(len(q))
        return np.zeros(len(q), dtype=bool)

    monkeypatch.setattr(problem.validity, "is_valid", is_valid)
    opts = TourOptions(ik_per_round=3, random_samples=100, max_iterations=2, connect_iterations=20, smooth=False,
                       **SLOW_OK)
    res = plan_viewpoint_tour(problem, opts, np.random.default_rng(0))
    assert res.status in (Status.SOLVED, Status.TIMEOUT)
    assert len(res.path) >= 1 and len(calls) >= 2


def test_connection_sub_problems_share_the_built_checkers(room):
    b = room.start + 0.1
    sub = room.with_endpoints(room.start, Goal(position=room.arm.end_effector(b), config=b))
    assert sub.validity is room.validity and sub.motion is room.motion
    assert sub.inspection is None and sub.n_points == 0 and sub.goal.config is b
    assert sub.arm is room.arm and sub.world is room.world
