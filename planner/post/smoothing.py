"""Post-processing of planned paths: shorter, smoother, and never worse than the input.

:func:`smooth` runs one of four methods (:class:`SmoothMethod`):

``shortcut``
    Coverage-preserving shortcutting (:mod:`planner.post.shortcut`).
``nlp``
    The CasADi/IPOPT smoothing NLP (:mod:`planner.post.nlp_stage`, :mod:`planner.post.path_nlp`)
    on the given path, then the polish (see ``all``).
``all`` (default)
    A quick shortcut pass, then the NLP from its result, then a short shortcut *polish* that
    drops the waypoints the dense NLP path no longer needs. (The NLP does the real work; a
    thorough shortcut first would only cost time.)
``ompl``
    OMPL's ``PathSimplifier`` through :func:`planner.motion.ompl_backend.simplify_ompl`, for comparison;
    it knows nothing of coverage, so on inspection problems its result is kept only if it
    happens to see every point the input saw.

Whatever a stage produces is judged by one rule (:class:`planner.post.acceptance.AcceptanceRule`,
built on the independent checker :func:`planner.core.pathcheck.check_path`: every waypoint
valid, every motion certified, the start unchanged, the goal still reached, every point the
input saw still seen from some waypoint) and kept only when it is also no longer than the path
so far in the problem's cost metric (:attr:`planner.core.problem.Problem.cost_metric`, which the
shortcuts and the NLP objective minimise too). So the result is never invalid, never longer, and
never sees less than the input.

Anytime and deadline-bound: :func:`smooth` runs to one :class:`planner.core.budget.Deadline`
(the caller's, capped at ``max_time_s``); every stage gets a share of it, stops at it, and the
best accepted path so far is returned. By default the work is bounded by counts (shortcut rounds,
IPOPT iterations, repair attempts), so the seed alone decides the result; when a time limit binds
the report says so (:attr:`SmoothReport.budget_hit`).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum
from functools import partial
from typing import Any

import numpy as np

from planner.core.budget import Deadline, resolve
from planner.core.metrics import Metric
from planner.core.problem import Problem
from planner.motion.ompl_options import SimplifyMethod
from planner.post.acceptance import AcceptanceRule, Verdict
from planner.post.nlp_stage import run_nlp_stage
from planner.post.path_nlp import NlpOptions
from planner.post.shortcut import ShortcutOptions, shortcut_path

log = logging.getLogger(__name__)

#: Share of the time left that the shortcut pass before the NLP may use (fraction; a cap: its
#: rounds bound it first).
PRE_NLP_SHARE = 0.2
#: Share of the time left that the NLP stage may use; the polish gets the rest (fraction).
NLP_SHARE = 0.85
#: :attr:`SmoothReport.budget_hit` when a time limit or the deadline cut the work short.
TIME_HIT = "time"


class SmoothMethod(str, Enum):
    """Post-processing method of :func:`smooth`."""

    SHORTCUT = "shortcut"
    NLP = "nlp"
    ALL = "all"
    OMPL = "ompl"


def _quick_shortcut() -> ShortcutOptions:
    """Greedy passes and a few random rounds: the shortcut pass around the NLP."""
    return ShortcutOptions(max_rounds=10, patience=3, max_time_s=3.0)


def _polish() -> ShortcutOptions:
    """Greedy passes and a few full shortcuts: drops the NLP path's redundant waypoints."""
    return ShortcutOptions(max_rounds=10, patience=3, partial_share=0.0, vertex_share=0.5,
                           max_time_s=3.0)


@dataclass(frozen=True)
class SmoothOptions:
    """Options of :func:`smooth`.

    Attributes
    ----------
    method
        Which stages run (:class:`SmoothMethod`).
    max_time_s
        Overall wall-clock cap (seconds), also on the caller's deadline; each stage also has
        its own cap. The counts in the stage options bound the work first.
    shortcut
        Options of the ``shortcut`` method.
    pre_nlp
        Options of the quick shortcut pass before the NLP (``all``).
    nlp
        Options of the NLP stage.
    polish
        Options of the shortcut pass after the NLP (``all`` and ``nlp``).
    ompl_method
        The ``PathSimplifier`` operation of the ``ompl`` method.
    ompl_time_s
        Budget of the time-bounded OMPL operations (seconds).
    """

    method: SmoothMethod = SmoothMethod.ALL
    max_time_s: float = 30.0
    shortcut: ShortcutOptions = field(default_factory=ShortcutOptions)
    pre_nlp: ShortcutOptions = field(default_factory=_quick_shortcut)
    nlp: NlpOptions = field(default_factory=NlpOptions)
    polish: ShortcutOptions = field(default_factory=_polish)
    ompl_method: SimplifyMethod = SimplifyMethod.SIMPLIFY_MAX
    ompl_time_s: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "method", SmoothMethod(self.method))
        object.__setattr__(self, "ompl_method", SimplifyMethod(self.ompl_method))
        for name in ("max_time_s", "ompl_time_s"):
            v = getattr(self, name)
            if not (v > 0.0 and math.isfinite(v)):
                raise ValueError(f"{name} must be a positive number of seconds, got {v}")


@dataclass(frozen=True)
class StageReport:
    """One stage of :func:`smooth`.

    Attributes
    ----------
    name
        ``"shortcut"``, ``"nlp"``, ``"polish"`` or ``"ompl"``.
    cost_before, cost_after
        Cost of the path entering and leaving the stage in the problem's metric
        (:attr:`SmoothReport.cost_metric`).
    time_s
        Wall-clock time of the stage (seconds).
    kept
        Whether the stage's result was kept (it passed the exact checks and was not longer).
    detail
        One line on what happened (iterations, repairs, why a result was rejected).
    budget_hit
        Whether a time limit or the deadline cut the stage short.
    """

    name: str
    cost_before: float
    cost_after: float
    time_s: float
    kept: bool
    detail: str = ""
    budget_hit: bool = False

    @property
    def gain(self) -> float:
        """Cost removed by this stage (workspace units)."""
        return self.cost_before - self.cost_after


@dataclass(frozen=True)
class SmoothReport:
    """What :func:`smooth` did.

    Attributes
    ----------
    method
        The method run.
    cost_metric
        The metric of every cost here (the problem's): ``joints`` and ``ee`` in workspace units,
        ``cspace`` in radians.
    cost_before, cost_after
        Cost of the input and of the output in :attr:`cost_metric`.
    coverage_before, coverage_after
        Fraction of inspection points seen from the waypoints; ``None`` without points.
    goal_reached
        Whether the output's last waypoint reaches the goal; ``None`` without a goal.
    waypoints_before, waypoints_after
        Waypoint counts.
    stages
        Per-stage reports, in order.
    time_s
        Total wall-clock time (seconds).
    budget_hit
        ``"time"`` when a time limit or the deadline (or its cancellation) cut the work short,
        else ``None`` (the counts alone decided: the seed fixes the result).
    """

    method: SmoothMethod
    cost_metric: Metric
    cost_before: float
    cost_after: float
    coverage_before: float | None
    coverage_after: float | None
    goal_reached: bool | None
    waypoints_before: int
    waypoints_after: int
    stages: tuple[StageReport, ...]
    time_s: float
    budget_hit: str | None = None

    @property
    def reduction(self) -> float:
        """Relative cost reduction (fraction of the input's cost)."""
        return 1.0 - self.cost_after / self.cost_before if self.cost_before > 0.0 else 0.0

    def gain_shares(self) -> dict[str, float]:
        """Share of the total cost reduction contributed by each stage (fractions summing to 1)."""
        total = self.cost_before - self.cost_after
        shares: dict[str, float] = {}
        for s in self.stages:
            shares[s.name] = shares.get(s.name, 0.0) + (s.gain / total if total > 0.0 else 0.0)
        return shares

    def to_dict(self, timings: bool = True) -> dict[str, Any]:
        """JSON-ready dictionary; ``timings=False`` leaves out every wall-clock figure (times and
        the stage details, which quote solve times), so equal runs give equal dictionaries."""
        out: dict[str, Any] = {
            "method": self.method.value,
            "cost_metric": self.cost_metric.value,
            "cost_before": self.cost_before,
            "cost_after": self.cost_after,
            "reduction": self.reduction,
            "coverage_before": self.coverage_before,
            "coverage_after": self.coverage_after,
            "goal_reached": self.goal_reached,
            "waypoints_before": self.waypoints_before,
            "waypoints_after": self.waypoints_after,
            "stages": [{"name": s.name, "cost_before": s.cost_before, "cost_after": s.cost_after,
                        "kept": s.kept} for s in self.stages],
            "budget_hit": self.budget_hit,
        }
        if timings:
            out["time_s"] = self.time_s
            for d, s in zip(out["stages"], self.stages):
                d.update(time_s=s.time_s, detail=s.detail)
        return out


# ---------------------------------------------------------------------- the run
@dataclass(frozen=True)
class _Proposal:
    """What a stage proposes: a path (or ``None``), one line on what it did, the path's verdict
    when the stage has judged it already, and whether a time limit cut the stage short."""

    path: np.ndarray | None
    detail: str
    verdict: Verdict | None = None
    budget_hit: bool = False


def _join(detail: str, note: str) -> str:
    """``note`` appended to a stage's detail line."""
    return f"{detail}; {note}" if detail else note


class _SmoothRun:
    """State of one :func:`smooth` run: the acceptance rule, the best path so far, the stages.

    Raises
    ------
    ValueError
        The input path is not acceptable itself (see :class:`planner.post.acceptance.AcceptanceRule`).
    """

    def __init__(self, problem: Problem, path: np.ndarray, options: SmoothOptions,
                 rng: np.random.Generator, deadline: Deadline | None) -> None:
        self.problem, self.options, self.rng = problem, options, rng
        self.t0 = time.perf_counter()
        self.deadline = resolve(deadline, options.max_time_s)
        self.rule, verdict = AcceptanceRule.for_input(problem, path)
        if not verdict.ok:
            raise ValueError(f"cannot smooth an invalid path: {verdict.why}")
        self.input, self.input_report = path, verdict.report
        self.best, self.best_report = path, verdict.report
        self.stages: list[StageReport] = []
        #: Whether a time limit or the deadline cut some work short.
        self.hit = False

    def run(self) -> tuple[np.ndarray, SmoothReport]:
        """Run the method's stages and report."""
        if len(self.input) >= 2:
            self.run_stages(self.options.method)
        report = self.report()
        log.info("smooth (%s): %s cost %.1f -> %.1f (%.0f %%) in %.2f s%s", report.method.value,
                 report.cost_metric.value, report.cost_before, report.cost_after,
                 100.0 * report.reduction, report.time_s, " (time budget hit)" if self.hit else "")
        return self.best, report

    def run_stages(self, method: SmoothMethod) -> None:
        """The stages of ``method``, in order, each on its share of the deadline; the polish runs
        only after a kept NLP result."""
        o = self.options
        if method is SmoothMethod.SHORTCUT:
            self.stage("shortcut", partial(self.shortcut, o.shortcut), self.deadline)
        if method is SmoothMethod.ALL:
            self.stage("shortcut", partial(self.shortcut, o.pre_nlp), self.deadline.fraction(PRE_NLP_SHARE))
        nlp_kept = (method in (SmoothMethod.NLP, SmoothMethod.ALL)
                    and self.stage("nlp", self.nlp, self.deadline.fraction(NLP_SHARE)))
        if nlp_kept:
            self.stage("polish", partial(self.shortcut, o.polish), self.deadline)
        if method is SmoothMethod.OMPL:
            self.stage("ompl", self.ompl, self.deadline)

    def stage(self, name: str, propose: Callable[[np.ndarray, Deadline], _Proposal],
              share: Deadline) -> bool:
        """Run one stage on the best path within ``share``, keep its result if acceptable and no
        longer, report it. A stage whose share has expired is not started.

        Returns whether the result was kept.
        """
        if share.expired():
            self.hit = True
            return False
        s0 = time.perf_counter()
        before = self.best_report.cost
        try:
            proposal = propose(self.best, share)
        except RuntimeError as exc:          # a solver failure must not lose the path
            proposal = _Proposal(None, f"failed: {exc}")
        kept, detail = self.consider(proposal)
        self.hit = self.hit or proposal.budget_hit
        self.stages.append(StageReport(name, before, self.best_report.cost, time.perf_counter() - s0,
                                       kept, detail, proposal.budget_hit))
        return kept

    def consider(self, proposal: _Proposal) -> tuple[bool, str]:
        """Make the proposed path the best one if the rule accepts it and it is no longer.

        Returns whether it was kept and the stage's detail line (with why it was rejected).
        """
        if proposal.path is None:
            return False, proposal.detail
        path = np.asarray(proposal.path, dtype=float)
        verdict = proposal.verdict if proposal.verdict is not None else self.rule.judge(path)
        if not verdict.ok:
            return False, _join(proposal.detail, f"rejected: {verdict.why}")
        cost, best_cost = verdict.report.cost, self.best_report.cost
        if cost > best_cost:
            return False, _join(proposal.detail, f"rejected: longer ({cost:.1f} > {best_cost:.1f})")
        self.best, self.best_report = path, verdict.report
        return True, proposal.detail

    # ------------------------------------------------------------------ stages
    def shortcut(self, options: ShortcutOptions, path: np.ndarray, share: Deadline) -> _Proposal:
        """A shortcut pass with ``options`` within ``share``."""
        out, st = shortcut_path(self.problem, path, options, self.rng, deadline=share)
        return _Proposal(out, f"{st.rounds} rounds, {st.accepted} edits, {st.motions_checked} motions checked",
                         budget_hit=st.budget_hit)

    def nlp(self, path: np.ndarray, share: Deadline) -> _Proposal:
        """The NLP stage (:func:`planner.post.nlp_stage.run_nlp_stage`) within ``share``."""
        result = run_nlp_stage(self.rule, path, self.options.nlp, share)
        return _Proposal(result.path, result.detail, result.verdict, result.budget_hit)

    def ompl(self, path: np.ndarray, share: Deadline) -> _Proposal:
        """OMPL's ``PathSimplifier`` (OMPL is imported here, only when this stage runs); its
        time-bounded operations get ``ompl_time_s``, cut to ``share``."""
        from planner.motion.ompl_backend import simplify_ompl

        o = self.options
        budget = min(o.ompl_time_s, share.remaining())
        out = simplify_ompl(self.problem, path, o.ompl_method, budget, self.rng)
        return _Proposal(out, o.ompl_method.value)

    # ------------------------------------------------------------------ report
    def report(self) -> SmoothReport:
        """What the run did so far."""
        before, after = self.input_report, self.best_report
        return SmoothReport(
            method=self.options.method,
            cost_metric=self.problem.cost_metric,
            cost_before=before.cost,
            cost_after=after.cost,
            coverage_before=before.coverage,
            coverage_after=after.coverage,
            goal_reached=after.goal_reached,
            waypoints_before=len(self.input),
            waypoints_after=len(self.best),
            stages=tuple(self.stages),
            time_s=time.perf_counter() - self.t0,
            budget_hit=TIME_HIT if self.hit else None,
        )


# ---------------------------------------------------------------------- entry point
def smooth(problem: Problem, path: np.ndarray, options: SmoothOptions | None = None,
           rng: np.random.Generator | None = None,
           deadline: Deadline | None = None) -> tuple[np.ndarray, SmoothReport]:
    """Shorten and smooth a valid path without losing validity, the goal, or coverage.

    Parameters
    ----------
    problem
        The problem the path solves; its cost metric is what every stage minimises.
    path
        Waypoints ``(N, n)`` (radians) of a valid path starting at the problem's start.
    options
        Method and per-stage options.
    rng
        Source of every random choice (shortcut candidates, OMPL's seed).
    deadline
        The caller's deadline (capped at ``options.max_time_s``). Every stage stops at its share
        of it; after :meth:`~planner.core.budget.Deadline.cancel` the best accepted path so far
        is returned at once.

    Returns
    -------
    path
        The new waypoints: valid, same start, the goal still reached (goal problems), every point
        the input saw still seen, and no longer than the input (the problem's metric).
    report
        Costs (in the problem's metric), coverage, time, gain per stage, and ``budget_hit``.

    Raises
    ------
    ValueError
        The path has the wrong shape or is not valid to begin with.
    """
    options = options if options is not None else SmoothOptions()
    rng = rng if rng is not None else np.random.default_rng()
    path = problem.arm.check_config_shape(np.array(path, dtype=float))
    return _SmoothRun(problem, path, options, rng, deadline).run()


__all__ = ["SmoothMethod", "SmoothOptions", "SmoothReport", "StageReport", "smooth"]
