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
input saw still seen from some waypoint) and kept only when it is also no longer (``joints``
metric) than the path so far. So the result is never invalid, never longer, and never sees less than the input.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum
from functools import partial
from typing import Any

import numpy as np

from planner.core.problem import Problem
from planner.motion.ompl_options import SimplifyMethod
from planner.post.acceptance import AcceptanceRule, Verdict
from planner.post.nlp_stage import run_nlp_stage
from planner.post.path_nlp import NlpOptions
from planner.post.shortcut import ShortcutOptions, shortcut_path

log = logging.getLogger(__name__)

#: Shortest time budget (seconds) a stage gets, even when the run's deadline has passed.
MIN_STAGE_BUDGET_S = 1e-3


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
        Overall wall-clock budget (seconds); each stage also has its own.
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
        Joints-metric cost of the path entering and leaving the stage (workspace units).
    time_s
        Wall-clock time of the stage (seconds).
    kept
        Whether the stage's result was kept (it passed the exact checks and was not longer).
    detail
        One line on what happened (iterations, repairs, why a result was rejected).
    """

    name: str
    cost_before: float
    cost_after: float
    time_s: float
    kept: bool
    detail: str = ""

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
    cost_before, cost_after
        Joints-metric cost of the input and of the output (workspace units).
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
    """

    method: SmoothMethod
    cost_before: float
    cost_after: float
    coverage_before: float | None
    coverage_after: float | None
    goal_reached: bool | None
    waypoints_before: int
    waypoints_after: int
    stages: tuple[StageReport, ...]
    time_s: float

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
        }
        if timings:
            out["time_s"] = self.time_s
            for d, s in zip(out["stages"], self.stages):
                d.update(time_s=s.time_s, detail=s.detail)
        return out


# ---------------------------------------------------------------------- the run
@dataclass(frozen=True)
class _Proposal:
    """What a stage proposes: a path (or ``None``), one line on what it did, and the path's
    verdict when the stage has judged it already."""

    path: np.ndarray | None
    detail: str
    verdict: Verdict | None = None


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
                 rng: np.random.Generator, t0: float) -> None:
        self.problem, self.options, self.rng, self.t0 = problem, options, rng, t0
        self.deadline = t0 + options.max_time_s
        self.rule, verdict = AcceptanceRule.for_input(problem, path)
        if not verdict.ok:
            raise ValueError(f"cannot smooth an invalid path: {verdict.why}")
        self.input, self.input_report = path, verdict.report
        self.best, self.best_report = path, verdict.report
        self.stages: list[StageReport] = []

    def run(self) -> tuple[np.ndarray, SmoothReport]:
        """Run the method's stages and report."""
        if len(self.input) >= 2:
            self.run_stages(self.options.method)
        report = self.report()
        log.info("smooth (%s): cost %.1f -> %.1f (%.0f %%) in %.2f s", report.method.value,
                 report.cost_before, report.cost_after, 100.0 * report.reduction, report.time_s)
        return self.best, report

    def run_stages(self, method: SmoothMethod) -> None:
        """The stages of ``method``, in order; the polish runs only after a kept NLP result."""
        o = self.options
        if method is SmoothMethod.SHORTCUT:
            self.stage("shortcut", partial(self.shortcut, o.shortcut))
        if method is SmoothMethod.ALL:
            self.stage("shortcut", partial(self.shortcut, o.pre_nlp))
        nlp_kept = (method in (SmoothMethod.NLP, SmoothMethod.ALL) and self.time_left()
                    and self.stage("nlp", self.nlp))
        if nlp_kept and self.time_left():
            self.stage("polish", partial(self.shortcut, o.polish))
        if method is SmoothMethod.OMPL:
            self.stage("ompl", self.ompl)

    def time_left(self) -> bool:
        """Whether the run's deadline is still ahead."""
        return time.perf_counter() < self.deadline

    def budget(self, own_s: float) -> float:
        """A stage's time budget (seconds): its own, cut to the time left, never below
        :data:`MIN_STAGE_BUDGET_S`."""
        return max(min(own_s, self.deadline - time.perf_counter()), MIN_STAGE_BUDGET_S)

    def stage(self, name: str, propose: Callable[[np.ndarray], _Proposal]) -> bool:
        """Run one stage on the best path, keep its result if acceptable and no longer, report it.

        Returns whether the result was kept.
        """
        s0 = time.perf_counter()
        before = self.best_report.cost
        try:
            proposal = propose(self.best)
        except RuntimeError as exc:          # a solver failure must not lose the path
            proposal = _Proposal(None, f"failed: {exc}")
        kept, detail = self.consider(proposal)
        self.stages.append(StageReport(name, before, self.best_report.cost,
                                       time.perf_counter() - s0, kept, detail))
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
    def shortcut(self, options: ShortcutOptions, path: np.ndarray) -> _Proposal:
        """A shortcut pass with ``options``, its time budget cut to the run's."""
        local = dataclasses.replace(options, max_time_s=self.budget(options.max_time_s))
        out, st = shortcut_path(self.problem, path, local, self.rng)
        return _Proposal(out, f"{st.rounds} rounds, {st.accepted} edits, {st.motions_checked} motions checked")

    def nlp(self, path: np.ndarray) -> _Proposal:
        """The NLP stage (:func:`planner.post.nlp_stage.run_nlp_stage`)."""
        result = run_nlp_stage(self.rule, path, self.options.nlp, self.deadline)
        return _Proposal(result.path, result.detail, result.verdict)

    def ompl(self, path: np.ndarray) -> _Proposal:
        """OMPL's ``PathSimplifier`` (OMPL is imported here, only when this stage runs)."""
        from planner.motion.ompl_backend import simplify_ompl

        o = self.options
        out = simplify_ompl(self.problem, path, o.ompl_method, self.budget(o.ompl_time_s), self.rng)
        return _Proposal(out, o.ompl_method.value)

    # ------------------------------------------------------------------ report
    def report(self) -> SmoothReport:
        """What the run did so far."""
        before, after = self.input_report, self.best_report
        return SmoothReport(
            method=self.options.method,
            cost_before=before.cost,
            cost_after=after.cost,
            coverage_before=before.coverage,
            coverage_after=after.coverage,
            goal_reached=after.goal_reached,
            waypoints_before=len(self.input),
            waypoints_after=len(self.best),
            stages=tuple(self.stages),
            time_s=time.perf_counter() - self.t0,
        )


# ---------------------------------------------------------------------- entry point
def smooth(problem: Problem, path: np.ndarray, options: SmoothOptions | None = None,
           rng: np.random.Generator | None = None) -> tuple[np.ndarray, SmoothReport]:
    """Shorten and smooth a valid path without losing validity, the goal, or coverage.

    Parameters
    ----------
    problem
        The problem the path solves.
    path
        Waypoints ``(N, n)`` (radians) of a valid path starting at the problem's start.
    options
        Method and per-stage options.
    rng
        Source of every random choice (shortcut candidates, OMPL's seed).

    Returns
    -------
    path
        The new waypoints: valid, same start, the goal still reached (goal problems), every point
        the input saw still seen, and no longer than the input (``joints`` metric).
    report
        Costs, coverage, time and gain per stage.

    Raises
    ------
    ValueError
        The path has the wrong shape or is not valid to begin with.
    """
    options = options if options is not None else SmoothOptions()
    rng = rng if rng is not None else np.random.default_rng()
    t0 = time.perf_counter()
    path = problem.arm.check_config_shape(np.array(path, dtype=float))
    return _SmoothRun(problem, path, options, rng, t0).run()


__all__ = ["SmoothMethod", "SmoothOptions", "SmoothReport", "StageReport", "smooth"]
