"""Viewpoint-first inspection planner: viewpoints by IK -> set cover -> tour -> connect -> post-process.

The inspection RRT explores blindly and must revisit regions; this planner first chooses where
to look (after Englot & Hover's redundant roadmaps with set cover and a tour):

1. **Candidates.** Valid uniform samples that see something, then, for every point none of them
   sees, viewing configurations from the viewpoint solver (:mod:`planner.inspection.viewpoint`), referenced
   to the start and then to random valid configurations. Each candidate's seen set comes from
   the batch visibility code.
2. **Cover.** Greedy weighted set cover: repeatedly take the candidate with the most uncovered
   points per unit of (estimated) travel from the chosen set, until the target coverage of the
   points that some candidate sees.
3. **Tour.** Order start + chosen viewpoints to minimise travel (``joints`` metric estimate):
   nearest neighbour, then 2-opt and or-opt moves on the open tour (start fixed).
4. **Connect.** Consecutive viewpoints are joined by a direct motion when it is valid, else by
   bidirectional RRT-Connect; a viewpoint that cannot be reached is skipped and banned, and the
   next round re-covers the points it would have seen.
5. **Post-process.** Coverage-preserving shortcutting (:mod:`planner.post.shortcut`).
6. **Anytime.** While ``improve_rounds`` and the time budget allow: more candidates, a
   randomised re-cover and re-tour; the best valid path is kept.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np

from planner.core.metrics import Metric, joints_distance_from_positions, path_cost
from planner.core.problem import Goal, Problem
from planner.core.result import PlanResult, Status
from planner.inspection.viewpoint import ViewpointOptions, get_solver
from planner.motion.connect import ConnectOptions, plan_connect
from planner.motion.goals import GoalMode
from planner.motion.run import check_budgets, options_dict
from planner.motion.space import JointSpace
from planner.post.shortcut import ShortcutOptions, shortcut_path

log = logging.getLogger(__name__)

#: Travel added to every candidate's estimated cost in the set cover (workspace units), so a
#: far candidate seeing many points can beat a near one seeing one.
COVER_FIXED_COST = 50.0


#: Viewpoint-solver options of the tour when none are given: few starts per point (a point that
#: fails is retried with other references in later rounds; a point nothing can see must not
#: eat the budget). No time cap binds in practice, so runs depend on the seed only.
TOUR_VIEWPOINT = ViewpointOptions(max_starts=3, max_time_s=5.0)


@dataclass(frozen=True)
class TourOptions:
    """Options of :func:`plan_viewpoint_tour`.

    Attributes
    ----------
    max_time_s
        Wall-clock budget (seconds) of the whole run, improvement rounds included.
    max_iterations
        Cover/tour/connect rounds at most (the first one included).
    coverage
        Target fraction of the points in ``(0, 1]``; ``None``: the problem's target.
    improve_rounds
        Extra anytime rounds after the first full-coverage path (bounded by the budgets).
    ik_per_point
        Viewpoint solves per point in the first round (the first referenced to the start).
    ik_per_round
        Viewpoint solves per improvement round (random points, random references).
    random_samples
        Uniform samples per round whose valid, seeing members join the candidates.
    connect_time_s
        Budget of one RRT-Connect connection (seconds).
    connect_iterations
        Iteration budget of one RRT-Connect connection.
    smooth
        Post-process each tour with coverage-preserving shortcutting.
    smooth_time_s
        Budget of one shortcutting pass (seconds).
    viewpoint
        Viewpoint-solver options; ``None``: :data:`TOUR_VIEWPOINT`.
    """

    max_time_s: float = 10.0
    max_iterations: int = 50
    coverage: float | None = None
    improve_rounds: int = 2
    ik_per_point: int = 1
    ik_per_round: int = 10
    random_samples: int = 4000
    connect_time_s: float = 1.0
    connect_iterations: int = 5000
    smooth: bool = True
    smooth_time_s: float = 1.0
    viewpoint: ViewpointOptions | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        check_budgets(self.max_time_s, self.max_iterations)
        if self.coverage is not None and not 0.0 < self.coverage <= 1.0:
            raise ValueError(f"coverage must be in (0, 1], got {self.coverage}")
        for name in ("improve_rounds", "ik_per_round", "random_samples"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.ik_per_point < 1:
            raise ValueError(f"ik_per_point must be >= 1, got {self.ik_per_point}")
        if not (self.connect_time_s > 0 and self.smooth_time_s > 0 and self.connect_iterations >= 1):
            raise ValueError("connect_time_s and smooth_time_s must be positive, connect_iterations >= 1")


class _Candidates:
    """Candidate viewpoints: configurations ``(C, n)``, joint positions and seen sets ``(C, P)``."""

    def __init__(self, problem: Problem) -> None:
        n, p = problem.arm.n_joints, problem.n_points
        self.problem = problem
        self.configs = np.zeros((0, n))
        self.seen = np.zeros((0, p), dtype=bool)
        self.joints = np.zeros((0, n + 1, 2))
        self.banned = np.zeros(0, dtype=bool)

    def __len__(self) -> int:
        return len(self.configs)

    def add(self, qs: np.ndarray) -> None:
        qs = np.atleast_2d(qs)
        if not len(qs):
            return
        seen = self.problem.visibility.seen(qs)
        keep = seen.any(axis=1)
        qs, seen = qs[keep], seen[keep]
        self.configs = np.vstack((self.configs, qs))
        self.seen = np.vstack((self.seen, seen))
        self.joints = np.concatenate((self.joints, self.problem.arm.joint_positions(qs)))
        self.banned = np.concatenate((self.banned, np.zeros(len(qs), dtype=bool)))


def _cover(cand: _Candidates, start_joints: np.ndarray, needed: int, start_seen: np.ndarray,
           rng: np.random.Generator, noise: float) -> list[int]:
    """Greedy weighted set cover; returns candidate indices (``[]`` when nothing is needed)."""
    covered = start_seen.copy()
    chosen: list[int] = []
    ref = start_joints[None]
    alive = ~cand.banned
    # travel estimate: distance to the nearest chosen configuration (start included)
    near = joints_distance_from_positions(cand.joints, ref)
    while covered.sum() < needed:
        gain = (cand.seen & ~covered).sum(axis=1)
        score = gain / (COVER_FIXED_COST + near)
        if noise > 0:
            score = score * rng.uniform(1.0 - noise, 1.0 + noise, size=len(score))
        score[~alive | (gain == 0)] = -1.0
        best = int(np.argmax(score))
        if score[best] <= 0:
            break
        chosen.append(best)
        covered |= cand.seen[best]
        near = np.minimum(near, joints_distance_from_positions(cand.joints, cand.joints[best][None]))
    return chosen


def _tour(dist: np.ndarray) -> list[int]:
    """Open tour from node 0 through all nodes: nearest neighbour, then 2-opt and or-opt."""
    m = len(dist)
    order = [0]
    left = set(range(1, m))
    while left:
        last = order[-1]
        nxt = min(left, key=lambda j: dist[last, j])
        order.append(nxt)
        left.remove(nxt)

    def length(o: list[int]) -> float:
        return float(sum(dist[o[i], o[i + 1]] for i in range(len(o) - 1)))

    improved = True
    while improved:
        improved = False
        # 2-opt: reverse o[i..j] (open path: the end may move freely)
        for i in range(1, m - 1):
            for j in range(i + 1, m):
                a, b = order[i - 1], order[i]
                c = order[j]
                d = order[j + 1] if j + 1 < m else None
                before = dist[a, b] + (dist[c, d] if d is not None else 0.0)
                after = dist[a, c] + (dist[b, d] if d is not None else 0.0)
                if after < before - 1e-9:
                    order[i : j + 1] = order[i : j + 1][::-1]
                    improved = True
        # or-opt: move one node elsewhere
        for i in range(1, m):
            base = length(order)
            node = order[i]
            rest = order[:i] + order[i + 1 :]
            best_len, best_pos = base, None
            for pos in range(1, len(rest) + 1):
                trial = [*rest[:pos], node, *rest[pos:]]
                tl = length(trial)
                if tl < best_len - 1e-9:
                    best_len, best_pos = tl, pos
            if best_pos is not None:
                order = [*rest[:best_pos], node, *rest[best_pos:]]
                improved = True
    return order


def _connect(problem: Problem, a: np.ndarray, b: np.ndarray, options: TourOptions,
             rng: np.random.Generator, deadline: float) -> np.ndarray | None:
    """Waypoints from ``a`` to ``b`` (both included), or ``None`` when no connection was found."""
    if problem.motion.motion_valid(a, b):
        return np.vstack((a, b))
    budget = min(options.connect_time_s, deadline - time.perf_counter())
    if budget <= 0:
        return None
    sub = dataclasses.replace(problem, start=a, goal=Goal(position=problem.arm.end_effector(b), config=b),
                              inspection=None)
    sub.__dict__["validity"] = problem.validity  # share the built checkers (same arm and world)
    sub.__dict__["motion"] = problem.motion
    res = plan_connect(sub, ConnectOptions(max_time_s=budget, max_iterations=options.connect_iterations,
                                           goal_mode=GoalMode.CONFIG), rng)
    return res.path if res.solved else None


def plan_viewpoint_tour(problem: Problem, options: TourOptions | None = None,
                        rng: np.random.Generator | None = None) -> PlanResult:
    """Plan an inspection path viewpoint-first (see the module docstring).

    Returns
    -------
    PlanResult
        ``SOLVED`` when the target coverage was reached; otherwise ``TIMEOUT``/``FAILED`` with the
        best path found. ``extra`` holds the first-solution time, the cost before post-processing,
        the points no candidate sees, and per-round figures.
    """
    options = options or TourOptions()
    rng = rng if rng is not None else np.random.default_rng()
    t0 = time.perf_counter()
    deadline = t0 + options.max_time_s
    if problem.n_points == 0:
        raise ValueError("the problem has no inspection points")
    arm, vis = problem.arm, problem.visibility
    n_pts = vis.n_points
    frac = options.coverage if options.coverage is not None else problem.inspection.coverage
    needed_total = math.ceil(frac * n_pts - 1e-9)
    solver = get_solver(arm, problem.world, options.viewpoint or TOUR_VIEWPOINT)
    space = JointSpace(arm)
    start = np.asarray(problem.start, dtype=float)
    start_seen = vis.seen(start)
    start_joints = arm.joint_positions(start)
    cand = _Candidates(problem)

    def add_ik(targets: np.ndarray, refs: np.ndarray) -> int:
        found = []
        for t, ref in zip(targets, refs):
            if time.perf_counter() >= deadline:
                break
            r = solver.solve(vis.points[t], q_ref=ref, rng=rng)
            if r.success:
                found.append(r.config)
        if found:
            cand.add(np.array(found))
        return len(found)

    def add_random(count: int) -> None:
        if count:
            qs = space.sampler(rng).uniform(count)
            cand.add(qs[problem.validity.is_valid(qs)])

    def random_valid(count: int) -> np.ndarray:
        out = np.zeros((0, arm.n_joints))
        while len(out) < count:
            qs = space.sampler(rng).uniform(max(64, 4 * count))
            out = np.vstack((out, qs[problem.validity.is_valid(qs)]))
        return out[:count]

    # round-0 candidates: uniform samples (cheap, batched), then the viewpoint solver for each
    # point no candidate sees yet — first referenced to the start, then to random configurations
    pts = np.arange(n_pts)
    unseeable_reasons = {int(i): solver.unreachable_reason(vis.points[i]) for i in pts}
    targets = np.array([i for i in pts if unseeable_reasons[int(i)] is None and not start_seen[i]], dtype=int)
    add_random(options.random_samples)
    for k in range(options.ik_per_point):
        missing = targets[~cand.seen[:, targets].any(axis=0)] if len(cand) else targets
        refs = np.repeat(start[None], len(missing), axis=0) if k == 0 else random_valid(len(missing))
        add_ik(missing, refs)

    best_path: np.ndarray | None = None
    best_raw_cost = math.inf
    best_cov = -1.0
    first_solution_s = None
    rounds, connections, rrt_connections, improve = 0, 0, 0, 0
    status, reason = Status.TIMEOUT, ""
    while rounds < options.max_iterations and time.perf_counter() < deadline:
        rounds += 1
        coverable = start_seen | (cand.seen[~cand.banned].any(axis=0) if len(cand) else start_seen)
        needed = min(needed_total, int(coverable.sum()))
        chosen = _cover(cand, start_joints, needed, start_seen, rng, noise=0.0 if rounds == 1 else 0.3)
        nodes = np.vstack((start[None], cand.configs[chosen])) if chosen else start[None]
        joints = arm.joint_positions(nodes)
        dist = joints_distance_from_positions(joints[:, None], joints[None, :])
        order = _tour(dist)
        legs = [start[None]]
        here = 0  # tour node the path has reached
        for node in order[1:]:
            seg = _connect(problem, nodes[here], nodes[node], options, rng, deadline)
            connections += 1
            if seg is None:  # skip it; it is banned, and the next round re-covers its points
                cand.banned[chosen[node - 1]] = True
                log.debug("round %d: viewpoint %d unreachable; banned", rounds, chosen[node - 1])
                continue
            rrt_connections += len(seg) > 2
            legs.append(seg[1:])
            here = node
        raw = np.vstack(legs)
        raw_cost = path_cost(arm, raw, Metric.JOINTS)
        path = raw
        if options.smooth and len(raw) > 2:
            path, _ = shortcut_path(problem, raw, ShortcutOptions(max_time_s=options.smooth_time_s), rng)
        cov = float(vis.seen(path).any(axis=0).mean())
        cost = path_cost(arm, path, Metric.JOINTS)
        if best_path is None or cov > best_cov + 1e-12 or (
                abs(cov - best_cov) <= 1e-12 and cost < path_cost(arm, best_path, Metric.JOINTS)):
            best_path, best_raw_cost, best_cov = path, raw_cost, cov
        reached = round(best_cov * n_pts) >= needed_total
        if reached and first_solution_s is None:
            first_solution_s = time.perf_counter() - t0
        complete = round(cov * n_pts) >= needed  # this tour saw every point its cover promised
        if reached or (complete and needed < needed_total):
            if improve >= options.improve_rounds:
                break
            improve += 1
        # more candidates for the next round: points no candidate sees first, then random ones
        if options.ik_per_round and len(targets):
            missing = targets[~(cand.seen[:, targets] & ~cand.banned[:, None]).any(axis=0)]
            others = np.setdiff1d(targets, missing)
            count = min(options.ik_per_round, len(targets))
            pick = np.concatenate((rng.permutation(missing), rng.permutation(others)))[:count]
            add_ik(pick, random_valid(len(pick)))
        add_random(options.random_samples)

    if best_path is None:
        best_path = start[None].copy()
        best_cov = float(start_seen.mean())
    seen_any = vis.first_seen(best_path) >= 0
    coverage = float(seen_any.mean())
    if round(coverage * n_pts) >= needed_total:
        status, reason = Status.SOLVED, f"saw {int(seen_any.sum())}/{n_pts} points"
    else:
        never = [int(i) for i in pts if not (start_seen[i] or (len(cand) and cand.seen[:, i].any()))]
        reason = (f"saw {int(seen_any.sum())}/{n_pts} points; no viewpoint found for {never}"
                  if never else f"saw {int(seen_any.sum())}/{n_pts} points before the budget ran out")
    unseeable = sorted(int(i) for i, why in unseeable_reasons.items() if why is not None)
    return PlanResult(
        path=best_path, status=status, cost=path_cost(arm, best_path, Metric.JOINTS), iterations=rounds,
        time_s=time.perf_counter() - t0, tree_size=len(cand), reason=reason, coverage=coverage,
        seen=tuple(int(i) for i in np.nonzero(seen_any)[0]), planner="viewpoint-tour",
        options=options_dict(dataclasses.replace(options, viewpoint=None)),
        extra={"new_seen": vis.new_seen(best_path),
               "first_solution_s": first_solution_s, "raw_cost": best_raw_cost,
               "candidates": len(cand), "connections": connections, "rrt_connections": rrt_connections,
               "unseeable_points": unseeable, "target_coverage": frac},
    )
