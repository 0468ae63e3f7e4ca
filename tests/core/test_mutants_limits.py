"""Joint limits on the LAST joint: every other limited-arm test limits joint 0 or 1, so a limit
check that skips the last joint passed them all.

Every state checker (the batch test, the clearance-returning check, the one-state test, its
reason, the motion checker, the independent path checker and the shapely reference) must refuse
a configuration whose last joint is outside its limits, and accept it inside.
"""

from __future__ import annotations

import numpy as np
import pytest

from planner.core import reference
from planner.core.arm import Arm
from planner.core.pathcheck import IssueKind, check_path
from planner.core.problem import Problem
from planner.core.validity import ArmValidity
from planner.core.world import World

#: Limit of the last joint (radians).
LO, HI = -0.5, 0.5
WORLD = World(bounds=(0.0, 0.0, 300.0, 300.0))


def _arm(n: int) -> Arm:
    limits = (None,) * (n - 1) + ((LO, HI),)
    return Arm(links=(30.0,) * n, base=(150.0, 150.0), range=None, joint_limits=limits)


@pytest.mark.parametrize("n", [2, 3, 4])
def test_the_last_joint_limit_is_enforced_by_every_state_check(n: int) -> None:
    arm = _arm(n)
    v = ArmValidity(arm, WORLD)
    inside = np.zeros(n)
    inside[-1] = 0.4
    q = np.array([inside, inside, inside])
    q[1, -1], q[2, -1] = HI + 0.2, LO - 0.2       # over and under the last joint's limit
    assert v.is_valid(q).tolist() == [True, False, False]
    valid, clear = v.check(q)
    assert valid.tolist() == [True, False, False] and clear[1] == clear[2] == 0.0
    for row, expect in zip(q, [True, False, False]):
        assert v.is_valid_one(row) is expect
        assert (v.first_problem(row) is None) is expect
        assert reference.is_valid(arm, WORLD, row) is expect
    assert f"joint {n - 1} angle" in v.first_problem(q[1])


def test_the_path_checker_names_the_last_joint() -> None:
    arm = _arm(3)
    start = np.array([0.0, 0.3, 0.0])
    problem = Problem(name="limited last joint", arm=arm, world=WORLD, start=start)
    path = np.array([start, [0.0, 0.3, 0.45], [0.0, 0.3, 0.9]])
    for use_reference in (False, True):
        report = check_path(problem, path, reference=use_reference)
        assert report.valid_waypoints.tolist() == [True, True, False]
        (issue,) = report.issues
        assert (issue.kind, issue.waypoint, issue.joint) == (IssueKind.JOINT_LIMIT, 2, 2)


def test_the_motion_checker_refuses_a_motion_out_of_the_last_joints_limits() -> None:
    arm = _arm(3)
    problem = Problem(name="limited last joint", arm=arm, world=WORLD, start=np.zeros(3))
    a, b = np.array([0.0, 0.3, 0.45]), np.array([0.0, 0.3, -0.45])
    assert problem.motion.motion_valid(a, b)
    assert not problem.motion.motion_valid(a, np.array([0.0, 0.3, 0.6]))
