"""What every planner run shares: budget and step checks, the options record, the result builder."""

from __future__ import annotations

import logging
import math
import time
from dataclasses import asdict
from enum import Enum
from typing import Any

import numpy as np

from planner.core.budget import Deadline
from planner.core.problem import Problem
from planner.core.result import PlanResult, Status, Tree

log = logging.getLogger(__name__)


def check_budgets(max_time_s: float, max_iterations: int) -> None:
    """``ValueError`` unless ``max_time_s > 0`` (seconds) and ``max_iterations`` is an int >= 1."""
    if not max_time_s > 0.0:
        raise ValueError(f"max_time_s must be positive seconds, got {max_time_s}")
    if isinstance(max_iterations, bool) or not isinstance(max_iterations, int) or max_iterations < 1:
        raise ValueError(f"max_iterations must be an integer >= 1, got {max_iterations!r}")


def check_step(step: float) -> None:
    """``ValueError`` unless ``step`` is a positive finite number of radians."""
    if not (step > 0.0 and math.isfinite(step)):
        raise ValueError(f"step must be a positive finite number of radians, got {step}")


def options_dict(options: Any) -> dict[str, Any]:
    """JSON-ready dictionary of an options dataclass (Enums as their values)."""
    return {k: (v.value if isinstance(v, Enum) else v) for k, v in asdict(options).items()}


def options_record(options: Any) -> dict[str, Any]:
    """The JSON-ready record of a planner's options: its own ``to_dict()`` when it has one."""
    to_dict = getattr(options, "to_dict", None)
    return to_dict() if callable(to_dict) else options_dict(options)


def build_result(problem: Problem, planner: str, options: Any, *, status: Status, reason: str,
                 started: float, path: np.ndarray | None = None, iterations: int = 0, tree_size: int = 0,
                 trees: tuple[Tree, ...] = (), inspection: bool = False, time_s: float | None = None,
                 extra: dict[str, Any] | None = None) -> PlanResult:
    """The one way a planner run makes its :class:`PlanResult`.

    Parameters
    ----------
    problem
        The problem planned on (prices the path in its cost metric).
    planner, options
        The planner's name and options (recorded with :func:`options_record`).
    status, reason
        How the run ended, in one line.
    started
        ``time.perf_counter()`` at the start of the run; ``time_s`` overrides the elapsed time.
    path
        Waypoints ``(N, n)`` (radians); ``None`` or empty when there is none.
    inspection
        Also report ``coverage``, ``seen`` and ``extra["new_seen"]`` of ``path`` (inspection
        planners).
    extra
        Planner-specific JSON-ready figures.
    """
    arm = problem.arm
    path = np.zeros((0, arm.n_joints)) if path is None else np.asarray(path, dtype=float)
    cost = problem.path_cost(path) if len(path) else math.inf
    extra = dict(extra or {})
    coverage, seen = None, ()
    if inspection:
        vis = problem.visibility
        first = vis.first_seen(path) if len(path) else np.full(vis.n_points, -1)
        coverage = float((first >= 0).mean())
        seen = tuple(int(i) for i in np.nonzero(first >= 0)[0])
        extra = {"new_seen": vis.new_seen(path), **extra}
    log.debug("%s: %s after %d iterations (%s)", planner, status.value, iterations, reason)
    return PlanResult(path=path, status=status, cost=cost, iterations=iterations,
                      time_s=time.perf_counter() - started if time_s is None else time_s,
                      tree_size=tree_size, reason=reason, coverage=coverage, seen=seen, planner=planner,
                      options=options_record(options), trees=trees, extra=extra,
                      cost_metric=problem.cost_metric)


def failed_result(problem: Problem, planner: str, options: Any, reason: str, started: float) -> PlanResult:
    """A ``FAILED`` result without a path (the planner could not start, e.g. no goal states)."""
    return build_result(problem, planner, options, status=Status.FAILED, reason=reason, started=started)


def time_reason(deadline: Deadline, max_time_s: float) -> str:
    """Why a run stopped on its deadline: cancelled (e.g. by a signal), or its time budget."""
    if deadline.cancelled is not None:
        return f"stopped: {deadline.cancelled}"
    return f"time budget ({max_time_s:g} s) used up"


#: Coverage gains below this (a fraction) do not count as an improvement (float round-off).
COVERAGE_EPS = 1e-12


class ProgressLog:
    """The anytime record of a run: ``[t, coverage, cost]`` each time the best path improves.

    ``t`` is seconds since ``started`` (``time.perf_counter()``), ``coverage`` the fraction of
    inspection points the best path sees (``None`` for motion problems) and ``cost`` its length
    in the problem's cost metric. An entry is kept only if it is better than the last one
    (:meth:`ranks_above`): more coverage, counted up to ``target``, or the same at a lower cost,
    so the log is monotone by construction in that order. Past the target only the cost counts:
    a cheaper path that still reaches the target beats one that sees more (the coverage asked
    for is a constraint, the cost the objective).
    """

    def __init__(self, started: float, target: float | None = None) -> None:
        self.started = started
        #: Coverage (fraction) past which more points no longer count; ``None``: no cap.
        self.target = target
        self.entries: list[list[float | None]] = []

    def ranked(self, coverage: float | None) -> float | None:
        """The coverage that ranks paths: ``coverage`` capped at the target."""
        return coverage if coverage is None or self.target is None else min(coverage, self.target)

    def ranks_above(self, coverage: float | None, cost: float, best_cov: float | None, best_cost: float) -> bool:
        """Whether a path with ``coverage`` and ``cost`` ranks above one with ``best_cov`` and
        ``best_cost``: more (capped) coverage, or as much at a lower cost."""
        cov, best = self.ranked(coverage), self.ranked(best_cov)
        if cov is not None and best is not None:
            if cov > best + COVERAGE_EPS:
                return True
            if cov < best - COVERAGE_EPS:
                return False
        return cost < best_cost

    def improves(self, coverage: float | None, cost: float) -> bool:
        """Whether a path with ``coverage`` and ``cost`` beats the last entry."""
        if not self.entries:
            return True
        _, best_cov, best_cost = self.entries[-1]
        return self.ranks_above(coverage, cost, best_cov, best_cost)

    def record(self, coverage: float | None, cost: float, now: float | None = None) -> bool:
        """Log a new best path (if it improves); returns whether it did."""
        if not self.improves(coverage, cost):
            return False
        t = (time.perf_counter() if now is None else now) - self.started
        self.entries.append([round(t, 6), coverage, cost])
        return True

    def to_list(self) -> list[list[float | None]]:
        """JSON-ready copy, for ``PlanResult.extra["progress"]``."""
        return [list(e) for e in self.entries]
