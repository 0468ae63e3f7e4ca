"""Lazy, batched probabilistic roadmap (``prm``): many samples and edges per call, few checks.

Each growth round adds a batch of valid nodes to a :class:`~planner.motion.roadmap.Roadmap`
(uniform samples screened by the bounds and focus samples around the query's start and goal
states, optionally Gaussian and bridge-test samples near obstacles and in narrow passages; one
validity call per chunk), connects every node to its exact ``k``
nearest neighbours under the planning metric (every new edge's midpoint checked at once, one
call: ``eager_points``), and queries it: the start and the goal states
(closed-form inverse kinematics for a position goal,
:meth:`~planner.motion.roadmap_sampling.NodeSampler.reaching`) join as temporary nodes, Dijkstra finds the
shortest path, and only that path's unchecked edges are certified, in ONE batched motion call;
invalid edges leave the graph and the search repeats. A query that finds no path grows the
roadmap by another batch. The returned path's every motion is certified in path order.

Work is bounded by counts (growth rounds, samples per round, searches per query), so the seed
alone decides the result; ``max_time_s`` and the caller's deadline are caps.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, fields

import numpy as np

from planner.core.budget import Deadline, resolve
from planner.core.metrics import Metric
from planner.core.problem import Problem
from planner.core.result import PlanResult, Status, Tree
from planner.motion.goals import GoalMode, GoalRegion, make_goal_region
from planner.motion.roadmap import Roadmap, RoadmapOptions
from planner.motion.roadmap_sampling import NodeSampler
from planner.motion.run import ProgressLog, build_result, check_budgets, failed_result, time_reason
from planner.motion.space import JointSpace

log = logging.getLogger(__name__)

#: Name of this planner in results and path files.
PLANNER_NAME = "prm"
#: Default growth rounds (roadmap batches).
DEFAULT_ROUNDS = 12
#: Largest batch, as a multiple of the first (geometric growth stops growing there).
MAX_BATCH_SCALE = 64.0
#: Closed-form IK draws (of joints 2..n-1) per wanted goal state before giving up (a count).
IK_DRAWS_PER_SOLUTION = 1024
#: Goal states closer than this (radians, cspace norm) to an earlier one are dropped.
IK_SEPARATION = 0.1


@dataclass(frozen=True)
class PrmOptions:
    """Options of :func:`plan_prm`.

    Attributes
    ----------
    max_time_s
        Wall-clock cap (seconds).
    max_iterations
        Growth rounds: roadmap batches added before giving up (a count; decides by default).
    samples
        Valid uniform nodes per batch. The defaults (200 uniform, 10 focus, no Gaussian or bridge
        nodes, doubling batches) were the fastest of the settings tried on the cluttered maps
        and the room (``scripts/bench_prm.py``): the goal states' few focus nodes already sit next
        to the obstacles that matter, and every extra node costs its eager edge checks. (300
        seeds each on cluttered_motion, pocket_1 and pocket_5: 10 focus nodes instead of 50 took
        about 10 % off the median on cluttered_motion and pocket_1; none at all took a little
        more there but doubled the slowest runs on pocket_5.)
    gaussian
        Valid Gaussian nodes (near obstacles) per batch.
    bridge
        Valid bridge-test nodes (narrow passages) per batch.
    focus
        Valid nodes per batch drawn around the start and the goal states (a goal deep in a pocket
        gets nodes next to it).
    gaussian_std
        Standard deviation of the Gaussian sampler's offsets (radians per joint).
    bridge_std
        Standard deviation of the bridge test's offsets (radians per joint).
    focus_std
        Standard deviation of the focus samples' offsets (radians per joint).
    growth
        Batch ``r`` (from 0) has ``min(growth ** r, MAX_BATCH_SCALE)`` times the counts above
        (``growth >= 1``): a small first roadmap for an easy query, geometrically larger ones
        when it fails.
    neighbours
        Nearest neighbours each node (and the start and the goal states) is connected to.
    max_draws
        Raw draws per wanted node before a sampler gives up (a count).
    max_searches
        Dijkstra searches (each followed by one batched edge check) per query.
    screen_resolution
        Spacing (workspace units of displacement bound) of the cheap state screen an edge passes
        before it is certified; ``None``: the motion checker's resolution.
    screen_around
        The screen of a candidate path also takes every unknown edge at its nodes.
    eager_points
        States of every new edge checked when it is made (one call per batch; ``0``: fully lazy).
    certify_refine
        Small certification batches are sampled up to this many times finer than the motion
        checker's resolution (fewer bisection rounds, the same guarantee; ``1``: never).
    coarse_points
        Screen states of the unknown edges next to a candidate path (``0``: all; see
        :class:`~planner.motion.roadmap.RoadmapOptions`).
    metric
        Planning metric of the neighbours and edge weights; ``None``: the problem's cost metric.
    goal_mode
        ``POSITION``: roadmap nodes whose end effector reaches the goal count as goals too;
        ``CONFIG``: only the goal states do.
    ik_solutions
        Goal states computed by (closed-form) inverse kinematics for a position-only goal.
    """

    max_time_s: float = 10.0
    max_iterations: int = DEFAULT_ROUNDS
    samples: int = 200
    gaussian: int = 0
    bridge: int = 0
    focus: int = 10
    gaussian_std: float = 0.15
    bridge_std: float = 0.5
    focus_std: float = 0.3
    growth: float = 2.0
    neighbours: int = 10
    max_draws: int = 200
    max_searches: int = 500
    screen_resolution: float | None = None
    screen_around: bool = True
    eager_points: int = 1
    certify_refine: float = 4.0
    coarse_points: int = 4
    metric: Metric | None = None
    goal_mode: GoalMode = GoalMode.POSITION
    ik_solutions: int = 12

    def __post_init__(self) -> None:
        check_budgets(self.max_time_s, self.max_iterations)
        if self.metric is not None:
            object.__setattr__(self, "metric", Metric(self.metric))
        object.__setattr__(self, "goal_mode", GoalMode(self.goal_mode))
        if not (self.growth >= 1.0 and math.isfinite(self.growth)):
            raise ValueError(f"growth must be a finite factor >= 1, got {self.growth}")
        if self.ik_solutions < 1:
            raise ValueError(f"ik_solutions must be >= 1, got {self.ik_solutions}")
        self.roadmap_options(Metric.JOINTS)  # the roadmap options check the rest

    def roadmap_options(self, metric: Metric) -> RoadmapOptions:
        """The roadmap options these options imply, with planning metric ``metric``."""
        # every roadmap option is also a PRM option, by the same name (a missing one fails here,
        # in __post_init__)
        shared = {f.name: getattr(self, f.name) for f in fields(RoadmapOptions) if f.name != "metric"}
        return RoadmapOptions(**shared, metric=metric)


def plan_prm(problem: Problem, options: PrmOptions | None = None, rng: np.random.Generator | None = None,
             deadline: Deadline | None = None, roadmap: Roadmap | None = None) -> PlanResult:
    """Plan a motion to ``problem``'s goal with the lazy batched PRM.

    Parameters
    ----------
    problem
        A problem with a goal.
    options
        Budgets, batch sizes, neighbours, metric, goal mode.
    rng
        The run's only source of randomness (default: a fresh unseeded generator).
    deadline
        The caller's deadline (also capped at ``options.max_time_s``); cancelling it stops the run.
    roadmap
        A roadmap of this problem's arm and world to query (and grow) instead of a new one; its
        own options then decide the batches and the metric.

    Returns
    -------
    PlanResult
        ``SOLVED`` with a certified path, ``TIMEOUT`` when the growth rounds or the time ran
        out, ``FAILED`` without goal states. ``extra`` holds the roadmap's figures.
    """
    options = options or PrmOptions()
    rng = rng if rng is not None else np.random.default_rng()
    t0 = time.perf_counter()
    try:
        goal = goal_region(problem, rng, options)
    except ValueError as exc:
        return failed_result(problem, PLANNER_NAME, options, str(exc), t0)
    if roadmap is None:
        roadmap = Roadmap(problem, options.roadmap_options(options.metric or problem.cost_metric), rng)
    return _PrmRun(problem, options, goal, roadmap, t0, resolve(deadline, options.max_time_s)).solve()


def goal_region(problem: Problem, rng: np.random.Generator, options: PrmOptions) -> GoalRegion:
    """The goal region of ``problem``: its goal configuration, or up to ``options.ik_solutions``
    valid closed-form IK states of its goal position (the damped-least-squares solver of
    :func:`~planner.motion.goals.make_goal_region` when the closed form finds none).

    Raises
    ------
    ValueError
        The problem has no goal, or no valid configuration reaches the goal position.
    """
    goal = problem.goal
    if goal is None or goal.config is not None:
        return make_goal_region(problem, rng, options.goal_mode, options.ik_solutions)
    sampler = NodeSampler(JointSpace(problem.arm), problem.validity, rng)
    configs = sampler.reaching(goal.position, options.ik_solutions, options.ik_solutions * IK_DRAWS_PER_SOLUTION,
                               IK_SEPARATION)
    if not len(configs):
        return make_goal_region(problem, rng, options.goal_mode, options.ik_solutions)
    return GoalRegion(arm=problem.arm, position=np.asarray(goal.position, dtype=float),
                      tolerance=float(goal.tolerance), configs=configs, mode=options.goal_mode)


def runner_with(roadmap: Roadmap) -> Callable[..., PlanResult]:
    """A registry-style runner ``(problem, options, rng, deadline=None) -> PlanResult`` that plans on
    ``roadmap`` (e.g. one read with :func:`planner.motion.roadmap.load_roadmap`)."""

    def run(problem: Problem, options: PrmOptions | None = None, rng: np.random.Generator | None = None,
            deadline: Deadline | None = None) -> PlanResult:
        return plan_prm(problem, options, rng, deadline, roadmap=roadmap)

    return run


class _PrmRun:
    """One PRM run: grow the roadmap and query it until a path is found or the budget ends."""

    def __init__(self, problem: Problem, options: PrmOptions, goal: GoalRegion, roadmap: Roadmap,
                 t0: float, deadline: Deadline) -> None:
        self.problem, self.options, self.goal, self.roadmap = problem, options, goal, roadmap
        self.t0, self.deadline = t0, deadline
        self.start = np.asarray(problem.start, dtype=float)
        self.log = ProgressLog(t0)
        self.rounds = 0

    def tree(self, nodes: np.ndarray) -> Tree:
        """For pictures: the start, then the shortest-path tree over the certified roadmap edges
        from the path's first roadmap node (the direct path itself when it has none)."""
        rm, n = self.roadmap, len(self.roadmap)
        inner = nodes[nodes < n]
        if not len(inner):
            return Tree(configs=self.start[None].copy(), parents=np.array([-1]))
        order, parents = rm.certified_tree(int(inner[0]))
        parents = np.where(parents >= 0, parents + 1, 0)
        return Tree(configs=np.vstack((self.start, rm.nodes[order])), parents=np.concatenate(([-1], parents)))

    def finish(self, status: Status, reason: str, path: np.ndarray | None = None,
               time_hit: bool = False, trees: tuple[Tree, ...] = ()) -> PlanResult:
        rm = self.roadmap
        extra = {"progress": self.log.to_list(), "growth_rounds": self.rounds, "roadmap_nodes": len(rm),
                 "roadmap_edges": len(rm.pairs), "edges_checked": rm.stats.edges_checked,
                 "edges_invalid": rm.stats.edges_invalid, "searches": rm.stats.searches,
                 "metric": rm.metric.value}
        if time_hit:
            extra["budget_hit"] = "time"
        return build_result(self.problem, PLANNER_NAME, self.options, status=status, reason=reason,
                            started=self.t0, path=path, iterations=self.rounds, tree_size=len(rm), trees=trees,
                            extra=extra)

    def solve(self) -> PlanResult:
        """Query (when the roadmap has nodes), grow, repeat."""
        if self.goal.mode is GoalMode.POSITION and self.goal.reached(self.start)[0]:
            return self.finish(Status.SOLVED, "the start reaches the goal", self.start[None].copy())
        test = self.goal.reached if self.goal.mode is GoalMode.POSITION else None
        while True:
            if len(self.roadmap):
                out = self.roadmap.query(self.start, self.goal.configs, self.deadline, goal_test=test)
                if out.path is not None:
                    self.log.record(None, self.problem.path_cost(out.path))
                    return self.finish(Status.SOLVED, f"roadmap path found after {self.rounds} growth rounds",
                                       out.path, trees=(self.tree(out.nodes),))
            if self.deadline.expired():
                return self.finish(Status.TIMEOUT, time_reason(self.deadline, self.options.max_time_s),
                                   time_hit=True)
            if self.rounds >= self.options.max_iterations:
                return self.finish(Status.TIMEOUT, f"growth budget ({self.options.max_iterations} rounds) used up")
            self.roadmap.grow(self.deadline, focus=np.vstack((self.start, self.goal.configs)),
                              scale=min(self.options.growth ** self.rounds, MAX_BATCH_SCALE))
            self.rounds += 1
