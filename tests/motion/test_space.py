"""State space, samplers, goal region and space information (planner/space.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.core.arm import Arm
from planner.core.metrics import Metric, distance, joint_delta
from planner.core.problem import Goal, Problem
from planner.core.world import World
from planner.motion.goals import GoalMode, GoalRegion, make_goal_region
from planner.motion.space import JointSpace
from planner.motion.space_information import SpaceInformation

LIMITED = Arm(links=(50.0, 40.0, 30.0), joint_limits=((-1.0, 1.0), (-math.pi, math.pi), (0.0, 2.0)))


def test_free_space_bounds_and_extent() -> None:
    space = JointSpace(Arm())
    assert not space.limited.any()
    assert np.allclose(space.low, -math.pi) and np.allclose(space.high, math.pi)
    assert space.extent == pytest.approx(2.0 * math.pi)  # sqrt(4 * pi^2)


def test_limited_joints_are_intervals_and_full_turn_limits_are_free() -> None:
    space = JointSpace(LIMITED)
    assert space.limited.tolist() == [True, False, True]
    assert space.low.tolist() == [-1.0, -math.pi, 0.0]
    assert space.high.tolist() == [1.0, math.pi, 2.0]


def test_enforce_bounds_wraps_free_and_clips_limited() -> None:
    space = JointSpace(LIMITED)
    q = space.enforce_bounds(np.array([[1.5, 3.5, -0.5], [-2.0, -3.5, 2.5]]))
    assert q[:, 0].tolist() == [1.0, -1.0]
    assert q[:, 1] == pytest.approx([3.5 - 2 * math.pi, -3.5 + 2 * math.pi])
    assert q[:, 2].tolist() == [0.0, 2.0]
    assert space.satisfies_bounds(q).all()
    assert not space.satisfies_bounds(np.array([1.5, 0.0, 0.0]))[0]


def test_uniform_samples_fill_the_space_and_respect_limits() -> None:
    space = JointSpace(LIMITED)
    q = space.sampler(np.random.default_rng(0)).uniform(4000)
    assert q.shape == (4000, 3)
    assert space.satisfies_bounds(q).all()
    assert (q[:, 1] >= -math.pi).all() and (q[:, 1] < math.pi).all()
    # every joint covers its whole range (within 2 % at each end)
    span = space.high - space.low
    assert (q.min(axis=0) < space.low + 0.02 * span).all()
    assert (q.max(axis=0) > space.high - 0.02 * span).all()


def test_sampler_reproducible_from_the_generator() -> None:
    space = JointSpace(Arm())
    a = space.sampler(np.random.default_rng(7)).uniform(5)
    b = space.sampler(np.random.default_rng(7)).uniform(5)
    c = space.sampler(np.random.default_rng(8)).uniform(5)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_uniform_near_stays_within_the_radius_across_the_wrap() -> None:
    arm = Arm()
    space = JointSpace(arm)
    near = np.array([math.pi - 0.05, -math.pi + 0.01, 0.0, 1.0])
    q = space.sampler(np.random.default_rng(1)).uniform_near(near, 0.2, 2000)
    d = np.abs(joint_delta(arm, near, q))
    assert (d <= 0.2 + 1e-12).all()
    assert (q >= -math.pi).all() and (q < math.pi).all()
    # samples on both sides of the +-pi seam
    assert (q[:, 0] < 0).any() and (q[:, 0] > 0).any()


def test_gaussian_spread_matches_std() -> None:
    arm = Arm()
    space = JointSpace(arm)
    mean = np.array([0.3, -0.2, 1.0, 2.0])
    q = space.sampler(np.random.default_rng(2)).gaussian(mean, 0.1, 20000)
    d = joint_delta(arm, mean, q)
    assert np.abs(d.mean(axis=0)).max() < 0.005
    assert d.std(axis=0) == pytest.approx(np.full(4, 0.1), rel=0.03)


def test_sampler_rejects_negative_spread() -> None:
    sampler = JointSpace(Arm()).sampler(np.random.default_rng(0))
    with pytest.raises(ValueError):
        sampler.uniform_near(np.zeros(4), -1.0, 3)
    with pytest.raises(ValueError):
        sampler.gaussian(np.zeros(4), -0.1, 3)


def test_steer_bounds_the_step_and_keeps_near_targets_exact() -> None:
    arm = Arm()
    space = JointSpace(arm)
    rng = np.random.default_rng(3)
    a = space.sampler(rng).uniform(500)
    b = space.sampler(rng).uniform(500)
    s = space.steer(a, b, 0.4)
    d = distance(arm, a, s, Metric.CSPACE)
    assert (d <= 0.4 + 1e-9).all()
    far = distance(arm, a, b, Metric.CSPACE) > 0.4
    assert d[far] == pytest.approx(np.full(far.sum(), 0.4))
    # the step lies on the shortest-arc motion a -> b
    assert np.allclose(joint_delta(arm, a, s)[far],
                       joint_delta(arm, a, b)[far] * (0.4 / distance(arm, a, b, Metric.CSPACE)[far])[:, None])
    close = b[0] + 0.01
    assert np.array_equal(space.steer(b[0], close, 0.4), close)


def test_steer_takes_the_short_way_round_only_for_free_joints() -> None:
    a, b = np.array([3.0, 0.0, 0.5]), np.array([-3.0, 0.0, 0.5])
    free = JointSpace(Arm(links=(50.0, 40.0, 30.0))).steer(a, b, 0.1)
    assert free[0] == pytest.approx(3.1)  # through +pi
    limited_arm = Arm(links=(50.0, 40.0, 30.0), joint_limits=((-3.1, 3.1), (-1.0, 1.0), (0.0, 1.0)))
    limited = JointSpace(limited_arm).steer(a, b, 0.1)
    assert limited[0] == pytest.approx(2.9)  # straight through 0, never across the limit


def test_goal_region_position_and_config_modes() -> None:
    arm = Arm()
    goal_q = np.array([0.3, 0.15, 1.0, 1.1])
    pos = arm.end_effector(goal_q)
    region = GoalRegion(arm=arm, position=pos, tolerance=2.0, configs=goal_q[None])
    near = goal_q + np.array([0.0, 0.0, 0.0, 0.02])  # end effector moves 0.8 units
    far = goal_q + np.array([0.0, 0.0, 0.0, 0.2])
    assert region.reached(np.vstack((goal_q, near, far))).tolist() == [True, True, False]
    exact = GoalRegion(arm=arm, position=pos, tolerance=2.0, configs=goal_q[None], mode=GoalMode.CONFIG)
    assert exact.reached(np.vstack((goal_q, near))).tolist() == [True, False]
    # the same configuration written across the wrap still equals the goal
    assert exact.reached(goal_q + np.array([2 * math.pi, 0, 0, 0]))[0]


def test_make_goal_region_config_goal(room_motion: Problem) -> None:
    region = make_goal_region(room_motion, np.random.default_rng(0))
    assert np.array_equal(region.configs, room_motion.goal.config[None])
    assert region.reached(room_motion.goal.config)[0]
    assert not region.reached(room_motion.start)[0]


def test_make_goal_region_position_goal_uses_valid_ik_solutions(cluttered_motion: Problem) -> None:
    region = make_goal_region(cluttered_motion, np.random.default_rng(0), ik_solutions=5)
    assert 1 <= len(region.configs) <= 5
    assert cluttered_motion.validity.is_valid(region.configs).all()
    assert region.reached(region.configs).all()


def test_make_goal_region_errors(room_inspection: Problem) -> None:
    with pytest.raises(ValueError, match="no goal"):
        make_goal_region(room_inspection, np.random.default_rng(0))
    arm = Arm()
    unreachable = Problem(name="far", arm=arm, world=World((0.0, 0.0, 400.0, 400.0)),
                          start=np.zeros(4), goal=Goal(position=np.array([390.0, 390.0])))
    with pytest.raises(ValueError, match="no valid configuration"):
        make_goal_region(unreachable, np.random.default_rng(0))


def test_space_information_motion_screen_agrees_with_the_motion_checker(room_motion: Problem) -> None:
    si = SpaceInformation(room_motion, np.random.default_rng(4))
    rng = np.random.default_rng(5)
    a = rng.uniform(-0.2, 1.6, size=(300, 4))
    a = a[room_motion.validity.is_valid(a)]
    b = a + rng.uniform(-0.4, 0.4, size=a.shape)
    expected = room_motion.motion.motions_valid(a, b)
    assert expected.any() and not expected.all()
    assert np.array_equal(si.motions_valid(a, b), expected)
    ends = room_motion.validity.is_valid(b)
    assert np.array_equal(si.motions_valid(a[ends], b[ends], screen=False), expected[ends])


def test_space_information_without_goal_refuses_goal_test(room_inspection: Problem) -> None:
    si = SpaceInformation(room_inspection, np.random.default_rng(0))
    assert si.dimension == 4
    with pytest.raises(ValueError):
        si.goal_reached(room_inspection.start)
