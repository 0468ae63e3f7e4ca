"""Independent check of a path against a problem: validity, cost, goal and coverage.

This is what ``planner check`` runs and what the tests use to re-check planner output; it
relies only on the validity, motion and visibility code, never on a planner's bookkeeping.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planner.core.metrics import Metric, joint_delta, path_cost
from planner.core.problem import Problem

#: A path must start within this of the problem's start configuration (radians per joint).
START_TOLERANCE = 1e-6


@dataclass(frozen=True)
class PathReport:
    """Result of :func:`check_path`.

    Attributes
    ----------
    valid
        Every waypoint and every motion is valid and the path starts at the start.
    problems
        What is wrong, first problem first (empty when valid).
    cost
        Length in the problem's cost metric (:attr:`cost_metric`).
    cost_cspace
        Joint-space length (radians).
    goal_reached
        Whether the last waypoint reaches the goal; ``None`` without a goal.
    coverage
        Fraction of inspection points seen from some waypoint; ``None`` without points.
    seen
        Indices of the points seen.
    n_waypoints
        Number of waypoints.
    cost_metric
        The metric of :attr:`cost` (the problem's).
    costs
        The length in every metric: ``joints`` and ``ee`` in workspace units, ``cspace`` in radians.
    """

    valid: bool
    problems: list[str]
    cost: float
    cost_cspace: float
    goal_reached: bool | None
    coverage: float | None
    seen: list[int] = field(default_factory=list)
    n_waypoints: int = 0
    cost_metric: Metric = Metric.JOINTS
    costs: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary."""
        return {
            "valid": self.valid,
            "cost": self.cost,
            "cost_metric": self.cost_metric.value,
            "costs": self.costs,
            "cost_cspace": self.cost_cspace,
            "goal_reached": self.goal_reached,
            "coverage": self.coverage,
            "seen": self.seen,
            "n_waypoints": self.n_waypoints,
            "problems": self.problems,
        }


def check_path(problem: Problem, configs: np.ndarray) -> PathReport:
    """Check every waypoint and every motion of ``configs`` ``(N, n)`` in ``problem``."""
    configs = np.asarray(configs, dtype=float)
    issues: list[str] = []
    if np.abs(joint_delta(problem.arm, problem.start, configs[0])).max() > START_TOLERANCE:
        issues.append("waypoint 0 is not the problem's start configuration")
    valid_states = problem.validity.is_valid(configs)
    for i in np.nonzero(~valid_states)[0]:
        issues.append(f"waypoint {i}: {problem.validity.first_problem(configs[i])}")
    if len(configs) > 1:
        motions = problem.motion.motions_valid(configs[:-1], configs[1:])
        for i in np.nonzero(~motions)[0]:
            if valid_states[i] and valid_states[i + 1]:
                issues.append(f"motion {i} -> {i + 1} is not collision-free")
    goal = None
    if problem.goal is not None:
        goal = bool(problem.goal_reached(configs[-1]))
    coverage, seen = None, []
    if problem.n_points:
        cov, idx = problem.visibility.coverage(configs)
        coverage, seen = float(cov), [int(i) for i in idx]
    costs = {m.value: path_cost(problem.arm, configs, m) for m in Metric}
    return PathReport(
        valid=not issues,
        problems=issues,
        cost=costs[problem.cost_metric.value],
        cost_cspace=costs[Metric.CSPACE.value],
        cost_metric=problem.cost_metric,
        costs=costs,
        goal_reached=goal,
        coverage=coverage,
        seen=seen,
        n_waypoints=len(configs),
    )
