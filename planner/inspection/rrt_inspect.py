"""Inspection RRT: a tree whose vertices carry the set of points seen on the way from the root.

Each vertex holds a configuration and ``I(v)``, the inspection points seen from some vertex
on the tree path root -> v (see :mod:`planner.inspection.inspection_tree`). A new vertex ``x``
hanging from ``p`` gets ``I(x) = I(p) | seen(x)``. The *best* vertex has the most points, then
the lowest cost-to-come, priced in the problem's cost metric (``problem.cost_metric``; the
nearest-vertex metric ``options.metric`` is a separate choice).

Sampling. With probability ``p`` (the goal bias) an inspection point is chosen by a
:class:`TargetHeuristic` among those the best vertex has not seen, and the viewpoint solver
(:mod:`planner.inspection.viewpoint`) is asked for a configuration that sees it, warm-started from — and
kept close to — the best vertex; the tree then greedily extends toward that configuration
(connect-style: every step toward it in one certified motion check, the valid prefix kept).
Otherwise a uniform sample gets one E1/E2 extension from its nearest vertex.

The seed's competition improvements, each an option:

* dynamic goal bias: ``p = weight * success rate of the last `window` extensions``, floored at
  ``min_goal_bias`` so random sampling never stops, capped at ``max_goal_bias``;
* rounds (inner/outer iterations): every ``round_iterations`` iterations, if the best vertex
  has gained points since the round began, the round ends; the next round restarts the tree at
  that vertex with only the still-unseen points as targets, and the rounds' paths concatenate;
* rewiring over the ``ceil(log n)`` nearest vertices (:class:`Rewire`);
* stall reset: the tree of the current round restarts when no point was gained for
  ``stall_reset_iterations`` iterations (counted, not timed, so a seed reproduces the run).

Anytime. The run keeps the best path found so far (the finished rounds' paths plus the path to
the best vertex: more points, or as many at a lower cost) and returns it whenever it stops — on
the target coverage, the iteration budget, the deadline (``resolve(deadline, max_time_s)``) or
:meth:`~planner.core.budget.Deadline.cancel`. Each improvement is logged in
``extra["progress"]`` (:class:`~planner.motion.run.ProgressLog`). Work is bounded by counts
(iterations, rounds, viewpoint starts and IPOPT iterations), so the seed alone decides the run;
when a time cap cut it short, ``extra["budget_hit"]`` is ``"time"``.
"""

from __future__ import annotations

import logging
import time
from collections import deque
from dataclasses import dataclass, field, replace
from enum import Enum

import numpy as np

from planner.core.budget import Deadline, resolve
from planner.core.metrics import Metric
from planner.core.problem import Problem
from planner.core.result import PlanResult, Status
from planner.inspection.coverage import points_needed
from planner.inspection.inspection_tree import InspectionTree, Rewire, bits_of, mask_of
from planner.inspection.viewpoint import ViewpointOptions, ViewpointResult, get_solver
from planner.motion.connect import connect_chain
from planner.motion.rrt import DEFAULT_STEP, Extension
from planner.motion.run import (
    ProgressLog,
    build_result,
    check_budgets,
    check_step,
    failed_result,
    time_reason,
)
from planner.motion.space_information import SpaceInformation

log = logging.getLogger(__name__)

#: Name of this planner in results and path files.
PLANNER_NAME = "rrt-inspect"
#: A point aimed at this many times without success (no viewpoint found, or the tree could not
#: reach it) is not targeted again until the next round or reset.
MAX_TARGET_FAILURES = 3


class TargetHeuristic(str, Enum):
    """Which inspection point a goal-biased iteration aims at."""

    #: Any point, uniformly.
    RANDOM = "random"
    #: A point the best vertex has not seen, uniformly.
    RANDOM_UNSEEN = "random-unseen"
    #: The unseen point nearest to the best vertex's end effector (the seed found it best).
    NEAREST_UNSEEN = "nearest-unseen"


@dataclass(frozen=True)
class InspectionOptions:
    """Options of :func:`plan_inspection`.

    Attributes
    ----------
    max_time_s
        Wall-clock cap (seconds); the run also stops at the caller's deadline.
    max_iterations
        Iteration budget (one sample per iteration, over all rounds).
    coverage
        Target fraction of the points in ``(0, 1]``; ``None``: the problem's target.
    extend
        Extension of uniform samples (E1: all the way; E2: at most ``step``).
    step
        Largest cspace norm (radians) of one extension step (E2, and each step toward a
        viewpoint).
    goal_bias
        Probability of a viewpoint-directed iteration, in ``[0, 1]`` (the initial value when
        the bias is dynamic).
    dynamic_goal_bias
        Adapt the goal bias to the recent extension success rate.
    bias_window
        Extensions in the success-rate window of the dynamic bias.
    bias_weight
        Dynamic bias = ``bias_weight * success rate`` (dimensionless).
    min_goal_bias, max_goal_bias
        Floor and cap of the dynamic bias.
    target
        Target-point heuristic.
    round_iterations
        Inner iterations per round; ``None`` disables rounds (one tree for the whole run).
    rewire
        Rewiring variant.
    stall_reset_iterations
        Restart the round's tree after this many iterations without new points; ``None`` never.
        (The seed used one hour of wall time; iterations keep runs reproducible.)
    metric
        Metric of the nearest-vertex queries (the path cost is always priced in the problem's
        ``cost_metric``).
    viewpoint
        Options of the viewpoint solver; ``None``: fast defaults for planning.
    """

    max_time_s: float = 30.0
    max_iterations: int = 1_000_000
    coverage: float | None = None
    extend: Extension = Extension.E2
    step: float = DEFAULT_STEP
    goal_bias: float = 0.2
    dynamic_goal_bias: bool = True
    bias_window: int = 100
    bias_weight: float = 1.0
    min_goal_bias: float = 0.05
    max_goal_bias: float = 0.5
    target: TargetHeuristic = TargetHeuristic.NEAREST_UNSEEN
    round_iterations: int | None = 20
    rewire: Rewire = Rewire.NONE
    stall_reset_iterations: int | None = 1000
    metric: Metric = Metric.JOINTS
    viewpoint: ViewpointOptions | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        check_budgets(self.max_time_s, self.max_iterations)
        check_step(self.step)
        for name, enum in (("extend", Extension), ("target", TargetHeuristic), ("rewire", Rewire),
                           ("metric", Metric)):
            object.__setattr__(self, name, enum(getattr(self, name)))
        if self.coverage is not None and not 0.0 < self.coverage <= 1.0:
            raise ValueError(f"coverage must be in (0, 1], got {self.coverage}")
        for name in ("goal_bias", "min_goal_bias", "max_goal_bias"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be a probability in [0, 1], got {getattr(self, name)}")
        if self.min_goal_bias > self.max_goal_bias:
            raise ValueError("min_goal_bias must not exceed max_goal_bias")
        if self.bias_window < 1 or not self.bias_weight >= 0.0:
            raise ValueError("bias_window must be >= 1 and bias_weight >= 0")
        if self.round_iterations is not None and self.round_iterations < 1:
            raise ValueError(f"round_iterations must be >= 1 or None, got {self.round_iterations}")
        if self.stall_reset_iterations is not None and self.stall_reset_iterations < 1:
            raise ValueError(f"stall_reset_iterations must be >= 1 or None, got {self.stall_reset_iterations}")


#: Starts per viewpoint solve when planning: few, since a failed target is simply retried later.
PLANNING_VIEWPOINT_STARTS = 3
#: Time cap of one planning viewpoint solve (seconds): a safety net far above a normal solve
#: (median ~0.02 s, slowest ~0.3 s on the bundled problems), so the counts decide.
PLANNING_VIEWPOINT_TIME_CAP_S = 5.0
#: Viewpoint-solver options used by the planner when none are given: bounded by counts (the
#: starts above times the solver's own iterations per start, ``ViewpointOptions.max_iter``), so
#: results depend on the seed only, not on the machine's speed.
PLANNING_VIEWPOINT = ViewpointOptions(max_starts=PLANNING_VIEWPOINT_STARTS,
                                      max_time_s=PLANNING_VIEWPOINT_TIME_CAP_S)
#: IPOPT's return status when its wall-time limit stopped it.
IPOPT_WALL_TIME_STATUS = "Maximum_WallTime_Exceeded"
#: Start of a viewpoint solve's failure reason when its own time cap stopped it.
VIEWPOINT_TIME_REASON = "time budget"


class GoalBias:
    """The goal-bias probability: fixed, or the seed's dynamic rule.

    Dynamic: ``p = bias_weight * (successful extensions / extensions)`` over the last
    ``bias_window`` extensions, clipped to ``[min_goal_bias, max_goal_bias]``; until the first
    extension it is ``goal_bias``.
    """

    def __init__(self, options: InspectionOptions) -> None:
        self.options = options
        self.value = options.goal_bias
        self._window: deque[bool] = deque(maxlen=options.bias_window)
        self._successes = 0

    def update(self, success: bool) -> float:
        """Record one extension's outcome; returns the new probability."""
        o = self.options
        if not o.dynamic_goal_bias:
            return self.value
        if len(self._window) == self._window.maxlen:
            self._successes -= self._window[0]
        self._window.append(success)
        self._successes += success
        rate = self._successes / len(self._window)
        self.value = min(o.max_goal_bias, max(o.min_goal_bias, o.bias_weight * rate))
        return self.value


def solve_hit_time(res: ViewpointResult) -> bool:
    """Whether a viewpoint solve was cut short by a time cap (its own or IPOPT's wall time)."""
    return res.ipopt_status == IPOPT_WALL_TIME_STATUS or res.reason.startswith(VIEWPOINT_TIME_REASON)


@dataclass
class BestPath:
    """The best inspection path found so far: its points, its cost and its waypoints.

    Attributes
    ----------
    count
        Points seen along the path.
    cost
        Length in the problem's cost metric (units of that metric).
    path
        Waypoints ``(N, n)`` (radians), the start first.
    """

    count: int
    cost: float
    path: np.ndarray

    def beaten_by(self, count: int, cost: float) -> bool:
        """Whether a path with ``count`` points and ``cost`` is better: more points, or as many
        at a lower cost."""
        return count > self.count or (count == self.count and cost < self.cost)


def plan_inspection(problem: Problem, options: InspectionOptions | None = None,
                    rng: np.random.Generator | None = None, deadline: Deadline | None = None) -> PlanResult:
    """Plan an inspection path with the inspection RRT.

    Parameters
    ----------
    problem
        A problem with inspection points.
    options
        Budgets, target coverage, sampling and the competition improvements.
    rng
        The run's only source of randomness (default: a fresh unseeded generator).
    deadline
        The caller's deadline (also capped at ``options.max_time_s``); cancelling it stops the
        run, which then returns its best path.

    Returns
    -------
    PlanResult
        ``SOLVED`` when the target coverage was reached; otherwise ``TIMEOUT`` with the best
        path found, or ``FAILED`` without a path when the problem has no inspection points.
        ``coverage``/``seen`` describe the returned path; ``extra["new_seen"]`` lists the points
        first seen at each waypoint, ``extra["progress"]`` the ``[t_s, coverage, cost]`` of
        each improvement of the best path, and ``extra["budget_hit"] == "time"`` says a time
        cap (the deadline, or a viewpoint solve's own) cut the work short.
    """
    options = options or InspectionOptions()
    rng = rng if rng is not None else np.random.default_rng()
    t0 = time.perf_counter()
    if problem.n_points == 0:
        return failed_result(problem, PLANNER_NAME, _jsonable(options), "the problem has no inspection points", t0)
    return _InspectionRun(problem, options, rng, t0, resolve(deadline, options.max_time_s)).solve()


def _jsonable(options: InspectionOptions) -> InspectionOptions:
    """The options without the nested viewpoint options (not JSON-ready)."""
    return replace(options, viewpoint=None)


class _InspectionRun:
    """State of one inspection-RRT run: the current round's tree, the finished rounds, the loop.

    Parameters
    ----------
    problem
        A problem with inspection points.
    options
        The run's options.
    rng
        The run's only source of randomness.
    t0
        ``time.perf_counter()`` at the start of the run (seconds).
    deadline
        When the run must stop (the caller's deadline capped at ``options.max_time_s``).
    """

    def __init__(self, problem: Problem, options: InspectionOptions, rng: np.random.Generator,
                 t0: float, deadline: Deadline) -> None:
        self.problem, self.options, self.rng, self.t0 = problem, options, rng, t0
        self.deadline = deadline
        self.si = SpaceInformation(problem, rng)
        self.vis = problem.visibility
        self.points = self.vis.points
        self.target_frac, self.needed = points_needed(problem, options.coverage)
        self.solver = get_solver(problem.arm, problem.world, options.viewpoint or PLANNING_VIEWPOINT)
        #: Paths of the finished rounds (the first is the start; each next one starts at its root).
        self.prefix = [self.si.start[None].copy()]
        #: Cost of the finished rounds' paths (problem's cost metric).
        self.prefix_cost = 0.0
        self.root, self.root_bits = self.si.start.copy(), bits_of(self.vis.seen(self.si.start))
        #: Failed attempts per point since the round (or reset) began.
        self.failures = np.zeros(self.vis.n_points, dtype=int)
        #: Viewpoints the tree approached but did not reach, by point.
        self.pending: dict[int, np.ndarray] = {}
        self.tree, self.seen_of = self._restart_tree()
        self.bias = GoalBias(options)
        self.iterations, self.rounds, self.resets = 0, 1, 0
        self.solves, self.solve_failures = 0, 0
        self.round_start_count = self.gained_count = self.tree.count[0]
        self.round_iter = 0
        self.last_gain_it = 0
        #: Whether a time cap cut work short (the deadline, or a viewpoint solve's own cap).
        self.time_hit = False
        self.log = ProgressLog(t0)
        self.best = BestPath(self.tree.count[0], 0.0, self.si.start[None].copy())
        self.log.record(self.best.count / self.vis.n_points, self.best.cost)

    @property
    def best_count(self) -> int:
        """Points seen on the way to the current tree's best vertex (earlier rounds included)."""
        return self.tree.count[self.tree.best]

    def solve(self) -> PlanResult:
        """Iterate until the target coverage is reached or a budget runs out."""
        while True:
            stop = self._stop()
            if stop is not None:
                return self.finish(*stop)
            self.iterations += 1
            self.round_iter += 1
            self._record(self._iterate())
            self._note_best()
            if self.best.count >= self.needed or self._end_round():
                continue
            self._stall_reset()

    def _stop(self) -> tuple[Status, str] | None:
        """How the run ends before the next iteration, or ``None`` to go on."""
        opts = self.options
        if self.best.count >= self.needed:
            return Status.SOLVED, f"reached {self.best.count}/{self.vis.n_points} points"
        if self.iterations >= opts.max_iterations:
            return Status.TIMEOUT, f"iteration budget ({opts.max_iterations}) used up"
        if self.deadline.expired():
            self.time_hit = True
            return Status.TIMEOUT, time_reason(self.deadline, opts.max_time_s)
        return None

    def _note_best(self) -> None:
        """Keep the current tree's best vertex (with the finished rounds) if it beats the best
        path so far, and log the improvement."""
        v = self.tree.best
        count, cost = self.tree.count[v], self.prefix_cost + self.tree.cost[v]
        if not self.best.beaten_by(count, cost):
            return
        self.best = BestPath(count, cost, np.vstack([*self.prefix, self.tree.path_to(v)[1:]]))
        self.log.record(count / self.vis.n_points, cost)

    def _iterate(self) -> list[int]:
        """One sample: a viewpoint of a target point (goal bias) or a uniform sample; returns the
        vertices added."""
        target, q_target = None, None
        if self.rng.random() < self.bias.value:
            target, q_target = self._viewpoint_target()
        if q_target is not None:
            return self._extend_toward_target(target, q_target)
        q_rand = self.si.sampler.uniform(1)[0]
        return self._extend_once(q_rand)

    def _viewpoint_target(self) -> tuple[int | None, np.ndarray | None]:
        """The target point and a configuration that sees it (``None`` when none was found)."""
        best_v = self.tree.best
        q_best = self.tree.tree.configs[best_v]
        target = _pick_target(self.options.target, self.rng, self.points, self.tree.bits[best_v], self.failures,
                              self.problem.arm.end_effector(q_best))
        if target is None:
            return None, None
        if target in self.pending:
            return target, self.pending.pop(target)  # the tree got closer last time: aim again
        self.solves += 1
        res = self.solver.solve(self.points[target], q_ref=q_best, rng=self.rng, deadline=self.deadline)
        self.time_hit |= solve_hit_time(res)
        if res.success:
            return target, res.config
        self.failures[target] += 1
        self.solve_failures += 1
        return target, None

    def _extend_toward_target(self, target: int, q_target: np.ndarray) -> list[int]:
        """Greedy extension toward a viewpoint of ``target``; a miss counts as a failure, and a
        partial approach is remembered to aim at again."""
        added = self._extend_connect(q_target)
        if not added or not np.array_equal(self.tree.tree.configs[added[-1]], q_target):
            self.failures[target] += 1
            if added:
                self.pending[target] = q_target
        return added

    def _record(self, added: list[int]) -> None:
        """After an extension: rewire, update the goal bias and the last gain."""
        if added and self.options.rewire is not Rewire.NONE:
            self.tree.rewire(added[-1], self.options.rewire, self.seen_of)
        self.bias.update(bool(added))
        if self.best_count > self.gained_count:
            self.gained_count = self.best_count
            self.last_gain_it = self.iterations

    def _end_round(self) -> bool:
        """At the end of a round, restart the tree at the best vertex if it gained points;
        returns whether it did."""
        if self.options.round_iterations is None or self.round_iter < self.options.round_iterations:
            return False
        self.round_iter = 0
        if self.best_count <= self.round_start_count:
            return False
        v = self.tree.best
        self.prefix.append(self.tree.path_to(v)[1:])
        self.prefix_cost += self.tree.cost[v]
        self.root, self.root_bits = self.tree.tree.configs[v].copy(), self.tree.bits[v]
        self.tree, self.seen_of = self._restart_tree()
        self.round_start_count = self.tree.count[0]
        self.rounds += 1
        return True

    def _stall_reset(self) -> None:
        """Restart the round's tree when no point was gained for ``stall_reset_iterations``."""
        stall = self.options.stall_reset_iterations
        if stall is None or self.iterations - self.last_gain_it < stall:
            return
        self.tree, self.seen_of = self._restart_tree()
        self.resets += 1
        self.last_gain_it = self.iterations
        self.gained_count = self.tree.count[0]

    def _restart_tree(self) -> tuple[InspectionTree, dict[int, int]]:
        """A fresh tree at the round's root and its seen-from-here map; clears the per-round
        target failures and pending viewpoints."""
        self.failures[:] = 0
        self.pending.clear()
        tree = InspectionTree(self.si, self.options.metric, self.root, self.root_bits, self.problem.cost_metric)
        return tree, {0: bits_of(self.vis.seen(self.root))}

    # ------------------------------------------------------------------ extensions
    def _add(self, qs: np.ndarray, parent: int) -> list[int]:
        """Add a chain of vertices hanging from ``parent``, with the points each one sees."""
        bits = [bits_of(r) for r in self.vis.seen(qs)]
        idx = self.tree.add_chain(qs, parent, bits)
        for v, b in zip(idx, bits):
            self.seen_of[v] = b
        return idx

    def _extend_once(self, q_rand: np.ndarray) -> list[int]:
        """One E1/E2 extension toward a uniform sample; the new vertex index in a list, or ``[]``."""
        si, tree = self.si, self.tree.tree
        i_near, _ = tree.nearest(q_rand)
        q_near = tree.configs[i_near]
        q_new = q_rand if self.options.extend is Extension.E1 else si.space.steer(q_near, q_rand, self.options.step)
        if not si.motions_valid(q_near[None], q_new[None])[0]:
            return []
        return self._add(q_new[None], i_near)

    def _extend_connect(self, q_goal: np.ndarray) -> list[int]:
        """Greedy steps from the nearest vertex toward ``q_goal``; the valid prefix is added."""
        si, tree = self.si, self.tree.tree
        i_near, _ = tree.nearest(q_goal)
        q_near = tree.configs[i_near]
        chain = connect_chain(si.space, q_near, q_goal, self.options.step)
        ok = si.motions_valid(np.vstack((q_near[None], chain[:-1])), chain)
        bad = np.flatnonzero(~ok)
        keep = int(bad[0]) if len(bad) else len(chain)
        if keep == 0:
            return []
        return self._add(chain[:keep], i_near)

    # ------------------------------------------------------------------ result
    def finish(self, status: Status, reason: str) -> PlanResult:
        """The result: the best path so far (finished rounds' paths plus the path to a best vertex)."""
        extra = {"rounds": self.rounds, "resets": self.resets, "viewpoint_solves": self.solves,
                 "viewpoint_failures": self.solve_failures, "target_coverage": self.target_frac,
                 "progress": self.log.to_list()}
        if self.time_hit:
            extra["budget_hit"] = "time"
        return build_result(
            self.problem, PLANNER_NAME, _jsonable(self.options), status=status, reason=reason,
            started=self.t0, path=self.best.path, iterations=self.iterations, tree_size=len(self.tree),
            trees=(self.tree.tree.to_tree(),), inspection=True, extra=extra)


def _pick_target(heuristic: TargetHeuristic, rng: np.random.Generator, points: np.ndarray, best_bits: int,
                 failures: np.ndarray, best_ee: np.ndarray) -> int | None:
    """Index of the point to aim at, or ``None`` when no point is left to target."""
    n = len(points)
    eligible = failures < MAX_TARGET_FAILURES
    if heuristic is TargetHeuristic.RANDOM:
        cand = np.nonzero(eligible)[0]
    else:
        unseen = ~mask_of(best_bits, n)
        cand = np.nonzero(unseen & eligible)[0]
        if not len(cand):
            cand = np.nonzero(unseen)[0]  # every unseen point failed lately: try again anyway
            failures[cand] = 0
    if not len(cand):
        return None
    if heuristic is TargetHeuristic.NEAREST_UNSEEN:
        d = ((points[cand] - best_ee) ** 2).sum(axis=1)
        return int(cand[int(np.argmin(d))])
    return int(cand[rng.integers(len(cand))])
