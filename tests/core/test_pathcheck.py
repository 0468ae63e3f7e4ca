"""The independent path checker."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.core.metrics import Metric, path_cost
from planner.core.pathcheck import PathReport, check_path
from planner.core.problem import Problem

BELOW_WALL = [0.6, -0.6, 0.0, 0.0]


def test_staying_at_the_start_is_valid(room_motion: Problem) -> None:
    report = check_path(room_motion, np.stack([room_motion.start, room_motion.start]))
    assert report.valid and report.problems == []
    assert report.cost == 0.0 and report.cost_cspace == 0.0
    assert report.goal_reached is False
    assert report.coverage is None and report.seen == []
    assert report.n_waypoints == 2


def test_single_waypoint_path(room_motion: Problem) -> None:
    report = check_path(room_motion, room_motion.start[None])
    assert report.valid and report.n_waypoints == 1 and report.cost == 0.0


def test_costs_are_the_joints_and_cspace_lengths(room_motion: Problem) -> None:
    path = np.array([room_motion.start, BELOW_WALL, [0.2, 0.0, 0.0, -0.2]])
    report = check_path(room_motion, path)
    assert report.valid
    assert report.cost == pytest.approx(path_cost(room_motion.arm, path, Metric.JOINTS))
    assert report.cost_cspace == pytest.approx(path_cost(room_motion.arm, path, Metric.CSPACE))
    # hand check of the cspace length: |(-0.18, 0.18, 0, 0)| + |(-0.4, 0.6, 0, -0.2)|
    assert report.cost_cspace == pytest.approx(math.hypot(0.18, 0.18) + math.sqrt(0.16 + 0.36 + 0.04))


def test_motion_through_the_wall_is_named(room_motion: Problem) -> None:
    report = check_path(room_motion, np.stack([room_motion.start, room_motion.goal.config]))
    assert not report.valid
    assert report.problems == ["motion 0 -> 1 is not collision-free"]
    assert report.goal_reached is True  # reported even though the path is invalid


def test_invalid_waypoints_are_named_with_their_reason(room_motion: Problem) -> None:
    path = np.array([room_motion.start, [-0.5, 0.0, 0.0, 0.0], BELOW_WALL, [0.78, -0.78, math.pi, 0]])
    report = check_path(room_motion, path)
    assert not report.valid
    assert report.problems[0].startswith("waypoint 1: joint 1 at (")
    assert report.problems[1] == "waypoint 3: links 1 and 2 fold onto each other"
    # motions touching an invalid waypoint are not reported again
    assert len(report.problems) == 2


def test_path_must_start_at_the_start(room_motion: Problem) -> None:
    report = check_path(room_motion, np.array([BELOW_WALL, room_motion.start]))
    assert not report.valid
    assert report.problems == ["waypoint 0 is not the problem's start configuration"]
    # a full turn of a joint is the same configuration
    turned = room_motion.start + np.array([2 * math.pi, 0, -2 * math.pi, 0])
    assert check_path(room_motion, np.array([turned, BELOW_WALL])).valid


def test_coverage_is_reported(room_inspection: Problem) -> None:
    q = np.random.default_rng(0).uniform(-math.pi, math.pi, size=(400, 4))
    report = check_path(room_inspection, np.vstack([room_inspection.start, q]))
    seen = room_inspection.visibility.seen(np.vstack([room_inspection.start, q])).any(axis=0)
    assert report.seen == np.nonzero(seen)[0].tolist()
    assert report.coverage == pytest.approx(seen.mean())
    assert report.goal_reached is None


def test_report_dict_fields(room_inspection: Problem) -> None:
    report = check_path(room_inspection, room_inspection.start[None])
    d = report.to_dict()
    assert set(d) == {"valid", "cost", "cost_metric", "costs", "cost_cspace", "goal_reached", "coverage",
                      "seen", "n_waypoints", "problems"}
    assert d["cost_metric"] == "joints" and set(d["costs"]) == {"joints", "cspace", "ee"}
    assert isinstance(report, PathReport) and d["valid"] is True and d["goal_reached"] is None
    assert d["coverage"] == report.coverage and d["seen"] == report.seen


def test_cost_is_priced_in_the_problems_metric(room_motion: Problem) -> None:
    path = np.array([room_motion.start, room_motion.start + 0.05])
    joints = check_path(room_motion, path)
    cspace = check_path(room_motion.with_cost(Metric.CSPACE), path)
    assert joints.cost == pytest.approx(path_cost(room_motion.arm, path, Metric.JOINTS))
    assert cspace.cost == pytest.approx(path_cost(room_motion.arm, path, Metric.CSPACE))
    assert cspace.cost_metric is Metric.CSPACE and cspace.costs == joints.costs
