"""Bidirectional RRT-Connect (planner/connect.py): paths re-checked with the independent checker."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.core.arm import Arm
from planner.core.metrics import Metric, distance, joint_delta
from planner.core.pathcheck import check_path
from planner.core.problem import Goal, Problem
from planner.core.result import PlanResult, Status
from planner.core.world import World
from planner.files.problem_file import load_problem
from planner.motion.connect import ConnectOptions, connect_chain, plan_connect
from planner.motion.goals import GoalMode
from planner.motion.space import JointSpace

#: Iteration budget of the tests (the planner needs about a hundred on the room).
BUDGET = 2000


def connect(problem: Problem, seed: int, **kw) -> PlanResult:
    kw.setdefault("max_time_s", math.inf)  # tests budget iterations, never time
    kw.setdefault("max_iterations", BUDGET)
    return plan_connect(problem, ConnectOptions(**kw), np.random.default_rng(seed))


def assert_solution(problem: Problem, result: PlanResult) -> None:
    assert result.status is Status.SOLVED, result.reason
    report = check_path(problem, result.path)
    assert report.valid, report.problems
    assert report.goal_reached
    assert result.cost == pytest.approx(report.cost)


@pytest.mark.parametrize("seed", range(6))
def test_room_paths_pass_the_checker(room_motion: Problem, seed: int) -> None:
    result = connect(room_motion, seed)
    assert_solution(room_motion, result)
    assert result.planner == "rrt-connect"
    assert result.tree_size == sum(len(t) for t in result.trees)


@pytest.mark.parametrize("seed", range(3))
def test_course_map_paths_pass_the_checker(course_maps, seed: int) -> None:
    problem = load_problem(course_maps / "map_mp.json")
    assert_solution(problem, connect(problem, seed))


def test_goal_tree_is_rooted_at_the_goal_configuration(room_motion: Problem) -> None:
    result = connect(room_motion, 0)
    start_tree, goal_tree = result.trees
    assert np.array_equal(start_tree.configs[0], room_motion.start) and start_tree.parents[0] == -1
    assert np.array_equal(goal_tree.configs[0], room_motion.goal.config) and goal_tree.parents[0] == -1
    assert (goal_tree.parents[1:] >= 0).all()


def test_tree_edges_are_at_most_one_step(room_motion: Problem) -> None:
    result = connect(room_motion, 2, step=0.4)
    for tree in result.trees:
        child = np.flatnonzero(tree.parents >= 0)
        d = distance(room_motion.arm, tree.configs[tree.parents[child]], tree.configs[child], Metric.CSPACE)
        assert d.max() <= 0.4 + 1e-9
    steps = distance(room_motion.arm, result.path[:-1], result.path[1:], Metric.CSPACE)
    assert steps.max() <= 0.4 + 1e-9


def test_connection_reaches_the_goal_configuration_in_config_mode(room_motion: Problem) -> None:
    result = connect(room_motion, 3, goal_mode=GoalMode.CONFIG)
    assert_solution(room_motion, result)
    assert result.reason == "the trees connected"
    assert np.abs(joint_delta(room_motion.arm, result.path[-1], room_motion.goal.config)).max() == 0.0


def test_position_goal_grows_the_goal_tree_from_ik_solutions() -> None:
    arm = Arm()
    target = np.array([-100.0, 80.0])
    wall = np.array([[-60.0, -20.0], [-50.0, -20.0], [-50.0, 120.0], [-60.0, 120.0]])
    problem = Problem(name="wall", arm=arm, world=World((-250.0, -250.0, 250.0, 250.0), (wall,)),
                      start=np.array([0.0, 0.3, 0.3, 0.3]), goal=Goal(position=target, tolerance=2.0))
    result = connect(problem, 1, ik_solutions=4)
    assert_solution(problem, result)
    roots = result.trees[1].configs[result.trees[1].parents == -1]
    assert 1 <= len(roots) <= 4
    assert problem.validity.is_valid(roots).all()
    assert (np.linalg.norm(arm.end_effector(roots) - target, axis=1) <= 2.0).all()


def test_speculative_batching_does_not_change_the_run(room_motion: Problem) -> None:
    one = connect(room_motion, 5, check_batch=1)
    many = connect(room_motion, 5)
    assert one.iterations == many.iterations
    assert np.array_equal(one.path, many.path)
    for a, b in zip(one.trees, many.trees):
        assert np.array_equal(a.configs, b.configs) and np.array_equal(a.parents, b.parents)


def test_same_seed_same_path(room_motion: Problem) -> None:
    a, b, c = connect(room_motion, 7), connect(room_motion, 7), connect(room_motion, 8)
    assert np.array_equal(a.path, b.path) and a.iterations == b.iterations
    assert not (a.path.shape == c.path.shape and np.array_equal(a.path, c.path))


def test_iteration_budget_is_respected(room_motion: Problem) -> None:
    result = connect(room_motion, 0, max_iterations=5)
    assert result.status is Status.TIMEOUT
    assert result.iterations == 5
    assert "iteration budget" in result.reason
    assert result.path.shape == (0, 4)


def test_no_goal_states_fails_with_a_reason() -> None:
    problem = Problem(name="far", arm=Arm(), world=World((0.0, 0.0, 400.0, 400.0)),
                      start=np.array([0.3, 0.2, 0.1, 0.1]), goal=Goal(position=np.array([390.0, 390.0])))
    result = connect(problem, 0)
    assert result.status is Status.FAILED and "no valid configuration" in result.reason


def test_connect_chain_steps_along_the_shortest_arc() -> None:
    arm = Arm()
    space = JointSpace(arm)
    a = np.array([3.0, 0.0, 0.0, 0.0])
    b = np.array([-3.0, 1.0, 0.0, 0.0])
    chain = connect_chain(space, a, b, 0.25)
    assert np.array_equal(chain[-1], b)
    steps = distance(arm, np.vstack((a, chain[:-1])), chain, Metric.CSPACE)
    total = distance(arm, a, b, Metric.CSPACE)
    assert steps.max() <= 0.25 + 1e-12
    assert steps.sum() == pytest.approx(total)
    assert np.all(np.abs(chain[:, 0]) >= 3.0 - 1e-12)  # through +-pi, not through 0
    assert len(connect_chain(space, a, a + 0.01, 0.25)) == 1


@pytest.mark.parametrize("kw", [{"step": -1.0}, {"max_iterations": 0}, {"ik_solutions": 0},
                                {"goal_mode": "near"}, {"check_batch": 0}])
def test_bad_options_are_rejected(kw: dict) -> None:
    with pytest.raises(ValueError):
        ConnectOptions(**kw)
