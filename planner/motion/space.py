"""OMPL-style state space of an arm's revolute joints, its samplers, and the planning context.

:class:`JointSpace` is the configuration space of n revolute joints: a free joint is a circle
(angles wrap to ``[-pi, pi)``, motions take the shortest arc), a limited joint an interval (no
wrapping). It follows :mod:`planner.core.metrics` exactly, so a motion the planner reasons about is
the motion :class:`planner.core.motion_check.MotionChecker` certifies.

:class:`StateSampler` draws states the way OMPL's samplers do (uniform, uniform near a state,
Gaussian around a state), always in batches and always from ONE ``numpy.random.Generator``,
so a seed reproduces a run exactly.

:class:`SpaceInformation` bundles everything a planner may use — sampling, distances, batch
state and motion validity, the goal test and goal samples — so planners never touch the
world, the arm's geometry or the checkers directly.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from planner.motion.goals import GoalRegion

from planner.core.arm import Arm, wrap_angle
from planner.core.metrics import Metric, distance, interpolate, joint_delta, normalise
from planner.core.problem import Problem

#: A joint whose limits span at least a full turn (minus this, radians) is a free joint.
FULL_TURN_SLACK = 1e-12


class JointSpace:
    """Configuration space of an arm's n revolute joints.

    Parameters
    ----------
    arm
        The arm; joints with ``Arm.joint_limits`` narrower than a full turn are intervals,
        the others circles.
    """

    def __init__(self, arm: Arm) -> None:
        self.arm = arm
        self.dimension = arm.n_joints
        # Arm.joint_limits holds (lo, hi) for limited joints and None for free ones
        self.limited = arm.limited
        self.low = np.where(self.limited, arm.lower, -math.pi)
        self.high = np.where(self.limited, arm.upper, math.pi)

    @property
    def extent(self) -> float:
        """Largest ``cspace`` distance between two states (radians)."""
        span = np.where(self.limited, self.high - self.low, math.pi)
        return float(np.sqrt((span * span).sum()))

    def enforce_bounds(self, q: np.ndarray) -> np.ndarray:
        """Wrap free joints to ``[-pi, pi)`` and clip limited joints into their interval."""
        q = np.asarray(q, dtype=float)
        return np.where(self.limited, np.clip(q, self.low, self.high), wrap_angle(q))

    def satisfies_bounds(self, q: np.ndarray) -> np.ndarray:
        """Whether limited joints lie inside their limits (free joints always do): ``(B,)``."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        inside = (q >= self.low) & (q <= self.high)
        return (inside | ~self.limited).all(axis=1)

    def delta(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Joint motion from ``a`` to ``b`` (radians): shortest arc, linear for limited joints."""
        return joint_delta(self.arm, a, b)

    def interpolate(self, a: np.ndarray, b: np.ndarray, t: np.ndarray | float) -> np.ndarray:
        """States a fraction ``t`` of the way along the motion ``a -> b``."""
        return interpolate(self.arm, a, b, t)

    def distance(self, a: np.ndarray, b: np.ndarray, metric: Metric = Metric.JOINTS) -> np.ndarray:
        """Distance under ``metric`` (pair, or one against many; see :func:`planner.core.metrics.distance`)."""
        return distance(self.arm, a, b, metric)

    def steer(self, a: np.ndarray, b: np.ndarray, max_step: float) -> np.ndarray:
        """States on the motions ``a -> b`` at most ``max_step`` radians (cspace norm) from ``a``.

        Broadcasts over leading axes; where ``b`` is within ``max_step`` it is returned unchanged
        (bit for bit), so a planner can tell that it reached its target.
        """
        a = np.asarray(a, dtype=float)
        b = np.asarray(b, dtype=float)
        d = self.delta(a, b)
        norm = np.sqrt((d * d).sum(axis=-1))
        far = norm > max_step
        if not np.any(far):
            return np.array(np.broadcast_to(b, np.broadcast_shapes(a.shape, b.shape)))
        scale = np.where(far, max_step / np.where(far, norm, 1.0), 1.0)
        stepped = normalise(self.arm, a + d * scale[..., None])
        return np.where(far[..., None], stepped, b)

    def sampler(self, rng: np.random.Generator) -> StateSampler:
        """A sampler of this space drawing from ``rng``."""
        return StateSampler(self, rng)


class StateSampler:
    """OMPL-style state sampler: every draw comes from one generator, in batches.

    Parameters
    ----------
    space
        The space sampled.
    rng
        The run's only source of randomness.
    """

    def __init__(self, space: JointSpace, rng: np.random.Generator) -> None:
        self.space = space
        self.rng = rng

    def uniform(self, count: int) -> np.ndarray:
        """``count`` states drawn uniformly from the space: ``(count, n)``."""
        s = self.space
        return self.rng.uniform(s.low, s.high, size=(count, s.dimension))

    def uniform_near(self, near: np.ndarray, radius: float, count: int) -> np.ndarray:
        """``count`` states uniform in the box of half-width ``radius`` (radians) per joint
        around ``near``, wrapped or clipped into the space: ``(count, n)``."""
        if not radius >= 0.0:
            raise ValueError(f"radius must be >= 0 radians, got {radius}")
        off = self.rng.uniform(-radius, radius, size=(count, self.space.dimension))
        return self.space.enforce_bounds(np.asarray(near, dtype=float) + off)

    def gaussian(self, mean: np.ndarray, std: float, count: int) -> np.ndarray:
        """``count`` states ``mean + N(0, std^2)`` per joint (radians), wrapped or clipped."""
        if not std >= 0.0:
            raise ValueError(f"std must be >= 0 radians, got {std}")
        off = self.rng.normal(0.0, std, size=(count, self.space.dimension))
        return self.space.enforce_bounds(np.asarray(mean, dtype=float) + off)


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
