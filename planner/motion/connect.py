"""Bidirectional RRT-Connect: the default planner for motion problems.

One tree grows from the start, one from the goal states (the goal configuration, or
inverse-kinematics solutions of a position goal). Each iteration extends one tree a step
toward a uniform sample and then greedily connects the other tree toward the new vertex; the
trees swap roles every iteration. The run ends when the trees meet, or — as the seed's RRT
does — when a vertex of the start tree reaches the goal (``GoalMode.POSITION``).

Hot path: the new vertex and every state of the greedy-connect chain (all steps toward the new
vertex, computed in advance) are screened with the cheap batch state check, then the extension
and the connect steps up to the first colliding state go through ONE certified motion check;
the valid prefix is what the connect step adds. Most iterations end at the screen (the new
vertex collides) and change no tree, so they are precomputed in batches (see
:meth:`_ConnectRun.solve`) without changing the run.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

import numpy as np

from planner.core.budget import Deadline, resolve
from planner.core.metrics import Metric
from planner.core.problem import Problem
from planner.core.result import PlanResult, Status
from planner.motion.goals import GoalMode, make_goal_region
from planner.motion.rrt import SampleStream
from planner.motion.run import build_result, check_budgets, check_step, failed_result, time_reason
from planner.motion.space import JointSpace
from planner.motion.space_information import SpaceInformation
from planner.motion.tree import SearchTree, speculation_depth

log = logging.getLogger(__name__)

#: Name of this planner in results and path files.
PLANNER_NAME = "rrt-connect"
#: Default extension / connection step (radians, cspace norm of the wrapped joint difference).
DEFAULT_CONNECT_STEP = 1.5


@dataclass(frozen=True)
class ConnectOptions:
    """Options of :func:`plan_connect`.

    Attributes
    ----------
    max_time_s
        Wall-clock budget (seconds).
    max_iterations
        Iteration budget (one extension, plus its connect attempt, per iteration).
    step
        Largest cspace norm (radians) of one extension or connection step.
    metric
        Metric of the nearest-vertex queries.
    goal_mode
        ``POSITION``: also stop when a start-tree vertex's end effector reaches the goal;
        ``CONFIG``: only a connection to a goal state counts.
    ik_solutions
        Goal-tree roots computed by inverse kinematics for a position-only goal.
    check_batch
        Most iterations precomputed together (speculatively; does not change the result, only
        the speed; 1 runs one iteration at a time).
    """

    max_time_s: float = 10.0
    max_iterations: int = 100_000
    step: float = DEFAULT_CONNECT_STEP
    metric: Metric = Metric.JOINTS
    goal_mode: GoalMode = GoalMode.POSITION
    ik_solutions: int = 8
    check_batch: int = 64

    def __post_init__(self) -> None:
        check_budgets(self.max_time_s, self.max_iterations)
        check_step(self.step)
        object.__setattr__(self, "metric", Metric(self.metric))
        object.__setattr__(self, "goal_mode", GoalMode(self.goal_mode))
        if self.ik_solutions < 1:
            raise ValueError(f"ik_solutions must be >= 1, got {self.ik_solutions}")
        if self.check_batch < 1:
            raise ValueError(f"check_batch must be >= 1, got {self.check_batch}")


def connect_chain(space: JointSpace, a: np.ndarray, b: np.ndarray, step: float) -> np.ndarray:
    """The greedy-connect states from ``a`` toward ``b``: ``(L, n)``, ``L >= 1``, ending at ``b``.

    Consecutive states (``a`` first) are at most ``step`` radians apart on the motion ``a -> b``;
    the last row is ``b`` itself, bit for bit.
    """
    d = space.delta(a, b)
    count = max(1, math.ceil(float(np.sqrt(d @ d)) / step))
    chain = space.interpolate(a, b, np.arange(1, count + 1) / count)
    chain[-1] = b
    return chain


def _valid_prefix(ok: np.ndarray) -> int:
    """Number of leading ``True`` values."""
    bad = np.flatnonzero(~ok)
    return int(bad[0]) if len(bad) else len(ok)


def plan_connect(problem: Problem, options: ConnectOptions | None = None,
                 rng: np.random.Generator | None = None, deadline: Deadline | None = None) -> PlanResult:
    """Plan a motion to ``problem``'s goal with bidirectional RRT-Connect.

    Parameters
    ----------
    problem
        A problem with a goal.
    options
        Budgets, step, metric, goal mode.
    rng
        The run's only source of randomness (default: a fresh unseeded generator).
    deadline
        The caller's deadline (also capped at ``options.max_time_s``); cancelling it stops the run.

    Returns
    -------
    PlanResult
        ``SOLVED`` with the path through both trees (or to the first start-tree vertex that
        reaches the goal), ``TIMEOUT`` when a budget ran out, ``FAILED`` without goal states.
        ``trees`` holds the start tree and the goal tree.
    """
    options = options or ConnectOptions()
    rng = rng if rng is not None else np.random.default_rng()
    t0 = time.perf_counter()
    try:
        goal = make_goal_region(problem, rng, options.goal_mode, options.ik_solutions)
    except ValueError as exc:
        return failed_result(problem, PLANNER_NAME, options, str(exc), t0)
    run = _ConnectRun(problem, SpaceInformation(problem, rng, goal), options, t0,
                      resolve(deadline, options.max_time_s))
    return run.solve()


@dataclass
class _IterationOutcome:
    """What one full extend-and-connect iteration did."""

    #: ``(tree side, vertex indices)`` of every vertex added.
    added: list[tuple[int, np.ndarray]]
    #: The solution path when the iteration solved the problem, else ``None``.
    path: np.ndarray | None = None
    reason: str = ""


class _ConnectRun:
    """State of one RRT-Connect run: the two trees and the loop."""

    def __init__(self, problem: Problem, si: SpaceInformation, options: ConnectOptions,
                 t0: float, deadline: Deadline) -> None:
        self.problem, self.si, self.options, self.t0 = problem, si, options, t0
        self.deadline = deadline
        self.goal = si.goal
        cap = min(options.max_iterations + 1, 1 << 12)
        self.trees = (SearchTree(si.space, options.metric, cap), SearchTree(si.space, options.metric, cap))
        self.trees[0].add(si.start, -1)
        self.trees[1].add_roots(self.goal.configs)
        self.position_goal = self.goal.mode is GoalMode.POSITION

    def finish(self, status: Status, reason: str, iterations: int,
               path: np.ndarray | None = None) -> PlanResult:
        return build_result(self.problem, PLANNER_NAME, self.options, status=status, reason=reason,
                            started=self.t0, path=path, iterations=iterations,
                            tree_size=sum(len(t) for t in self.trees),
                            trees=tuple(t.to_tree() for t in self.trees))

    def solve(self) -> PlanResult:
        """The loop, speculatively batched like :func:`planner.motion.rrt.plan_rrt`.

        Most iterations fail cheaply (the new vertex collides) and leave both trees as they
        are, so the next iterations' samples, nearest vertices, new vertices and state checks
        are computed in one batch; the iterations are replayed in order, an iteration with a
        valid new vertex runs in full, and the batch is cut where a vertex it added would be
        strictly nearer to a later sample than the precomputed one. The run equals the
        one-iteration-at-a-time loop exactly.
        """
        si, opts = self.si, self.options
        if self.position_goal and self.goal.reached(si.start)[0]:
            return self.finish(Status.SOLVED, "the start reaches the goal", 0, si.start[None].copy())
        stream = SampleStream(si, self.goal.configs, 0.0)
        done = 0
        side = 0  # tree extended by the next iteration (0: start tree, 1: goal tree)
        while True:
            if done >= opts.max_iterations:
                return self.finish(Status.TIMEOUT, f"iteration budget ({opts.max_iterations}) used up", done)
            if self.deadline.expired():
                return self.finish(Status.TIMEOUT, time_reason(self.deadline, opts.max_time_s), done)
            size = sum(len(t) for t in self.trees)
            k_max = min(opts.check_batch, opts.max_iterations - done, speculation_depth(size, done))
            targets = stream.peek(k_max)
            sides = (side + np.arange(k_max)) % 2
            kx, ky = self.trees[0].keys(targets)
            near = np.empty(k_max, dtype=np.int64)
            near_d = np.empty(k_max)
            q_near = np.empty_like(targets)
            for t in (0, 1):
                rows = sides == t
                if rows.any():
                    near[rows], near_d[rows] = self.trees[t].nearest_keys(kx[rows], ky[rows])
                    q_near[rows] = self.trees[t].configs[near[rows]]
            q_new = si.space.steer(q_near, targets, opts.step)
            new_ok = si.is_valid(q_new)
            cut = k_max
            k = 0
            while k < cut:
                if new_ok[k]:
                    out = self.extend_connect(int(sides[k]), int(near[k]), q_near[k], q_new[k])
                    if out.path is not None:
                        return self.finish(Status.SOLVED, out.reason, done + k + 1, out.path)
                    for t, idx in out.added:
                        later = np.flatnonzero(sides[k + 1 : cut] == t) + k + 1
                        if len(later):
                            d = self.trees[t].min_distances_from(idx, kx[later], ky[later])
                            stale = later[d < near_d[later]]
                            if len(stale):
                                cut = min(cut, int(stale[0]))
                k += 1
            stream.advance(cut)
            done += cut
            side = (side + cut) % 2

    def extend_connect(self, side: int, i_near: int, q_near: np.ndarray, q_new: np.ndarray) -> _IterationOutcome:
        """Extend tree ``side`` from vertex ``i_near`` to the valid state ``q_new``, then connect
        the other tree toward it greedily."""
        si, space, step = self.si, self.si.space, self.options.step
        ta, tb = self.trees[side], self.trees[1 - side]
        j_near, _ = tb.nearest(q_new)
        q_b = tb.configs[j_near]
        chain = connect_chain(space, q_b, q_new, step)
        # cheap state screen of the connect states, then ONE certified motion check of the
        # extension and of every connect step that ends in a valid state
        reach = _valid_prefix(np.append(si.is_valid(chain[:-1]), True))
        froms = np.vstack((q_near, q_b, chain[: reach - 1])) if reach else q_near[None]
        ok = si.motions_valid(froms, np.vstack((q_new, chain[:reach])), screen=False)
        if not ok[0]:
            return _IterationOutcome(added=[])
        v = ta.add(q_new, i_near)
        out = _IterationOutcome(added=[(side, np.array([v]))])
        if side == 0 and self.position_goal and self.goal.reached(q_new)[0]:
            out.path, out.reason = ta.path_to(v), "a start-tree vertex reached the goal"
            return out
        prefix = _valid_prefix(ok[1:])
        added = chain[: min(prefix, len(chain) - 1)]
        last_b = j_near
        if len(added):
            idx = tb.add_chain(added, j_near)
            out.added.append((1 - side, idx))
            last_b = int(idx[-1])
            if side == 1 and self.position_goal:
                hit = np.flatnonzero(self.goal.reached(added))
                if len(hit):
                    out.path, out.reason = tb.path_to(int(idx[hit[0]])), "a start-tree vertex reached the goal"
                    return out
        if prefix == len(chain):
            conn_s, conn_g = (v, last_b) if side == 0 else (last_b, v)
            out.path = np.vstack((self.trees[0].path_to(conn_s), self.trees[1].path_to(conn_g)[::-1]))
            out.reason = "the trees connected"
        return out
