"""The planning context: everything a planner may use about a problem (after OMPL's
``SpaceInformation``): sampling, distances, batch state and motion validity, the goal."""

from __future__ import annotations

import numpy as np

from planner.core.metrics import Metric
from planner.core.problem import Problem
from planner.motion.goals import GoalRegion
from planner.motion.space import JointSpace


class SpaceInformation:
    """Everything a planner may use about a problem (after OMPL's ``SpaceInformation``).

    Parameters
    ----------
    problem
        The planning problem (must have a goal for :attr:`goal`).
    rng
        The run's only source of randomness; :attr:`sampler` draws from it.
    goal
        The goal region; build it with :func:`make_goal_region`. ``None`` for problems
        without a goal (inspection).
    """

    def __init__(self, problem: Problem, rng: np.random.Generator,
                 goal: GoalRegion | None = None) -> None:
        self.space = JointSpace(problem.arm)
        self.rng = rng
        self.sampler = self.space.sampler(rng)
        self.start = np.asarray(problem.start, dtype=float)
        self.goal = goal
        self._validity = problem.validity
        self._motion = problem.motion
        self.arm = problem.arm

    @property
    def dimension(self) -> int:
        """Number of joints."""
        return self.space.dimension

    def is_valid(self, q: np.ndarray) -> np.ndarray:
        """Validity of states ``(B, n)``: boolean ``(B,)``, one vectorised call."""
        return self._validity.is_valid(np.atleast_2d(np.asarray(q, dtype=float)))

    def motions_valid(self, a: np.ndarray, b: np.ndarray, screen: bool = True) -> np.ndarray:
        """Certified validity of the motions ``a[k] -> b[k]`` (``(M, n)`` each): ``(M,)``.

        With ``screen`` the end states ``b`` are first tested with the cheap state check and
        only motions ending in a valid state go to the (exact, more expensive) motion check:
        the answer is the motion checker's either way, the cost lower when many targets
        collide. Pass ``screen=False`` when the end states are known to be valid.
        """
        a = np.atleast_2d(np.asarray(a, dtype=float))
        b = np.atleast_2d(np.asarray(b, dtype=float))
        if not screen:
            return self._motion.motions_valid(a, b)
        ok = self._validity.is_valid(b)
        if ok.any():
            ok[ok] = self._motion.motions_valid(a[ok], b[ok])
        return ok

    def distance(self, a: np.ndarray, b: np.ndarray, metric: Metric = Metric.JOINTS) -> np.ndarray:
        """Distance under ``metric`` (see :meth:`JointSpace.distance`)."""
        return self.space.distance(a, b, metric)

    def joint_positions(self, q: np.ndarray) -> np.ndarray:
        """Forward kinematics ``(B, n + 1, 2)``: what the ``joints`` metric compares."""
        return self.arm.joint_positions(q)

    def end_effector(self, q: np.ndarray) -> np.ndarray:
        """End-effector positions ``(B, 2)``."""
        return self.arm.end_effector(q)

    def goal_reached(self, q: np.ndarray) -> np.ndarray:
        """Goal test on states ``(B, n)``: boolean ``(B,)``."""
        if self.goal is None:
            raise ValueError("this planning problem has no goal")
        return self.goal.reached(q)

    @property
    def states_checked(self) -> int:
        """States the motion checker has examined so far (a cost counter)."""
        return self._motion.states_checked
