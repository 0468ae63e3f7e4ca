"""OMPL-style state space of an arm's revolute joints and its samplers.

:class:`JointSpace` is the configuration space of n revolute joints: a free joint is a circle
(angles wrap to ``[-pi, pi)``, motions take the shortest arc), a limited joint an interval (no
wrapping). It follows :mod:`planner.core.metrics` exactly, so a motion the planner reasons about is
the motion :class:`planner.core.motion_check.MotionChecker` certifies.

:class:`StateSampler` draws states the way OMPL's samplers do (uniform, uniform near a state,
Gaussian around a state), always in batches and always from ONE ``numpy.random.Generator``,
so a seed reproduces a run exactly.

:class:`~planner.motion.space_information.SpaceInformation` bundles everything a planner may
use — sampling, distances, batch state and motion validity, the goal test and goal samples — so
planners never touch the world, the arm's geometry or the checkers directly.
"""

from __future__ import annotations

import math

import numpy as np

from planner.core.arm import Arm, wrap_angle
from planner.core.metrics import Metric, distance, interpolate, joint_delta, normalise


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
