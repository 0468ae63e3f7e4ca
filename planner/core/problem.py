"""Planning problems: the start, the goal, the inspection points, and their built checkers.

Reading and writing problem files is :mod:`planner.files.problem_file`'s job.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from planner.core.arm import Arm
from planner.core.metrics import Metric, path_cost
from planner.core.motion_check import MotionChecker, MotionOptions
from planner.core.validity import ArmValidity
from planner.core.visibility import Visibility
from planner.core.world import World

#: Default goal tolerance (workspace units): the end effector must come this close.
DEFAULT_GOAL_TOLERANCE = 2.0


@dataclass(frozen=True, eq=False)
class Goal:
    """A goal: the end effector within ``tolerance`` of ``position``.

    ``config`` is set when the goal was given as a configuration; ``position`` is then its
    end-effector position.
    """

    position: np.ndarray
    tolerance: float = DEFAULT_GOAL_TOLERANCE
    config: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class Inspection:
    """Inspection points ``(P, 2)`` and the target coverage fraction in ``(0, 1]``."""

    points: np.ndarray
    coverage: float = 1.0


@dataclass(frozen=True, eq=False)
class Problem:
    """A planning problem: robot, world, start and a goal and/or inspection points.

    ``cost_metric`` is the scene's own cost convention: every stage optimises it and every
    report prices paths in it (``joints`` unless the problem file says otherwise).
    """

    name: str
    arm: Arm
    world: World
    start: np.ndarray
    goal: Goal | None = None
    inspection: Inspection | None = None
    source: str | None = None
    format: str = "native"
    motion_options: MotionOptions = field(default_factory=MotionOptions)
    cost_metric: Metric = Metric.JOINTS

    def __post_init__(self) -> None:
        object.__setattr__(self, "cost_metric", Metric(self.cost_metric))

    @cached_property
    def validity(self) -> ArmValidity:
        """State validity checker of this problem."""
        return ArmValidity(self.arm, self.world)

    @cached_property
    def motion(self) -> MotionChecker:
        """Certified motion checker of this problem."""
        return MotionChecker(self.validity, self.motion_options)

    @cached_property
    def visibility(self) -> Visibility:
        """Visibility of this problem's inspection points (none when it has no points)."""
        pts = self.inspection.points if self.inspection is not None else np.zeros((0, 2))
        return Visibility(self.arm, self.world, pts)

    def with_endpoints(self, start: np.ndarray, goal: Goal | None) -> Problem:
        """A motion problem from ``start`` to ``goal`` on this problem's arm and world.

        The copy has no inspection points and shares this problem's state validity and motion
        checkers (built here first if they were not yet): they depend only on the arm, the world
        and the motion options, which the copy keeps.

        Parameters
        ----------
        start
            Start configuration ``(n,)`` (radians).
        goal
            The goal of the copy (``None``: none).
        """
        sub = replace(self, start=start, goal=goal, inspection=None)
        # what ``cached_property`` would store on first use: the same objects, already built
        sub.__dict__["validity"] = self.validity
        sub.__dict__["motion"] = self.motion
        return sub

    def with_cost(self, metric: Metric | str) -> Problem:
        """This problem priced in ``metric``, sharing the built checkers."""
        other = replace(self, cost_metric=Metric(metric))
        for name in ("validity", "motion", "visibility"):
            if name in self.__dict__:
                other.__dict__[name] = self.__dict__[name]
        return other

    def path_cost(self, configs: np.ndarray) -> float:
        """Length of a path ``(N, n)`` in :attr:`cost_metric` (units of that metric)."""
        return path_cost(self.arm, configs, self.cost_metric)

    @property
    def n_points(self) -> int:
        """Number of inspection points."""
        return 0 if self.inspection is None else len(self.inspection.points)

    def goal_reached(self, q: np.ndarray) -> np.ndarray:
        """Whether configurations put the end effector within the goal tolerance."""
        if self.goal is None:
            raise ValueError("this problem has no goal")
        ee = self.arm.end_effector(q)
        return np.linalg.norm(ee - self.goal.position, axis=-1) <= self.goal.tolerance
