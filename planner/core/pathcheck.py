"""Independent check of a path against a problem: validity, cost, goal and coverage.

This is what ``planner check`` runs and what the tests use to re-check planner output; it
relies only on the validity, motion and visibility code, never on a planner's bookkeeping.

Every problem found is a :class:`PathIssue` naming its kind (the obstacle hit, the links in
self-contact, the joint folding through +-pi, out of bounds, a joint outside its limit, or a
motion that could not be certified although no sampled state collides), where it is (waypoint
or motion, joint, obstacle, links, clearance) and a one-line text.

With ``reference=True`` the check shares no code with :class:`~planner.core.validity.ArmValidity`,
:class:`~planner.core.motion_check.MotionChecker` or :class:`~planner.core.visibility.Visibility`:
waypoints, motions (sampled :data:`REFERENCE_REFINEMENT` times finer than the motion checker,
certified step by step, plus the analytic fold test), the goal and coverage all come from the
plain shapely code of :mod:`planner.core.reference`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planner.core import reference
from planner.core.metrics import Metric, interpolate, joint_delta, path_cost
from planner.core.problem import Problem
from planner.core.reference import IssueKind, StateIssue

#: A path must start within this of the problem's start configuration (radians per joint).
START_TOLERANCE = 1e-6

#: Motions are sampled this many times finer than the motion checker's resolution when a
#: rejected motion is diagnosed, and in the reference mode.
REFERENCE_REFINEMENT = 4

__all__ = ["REFERENCE_REFINEMENT", "START_TOLERANCE", "IssueKind", "PathIssue", "PathReport", "check_path"]


@dataclass(frozen=True)
class PathIssue:
    """One problem of a path.

    Attributes
    ----------
    kind
        What is wrong.
    text
        One line, e.g. ``"motion 3 -> 4 is not collision-free: link 2 touches obstacle 1"``.
    waypoint
        The invalid waypoint's index (waypoint problems).
    motion
        ``(i, i + 1)``: the motion's waypoints (motion problems).
    joint
        The joint involved: outside its limit, out of bounds, folding (the relative joint), or
        the link touching an obstacle.
    obstacle
        The obstacle's index (obstacle contact, or the nearest obstacle of an uncertified motion).
    links
        The two links in contact (self-contact, fold).
    clearance
        Workspace units: the smallest clearance along an uncertified motion.
    """

    kind: IssueKind
    text: str
    waypoint: int | None = None
    motion: tuple[int, int] | None = None
    joint: int | None = None
    obstacle: int | None = None
    links: tuple[int, int] | None = None
    clearance: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary: ``kind``, ``text`` and the fields that apply."""
        out: dict[str, Any] = {"kind": self.kind.value, "text": self.text}
        for name in ("waypoint", "motion", "joint", "obstacle", "links", "clearance"):
            value = getattr(self, name)
            if value is not None:
                out[name] = list(value) if isinstance(value, tuple) else value
        return out


@dataclass(frozen=True)
class PathReport:
    """Result of :func:`check_path`.

    Attributes
    ----------
    valid
        Every waypoint and every motion is valid and the path starts at the start.
    problems
        The texts of :attr:`issues` (empty when valid).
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
    issues
        What is wrong, first problem first, as :class:`PathIssue` objects.
    valid_waypoints
        Boolean ``(N,)``: the validity of every waypoint.
    valid_motions
        Boolean ``(N - 1,)``: the validity of every motion (``False`` next to an invalid
        waypoint); ``None`` when ``first_only`` stopped before the motions were checked.
    reference
        Whether the reference mode produced the report.
    min_clearance
        Reference mode: the smallest clearance of any checked state (workspace units).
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
    issues: list[PathIssue] = field(default_factory=list)
    valid_waypoints: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    valid_motions: np.ndarray | None = None
    reference: bool = False
    min_clearance: float | None = None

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
            "issues": [i.to_dict() for i in self.issues],
        }


def check_path(problem: Problem, configs: np.ndarray, *, reference: bool = False,
               first_only: bool = False) -> PathReport:
    """Check every waypoint and every motion of ``configs`` ``(N, n)`` in ``problem``.

    Parameters
    ----------
    problem
        The problem (arm, world, start, goal, points, motion resolution).
    configs
        Waypoints ``(N, n)`` (radians, finite). An empty path gives an invalid report.
    reference
        Use the plain shapely reference code for everything (see the module docstring): slow,
        for tests and certification.
    first_only
        Stop at the first problem (cheap acceptance checks): :attr:`PathReport.issues` then
        holds at most one issue and motions are not checked when a waypoint is invalid.

    Raises
    ------
    ValueError
        ``configs`` is not ``(N, n)`` or holds a non-finite value.
    """
    configs = np.asarray(configs, dtype=float)
    if configs.ndim != 2 or configs.shape[1] != problem.arm.n_joints:
        raise ValueError(f"expected waypoints of shape (N, {problem.arm.n_joints}), got {configs.shape}")
    if not np.isfinite(configs).all():
        raise ValueError("waypoints must be finite")
    run = _Check(problem, configs, reference, first_only)
    if len(configs) == 0:
        run.add(PathIssue(IssueKind.EMPTY, "the path is empty"))
    else:
        run.check_start()
        run.check_waypoints()
        run.check_motions()
    return run.report()


class _Check:
    """One :func:`check_path` call: the issues found so far and the masks."""

    def __init__(self, problem: Problem, configs: np.ndarray, use_reference: bool, first_only: bool) -> None:
        self.problem, self.configs = problem, configs
        self.use_reference, self.first_only = use_reference, first_only
        self.issues: list[PathIssue] = []
        self.valid_waypoints = np.zeros(len(configs), dtype=bool)
        self.valid_motions: np.ndarray | None = None
        self.min_clearance = math.inf

    @property
    def done(self) -> bool:
        return self.first_only and bool(self.issues)

    def add(self, issue: PathIssue) -> None:
        if not self.done:
            self.issues.append(issue)

    def check_start(self) -> None:
        if np.abs(joint_delta(self.problem.arm, self.problem.start, self.configs[0])).max() > START_TOLERANCE:
            self.add(PathIssue(IssueKind.START, "waypoint 0 is not the problem's start configuration", waypoint=0))

    def check_waypoints(self) -> None:
        arm, world = self.problem.arm, self.problem.world
        if self.use_reference:
            found = [reference.state_issue(arm, world, q) for q in self.configs]
            self.valid_waypoints = np.array([f is None for f in found], dtype=bool)
        else:
            self.valid_waypoints = np.asarray(self.problem.validity.is_valid(self.configs), dtype=bool)
            found = [None] * len(self.configs)
        for i in np.nonzero(~self.valid_waypoints)[0]:
            if self.done:
                break
            why = found[i] or self._name_state(self.configs[i])
            self.add(PathIssue(why.kind, f"waypoint {i}: {why.text}", waypoint=int(i), joint=why.joint,
                               obstacle=why.obstacle, links=why.links))
        if self.use_reference and len(self.configs) == 1 and self.valid_waypoints[0]:
            self.min_clearance = reference.clearance(arm, world, self.configs[0]).clearance

    def _name_state(self, q: np.ndarray) -> StateIssue:
        """Why the fast checker rejected ``q``, structured (by the reference), or its own words."""
        why = reference.state_issue(self.problem.arm, self.problem.world, q)
        if why is None:  # the two disagree on a borderline state: report the fast checker's words
            text = self.problem.validity.first_problem(q) or "invalid"
            why = StateIssue(IssueKind.INVALID, text)
        return why

    def check_motions(self) -> None:
        n = len(self.configs)
        if n < 2 or self.done:
            return
        a, b = self.configs[:-1], self.configs[1:]
        ends_ok = self.valid_waypoints[:-1] & self.valid_waypoints[1:]
        if self.use_reference:
            ok = ends_ok.copy()
            for i in np.nonzero(ends_ok)[0]:
                if self.done:
                    break
                verdict = reference.check_motion(self.problem.arm, self.problem.world, a[i], b[i], self._resolution)
                self.min_clearance = min(self.min_clearance, verdict.nearest.clearance)
                if verdict.issue is not None:
                    ok[i] = False
                    self.add(_motion_issue(int(i), verdict.issue))
        else:
            ok = np.asarray(self.problem.motion.motions_valid(a, b), dtype=bool)
            for i in np.nonzero(~ok & ends_ok)[0]:
                if self.done:
                    break
                self.add(self._diagnose(int(i)))
        self.valid_motions = ok & ends_ok

    @property
    def _resolution(self) -> float:
        return self.problem.motion_options.resolution / REFERENCE_REFINEMENT

    def _diagnose(self, i: int) -> PathIssue:
        """Name why the motion checker rejected motion ``i`` (both ends valid): a fold, the first
        colliding state sampled :data:`REFERENCE_REFINEMENT` times finer, or (from the reference's
        bisection) the closest approach of a motion that could not be certified."""
        arm, world = self.problem.arm, self.problem.world
        qa, qb = self.configs[i], self.configs[i + 1]
        if reference.fold_crossing(arm, qa, qb) is not None:
            return _motion_issue(i, reference.check_motion(arm, world, qa, qb, self._resolution).issue)
        bound = float(self.problem.motion.displacement_bound(qa, qb))
        steps = max(1, math.ceil(bound / self._resolution))
        t = np.linspace(0.0, 1.0, steps + 1)
        states = interpolate(arm, np.repeat(qa[None], steps + 1, axis=0), np.repeat(qb[None], steps + 1, axis=0), t)
        valid = self.problem.validity.is_valid(states)
        if not valid.all():
            return _motion_issue(i, self._name_state(states[int(np.argmin(valid))]))
        # nothing collides at the sampled states: the reference samples, bisects and measures
        verdict = reference.check_motion(arm, world, qa, qb, self._resolution)
        return _motion_issue(i, verdict.issue or reference.uncertified(verdict.nearest))

    def report(self) -> PathReport:
        problem, configs = self.problem, self.configs
        goal = coverage = None
        seen: list[int] = []
        if problem.goal is not None:
            goal = bool(len(configs)) and self._reaches_goal(configs[-1])
        if problem.n_points:
            seen = self._seen() if len(configs) else []
            coverage = len(seen) / problem.n_points
        costs = {m.value: path_cost(problem.arm, configs, m) for m in Metric}
        return PathReport(
            valid=not self.issues, problems=[i.text for i in self.issues], issues=list(self.issues),
            cost=costs[problem.cost_metric.value], cost_cspace=costs[Metric.CSPACE.value],
            cost_metric=problem.cost_metric, costs=costs, goal_reached=goal, coverage=coverage, seen=seen,
            n_waypoints=len(configs), valid_waypoints=self.valid_waypoints, valid_motions=self.valid_motions,
            reference=self.use_reference,
            min_clearance=self.min_clearance if self.use_reference and math.isfinite(self.min_clearance) else None,
        )

    def _reaches_goal(self, q: np.ndarray) -> bool:
        goal = self.problem.goal
        if self.use_reference:
            x, y = reference.joints(self.problem.arm, q)[-1]
            return math.hypot(x - goal.position[0], y - goal.position[1]) <= goal.tolerance
        return bool(self.problem.goal_reached(q))

    def _seen(self) -> list[int]:
        problem = self.problem
        if self.use_reference:
            return reference.sees_all(problem.arm, problem.world, self.configs, problem.inspection.points,
                                      problem.arm.self_occlusion)
        _, idx = problem.visibility.coverage(self.configs)
        return [int(i) for i in idx]


def _motion_issue(i: int, why: StateIssue) -> PathIssue:
    """The issue of motion ``i -> i + 1``: a fold, a colliding state or an uncertified step."""
    if why.kind is IssueKind.UNCERTIFIED:
        head = f"motion {i} -> {i + 1}"  # the text says "could not certify: ..."
    elif why.kind is IssueKind.FOLD:
        head = f"motion {i} -> {i + 1} is not valid"
    else:
        head = f"motion {i} -> {i + 1} is not collision-free"
    return PathIssue(why.kind, f"{head}: {why.text}", motion=(i, i + 1), joint=why.joint,
                     obstacle=why.obstacle, links=why.links, clearance=why.clearance)
