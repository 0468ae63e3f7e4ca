"""The seed's RRT: sample, nearest, extend (E1 or E2), certified motion check, add; goal bias.

The loop is a light Python loop over preallocated arrays (:class:`planner.motion.tree.SearchTree`).
Its hot path, the motion check, is *speculatively batched*: for the next ``check_batch``
iterations the samples are drawn (they do not depend on the tree), each one's nearest vertex
and extension are computed against the current tree, and all their motions are checked in one
vectorised call. The iterations are then replayed in order; as soon as a vertex added in the
batch would be strictly nearer to a later sample than the vertex it was checked from, the
batch is cut there and the rest is recomputed. The run is therefore exactly the sequential
RRT — the same seed gives the same tree and path for every ``check_batch`` — only faster.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from enum import Enum

import numpy as np

from planner.core.budget import Deadline, resolve
from planner.core.metrics import Metric
from planner.core.problem import Problem
from planner.core.result import PlanResult, Status
from planner.motion.goals import GoalMode, GoalRegion, make_goal_region
from planner.motion.run import build_result, check_budgets, check_step, failed_result, time_reason
from planner.motion.space_information import SpaceInformation
from planner.motion.tree import SearchTree, speculation_depth

log = logging.getLogger(__name__)


#: Name of this planner in results and path files.
PLANNER_NAME = "rrt"


#: Default E2 step (radians, cspace norm of the wrapped joint difference).
DEFAULT_STEP = 1.0


#: Samples drawn from the generator at a time (fixed, so results never depend on batching).
SAMPLE_BLOCK = 256


class Extension(str, Enum):
    """How far a new vertex goes from its nearest vertex toward the sample."""

    #: All the way to the sample.
    E1 = "e1"
    #: At most ``step`` radians (cspace norm of the wrapped joint difference).
    E2 = "e2"


@dataclass(frozen=True)
class RrtOptions:
    """Options of :func:`plan_rrt`.

    Attributes
    ----------
    max_time_s
        Wall-clock budget (seconds).
    max_iterations
        Iteration budget (one sample per iteration).
    extend
        Extension mode (:class:`Extension`).
    step
        E2 step: the largest cspace norm (radians) of a new vertex's joint difference from its
        nearest vertex. Ignored by E1.
    goal_bias
        Probability of sampling a goal state instead of a uniform one, in ``[0, 1]``.
    metric
        Metric of the nearest-vertex query.
    goal_mode
        Goal test applied to every new vertex (:class:`planner.motion.space.GoalMode`).
    ik_solutions
        Goal states computed by inverse kinematics for a position-only goal.
    check_batch
        Iterations whose motion checks are computed in one call (speculatively; does not
        change the result, only the speed).
    """

    max_time_s: float = 10.0
    max_iterations: int = 200_000
    extend: Extension = Extension.E2
    step: float = DEFAULT_STEP
    goal_bias: float = 0.05
    metric: Metric = Metric.JOINTS
    goal_mode: GoalMode = GoalMode.POSITION
    ik_solutions: int = 8
    check_batch: int = 128

    def __post_init__(self) -> None:
        check_budgets(self.max_time_s, self.max_iterations)
        object.__setattr__(self, "extend", Extension(self.extend))
        object.__setattr__(self, "metric", Metric(self.metric))
        object.__setattr__(self, "goal_mode", GoalMode(self.goal_mode))
        check_step(self.step)
        if not 0.0 <= self.goal_bias <= 1.0:
            raise ValueError(f"goal_bias must be a probability in [0, 1], got {self.goal_bias}")
        if self.ik_solutions < 1:
            raise ValueError(f"ik_solutions must be >= 1, got {self.ik_solutions}")
        if self.check_batch < 1:
            raise ValueError(f"check_batch must be >= 1, got {self.check_batch}")


class SampleStream:
    """Per-iteration targets (goal state with probability ``goal_bias``, else uniform).

    Draws :data:`SAMPLE_BLOCK` iterations at a time in a fixed order, so the sequence depends
    only on the generator, and lets the planner look ahead (:meth:`peek`) before it commits
    (:meth:`advance`).
    """

    def __init__(self, si: SpaceInformation, goal_configs: np.ndarray, goal_bias: float) -> None:
        self._si = si
        self._goals = np.atleast_2d(goal_configs)
        self._bias = goal_bias
        self._buf = np.empty((0, si.dimension))
        self._pos = 0

    def _draw_block(self) -> np.ndarray:
        rng = self._si.rng
        coin = rng.random(SAMPLE_BLOCK) < self._bias
        pick = rng.integers(len(self._goals), size=SAMPLE_BLOCK)
        uniform = self._si.sampler.uniform(SAMPLE_BLOCK)
        return np.where(coin[:, None], self._goals[pick], uniform)

    def peek(self, count: int) -> np.ndarray:
        """The next ``count`` targets ``(count, n)`` without consuming them."""
        while len(self._buf) - self._pos < count:
            self._buf = np.concatenate((self._buf[self._pos :], self._draw_block()))
            self._pos = 0
        return self._buf[self._pos : self._pos + count]

    def advance(self, count: int) -> None:
        """Consume ``count`` targets."""
        self._pos += count


def plan_rrt(problem: Problem, options: RrtOptions | None = None,
             rng: np.random.Generator | None = None, deadline: Deadline | None = None) -> PlanResult:
    """Plan a motion to ``problem``'s goal with the seed's RRT.

    Parameters
    ----------
    problem
        A problem with a goal.
    options
        Budgets, extension mode, step, goal bias, metric.
    rng
        The run's only source of randomness (default: a fresh unseeded generator).
    deadline
        The caller's deadline (also capped at ``options.max_time_s``); cancelling it stops the run.

    Returns
    -------
    PlanResult
        ``SOLVED`` with the tree path to the first vertex reaching the goal, ``TIMEOUT`` when
        a budget ran out, ``FAILED`` when there are no goal states.
    """
    options = options or RrtOptions()
    rng = rng if rng is not None else np.random.default_rng()
    t0 = time.perf_counter()
    try:
        goal = make_goal_region(problem, rng, options.goal_mode, options.ik_solutions)
    except ValueError as exc:
        return failed_result(problem, PLANNER_NAME, options, str(exc), t0)
    si = SpaceInformation(problem, rng, goal)
    tree = SearchTree(si.space, options.metric, capacity=min(options.max_iterations + 1, 1 << 14))
    tree.add(si.start, -1)
    if goal.reached(si.start)[0]:
        return _result(problem, options, tree, 0, t0, Status.SOLVED, "the start reaches the goal")
    stream = SampleStream(si, goal.configs, options.goal_bias)
    done, status, reason = _grow(si, goal, tree, stream, options, resolve(deadline, options.max_time_s))
    return _result(problem, options, tree, done.iterations, t0, status, reason, done.vertex)


@dataclass
class _Progress:
    iterations: int = 0
    vertex: int = -1


def _grow(si: SpaceInformation, goal: GoalRegion, tree: SearchTree, stream: SampleStream,
          options: RrtOptions, deadline: Deadline) -> tuple[_Progress, Status, str]:
    """The RRT loop (speculatively batched; see the module docstring)."""
    prog = _Progress()
    e1 = options.extend is Extension.E1
    while True:
        if prog.iterations >= options.max_iterations:
            return prog, Status.TIMEOUT, f"iteration budget ({options.max_iterations}) used up"
        if deadline.expired():
            return prog, Status.TIMEOUT, time_reason(deadline, options.max_time_s)
        k_max = min(options.check_batch, options.max_iterations - prog.iterations,
                    speculation_depth(tree.size, prog.iterations))
        targets = stream.peek(k_max)
        kx, ky = tree.keys(targets)
        near, near_d = tree.nearest_keys(kx, ky)
        q_near = tree.configs[near]
        q_new = targets if e1 else si.space.steer(q_near, targets, options.step)
        ok = si.motions_valid(q_near, q_new)
        reached = np.zeros(k_max, dtype=bool)
        if ok.any():
            reached[ok] = goal.reached(q_new[ok])
        cut = k_max  # first iteration whose precomputed nearest went stale
        k = 0
        while k < cut:
            if ok[k]:
                v = tree.add(q_new[k], int(near[k]))
                if reached[k]:
                    stream.advance(k + 1)
                    prog.iterations += k + 1
                    prog.vertex = v
                    return prog, Status.SOLVED, "a vertex reached the goal"
                if k + 1 < cut:
                    d = tree.distances_from(v, kx[k + 1 : cut], ky[k + 1 : cut])
                    stale = np.nonzero(d < near_d[k + 1 : cut])[0]
                    if len(stale):
                        cut = k + 1 + int(stale[0])
            k += 1
        stream.advance(cut)
        prog.iterations += cut


def _result(problem: Problem, options: RrtOptions, tree: SearchTree, iterations: int, t0: float,
            status: Status, reason: str, vertex: int = 0) -> PlanResult:
    path = tree.path_to(vertex) if status is Status.SOLVED else None
    return build_result(problem, PLANNER_NAME, options, status=status, reason=reason, started=t0, path=path,
                        iterations=iterations, tree_size=len(tree), trees=(tree.to_tree(),))
