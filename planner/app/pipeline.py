"""The plan pipeline: plan, post-process, re-check — what ``planner plan`` does, as a library call.

:func:`plan` runs a planner from the registry, post-processes its path (:func:`planner.post.smoothing.smooth`,
seeded by the same seed) and re-checks the final path with the independent checker
(:func:`planner.core.pathcheck.check_path`). The command line, ``planner bench`` and the scripts
all call it, so a script gets exactly what the command gives.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from planner.app.registry import (
    DEFAULT_INSPECTION_PLANNER,
    DEFAULT_MOTION_PLANNER,
    PlannerKind,
    run_planner,
)
from planner.core.budget import Deadline
from planner.core.pathcheck import PathReport, check_path
from planner.core.problem import Problem
from planner.core.result import PlanResult, Status
from planner.files.path_file import path_file_data

if TYPE_CHECKING:
    from planner.post.smoothing import SmoothMethod, SmoothReport

#: ``planner_fn(problem, kind, options, seed) -> PlanResult``, e.g. :func:`run_planner`.
PlannerFn = Callable[[Problem, str, Mapping[str, Any], int], PlanResult]
#: Coverage a checked path may fall short of its target by and still count (a float round-off).
COVERAGE_TOLERANCE = 1e-9
#: Share of the time left that planning may use when post-processing follows; post-processing
#: gets the rest, plus whatever planning leaves unused (dimensionless).
PLAN_SHARE = 0.7


def default_kind(problem: Problem, coverage_given: bool = False) -> PlannerKind:
    """The planner ``planner plan`` picks: the tour for problems with inspection points and no goal
    (or when a target coverage is given), RRT-Connect otherwise."""
    if problem.n_points and (problem.goal is None or coverage_given):
        return DEFAULT_INSPECTION_PLANNER
    return DEFAULT_MOTION_PLANNER


def target_coverage(problem: Problem, options: Mapping[str, Any]) -> float | None:
    """Coverage a run must reach: the ``coverage`` option, else the problem's; ``None`` without points."""
    if problem.n_points == 0:
        return None
    if options.get("coverage") is not None:
        return float(options["coverage"])
    return problem.inspection.coverage


@dataclass(frozen=True, eq=False)
class Outcome:
    """What :func:`plan` returns.

    Attributes
    ----------
    result
        The final result: the planner's, with the post-processed path, cost, coverage and seen
        points when post-processing ran.
    raw_cost
        Joints-metric cost of the planner's own path (workspace units; ``inf`` without one).
    smoothing
        The post-processing report, ``None`` when it did not run.
    check
        The independent checker's report on the final path; ``None`` without a path.
    target
        Target coverage of the run (``None`` for motion problems).
    seed
        The run's seed.
    """

    result: PlanResult
    raw_cost: float
    smoothing: SmoothReport | None
    check: PathReport | None
    target: float | None
    seed: int

    @property
    def success(self) -> bool:
        """Whether the checker accepts the final path: valid, reaching the goal (if any) and the
        target coverage (if any). The planner's own claim is ``result.status``."""
        if self.check is None:
            return False
        coverage_ok = self.target is None or self.check.coverage >= self.target - COVERAGE_TOLERANCE
        return self.check.valid and self.check.goal_reached is not False and coverage_ok

    @property
    def budget_hit(self) -> str | None:
        """``"time"`` when a time cap cut the planner's or the post-processing's work short (the
        result then depends on machine speed), else ``None``."""
        hit = self.result.extra.get("budget_hit")
        if hit is None and self.smoothing is not None:
            hit = self.smoothing.budget_hit
        return hit

    @property
    def agrees(self) -> bool:
        """Whether the planner's claim (solved or not) matches the checker's verdict."""
        return (self.result.status is Status.SOLVED) == self.success

    def path_file(self) -> dict[str, Any]:
        """The path-file JSON object (see :func:`planner.files.path_file.path_file_data`), with the
        raw cost and the post-processing report when it ran."""
        data = path_file_data(self.result, self.seed)
        if self.budget_hit is not None:
            data["budget_hit"] = self.budget_hit
        if self.smoothing is not None:
            data.update(raw_cost=self.raw_cost, smooth_time_s=self.smoothing.time_s,
                        smoothing=self.smoothing.to_dict(timings=False))
        return data


def post_process(problem: Problem, result: PlanResult, method: SmoothMethod, seed: int,
                 max_time_s: float | None = None,
                 deadline: Deadline | None = None) -> tuple[PlanResult, SmoothReport]:
    """``result`` with its path post-processed by ``method`` (seeded by ``seed``, within
    ``deadline``); coverage, seen points and ``new_seen`` are recomputed for the new waypoints."""
    from planner.post.smoothing import SmoothOptions, smooth

    options = SmoothOptions(method=method) if max_time_s is None else SmoothOptions(method=method,
                                                                                     max_time_s=max_time_s)
    path, report = smooth(problem, result.path, options, rng=np.random.default_rng(seed), deadline=deadline)
    if not problem.n_points:
        return dataclasses.replace(result, path=path, cost=report.cost_after), report
    first = problem.visibility.first_seen(path)
    extra = dict(result.extra)
    if "new_seen" in extra:  # the waypoints changed: recompute where each point is first seen
        extra["new_seen"] = problem.visibility.new_seen(path)
    return dataclasses.replace(
        result, path=path, cost=report.cost_after, coverage=float((first >= 0).mean()),
        seen=tuple(int(i) for i in np.nonzero(first >= 0)[0]), extra=extra,
    ), report


def plan(problem: Problem, kind: PlannerKind | str | None = None, options: Mapping[str, Any] | None = None,
         seed: int = 0, post: SmoothMethod | str | None = "all", post_time_s: float | None = None,
         planner_fn: PlannerFn = run_planner, deadline: Deadline | None = None) -> Outcome:
    """Plan, post-process and re-check: the library form of ``planner plan``.

    Parameters
    ----------
    problem
        The problem.
    kind
        The planner (a :class:`PlannerKind` or its name); ``None`` picks :func:`default_kind`.
    options
        The planner's options as a plain mapping (see :func:`planner.app.registry.option_names`).
    seed
        Seeds the planner and the post-processing: the same seed gives the same outcome.
    post
        Post-processing method (see :class:`planner.post.smoothing.SmoothMethod`), ``None`` for none.
    post_time_s
        Budget of the post-processing (seconds); ``None`` keeps its default.
    planner_fn
        The planner call (default :func:`run_planner`; tests and experiments may pass their own).
    deadline
        One budget for the whole call: planning gets :data:`PLAN_SHARE` of it when
        post-processing follows, post-processing the rest. Cancelling it (a signal) stops both;
        the result is then the best path so far with status ``interrupted``.

    Raises
    ------
    ValueError
        Unknown planner or option, or a bad option value (before anything runs).
    """
    options = dict(options or {})
    if kind is None:
        kind = default_kind(problem, options.get("coverage") is not None)
    name = kind.value if isinstance(kind, PlannerKind) else str(kind)
    if deadline is None:
        result = planner_fn(problem, name, options, seed)
    else:
        share = deadline.fraction(PLAN_SHARE) if post is not None else deadline
        result = planner_fn(problem, name, options, seed, deadline=share)
    raw_cost, report = result.cost, None
    if post is not None and len(result.path) >= 2 and not (deadline is not None and deadline.expired()):
        from planner.post.smoothing import SmoothMethod

        result, report = post_process(problem, result, SmoothMethod(post), seed, post_time_s, deadline)
    if deadline is not None and deadline.cancelled is not None:
        result = dataclasses.replace(result, status=Status.INTERRUPTED, reason=f"{deadline.cancelled}; "
                                     f"the best path so far ({result.reason})")
    check = check_path(problem, np.asarray(result.path, dtype=float)) if len(result.path) else None
    return Outcome(result=result, raw_cost=raw_cost, smoothing=report, check=check,
                   target=target_coverage(problem, options), seed=seed)
