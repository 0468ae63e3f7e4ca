"""The NLP stage of smoothing: pose a path to :class:`planner.post.path_nlp.PathNlp`, solve, repair.

The path is resampled to the NLP's waypoint count, keeping exactly the waypoints chosen to keep
seeing the inspection points (a greedy set cover of the points the input saw). Every solution is
judged by the run's :class:`planner.post.acceptance.AcceptanceRule`; a rejected one is solved
again with the obstacle margin grown, from the solution when its waypoints are valid, else from
the resampled path; when IPOPT found no feasible point, not at all.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planner.core.budget import Deadline
from planner.core.problem import Problem
from planner.post.acceptance import AcceptanceRule, Verdict
from planner.post.path_nlp import NlpOptions, NlpSolution, built_path_nlp, path_nlp, resample, unwrap

#: Factor by which each repair solve grows the obstacle margin (dimensionless).
REPAIR_MARGIN_GROWTH = 2.0
#: IPOPT statuses after which no repair is tried.
INFEASIBLE_STATUSES = frozenset({"Infeasible_Problem_Detected", "Restoration_Failed"})
#: Least time (seconds) left on the deadline for building a new NLP (a build of an inspection
#: NLP takes up to about a second on this machine and cannot be interrupted).
MIN_BUILD_WINDOW_S = 1.5
#: Most kept views the NLP takes (a count, so the seed still decides): on iris_like (400 points,
#: about 390 kept) one solve ran into its 10 s cap and no solution was kept, 25 s in all; such
#: paths get the shortcut stages only.
MAX_KEPT_VIEWS = 64


@dataclass(frozen=True)
class NlpPose:
    """A path posed to the NLP.

    Attributes
    ----------
    initial
        The resampled path ``(N, n)`` (radians): the initial guess, and the NLP's start.
    keepers
        ``(waypoint index in initial, inspection point index)``: that waypoint keeps seeing
        that point.
    """

    initial: np.ndarray
    keepers: tuple[tuple[int, int], ...]

    @property
    def n_waypoints(self) -> int:
        """The NLP's waypoint count ``N``."""
        return len(self.initial)


@dataclass(frozen=True)
class NlpStageResult:
    """What :func:`run_nlp_stage` produced.

    Attributes
    ----------
    path
        The accepted solution ``(N, n)`` (radians), or ``None`` when every solve was rejected.
    verdict
        The acceptance rule's verdict on ``path`` (``None`` without a path).
    detail
        One line on the waypoint count, the build and every solve.
    budget_hit
        Whether a time cap or the deadline stopped a solve or kept a repair from starting.
    """

    path: np.ndarray | None
    verdict: Verdict | None
    detail: str
    budget_hit: bool = False


def keeper_views(problem: Problem, path: np.ndarray, required: np.ndarray) -> dict[int, list[int]]:
    """Waypoints that will keep seeing the required points: a greedy set cover.

    Parameters
    ----------
    problem
        Supplies the visibility model.
    path
        Waypoints ``(N, n)`` (radians) that see every required point.
    required
        Boolean mask ``(P,)`` of the points to keep seeing.

    Returns
    -------
    dict
        ``{waypoint index: [point indices it is responsible for]}``.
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


def pose(problem: Problem, path: np.ndarray, required: np.ndarray, options: NlpOptions) -> NlpPose:
    """Resample ``path`` ``(M, n)`` (radians) for the NLP, keeping the waypoints that keep the
    ``required`` points (boolean mask ``(P,)``) in view as keepers."""
    arm = problem.arm
    keep = keeper_views(problem, path, required)
    U = unwrap(arm, path)
    span = float(np.abs(np.diff(U, axis=0)).max(axis=1).sum()) if len(path) > 1 else 0.0
    knots = np.array(sorted(keep), dtype=int)
    needed = max(math.ceil(span / options.step) + 1, len(knots) + 2)     # the knots and both ends
    n_wp = max(options.waypoint_count(needed), len(set(knots.tolist()) | {0, len(path) - 1}))
    initial, slots = resample(arm, path, n_wp, knots)
    all_knots = np.unique(np.concatenate(([0, len(path) - 1], knots))).astype(int)
    slot_of = dict(zip(all_knots.tolist(), slots.tolist()))
    keepers = tuple(sorted((slot_of[w], p) for w, pts in keep.items() for p in pts))
    return NlpPose(initial, keepers)


def run_nlp_stage(rule: AcceptanceRule, path: np.ndarray, options: NlpOptions,
                  deadline: Deadline | None = None) -> NlpStageResult:
    """Pose, solve, judge; on rejection re-solve with a grown margin until the repair attempts
    (a count) are used up or the deadline expires.

    Parameters
    ----------
    rule
        Judges every solution (and supplies the problem and the points to keep).
    path
        Waypoints ``(M, n)`` (radians) of an acceptable path.
    options
        NLP options, including the number of repair solves.
    deadline
        Every solve stops at it (IPOPT's iteration callback) and no repair starts after it;
        ``None``: only the options' per-solve cap.
    """
    problem = rule.problem
    deadline = deadline if deadline is not None else Deadline()
    run = _NlpRun(rule, path, options, deadline)
    if run.nlp is None:
        return NlpStageResult(None, None, "; ".join(run.notes), run.hit)
    for attempt in range(options.repair_attempts + 1):
        sol, verdict = run.attempt(attempt)
        if verdict.ok and verdict.report.cost <= run.input_cost:
            return NlpStageResult(sol.path, verdict, "; ".join(run.notes), run.hit)
        if attempt == options.repair_attempts:
            break
        if deadline.expired():
            run.hit = True
            break
        if not run.repair(sol, problem):
            break
    return NlpStageResult(None, None, "; ".join(run.notes), run.hit)


class _NlpRun:
    """The solves of one :func:`run_nlp_stage`: the posed path, the NLP, the repair state."""

    def __init__(self, rule: AcceptanceRule, path: np.ndarray, options: NlpOptions,
                 deadline: Deadline) -> None:
        self.rule, self.path, self.deadline = rule, path, deadline
        options = options.for_arm(rule.problem.arm)
        self.options, self.margin, self.hit = options, options.margin, False
        self.notes: list[str] = []
        #: The input's cost (the problem's metric): a longer solution is no use.
        self.input_cost = rule.problem.path_cost(path)
        self.pose(options)

    def pose(self, options: NlpOptions) -> None:
        """Resample the input for ``options`` and get (or build) its NLP. A build (which cannot be
        interrupted) is not started with less than :data:`MIN_BUILD_WINDOW_S` left: ``nlp`` is
        then ``None``."""
        problem = self.rule.problem
        self.options = options
        self.posed = pose(problem, self.path, self.rule.required_mask, options)
        structure = (problem, self.posed.n_waypoints, self.posed.keepers, options)
        if len(self.posed.keepers) > MAX_KEPT_VIEWS:
            self.nlp = None
            self.notes.append(f"{len(self.posed.keepers)} kept views > {MAX_KEPT_VIEWS}: no NLP")
            return
        if built_path_nlp(*structure) is None and self.deadline.remaining() < MIN_BUILD_WINDOW_S:
            self.nlp, self.hit = None, True
            self.notes.append(f"N={self.posed.n_waypoints}: not built, {self.deadline.remaining():.2f} s left")
            return
        self.nlp, built = path_nlp(*structure)
        kept = f", {len(self.posed.keepers)} kept views" if self.posed.keepers else ""
        self.notes.append(f"N={self.posed.n_waypoints}{kept}"
                          + (f", built in {self.nlp.build_time_s:.2f} s" if built else ""))
        self.guess = self.posed.initial

    def attempt(self, attempt: int) -> tuple[NlpSolution, Verdict]:
        """One solve from the current guess and margin, judged."""
        sol = self.nlp.solve(self.guess, self.margin, deadline=self.deadline, problem=self.rule.problem)
        self.hit = self.hit or sol.stopped
        verdict = self.rule.judge(sol.path)
        self.notes.append(_solve_note(attempt, sol, verdict))
        return sol, verdict

    def repair(self, sol: NlpSolution, problem: Problem) -> bool:
        """Prepare the next solve: the margin grown, from the solution when its waypoints are
        valid. Returns ``False`` when IPOPT found no feasible point: a larger margin cannot help
        (a finer resampling does not either: the infeasibility lies in the kept views)."""
        if not sol.success and not sol.stopped and sol.status in INFEASIBLE_STATUSES:
            return False
        self.margin *= REPAIR_MARGIN_GROWTH
        self.guess = sol.path if bool(problem.validity.is_valid(sol.path).all()) else self.posed.initial
        return True


def _solve_note(attempt: int, sol: NlpSolution, verdict: Verdict) -> str:
    """One solve in the stage's detail line."""
    note = f"solve {attempt + 1}: {sol.iterations} it, {sol.solve_time_s:.2f} s, {sol.status}"
    return note if verdict.ok else f"{note}, rejected ({verdict.why})"


__all__ = ["NlpPose", "NlpStageResult", "keeper_views", "pose", "run_nlp_stage"]
