"""What a post-processed path must keep: one rule, on top of :func:`planner.core.pathcheck.check_path`.

A result is acceptable when the independent checker finds it valid (the start unchanged, every
waypoint valid, every motion certified collision-free), its last waypoint still reaches the
goal (goal problems), and every inspection point the input path saw is still seen from some
waypoint.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.core.pathcheck import PathReport, check_path
from planner.core.problem import Problem


@dataclass(frozen=True)
class Verdict:
    """The rule applied to one path.

    Attributes
    ----------
    report
        The independent check of the path; ``None`` for an empty path (nothing to check).
    why
        Why the path is unacceptable, first reason first; ``None`` when it is acceptable.
    """

    report: PathReport | None
    why: str | None

    @property
    def ok(self) -> bool:
        """Whether the path is acceptable."""
        return self.why is None


class AcceptanceRule:
    """The acceptance rule of one post-processing run: keep what the input path has.

    Parameters
    ----------
    problem
        The problem the paths solve.
    required
        Indices of the inspection points every result must still see.
    """

    def __init__(self, problem: Problem, required: np.ndarray) -> None:
        self.problem = problem
        #: Indices of the inspection points a result must see (sorted, no repeats).
        self.required = np.unique(np.asarray(required, dtype=int))

    @classmethod
    def for_input(cls, problem: Problem, path: np.ndarray) -> tuple[AcceptanceRule, Verdict]:
        """The rule that keeps whatever ``path`` ``(N, n)`` (radians) sees, and ``path``'s own
        verdict under it (not ``ok`` when the input itself is invalid, off the start or short of
        the goal)."""
        report = check_path(problem, path) if len(path) else None
        rule = cls(problem, np.asarray(report.seen if report is not None else [], dtype=int))
        return rule, rule.judge(path, report)

    @property
    def required_mask(self) -> np.ndarray:
        """The required points as a boolean mask ``(P,)`` over the problem's points."""
        mask = np.zeros(self.problem.n_points, dtype=bool)
        mask[self.required] = True
        return mask

    def judge(self, path: np.ndarray, report: PathReport | None = None) -> Verdict:
        """Apply the rule to ``path`` ``(N, n)`` (radians); ``report`` is its check when known."""
        if len(path) == 0:
            return Verdict(None, "empty path")
        if report is None:
            report = check_path(self.problem, path)
        return Verdict(report, _why_unacceptable(report, self.required))


def _why_unacceptable(report: PathReport, required: np.ndarray) -> str | None:
    """The first reason the checked path breaks the rule, or ``None``."""
    if not report.valid:
        return report.problems[0]
    if report.goal_reached is False:
        return "the last waypoint does not reach the goal"
    lost = np.setdiff1d(required, np.asarray(report.seen, dtype=int))
    if len(lost):
        return f"{len(lost)} inspection point(s) no longer seen (first: {int(lost[0])})"
    return None


__all__ = ["AcceptanceRule", "Verdict"]
