"""The coverage an inspection run aims at: the target fraction and the point count it means."""

from __future__ import annotations

import math

from planner.core.problem import Problem

#: Slack subtracted before rounding the target count up, so that a fraction like ``0.3`` of
#: ``10`` points asks for 3 points, not 4 (dimensionless, in points).
COUNT_SLACK = 1e-9


def points_needed(problem: Problem, coverage: float | None) -> tuple[float, int]:
    """The target coverage fraction of a run and the number of points it asks for.

    Parameters
    ----------
    problem
        A problem with inspection points.
    coverage
        The run's target fraction in ``(0, 1]``; ``None``: the problem's own target.

    Returns
    -------
    tuple[float, int]
        The fraction, and ``ceil(fraction * P)`` points (``P`` the number of points).
    """
    fraction = coverage if coverage is not None else problem.inspection.coverage
    return fraction, math.ceil(fraction * problem.n_points - COUNT_SLACK)
