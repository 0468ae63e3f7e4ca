"""The seed's RRT (planner/rrt.py): paths re-checked with the independent checker."""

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
from planner.motion.goals import GoalMode
from planner.motion.rrt import Extension, RrtOptions, SampleStream, plan_rrt
from planner.motion.space_information import SpaceInformation

#: Iteration budget of the room tests (the seeds below solve well within it).
ROOM_BUDGET = 3000
ROOM_SEEDS = (0, 1, 4)


def free_problem(goal: Goal | None = None) -> Problem:
    """The course arm based mid-world with no obstacles."""
    arm = Arm(base=(0.0, 0.0))
    goal = goal or Goal(position=arm.end_effector(np.array([2.0, -1.0, 0.5, 0.3])),
                        config=np.array([2.0, -1.0, 0.5, 0.3]))
    return Problem(name="free", arm=arm, world=World((-250.0, -250.0, 250.0, 250.0)),
                   start=np.array([0.0, 0.5, -0.5, 0.2]), goal=goal)


def rrt(problem: Problem, seed: int, **kw) -> PlanResult:
    kw.setdefault("max_time_s", math.inf)  # tests budget iterations, never time
    kw.setdefault("max_iterations", ROOM_BUDGET)
    return plan_rrt(problem, RrtOptions(**kw), np.random.default_rng(seed))


def edge_lengths(result: PlanResult, arm: Arm) -> np.ndarray:
    tree = result.trees[0]
    child = np.flatnonzero(tree.parents >= 0)
    return distance(arm, tree.configs[tree.parents[child]], tree.configs[child], Metric.CSPACE)


def assert_solution(problem: Problem, result: PlanResult) -> None:
    assert result.status is Status.SOLVED, result.reason
    report = check_path(problem, result.path)
    assert report.valid, report.problems
    assert report.goal_reached
    assert result.cost == pytest.approx(report.cost)


@pytest.mark.parametrize("seed", ROOM_SEEDS)
def test_room_paths_pass_the_checker(room_motion: Problem, seed: int) -> None:
    result = rrt(room_motion, seed)
    assert_solution(room_motion, result)
    assert result.planner == "rrt"
    assert result.iterations <= ROOM_BUDGET
    assert result.tree_size == len(result.trees[0])


def test_course_map_path_passes_the_checker(course_maps) -> None:
    from planner.files.problem_file import load_problem

    problem = load_problem(course_maps / "map_mp.json")
    assert_solution(problem, rrt(problem, 0))


def test_e2_edges_are_at_most_one_step(room_motion: Problem) -> None:
    result = rrt(room_motion, 0, step=0.3, max_iterations=800)
    lengths = edge_lengths(result, room_motion.arm)
    assert len(lengths) > 20
    assert lengths.max() <= 0.3 + 1e-9
    assert np.mean(lengths > 0.3 - 1e-9) > 0.5  # most steps are full steps


def test_e1_edges_go_all_the_way_to_the_sample() -> None:
    problem = free_problem()
    result = rrt(problem, 0, extend=Extension.E1, goal_bias=0.0, max_iterations=60)
    lengths = edge_lengths(result, problem.arm)
    assert len(lengths) >= 10
    assert np.median(lengths) > 1.0
    # every vertex but the root is exactly one of the samples, in sampling order (the others
    # collide with the arm itself or fold it)
    stream = SampleStream(SpaceInformation(problem, np.random.default_rng(0)),
                          problem.goal.config[None], 0.0)
    samples = stream.peek(60)
    rows = [int(np.flatnonzero((samples == v).all(axis=1))[0]) for v in result.trees[0].configs[1:]]
    assert rows == sorted(rows)


def test_speculative_batching_does_not_change_the_run(room_motion: Problem) -> None:
    one = rrt(room_motion, 1, check_batch=1)
    many = rrt(room_motion, 1, check_batch=64)
    assert one.iterations == many.iterations
    assert np.array_equal(one.path, many.path)
    assert np.array_equal(one.trees[0].configs, many.trees[0].configs)
    assert np.array_equal(one.trees[0].parents, many.trees[0].parents)


def test_same_seed_same_path_and_different_seed_different_path(room_motion: Problem) -> None:
    a, b, c = rrt(room_motion, 4), rrt(room_motion, 4), rrt(room_motion, 0)
    assert np.array_equal(a.path, b.path)
    assert a.options == b.options
    assert not (a.path.shape == c.path.shape and np.array_equal(a.path, c.path))


def test_iteration_budget_is_respected(room_motion: Problem) -> None:
    result = rrt(room_motion, 0, max_iterations=25)
    assert result.status is Status.TIMEOUT
    assert result.iterations == 25
    assert "iteration budget" in result.reason
    assert result.path.shape == (0, 4) and result.cost == math.inf
    assert 1 <= result.tree_size <= 26


def test_time_budget_is_respected(room_motion: Problem) -> None:
    result = plan_rrt(room_motion, RrtOptions(max_time_s=1e-9), np.random.default_rng(0))
    assert result.status is Status.TIMEOUT
    assert "time budget" in result.reason


def test_goal_bias_is_the_fraction_of_goal_samples(room_motion: Problem) -> None:
    si = SpaceInformation(room_motion, np.random.default_rng(0))
    goal = room_motion.goal.config[None]
    for bias in (0.05, 0.2):
        samples = SampleStream(si, goal, bias).peek(20000)
        frac = np.mean((samples == goal).all(axis=1))
        assert frac == pytest.approx(bias, abs=0.01)


def test_goal_bias_speeds_up_an_open_problem() -> None:
    problem = free_problem()
    low = [rrt(problem, s, goal_bias=0.0, max_iterations=400).iterations for s in range(5)]
    high = [rrt(problem, s, goal_bias=0.3, max_iterations=400).iterations for s in range(5)]
    assert np.median(high) < 0.5 * np.median(low)


def test_pure_goal_bias_with_e1_goes_straight_to_the_goal() -> None:
    problem = free_problem()
    result = rrt(problem, 0, goal_bias=1.0, extend=Extension.E1)
    assert_solution(problem, result)
    assert result.iterations == 1
    assert np.array_equal(result.path, np.vstack((problem.start, problem.goal.config)))


def test_position_goal_is_reached_through_ik_goal_samples() -> None:
    target = np.array([-120.0, 60.0])
    problem = free_problem(Goal(position=target, tolerance=2.0))
    result = rrt(problem, 2, goal_bias=0.2)
    assert_solution(problem, result)
    assert np.linalg.norm(problem.arm.end_effector(result.path[-1]) - target) <= 2.0


def test_config_goal_mode_ends_at_the_goal_configuration(room_motion: Problem) -> None:
    result = rrt(room_motion, 0, goal_mode=GoalMode.CONFIG)
    assert_solution(room_motion, result)
    assert np.abs(joint_delta(room_motion.arm, result.path[-1], room_motion.goal.config)).max() < 1e-9


def test_start_at_the_goal_is_solved_at_once() -> None:
    problem = free_problem()
    at_goal = Problem(name="done", arm=problem.arm, world=problem.world, start=problem.goal.config,
                      goal=problem.goal)
    result = rrt(at_goal, 0)
    assert result.status is Status.SOLVED and result.iterations == 0
    assert result.path.shape == (1, 4)


def test_unreachable_position_goal_fails_with_a_reason() -> None:
    problem = free_problem(Goal(position=np.array([245.0, 245.0])))
    result = rrt(problem, 0)
    assert result.status is Status.FAILED
    assert "no valid configuration" in result.reason


@pytest.mark.parametrize("kw", [{"step": 0.0}, {"step": math.inf}, {"goal_bias": 1.5},
                                {"max_iterations": 0}, {"max_time_s": 0.0}, {"check_batch": 0},
                                {"extend": "e3"}, {"max_iterations": 2.5}])
def test_bad_options_are_rejected(kw: dict) -> None:
    with pytest.raises(ValueError):
        RrtOptions(**kw)


def test_options_convert_strings_and_report_json_ready() -> None:
    opts = RrtOptions(extend="e1", metric="cspace", goal_mode="config")
    assert opts.extend is Extension.E1 and opts.metric is Metric.CSPACE and opts.goal_mode is GoalMode.CONFIG
    result = rrt(free_problem(), 0, extend="e1", max_iterations=5)
    assert result.options["extend"] == "e1" and result.options["metric"] == "joints"
