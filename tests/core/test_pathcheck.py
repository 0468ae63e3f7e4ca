"""The independent path checker."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.core import reference
from planner.core.metrics import Metric, path_cost
from planner.core.pathcheck import IssueKind, PathReport, check_path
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
    assert report.problems == ["motion 0 -> 1 is not collision-free: link 3 touches obstacle 0"]
    (issue,) = report.issues
    assert issue.kind is IssueKind.OBSTACLE and issue.motion == (0, 1) and issue.obstacle == 0 and issue.joint == 3
    assert issue.waypoint is None and issue.text == report.problems[0]
    assert report.goal_reached is True  # reported even though the path is invalid
    assert report.valid_waypoints.tolist() == [True, True] and report.valid_motions.tolist() == [False]


def test_invalid_waypoints_are_named_with_their_reason(room_motion: Problem) -> None:
    path = np.array([room_motion.start, [-0.5, 0.0, 0.0, 0.0], BELOW_WALL, [0.78, -0.78, math.pi, 0]])
    report = check_path(room_motion, path)
    assert not report.valid
    assert report.problems[0].startswith("waypoint 1: joint 1 at (")
    assert report.problems[1] == "waypoint 3: links 1 and 2 fold onto each other"
    # motions touching an invalid waypoint are not reported again
    assert len(report.problems) == 2
    bounds, fold = report.issues
    assert (bounds.kind, bounds.waypoint, bounds.joint) == (IssueKind.OUT_OF_BOUNDS, 1, 1)
    assert (fold.kind, fold.waypoint, fold.joint, fold.links) == (IssueKind.FOLD, 3, 2, (1, 2))
    assert report.valid_waypoints.tolist() == [True, False, True, False]
    assert report.valid_motions.tolist() == [False, False, False]


def test_path_must_start_at_the_start(room_motion: Problem) -> None:
    report = check_path(room_motion, np.array([BELOW_WALL, room_motion.start]))
    assert not report.valid
    assert report.problems == ["waypoint 0 is not the problem's start configuration"]
    # a full turn of a joint is the same configuration
    turned = room_motion.start + np.array([2 * math.pi, 0, -2 * math.pi, 0])
    assert check_path(room_motion, np.array([turned, BELOW_WALL])).valid


def test_coverage_is_reported(room_inspection: Problem) -> None:
    q = np.random.default_rng(0).uniform(-math.pi, math.pi, size=(400, 4))
    path = np.vstack([room_inspection.start, q])
    report = check_path(room_inspection, path)
    # against the plain shapely visibility, not the Visibility code check_path is built on
    arm, world, points = room_inspection.arm, room_inspection.world, room_inspection.inspection.points
    expect = [i for i, p in enumerate(points) if any(reference.sees(arm, world, row, p) for row in path)]
    assert 0 < len(expect) < len(points)
    assert report.seen == expect
    assert report.coverage == pytest.approx(len(expect) / len(points))
    assert report.goal_reached is None
    ref = check_path(room_inspection, path, reference=True)
    assert ref.seen == expect and ref.coverage == report.coverage


def test_report_dict_fields(room_inspection: Problem) -> None:
    report = check_path(room_inspection, room_inspection.start[None])
    d = report.to_dict()
    assert set(d) == {"valid", "cost", "cost_metric", "costs", "cost_cspace", "goal_reached", "coverage",
                      "seen", "n_waypoints", "problems", "issues"}
    assert d["issues"] == [] and d["problems"] == []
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


# ---------------------------------------------------------------------- goal, empty, first-only
def test_goal_counts_only_at_the_last_waypoint(room_motion: Problem) -> None:
    goal = room_motion.goal.config
    # a valid path that reaches the goal configuration and then leaves it
    through = np.array([goal, goal + np.array([0.0, 0.0, 0.0, -0.3])])
    assert room_motion.goal_reached(through).tolist() == [True, False]
    problem = room_motion.with_endpoints(goal, room_motion.goal)
    report = check_path(problem, through)
    assert report.valid, report.problems
    assert report.goal_reached is False
    assert check_path(problem, through[::-1]).goal_reached is True
    assert check_path(problem, through, reference=True).goal_reached is False


def test_empty_path_is_an_invalid_report(room_motion: Problem, room_inspection: Problem) -> None:
    report = check_path(room_motion, np.zeros((0, 4)))
    assert not report.valid and report.problems == ["the path is empty"]
    assert report.issues[0].kind is IssueKind.EMPTY
    assert report.n_waypoints == 0 and report.cost == 0.0 and report.goal_reached is False
    assert report.valid_waypoints.shape == (0,)
    inspection = check_path(room_inspection, np.zeros((0, 4)), reference=True)
    assert not inspection.valid and inspection.coverage == 0.0 and inspection.seen == []


def test_wrong_arity_is_a_value_error(room_motion: Problem) -> None:
    with pytest.raises(ValueError, match="shape"):
        check_path(room_motion, np.zeros((3, 5)))
    with pytest.raises(ValueError, match="finite"):
        check_path(room_motion, np.array([room_motion.start, [0.0, math.nan, 0.0, 0.0]]))


def test_first_only_stops_at_the_first_problem(room_motion: Problem) -> None:
    path = np.array([BELOW_WALL, [-0.5, 0.0, 0.0, 0.0], room_motion.start, room_motion.goal.config])
    full = check_path(room_motion, path)
    first = check_path(room_motion, path, first_only=True)
    assert len(full.problems) == 3  # start, waypoint 1, motion 2 -> 3
    assert first.problems == full.problems[:1] and not first.valid
    assert first.valid_motions is None  # not checked: the verdict was already known
    np.testing.assert_array_equal(first.valid_waypoints, full.valid_waypoints)
    assert full.valid_motions.tolist() == [False, False, False]
    # a path whose only problem is a motion: the motion is found and named
    one = check_path(room_motion, path[2:].copy(), first_only=True)
    assert len(one.issues) == 1 and one.issues[0].kind is IssueKind.OBSTACLE and one.issues[0].motion == (0, 1)
    assert one.valid_motions.tolist() == [False]


# ---------------------------------------------------------------------- folds
def _two_link_problem() -> Problem:
    from planner.core.arm import Arm
    from planner.core.world import World

    arm = Arm(links=(10.0, 10.0), base=(50.0, 50.0), range=None)
    return Problem(name="two links", arm=arm, world=World(bounds=(0.0, 0.0, 100.0, 100.0)),
                   start=np.array([0.0, 2.9]))


@pytest.mark.parametrize("use_reference", [False, True])
def test_a_joint_folding_through_pi_is_named(use_reference: bool) -> None:
    problem = _two_link_problem()
    # 2.9 -> -2.9 along the shortest arc passes through pi: link 1 folds back over link 0
    path = np.array([[0.0, 2.9], [0.3, -2.9], [0.3, 0.0]])
    report = check_path(problem, path, reference=use_reference)
    assert report.valid_waypoints.all()
    assert report.valid_motions.tolist() == [False, True]
    (issue,) = report.issues
    assert issue.kind is IssueKind.FOLD and issue.motion == (0, 1) and issue.joint == 1 and issue.links == (0, 1)
    assert issue.text.startswith("motion 0 -> 1 is not valid: joint 1 folds through +-pi")
    # the long way round (through 0) does not fold
    around = np.array([[0.0, 2.9], [0.0, 1.0], [0.0, -1.0], [0.0, -2.9]])
    assert check_path(problem, around, reference=use_reference).valid


def test_uncertified_motion_names_the_nearest_obstacle() -> None:
    from planner.core.arm import Arm
    from planner.core.motion_check import MotionOptions
    from planner.core.world import World

    # a one-link arm sweeping past a box corner with a tiny gap: no sampled state collides, but
    # with no subdivisions allowed neither checker can certify the sweep
    arm = Arm(links=(10.0,), base=(0.0, 0.0), range=None)
    gap = 1e-3
    corner = 10.0 + gap
    world = World(bounds=(-20.0, -20.0, 20.0, 20.0),
                  obstacles=(np.array([[corner * math.cos(0.5), corner * math.sin(0.5)],
                                       [15.0, 15.0 * math.tan(0.5)], [15.0, 12.0]]),))
    problem = Problem(name="gap", arm=arm, world=world, start=np.array([0.0]),
                      motion_options=MotionOptions(resolution=50.0, max_subdivisions=0))
    report = check_path(problem, np.array([[0.0], [1.0]]))
    (issue,) = report.issues
    assert issue.kind is IssueKind.UNCERTIFIED and issue.obstacle == 0 and issue.motion == (0, 1)
    assert issue.clearance == pytest.approx(gap, abs=2e-3)
    assert issue.text.startswith("motion 0 -> 1: could not certify: passes within 0.001")
    assert issue.text.endswith("of obstacle 0")
    # the reference mode certifies it (it bisects) and reports how close it came
    ref = check_path(problem, np.array([[0.0], [1.0]]), reference=True)
    assert ref.valid and ref.min_clearance == pytest.approx(gap, abs=1e-6)
