"""Goal regions: the goal as planners see it (a test on states plus a finite set of goal states).

A position goal gets its goal states from inverse kinematics (:mod:`planner.motion.ik`).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np

from planner.core.arm import Arm
from planner.core.metrics import joint_delta
from planner.core.problem import Goal, Problem
from planner.motion.ik import IkOptions, solve_position


class GoalMode(str, Enum):
    """When a vertex counts as reaching the goal."""

    #: The end effector is within the goal tolerance of the goal position (the seed's test).
    POSITION = "position"
    #: The configuration equals a goal configuration (within ``config_tolerance`` radians).
    CONFIG = "config"


@dataclass(frozen=True, eq=False)
class GoalRegion:
    """The goal as planners see it: a test on states and a finite set of goal states.

    Attributes
    ----------
    position
        Goal position of the end effector ``(2,)`` (workspace units).
    tolerance
        Goal tolerance (workspace units).
    configs
        Goal states ``(G, n)`` (radians): the goal configuration, or valid inverse-kinematics
        solutions of a position goal. Used for goal bias and as roots of goal trees.
    mode
        Which test :meth:`reached` applies.
    config_tolerance
        ``CONFIG`` mode: largest cspace distance (radians) to a goal state that counts as equal.
    """

    arm: Arm
    position: np.ndarray
    tolerance: float
    configs: np.ndarray
    mode: GoalMode = GoalMode.POSITION
    config_tolerance: float = 1e-9

    def reached(self, q: np.ndarray) -> np.ndarray:
        """Whether states ``(B, n)`` reach the goal: boolean ``(B,)``."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        if self.mode is GoalMode.POSITION:
            d = self.arm.end_effector(q) - self.position
            return np.sqrt((d * d).sum(axis=-1)) <= self.tolerance
        d = joint_delta(self.arm, q[:, None, :], self.configs[None, :, :])
        return (np.sqrt((d * d).sum(axis=-1)) <= self.config_tolerance).any(axis=1)


def make_goal_region(problem: Problem, rng: np.random.Generator, mode: GoalMode = GoalMode.POSITION,
                     ik_solutions: int = 8, config_tolerance: float = 1e-9) -> GoalRegion:
    """The goal region of ``problem`` with its goal states.

    A goal given as a configuration has that one goal state; a position-only goal gets up to
    ``ik_solutions`` valid inverse-kinematics solutions (drawn from ``rng``).

    Raises
    ------
    ValueError
        The problem has no goal, or no valid configuration reaching the goal position was found.
    """
    goal: Goal | None = problem.goal
    if goal is None:
        raise ValueError("the problem has no goal")
    if goal.config is not None:
        configs = np.asarray(goal.config, dtype=float)[None, :]
    else:
        configs = solve_position(problem, goal.position, rng,
                                 IkOptions(max_solutions=ik_solutions, tolerance=goal.tolerance))
        if len(configs) == 0:
            raise ValueError(f"no valid configuration puts the end effector within {goal.tolerance:g} of "
                             f"({goal.position[0]:g}, {goal.position[1]:g})")
    return GoalRegion(arm=problem.arm, position=np.asarray(goal.position, dtype=float),
                      tolerance=float(goal.tolerance), configs=configs, mode=GoalMode(mode),
                      config_tolerance=config_tolerance)
