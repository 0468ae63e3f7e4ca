"""Inverse kinematics of an end-effector position (planner/ik.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.core.arm import Arm
from planner.core.metrics import Metric, distance
from planner.core.problem import Problem
from planner.core.world import World
from planner.motion.ik import IkOptions, dls_iterate, solve_position
from planner.motion.space import JointSpace


def _free_problem(arm: Arm) -> Problem:
    return Problem(name="free", arm=arm, world=World((-300.0, -300.0, 300.0, 300.0)), start=np.zeros(arm.n_joints))


def test_solutions_are_valid_and_reach_the_target(cluttered_motion: Problem) -> None:
    target = cluttered_motion.goal.position
    q = solve_position(cluttered_motion, target, np.random.default_rng(0), IkOptions(max_solutions=6))
    assert 1 <= len(q) <= 6
    assert cluttered_motion.validity.is_valid(q).all()
    err = np.linalg.norm(cluttered_motion.arm.end_effector(q) - target, axis=1)
    assert (err <= 2.0).all()
    assert err.max() < 1e-6  # damped least squares converges, it does not stop at the tolerance


def test_solutions_are_distinct(cluttered_motion: Problem) -> None:
    opts = IkOptions(max_solutions=8, min_separation=0.3)
    q = solve_position(cluttered_motion, cluttered_motion.goal.position, np.random.default_rng(1), opts)
    assert len(q) >= 2
    for i in range(len(q)):
        others = np.delete(q, i, axis=0)
        assert distance(cluttered_motion.arm, q[i], others, Metric.CSPACE).min() >= 0.3


def test_reproducible_with_the_same_seed(cluttered_motion: Problem) -> None:
    target = cluttered_motion.goal.position
    a = solve_position(cluttered_motion, target, np.random.default_rng(5))
    b = solve_position(cluttered_motion, target, np.random.default_rng(5))
    assert np.array_equal(a, b)


def test_unreachable_target_gives_no_solution() -> None:
    problem = _free_problem(Arm())
    q = solve_position(problem, np.array([250.0, 0.0]), np.random.default_rng(0), IkOptions(rounds=2))
    assert q.shape == (0, 4)


def test_damped_least_squares_converges_from_random_starts() -> None:
    arm = Arm()
    space = JointSpace(arm)
    target = np.array([120.0, 90.0])
    q0 = space.sampler(np.random.default_rng(2)).uniform(200)
    q = dls_iterate(space, q0, target, IkOptions(iterations=60))
    err = np.linalg.norm(arm.end_effector(q) - target, axis=1)
    assert np.mean(err < 1e-6) > 0.95


def test_limited_joints_stay_inside_their_limits() -> None:
    arm = Arm(links=(80.0, 70.0, 40.0), joint_limits=((0.0, 1.5), (-1.0, 1.0), (-1.0, 1.0)))
    problem = _free_problem(arm)
    target = np.array([100.0, 120.0])
    q = solve_position(problem, target, np.random.default_rng(3))
    assert len(q) >= 1
    lo = np.array([0.0, -1.0, -1.0])
    hi = np.array([1.5, 1.0, 1.0])
    assert ((q >= lo) & (q <= hi)).all()
    assert np.linalg.norm(arm.end_effector(q) - target, axis=1).max() <= IkOptions().lengths(arm.reach)[0]


def test_the_steps_do_not_depend_on_the_arm_s_size() -> None:
    """Tolerance and damping scale with the reach: an arm 1/230 the size (iris_like's 0.9-unit
    reach; with the old 5-unit damping it never converged) takes the same steps."""
    big, small = Arm(), Arm(links=tuple(x / 230 for x in Arm().links))
    q0 = JointSpace(big).sampler(np.random.default_rng(4)).uniform(100)
    target = np.array([120.0, 90.0])
    q_big = dls_iterate(JointSpace(big), q0, target, IkOptions())
    q_small = dls_iterate(JointSpace(small), q0, target / 230, IkOptions())
    assert np.allclose(q_big, q_small, atol=1e-9)
    assert np.mean(np.linalg.norm(small.end_effector(q_small) - target / 230, axis=1) < 1e-8) > 0.9


def test_a_small_arm_s_position_goal_is_planned(problems_dir) -> None:
    import dataclasses

    from planner.core.pathcheck import check_path
    from planner.core.problem import Goal
    from planner.files.problem_file import load_problem
    from planner.motion.connect import ConnectOptions, plan_connect

    iris = load_problem(problems_dir / "iris_like.json")
    problem = dataclasses.replace(iris, inspection=None, goal=Goal(position=np.array([0.6, 0.5]), tolerance=0.02))
    assert len(solve_position(problem, problem.goal.position, np.random.default_rng(0))) == 8
    result = plan_connect(problem, ConnectOptions(max_iterations=5000, max_time_s=600.0), np.random.default_rng(0))
    report = check_path(problem, result.path)
    assert report.valid and report.goal_reached


@pytest.mark.parametrize("field,value", [("max_solutions", 0), ("tolerance", 0.0), ("damping", -1.0),
                                         ("max_step", math.inf), ("min_separation", -0.1)])
def test_options_are_checked(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=field):
        IkOptions(**{field: value})
