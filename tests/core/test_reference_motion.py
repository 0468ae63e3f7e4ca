"""The reference diagnosis and motion check (:mod:`planner.core.reference`) against the fast code.

The reference is the independent side of ``check_path(..., reference=True)``: its state
diagnosis must agree with :class:`ArmValidity` (and name the same kind of failure), its clearance
must be the fast one, and the fast motion checker must never accept a motion on which the
reference finds a colliding state or a fold.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from random_worlds import validity_ambiguous

from planner.core import reference
from planner.core.arm import Arm
from planner.core.problem import Problem
from planner.core.reference import IssueKind
from planner.core.world import World

#: What ArmValidity.first_problem says for each kind (its words, checked independently).
FAST_WORDS = {
    IssueKind.JOINT_LIMIT: "outside its limits",
    IssueKind.FOLD: "fold onto each other",
    IssueKind.OUT_OF_BOUNDS: "out of bounds",
    IssueKind.SELF_CONTACT: "collide",
    IssueKind.OBSTACLE: "touches obstacle",
}


def _random(n: int, count: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-math.pi, math.pi, size=(count, n))


@pytest.mark.parametrize("name", ["room_motion", "cluttered_motion", "snake_inspection"])
def test_state_issue_agrees_with_the_fast_checker(name: str, request: pytest.FixtureRequest) -> None:
    problem: Problem = request.getfixturevalue(name)
    arm, world = problem.arm, problem.world
    q = _random(arm.n_joints, 300, seed=5)
    valid, clear = problem.validity.check(q)
    kinds = set()
    for row, ok, c in zip(q.tolist(), valid, clear):
        if validity_ambiguous(arm, world, row):
            continue
        why = reference.state_issue(arm, world, row)
        assert (why is None) == bool(ok), (row, why)
        if why is None:
            assert reference.clearance(arm, world, row).clearance == pytest.approx(c, rel=1e-9, abs=1e-9)
        else:
            kinds.add(why.kind)
            assert FAST_WORDS[why.kind] in problem.validity.first_problem(row)
            assert why.text == problem.validity.first_problem(row)
    assert len(kinds) >= 2  # more than one kind of failure occurs


def test_state_issue_fields() -> None:
    arm = Arm(links=(10.0, 10.0, 10.0), base=(50.0, 50.0), range=None, joint_limits=(None, None, (-1.0, 1.0)))
    box = np.array([[75.0, 45.0], [90.0, 45.0], [90.0, 55.0], [75.0, 55.0]])
    world = World(bounds=(0.0, 0.0, 100.0, 100.0), obstacles=(box,))
    assert reference.state_issue(arm, world, [0.0, 0.5, 0.5]) is None
    lim = reference.state_issue(arm, world, [0.0, 0.5, 1.5])
    assert (lim.kind, lim.joint) == (IssueKind.JOINT_LIMIT, 2)
    fold = reference.state_issue(arm, world, [0.0, math.pi, 0.0])
    assert (fold.kind, fold.joint, fold.links) == (IssueKind.FOLD, 1, (0, 1))
    hit = reference.state_issue(arm, world, [0.0, 0.0, 0.0])  # reaches (80, 50): through the box
    assert (hit.kind, hit.obstacle, hit.joint) == (IssueKind.OBSTACLE, 0, 2)
    out = reference.state_issue(Arm(links=(60.0,), base=(50.0, 50.0), range=None), world, [math.pi])
    assert (out.kind, out.joint) == (IssueKind.OUT_OF_BOUNDS, 1)
    curl = Arm(links=(10.0, 10.0, 10.0), base=(50.0, 50.0), range=None)
    self_hit = reference.state_issue(curl, World(bounds=(0.0, 0.0, 100.0, 100.0)), [0.0, 2.2, 2.2])
    assert (self_hit.kind, self_hit.links) == (IssueKind.SELF_CONTACT, (0, 2))


@pytest.mark.parametrize(("a", "b", "fold"), [
    ([0.0, 2.9], [0.0, -2.9], 1),         # shortest arc through pi
    ([0.0, 2.9], [0.0, 1.0], None),
    ([0.0, -3.0], [0.0, 3.0], 1),         # through -pi
    ([0.0, 3.0 + 2 * math.pi], [0.0, 3.0 + 2 * math.pi + 0.2], 1),  # unwrapped input, still through pi
    ([0.0, 1.0], [0.0, -1.0], None),      # through 0
    ([2.9, 0.0], [-2.9, 0.0], None),      # joint 0 is absolute: it never folds
])
def test_fold_crossing_known_answers(a: list[float], b: list[float], fold: int | None) -> None:
    arm = Arm(links=(10.0, 10.0), base=(50.0, 50.0), range=None)
    assert reference.fold_crossing(arm, a, b) == fold


def test_a_limited_joint_folds_only_on_its_own_interval() -> None:
    # a limited joint moves linearly, never along the wrapped arc
    arm = Arm(links=(10.0, 10.0), base=(50.0, 50.0), range=None, joint_limits=(None, (-2.9, 3.3)))
    assert reference.fold_crossing(arm, [0.0, 2.8], [0.0, -2.8]) is None  # goes through 0
    assert reference.fold_crossing(arm, [0.0, 3.0], [0.0, 3.2]) == 1


@pytest.mark.parametrize("name", ["room_motion", "cluttered_motion"])
def test_fast_motion_checker_never_accepts_what_the_reference_rejects(name: str,
                                                                      request: pytest.FixtureRequest) -> None:
    problem: Problem = request.getfixturevalue(name)
    arm, world = problem.arm, problem.world
    q = _random(arm.n_joints, 400, seed=3)
    q = q[problem.validity.is_valid(q)][:41]
    a, b = q[:-1], 0.7 * q[:-1] + 0.3 * q[1:]  # short motions: both outcomes occur
    fast = problem.motion.motions_valid(a, b)
    outcomes = set()
    for qa, qb, ok in zip(a, b, fast):
        verdict = reference.check_motion(arm, world, qa, qb, problem.motion_options.resolution / 4)
        collides = verdict.issue is not None and verdict.issue.kind is not IssueKind.UNCERTIFIED
        outcomes.add(collides)
        if collides:
            assert not ok, (qa, qb, verdict.issue)
        if ok:
            assert verdict.issue is None and verdict.nearest.clearance > 0.0
    assert outcomes == {True, False}


def test_check_motion_certifies_a_free_motion_and_counts_states() -> None:
    arm = Arm(links=(10.0, 10.0), base=(50.0, 50.0), range=None)
    world = World(bounds=(0.0, 0.0, 100.0, 100.0))
    verdict = reference.check_motion(arm, world, [0.0, 0.0], [1.0, 0.5], resolution=1.0)
    # displacement bound 1.0 * 20 + 0.5 * 10 = 25 units: 25 steps, 26 states
    assert verdict.issue is None and verdict.states == 26
    assert verdict.nearest.clearance == pytest.approx(30.0)  # the tip is 20 from the base, 50 from the border
    assert verdict.nearest.obstacle is None and verdict.nearest.links is None
