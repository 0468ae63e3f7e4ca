"""The plan pipeline: plan -> post-process -> re-check, one budget, one success rule."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import pytest

from planner.app.pipeline import PLAN_SHARE, default_kind, plan, target_coverage
from planner.app.registry import PlannerKind
from planner.core.budget import Deadline
from planner.core.pathcheck import check_path
from planner.core.problem import Problem
from planner.core.result import PlanResult, Status

ITERATIONS = {"max_iterations": 20_000, "max_time_s": 600.0}


def test_default_kind_follows_the_problem(room_motion: Problem, room_inspection: Problem) -> None:
    assert default_kind(room_motion) is PlannerKind.RRT_CONNECT
    assert default_kind(room_inspection) is PlannerKind.VIEWPOINT_TOUR
    assert target_coverage(room_motion, {}) is None
    assert target_coverage(room_inspection, {"coverage": 0.5}) == 0.5
    assert target_coverage(room_inspection, {}) == room_inspection.inspection.coverage


def test_plan_post_processes_and_rechecks(room_motion: Problem) -> None:
    raw = plan(room_motion, "rrt-connect", ITERATIONS, seed=3, post=None)
    out = plan(room_motion, "rrt-connect", ITERATIONS, seed=3, post="shortcut")
    assert raw.smoothing is None and out.smoothing is not None
    assert out.raw_cost == pytest.approx(raw.result.cost)
    independent = check_path(room_motion, out.result.path)
    assert out.check.valid and independent.valid and independent.goal_reached
    assert out.result.cost == pytest.approx(independent.cost) and out.result.cost <= raw.result.cost
    assert out.success and out.agrees
    data = out.path_file()
    assert data["raw_cost"] == pytest.approx(raw.result.cost) and data["cost_metric"] == "joints"


def test_the_scenes_metric_prices_the_result(room_motion: Problem) -> None:
    out = plan(room_motion.with_cost("cspace"), "rrt-connect", ITERATIONS, seed=3, post=None)
    assert out.result.cost_metric.value == "cspace"
    assert out.result.cost == pytest.approx(check_path(room_motion.with_cost("cspace"), out.result.path).cost)


def _fake(status: Status, path: np.ndarray, seen: Mapping[str, Any] | None = None):
    def planner_fn(problem: Problem, kind: str, options: Mapping[str, Any], seed: int,
                   deadline: Deadline | None = None) -> PlanResult:
        planner_fn.deadline = deadline
        return PlanResult(path=path, status=status, cost=0.0, iterations=1, time_s=0.0, tree_size=1,
                          reason="fake", extra=dict(seen or {}))
    planner_fn.deadline = None
    return planner_fn


def test_success_is_the_checkers_verdict_not_the_planners_claim(room_motion: Problem) -> None:
    stay = room_motion.start[None]  # valid, but does not reach the goal
    out = plan(room_motion, "fake", {}, post=None, planner_fn=_fake(Status.SOLVED, stay))
    assert out.check.valid and not out.success and not out.agrees
    empty = plan(room_motion, "fake", {}, post=None, planner_fn=_fake(Status.TIMEOUT, np.zeros((0, 4))))
    assert empty.check is None and not empty.success and empty.agrees


def test_planning_gets_its_share_of_the_deadline(room_motion: Problem) -> None:
    fake = _fake(Status.TIMEOUT, np.zeros((0, 4)))
    deadline = Deadline.after(100.0)
    plan(room_motion, "fake", {}, post="shortcut", planner_fn=fake, deadline=deadline)
    assert fake.deadline.remaining() == pytest.approx(PLAN_SHARE * 100.0, abs=0.5)
    plan(room_motion, "fake", {}, post=None, planner_fn=fake, deadline=deadline)
    assert fake.deadline.at == deadline.at  # no post-processing: all of it


def test_a_cancelled_deadline_marks_the_result_interrupted_and_skips_post(room_motion: Problem) -> None:
    deadline = Deadline()
    deadline.cancel("interrupted (SIGINT)")
    fake = _fake(Status.TIMEOUT, np.vstack((room_motion.start, room_motion.start)))
    out = plan(room_motion, "fake", {}, post="all", planner_fn=fake, deadline=deadline)
    assert out.result.status is Status.INTERRUPTED and out.smoothing is None
    assert out.result.reason.startswith("interrupted (SIGINT)")
    assert out.path_file()["status"] == "interrupted"


def test_budget_hit_reaches_the_path_file(room_motion: Problem) -> None:
    fake = _fake(Status.TIMEOUT, room_motion.start[None], {"budget_hit": "time"})
    out = plan(room_motion, "fake", {}, post=None, planner_fn=fake)
    assert out.budget_hit == "time" and out.path_file()["budget_hit"] == "time"
    assert plan(room_motion, "rrt-connect", ITERATIONS, seed=1, post=None).budget_hit is None


def test_cost_is_infinite_without_a_path(room_motion: Problem) -> None:
    out = plan(room_motion, "rrt-connect", {"max_iterations": 1, "max_time_s": 600.0}, seed=0, post="all")
    assert out.result.status is Status.TIMEOUT and math.isinf(out.result.cost) and out.check is None
