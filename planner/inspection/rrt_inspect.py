"""Inspection RRT: a tree whose vertices carry the set of points seen on the way from the root.

Each vertex holds a configuration and ``I(v)``, the inspection points seen from some vertex
on the tree path root -> v (a Python-int bitset). A new vertex ``x`` hanging from ``p`` gets
``I(x) = I(p) | seen(x)``. The *best* vertex has the most points, then the lowest cost-to-come
(joints metric); the run returns the tree path to it.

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
"""

from __future__ import annotations

import logging
import math
import time
from collections import deque
from dataclasses import dataclass, field, replace
from enum import Enum

import numpy as np

from planner.core.metrics import Metric, path_cost
from planner.core.problem import Problem
from planner.core.result import PlanResult, Status, Tree
from planner.core.visibility import Visibility
from planner.inspection.viewpoint import ViewpointOptions, get_solver
from planner.motion.connect import connect_chain
from planner.motion.rrt import DEFAULT_STEP, Extension
from planner.motion.run import check_budgets, check_step, options_dict
from planner.motion.space_information import SpaceInformation
from planner.motion.tree import SearchTree

log = logging.getLogger(__name__)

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


class Rewire(str, Enum):
    """Rewiring of the ``ceil(log n)`` nearest vertices after each addition."""

    #: No rewiring.
    NONE = "none"
    #: Re-parent a neighbour when the path through the new vertex is strictly shorter and sees
    #: at least as many points.
    V1 = "v1"
    #: As V1, and also re-parent a leaf whose path through the new vertex sees strictly more.
    V2 = "v2"


@dataclass(frozen=True)
class InspectionOptions:
    """Options of :func:`plan_inspection`.

    Attributes
    ----------
    max_time_s
        Wall-clock budget (seconds).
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
        Metric of the nearest-vertex queries.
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


#: Viewpoint-solver options used by the planner when none are given: few starts per call, since
#: a failed target is simply retried later. The time cap is a safety net far above a normal
#: solve, so results depend on the seed only, not on the machine's speed.
PLANNING_VIEWPOINT = ViewpointOptions(max_starts=3, max_time_s=5.0)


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


def bits_of(seen_row: np.ndarray) -> int:
    """Bitset (Python int, bit i = point i) of a boolean row ``(P,)``."""
    return int.from_bytes(np.packbits(seen_row, bitorder="little").tobytes(), "little")


def indices_of(bits: int) -> list[int]:
    """Point indices of a bitset, ascending."""
    out, i = [], 0
    while bits:
        if bits & 1:
            out.append(i)
        bits >>= 1
        i += 1
    return out


class _InspectionTree:
    """A :class:`SearchTree` plus per-vertex seen sets, counts and costs-to-come."""

    def __init__(self, si: SpaceInformation, metric: Metric, root: np.ndarray, root_bits: int) -> None:
        self.si = si
        self.tree = SearchTree(si.space, metric)
        self.tree.add(root, -1)
        self.bits = [root_bits]
        self.count = [root_bits.bit_count()]
        self.cost = [0.0]
        self.children: list[list[int]] = [[]]
        self.best = 0

    def __len__(self) -> int:
        return len(self.tree)

    def _better(self, v: int, w: int) -> bool:
        return self.count[v] > self.count[w] or (self.count[v] == self.count[w] and self.cost[v] < self.cost[w])

    def add_chain(self, qs: np.ndarray, parent: int, seen_bits: list[int]) -> list[int]:
        """Add a chain of vertices hanging from ``parent``; returns their indices."""
        idx = self.tree.add_chain(qs, parent)
        pts = self.tree.space.arm.joint_positions(np.vstack((self.tree.configs[parent][None], qs)))
        steps = np.sqrt(((pts[1:, 1:] - pts[:-1, 1:]) ** 2).sum(axis=-1)).sum(axis=-1)
        prev = parent
        for k, v in enumerate(idx.tolist()):
            b = self.bits[prev] | seen_bits[k]
            self.bits.append(b)
            self.count.append(b.bit_count())
            self.cost.append(self.cost[prev] + float(steps[k]))
            self.children.append([])
            self.children[prev].append(v)
            if self._better(v, self.best):
                self.best = v
            prev = v
        return idx.tolist()

    def rewire(self, v: int, variant: Rewire, seen_of: dict[int, int]) -> int:
        """Re-parent the ``ceil(log n)`` nearest vertices through ``v`` where ``variant`` allows.

        ``seen_of`` maps a vertex to the points seen from its own configuration. Returns the
        number of vertices re-parented.
        """
        n = len(self.tree)
        k = max(1, math.ceil(math.log(n))) if n > 1 else 0
        if k == 0:
            return 0
        q = self.tree.configs[v]
        d = self.tree.distances_to_all(v)
        d[v] = math.inf
        d[self.tree.parents[v]] = math.inf
        near = np.argsort(d)[:k]
        near = near[np.isfinite(d[near])]
        if not len(near):
            return 0
        ok = self.si.motions_valid(np.repeat(q[None], len(near), axis=0), self.tree.configs[near])
        moved = 0
        for u, good in zip(near.tolist(), ok.tolist()):
            if not good or self._is_ancestor(u, v):
                continue
            new_cost = self.cost[v] + float(d[u])
            new_bits = self.bits[v] | seen_of[u]
            new_count = new_bits.bit_count()
            shorter = new_cost < self.cost[u] and new_count >= self.count[u]
            leaf_more = variant is Rewire.V2 and not self.children[u] and new_count > self.count[u]
            if shorter or leaf_more:
                old = int(self.tree.parents[u])
                self.children[old].remove(u)
                self.children[v].append(u)
                self.tree.set_parent(u, v)
                self._refresh(u, new_cost, new_bits, seen_of)
                moved += 1
        return moved

    def _is_ancestor(self, u: int, v: int) -> bool:
        """Whether ``u`` lies on the tree path root -> ``v``."""
        i = v
        while i >= 0:
            if i == u:
                return True
            i = int(self.tree.parents[i])
        return False

    def _refresh(self, u: int, cost: float, bits: int, seen_of: dict[int, int]) -> None:
        """Set ``u``'s cost and set and propagate them to its subtree."""
        delta = cost - self.cost[u]
        stack = [(u, bits)]
        first = True
        while stack:
            w, b = stack.pop()
            self.bits[w] = b
            self.count[w] = b.bit_count()
            self.cost[w] = cost if first else self.cost[w] + delta
            first = False
            for c in self.children[w]:
                stack.append((c, b | seen_of[c]))
        self.best = max(range(len(self.tree)), key=lambda i: (self.count[i], -self.cost[i]))

    def path_to(self, v: int) -> np.ndarray:
        return self.tree.path_to(v)


def plan_inspection(problem: Problem, options: InspectionOptions | None = None,
                    rng: np.random.Generator | None = None) -> PlanResult:
    """Plan an inspection path with the inspection RRT.

    Parameters
    ----------
    problem
        A problem with inspection points.
    options
        Budgets, target coverage, sampling and the competition improvements.
    rng
        The run's only source of randomness (default: a fresh unseeded generator).

    Returns
    -------
    PlanResult
        ``SOLVED`` when the target coverage was reached; otherwise ``TIMEOUT`` with the best
        path found. ``coverage``/``seen`` describe the returned path; ``extra["new_seen"]`` lists
        the points first seen at each waypoint.
    """
    options = options or InspectionOptions()
    rng = rng if rng is not None else np.random.default_rng()
    t0 = time.perf_counter()
    if problem.n_points == 0:
        raise ValueError("the problem has no inspection points")
    si = SpaceInformation(problem, rng)
    vis = problem.visibility
    points = vis.points
    n_pts = vis.n_points
    target_frac = options.coverage if options.coverage is not None else problem.inspection.coverage
    needed = math.ceil(target_frac * n_pts - 1e-9)
    solver = get_solver(problem.arm, problem.world, options.viewpoint or PLANNING_VIEWPOINT)
    deadline = t0 + options.max_time_s

    seen_start = bits_of(vis.seen(si.start))
    prefix = [si.start[None].copy()]  # paths of finished rounds (each starts at its root)
    root, root_bits = si.start.copy(), seen_start
    tree = _InspectionTree(si, options.metric, root, root_bits)
    seen_of: dict[int, int] = {0: seen_start}
    failures = np.zeros(n_pts, dtype=int)
    pending: dict[int, np.ndarray] = {}  # viewpoints the tree approached but did not reach
    bias = GoalBias(options)
    iterations, rounds, resets, solves, solve_fail = 0, 1, 0, 0, 0
    round_start_count = gained_count = tree.count[0]
    round_iter = 0
    last_gain_it = 0
    status, reason = Status.TIMEOUT, ""

    def best_total() -> int:
        return tree.count[tree.best]

    while True:
        if best_total() >= needed:
            status, reason = Status.SOLVED, f"reached {best_total()}/{n_pts} points"
            break
        if iterations >= options.max_iterations:
            reason = f"iteration budget ({options.max_iterations}) used up"
            break
        now = time.perf_counter()
        if now >= deadline:
            reason = f"time budget ({options.max_time_s:g} s) used up"
            break
        iterations += 1
        round_iter += 1
        best_v = tree.best
        best_bits = tree.bits[best_v]
        q_target = None
        if rng.random() < bias.value:
            target = _pick_target(options.target, rng, points, best_bits, failures,
                                  problem.arm.end_effector(tree.tree.configs[best_v]))
            if target is not None and target in pending:
                q_target = pending.pop(target)  # the tree got closer last time: aim again
            elif target is not None:
                solves += 1
                res = solver.solve(points[target], q_ref=tree.tree.configs[best_v], rng=rng)
                if res.success:
                    q_target = res.config
                else:
                    failures[target] += 1
                    solve_fail += 1
        if q_target is not None:
            added = _extend_connect(si, tree, q_target, options.step, vis, seen_of)
            if not added or not np.array_equal(tree.tree.configs[added[-1]], q_target):
                failures[target] += 1
                if added:
                    pending[target] = q_target
        else:
            q_rand = si.sampler.uniform(1)[0]
            added = _extend_once(si, tree, q_rand, options, vis, seen_of)
        success = bool(added)
        if added and options.rewire is not Rewire.NONE:
            tree.rewire(added[-1], options.rewire, seen_of)
        bias.update(success)
        if best_total() > gained_count:
            gained_count = best_total()
            last_gain_it = iterations
        if best_total() >= needed:
            continue
        # end of a round: restart the tree at the best vertex if it gained points
        if options.round_iterations is not None and round_iter >= options.round_iterations:
            round_iter = 0
            if best_total() > round_start_count:
                v = tree.best
                prefix.append(tree.path_to(v)[1:])
                root, root_bits = tree.tree.configs[v].copy(), tree.bits[v]
                tree = _InspectionTree(si, options.metric, root, root_bits)
                seen_of = {0: bits_of(vis.seen(root))}
                round_start_count = tree.count[0]
                rounds += 1
                failures[:] = 0
                pending.clear()
                continue
        if (options.stall_reset_iterations is not None
                and iterations - last_gain_it >= options.stall_reset_iterations):
            tree = _InspectionTree(si, options.metric, root, root_bits)
            seen_of = {0: bits_of(vis.seen(root))}
            resets += 1
            failures[:] = 0
            pending.clear()
            last_gain_it = iterations
            gained_count = tree.count[0]

    path = np.vstack([*prefix, tree.path_to(tree.best)[1:]])
    first = vis.first_seen(path)
    coverage = float((first >= 0).mean())
    new_seen = vis.new_seen(path)
    seen = tuple(int(i) for i in np.nonzero(first >= 0)[0])
    trees = (Tree(configs=tree.tree.configs.copy(), parents=tree.tree.parents.copy()),)
    return PlanResult(
        path=path, status=status, cost=path_cost(problem.arm, path, Metric.JOINTS),
        iterations=iterations, time_s=time.perf_counter() - t0, tree_size=len(tree), reason=reason,
        coverage=coverage, seen=seen, planner="rrt-inspect",
        options=options_dict(_jsonable(options)), trees=trees,
        extra={"new_seen": new_seen, "rounds": rounds, "resets": resets, "viewpoint_solves": solves,
               "viewpoint_failures": solve_fail, "target_coverage": target_frac},
    )


def _jsonable(options: InspectionOptions) -> InspectionOptions:
    """The options without the nested viewpoint options (not JSON-ready)."""
    return replace(options, viewpoint=None)


def _pick_target(heuristic: TargetHeuristic, rng: np.random.Generator, points: np.ndarray, best_bits: int,
                 failures: np.ndarray, best_ee: np.ndarray) -> int | None:
    """Index of the point to aim at, or ``None`` when no point is left to target."""
    n = len(points)
    eligible = failures < MAX_TARGET_FAILURES
    if heuristic is TargetHeuristic.RANDOM:
        cand = np.nonzero(eligible)[0]
    else:
        unseen = np.array([not (best_bits >> i) & 1 for i in range(n)])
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


def _add(tree: _InspectionTree, qs: np.ndarray, parent: int, vis: Visibility,
         seen_of: dict[int, int]) -> list[int]:
    rows = vis.seen(qs)
    bits = [bits_of(r) for r in rows]
    idx = tree.add_chain(qs, parent, bits)
    for v, b in zip(idx, bits):
        seen_of[v] = b
    return idx


def _extend_once(si: SpaceInformation, tree: _InspectionTree, q_rand: np.ndarray, options: InspectionOptions,
                 vis: Visibility, seen_of: dict[int, int]) -> list[int]:
    """One E1/E2 extension toward a uniform sample; the new vertex index in a list, or ``[]``."""
    i_near, _ = tree.tree.nearest(q_rand)
    q_near = tree.tree.configs[i_near]
    q_new = q_rand if options.extend is Extension.E1 else si.space.steer(q_near, q_rand, options.step)
    if not si.motions_valid(q_near[None], q_new[None])[0]:
        return []
    return _add(tree, q_new[None], i_near, vis, seen_of)


def _extend_connect(si: SpaceInformation, tree: _InspectionTree, q_goal: np.ndarray, step: float, vis: Visibility,
                    seen_of: dict[int, int]) -> list[int]:
    """Greedy steps from the nearest vertex toward ``q_goal``; the valid prefix is added."""
    i_near, _ = tree.tree.nearest(q_goal)
    q_near = tree.tree.configs[i_near]
    chain = connect_chain(si.space, q_near, q_goal, step)
    ok = si.motions_valid(np.vstack((q_near[None], chain[:-1])), chain)
    bad = np.flatnonzero(~ok)
    keep = int(bad[0]) if len(bad) else len(chain)
    if keep == 0:
        return []
    return _add(tree, chain[:keep], i_near, vis, seen_of)
