"""Post-processing of planned paths: shorter, smoother, and never worse than the input.

:func:`smooth` runs one of four methods (:class:`SmoothMethod`):

``shortcut``
    Coverage-preserving shortcutting (:mod:`planner.post.shortcut`).
``nlp``
    The CasADi/IPOPT smoothing NLP (:mod:`planner.post.path_nlp`) on the given path, then the polish
    (see ``all``).
``all`` (default)
    A quick shortcut pass, then the NLP from its result, then a short shortcut *polish* that
    drops the waypoints the dense NLP path no longer needs. (The NLP does the real work; a
    thorough shortcut first would only cost time.)
``ompl``
    OMPL's ``PathSimplifier`` through :func:`planner.motion.ompl_backend.simplify_ompl`, for comparison;
    it knows nothing of coverage, so on inspection problems its result is kept only if it
    happens to see every point the input saw.

Whatever a stage produces is re-checked with the exact checkers (every waypoint valid, every
motion certified, the start unchanged, the goal still reached, every point the input saw still
seen from some waypoint) and kept only when it is also no longer (``joints`` metric) than the
path so far. So the result is never invalid, never longer, and never sees less than the input.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import numpy as np

from planner.core.metrics import Metric, joint_delta, path_cost
from planner.core.pathcheck import START_TOLERANCE
from planner.core.problem import Problem
from planner.motion.ompl_options import SimplifyMethod
from planner.post.path_nlp import NlpOptions, path_nlp, resample, unwrap
from planner.post.shortcut import ShortcutOptions, shortcut_path

log = logging.getLogger(__name__)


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


# ---------------------------------------------------------------------- exact acceptance
@dataclass(frozen=True)
class _Target:
    """What every result must keep: the start, the goal, the points the input saw."""

    problem: Problem
    start: np.ndarray
    required: np.ndarray      # boolean (P,)

    def problem_with(self, path: np.ndarray) -> str | None:
        """Why ``path`` is unacceptable, or ``None`` (exact checks only)."""
        p = self.problem
        if len(path) == 0:
            return "empty path"
        if np.abs(joint_delta(p.arm, self.start, path[0])).max() > START_TOLERANCE:
            return "waypoint 0 is not the problem's start"
        valid = p.validity.is_valid(path)
        if not valid.all():
            return f"waypoint {int(np.argmin(valid))} is invalid"
        if len(path) > 1:
            motions = p.motion.motions_valid(path[:-1], path[1:])
            if not motions.all():
                return f"motion {int(np.argmin(motions))} is not certified collision-free"
        if p.goal is not None and not bool(p.goal_reached(path[-1])):
            return "the last waypoint does not reach the goal"
        if self.required.any():
            seen = p.visibility.seen(path).any(axis=0)
            lost = np.nonzero(self.required & ~seen)[0]
            if len(lost):
                return f"{len(lost)} inspection point(s) no longer seen (first: {int(lost[0])})"
        return None


def _seen_any(problem: Problem, path: np.ndarray) -> np.ndarray:
    if problem.n_points == 0:
        return np.zeros(0, dtype=bool)
    return problem.visibility.seen(path).any(axis=0)


# ---------------------------------------------------------------------- the NLP stage
def _keepers(problem: Problem, path: np.ndarray, required: np.ndarray) -> dict[int, list[int]]:
    """Waypoints that will keep seeing the required points: a greedy set cover.

    Returns ``{waypoint index: [point indices it is responsible for]}``.
    """
    if not required.any():
        return {}
    seen = problem.visibility.seen(path) & required
    left = required.copy()
    out: dict[int, list[int]] = {}
    while left.any():
        gain = (seen & left).sum(axis=1)
        w = int(np.argmax(gain))
        if gain[w] == 0:        # cannot happen: every required point is seen by some waypoint
            break
        pts = np.nonzero(seen[w] & left)[0]
        out[w] = [int(i) for i in pts]
        left[pts] = False
    return out


def _nlp_stage(target: _Target, path: np.ndarray, options: NlpOptions,
               deadline: float) -> tuple[np.ndarray | None, str]:
    """Resample, solve, re-check exactly; on failure re-solve with a doubled margin."""
    problem = target.problem
    arm = problem.arm
    keep = _keepers(problem, path, target.required)
    U = unwrap(arm, path)
    span = float(np.abs(np.diff(U, axis=0)).max(axis=1).sum()) if len(path) > 1 else 0.0
    knots = np.array(sorted(keep), dtype=int)
    needed = max(math.ceil(span / options.step) + 1, len(knots) + 2)
    n_wp = max(options.waypoint_count(needed), len(set(knots.tolist()) | {0, len(path) - 1}))
    initial, slots = resample(arm, path, n_wp, knots)
    all_knots = np.unique(np.concatenate(([0, len(path) - 1], knots))).astype(int)
    slot_of = dict(zip(all_knots.tolist(), slots.tolist()))
    keepers = tuple(sorted((slot_of[w], p) for w, pts in keep.items() for p in pts))
    nlp, built = path_nlp(problem, n_wp, keepers, options)
    margin = options.margin
    guess = initial
    notes = [f"N={n_wp}" + (f", {len(keepers)} kept views" if keepers else "")]
    if built:
        notes.append(f"built in {nlp.build_time_s:.2f} s")
    for attempt in range(options.repair_attempts + 1):
        sol = nlp.solve(guess, margin)
        why = target.problem_with(sol.path)
        notes.append(f"solve {attempt + 1}: {sol.iterations} it, {sol.solve_time_s:.2f} s, "
                     f"{sol.status}" + (f", rejected ({why})" if why else ""))
        if why is None:
            return sol.path, "; ".join(notes)
        if time.perf_counter() >= deadline:
            break
        margin *= 2.0
        guess = sol.path if _all_waypoints_valid(problem, sol.path) else initial
    return None, "; ".join(notes)


def _all_waypoints_valid(problem: Problem, path: np.ndarray) -> bool:
    return bool(problem.validity.is_valid(path).all())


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
    deadline = t0 + options.max_time_s
    arm = problem.arm
    path = arm.check_config_shape(np.array(path, dtype=float))
    target = _Target(problem, np.asarray(problem.start, dtype=float), _seen_any(problem, path))
    why = target.problem_with(path)
    if why is not None:
        raise ValueError(f"cannot smooth an invalid path: {why}")
    cost0 = path_cost(arm, path, Metric.JOINTS)
    best, best_cost = path, cost0
    stages: list[StageReport] = []

    def run(name: str, fn: Any) -> None:
        nonlocal best, best_cost
        s0 = time.perf_counter()
        try:
            out, detail = fn(best)
        except RuntimeError as exc:          # a solver failure must not lose the path
            out, detail = None, f"failed: {exc}"
        kept = False
        if out is not None:
            out = np.asarray(out, dtype=float)
            why = target.problem_with(out)
            cost = path_cost(arm, out, Metric.JOINTS) if why is None else math.inf
            if why is not None:
                detail = f"{detail}; rejected: {why}" if detail else f"rejected: {why}"
            elif cost > best_cost:
                detail = f"{detail}; rejected: longer ({cost:.1f} > {best_cost:.1f})"
            else:
                kept = True
        before = best_cost
        if kept:
            best, best_cost = out, cost
        stages.append(StageReport(name, before, best_cost, time.perf_counter() - s0, kept, detail))

    def budget(own: float) -> float:
        return max(min(own, deadline - time.perf_counter()), 1e-3)

    def shortcut_fn(opts: ShortcutOptions) -> Any:
        def fn(p: np.ndarray) -> tuple[np.ndarray, str]:
            local = dataclasses.replace(opts, max_time_s=budget(opts.max_time_s))
            out, st = shortcut_path(problem, p, local, rng)
            return out, f"{st.rounds} rounds, {st.accepted} edits, {st.motions_checked} motions checked"
        return fn

    def nlp_fn(p: np.ndarray) -> tuple[np.ndarray | None, str]:
        return _nlp_stage(target, p, options.nlp, deadline)

    def ompl_fn(p: np.ndarray) -> tuple[np.ndarray, str]:
        from planner.motion.ompl_backend import simplify_ompl

        out = simplify_ompl(problem, p, options.ompl_method, budget(options.ompl_time_s), rng)
        return out, options.ompl_method.value

    method = options.method
    if len(path) >= 2:
        if method is SmoothMethod.SHORTCUT:
            run("shortcut", shortcut_fn(options.shortcut))
        if method is SmoothMethod.ALL:
            run("shortcut", shortcut_fn(options.pre_nlp))
        if method in (SmoothMethod.NLP, SmoothMethod.ALL) and time.perf_counter() < deadline:
            run("nlp", nlp_fn)
            if stages[-1].kept and time.perf_counter() < deadline:
                run("polish", shortcut_fn(options.polish))
        if method is SmoothMethod.OMPL:
            run("ompl", ompl_fn)
    report = SmoothReport(
        method=method,
        cost_before=cost0,
        cost_after=best_cost,
        coverage_before=float(target.required.mean()) if problem.n_points else None,
        coverage_after=float(_seen_any(problem, best).mean()) if problem.n_points else None,
        goal_reached=None if problem.goal is None else bool(problem.goal_reached(best[-1])),
        waypoints_before=len(path),
        waypoints_after=len(best),
        stages=tuple(stages),
        time_s=time.perf_counter() - t0,
    )
    log.info("smooth (%s): cost %.1f -> %.1f (%.0f %%) in %.2f s", method.value, cost0, best_cost,
             100.0 * report.reduction, report.time_s)
    return best, report


__all__ = ["SmoothMethod", "SmoothOptions", "SmoothReport", "StageReport", "smooth"]
