"""Inverse kinematics of an end-effector position, batched over many random starts.

Damped least squares (Levenberg–Marquardt steps) runs on a whole batch of random starts at
once; converged starts that are valid configurations are the solutions. The Jacobian of a
planar arm's end effector is analytic: turning joint ``i`` moves the end effector along the
perpendicular of ``ee - P_i``. Used for the goal states of position-only goals (goal bias of
:mod:`planner.motion.rrt`, goal-tree roots of :mod:`planner.motion.connect`).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from planner.core.arm import COURSE_REACH
from planner.core.checks import require_counts
from planner.core.metrics import joint_delta
from planner.core.problem import Problem
from planner.motion.space import JointSpace

log = logging.getLogger(__name__)

#: Default tolerance and damping of :class:`IkOptions`, as fractions of the arm's reach (2 and 5
#: units for the course arm, :data:`~planner.core.arm.COURSE_REACH`): a damping of 5 units stalled
#: a 0.9-reach arm's steps, so no position goal of such an arm was ever solved.
TOLERANCE_FRACTION = 2.0 / COURSE_REACH
DAMPING_FRACTION = 5.0 / COURSE_REACH


@dataclass(frozen=True)
class IkOptions:
    """Options of :func:`solve_position`.

    Attributes
    ----------
    max_solutions
        Stop once this many distinct valid solutions are found.
    tolerance
        A solution's end effector is at most this far from the target (workspace units;
        ``None``: :data:`TOLERANCE_FRACTION` of the arm's reach).
    starts
        Random starts per round (one batch).
    rounds
        Rounds of random starts before giving up.
    iterations
        Damped-least-squares iterations per round.
    damping
        Damping ``lambda`` of the steps (workspace units; ``None``: :data:`DAMPING_FRACTION` of
        the arm's reach); larger is slower but steadier.
    max_step
        Largest joint change per iteration (radians, cspace norm).
    min_separation
        Solutions closer than this (radians, cspace norm) to an earlier one are dropped.
    """

    max_solutions: int = 8
    tolerance: float | None = None
    starts: int = 64
    rounds: int = 4
    iterations: int = 40
    damping: float | None = None
    max_step: float = 0.5
    min_separation: float = 0.1

    def __post_init__(self) -> None:
        require_counts(self, ("max_solutions", "starts", "rounds", "iterations"), 1)
        for name in ("tolerance", "damping"):
            value = getattr(self, name)
            if value is not None and not (value > 0.0 and math.isfinite(value)):
                raise ValueError(f"{name} must be positive and finite or None, got {value}")
        if not (self.max_step > 0.0 and math.isfinite(self.max_step)):
            raise ValueError(f"max_step must be positive and finite, got {self.max_step}")
        if not self.min_separation >= 0.0:
            raise ValueError(f"min_separation must be >= 0 radians, got {self.min_separation}")

    def lengths(self, reach: float) -> tuple[float, float]:
        """``(tolerance, damping)`` in workspace units for an arm of this reach (workspace units)."""
        return (TOLERANCE_FRACTION * reach if self.tolerance is None else self.tolerance,
                DAMPING_FRACTION * reach if self.damping is None else self.damping)


def dls_iterate(space: JointSpace, q: np.ndarray, target: np.ndarray, options: IkOptions) -> np.ndarray:
    """Run ``options.iterations`` damped-least-squares steps on every start ``q`` ``(B, n)``.

    Returns the final configurations ``(B, n)`` (free joints wrapped, limited ones clipped).
    """
    arm = space.arm
    q = np.array(q, dtype=float)
    lam2 = options.lengths(arm.reach)[1] ** 2
    for _ in range(options.iterations):
        pts = arm.joint_positions(q)
        ee = pts[:, -1, :]
        err = target - ee  # (B, 2)
        jac = arm.pose_jacobian(pts)
        jx, jy = jac[:, 0], jac[:, 1]  # of the end-effector position
        # (J J^T + lambda^2 I) is 2 x 2 per start: solve it in closed form
        a = (jx * jx).sum(axis=1) + lam2
        b = (jx * jy).sum(axis=1)
        c = (jy * jy).sum(axis=1) + lam2
        det = a * c - b * b
        ux = (c * err[:, 0] - b * err[:, 1]) / det
        uy = (a * err[:, 1] - b * err[:, 0]) / det
        dq = jx * ux[:, None] + jy * uy[:, None]
        norm = np.sqrt((dq * dq).sum(axis=1))
        dq *= np.minimum(1.0, options.max_step / np.maximum(norm, 1e-300))[:, None]
        q = space.enforce_bounds(q + dq)
    return q


def solve_position(problem: Problem, target: np.ndarray, rng: np.random.Generator,
                   options: IkOptions | None = None) -> np.ndarray:
    """Valid configurations whose end effector is within the options' tolerance of ``target``.

    Parameters
    ----------
    problem
        Supplies the arm and the validity checker.
    target
        End-effector position ``(2,)`` (workspace units).
    rng
        Source of the random starts.
    options
        Batch sizes and tolerances.

    Returns
    -------
    numpy.ndarray
        ``(G, n)`` distinct solutions in the order found, ``0 <= G <= options.max_solutions``
        (empty when the target is out of reach or every solution collides).
    """
    options = options or IkOptions()
    space = JointSpace(problem.arm)
    sampler = space.sampler(rng)
    target = np.asarray(target, dtype=float)
    found: list[np.ndarray] = []
    for _ in range(options.rounds):
        q = dls_iterate(space, sampler.uniform(options.starts), target, options)
        err = np.linalg.norm(problem.arm.end_effector(q) - target, axis=1)
        ok = err <= options.lengths(problem.arm.reach)[0]
        ok[ok] = problem.validity.is_valid(q[ok])
        for cand in q[ok]:
            if found:
                d = joint_delta(problem.arm, np.asarray(found), cand)
                if np.sqrt((d * d).sum(axis=1)).min() < options.min_separation:
                    continue
            found.append(cand)
            if len(found) == options.max_solutions:
                return np.asarray(found)
    if not found:
        log.debug("no IK solution for target (%g, %g)", target[0], target[1])
    return np.asarray(found, dtype=float).reshape(-1, problem.arm.n_joints)
