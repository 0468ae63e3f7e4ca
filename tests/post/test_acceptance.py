"""The one acceptance rule of post-processing, built on the independent path checker."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from planner.core.arm import Arm
from planner.core.metrics import interpolate
from planner.core.pathcheck import check_path
from planner.core.problem import Goal, Inspection, Problem
from planner.core.world import World
from planner.post.acceptance import AcceptanceRule

#: Waypoints of the straight test path.
WAYPOINTS = 9
#: Distance (workspace units) of the inspection point in front of the viewing waypoint's camera.
POINT_DISTANCE = 30.0


@pytest.fixture(scope="module")
def viewing() -> tuple[Problem, np.ndarray]:
    """An empty world with a configuration goal and one inspection point that only the middle
    waypoint of a straight path sees; returns the problem and the path."""
    arm = Arm(links=(80.0, 70.0, 40.0, 40.0), base=(300.0, 300.0))
    start, goal_q = np.array([0.0, 0.3, 0.2, -0.2]), np.array([1.2, 0.6, -0.4, 0.3])
    path = interpolate(arm, start, goal_q, np.linspace(0.0, 1.0, WAYPOINTS))
    view = path[WAYPOINTS // 2]
    heading = float(arm.heading(view))
    point = arm.end_effector(view) + POINT_DISTANCE * np.array([math.cos(heading), math.sin(heading)])
    problem = Problem(name="viewing", arm=arm, world=World(bounds=(0.0, 0.0, 600.0, 600.0)), start=start,
                      goal=Goal(position=arm.end_effector(goal_q), config=goal_q),
                      inspection=Inspection(points=point[None]))
    assert check_path(problem, path).coverage == 1.0
    return problem, path


def test_the_input_is_acceptable_and_fixes_what_must_be_seen(viewing):
    problem, path = viewing
    rule, verdict = AcceptanceRule.for_input(problem, path)
    reference = check_path(problem, path, reference=True)  # shapely predicates, not the rule's checker
    assert verdict.ok and reference.valid and verdict.report.seen == reference.seen
    assert rule.required.tolist() == [0]
    assert rule.required_mask.tolist() == [True]


def test_losing_a_seen_point_is_rejected(viewing):
    problem, path = viewing
    rule, _ = AcceptanceRule.for_input(problem, path)
    direct = path[[0, -1]]
    assert check_path(problem, direct).valid
    assert "no longer seen" in rule.judge(direct).why
    assert rule.judge(path[[0, WAYPOINTS // 2, -1]]).ok


def test_missing_the_goal_or_the_start_is_rejected(viewing):
    problem, path = viewing
    rule, _ = AcceptanceRule.for_input(problem, path)
    assert "goal" in rule.judge(path[:-1]).why
    assert "start" in rule.judge(path[1:]).why
    assert rule.judge(path[:0]).why == "empty path"


def test_an_invalid_waypoint_is_rejected_with_the_checkers_reason(viewing):
    problem, path = viewing
    rule, _ = AcceptanceRule.for_input(problem, path)
    bad = path.copy()
    bad[2, 2] += math.pi                     # folds links 2 and 3 onto each other
    report = check_path(problem, bad)
    assert not report.valid
    assert rule.judge(bad).why == report.problems[0]


def test_a_point_unseen_by_the_input_is_not_required(viewing):
    problem, path = viewing
    extra = dataclasses.replace(problem, inspection=Inspection(points=np.vstack((problem.inspection.points,
                                                                                 [[5.0, 5.0]]))))
    rule, verdict = AcceptanceRule.for_input(extra, path)
    assert verdict.ok and rule.required.tolist() == [0]
