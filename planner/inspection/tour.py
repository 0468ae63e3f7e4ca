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

import logging
import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from planner.core.metrics import Metric, joints_distance_from_positions, path_cost
from planner.core.problem import Goal, Problem
from planner.core.result import PlanResult, Status
from planner.inspection.coverage import points_needed
from planner.inspection.viewpoint import ViewpointOptions, get_solver
from planner.motion.connect import ConnectOptions, plan_connect
from planner.motion.goals import GoalMode
from planner.motion.run import build_result, check_budgets, failed_result
from planner.motion.space import JointSpace
from planner.post.shortcut import ShortcutOptions, shortcut_path

log = logging.getLogger(__name__)

#: Name of this planner in results and path files.
PLANNER_NAME = "viewpoint-tour"
#: Travel added to every candidate's estimated cost in the set cover (workspace units), so a
#: far candidate seeing many points can beat a near one seeing one.
COVER_FIXED_COST = 50.0
#: Relative noise of the set-cover scores in the improvement rounds (dimensionless): each score
#: is multiplied by a uniform factor in ``[1 - noise, 1 + noise]`` so the cover varies.
RECOVER_NOISE = 0.3
#: Smallest tour-length decrease (``joints`` metric, workspace units) a 2-opt or or-opt move
#: must bring to be taken (so rounding noise cannot make the local search cycle).
TOUR_IMPROVEMENT_TOL = 1e-9
#: Coverage fractions closer than this count as equal when comparing two tours.
COVERAGE_TIE_TOL = 1e-12
#: Waypoints of a direct motion (its two ends): a longer leg came from RRT-Connect, and a
#: longer path can be shortcut.
DIRECT_WAYPOINTS = 2
#: Uniform samples per batch when drawing random valid configurations: this many per state
#: asked for, and at least :data:`MIN_VALID_BATCH`.
VALID_BATCH_PER_STATE = 4
#: Smallest batch of uniform samples when drawing random valid configurations.
MIN_VALID_BATCH = 64
#: Batches drawn at most when looking for random valid configurations; fewer states come back
#: when valid ones are rarer than about ``1 / (VALID_BATCH_PER_STATE * MAX_VALID_BATCHES)``.
MAX_VALID_BATCHES = 50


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


class _ViewpointPool:
    """Candidate viewpoints: configurations ``(C, n)``, joint positions ``(C, n + 1, 2)`` and seen
    sets ``(C, P)``; a candidate is kept only when it sees some point.

    ``banned`` marks the candidates a connection could not reach; the cover skips them.
    """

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
        """Add the configurations ``(k, n)`` (radians) that see at least one point."""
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

    def seen_by_any(self, allowed_only: bool = False) -> np.ndarray:
        """Points ``(P,)`` some candidate sees (only the candidates not banned, if asked)."""
        if not len(self):
            return np.zeros(self.seen.shape[1], dtype=bool)
        seen = self.seen[~self.banned] if allowed_only else self.seen
        return seen.any(axis=0)


def _cover(cand: _ViewpointPool, start_joints: np.ndarray, needed: int, start_seen: np.ndarray,
           rng: np.random.Generator, noise: float) -> list[int]:
    """Greedy weighted set cover; returns candidate indices (``[]`` when nothing is needed).

    Parameters
    ----------
    cand
        The candidates (banned ones are never chosen).
    start_joints
        Joint positions ``(n + 1, 2)`` of the start (workspace units).
    needed
        Points to cover, the start's included.
    start_seen
        Points ``(P,)`` the start sees.
    rng
        Source of the score noise (drawn only when ``noise > 0``).
    noise
        Relative noise of the scores (dimensionless, ``0``: the plain greedy cover).
    """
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
    """Open tour from node 0 through all nodes: nearest neighbour, then 2-opt and or-opt.

    ``dist`` is the ``(m, m)`` matrix of travel estimates; the tour starts at node 0 and may end
    anywhere.
    """
    order = _nearest_neighbour_tour(dist)
    improved = True
    while improved:
        improved = _two_opt_pass(dist, order)
        order, moved = _or_opt_pass(dist, order)
        improved = improved or moved
    return order


def _open_length(dist: np.ndarray, order: list[int]) -> float:
    """Length of the open tour ``order``."""
    return float(sum(dist[order[i], order[i + 1]] for i in range(len(order) - 1)))


def _nearest_neighbour_tour(dist: np.ndarray) -> list[int]:
    """The nearest-neighbour open tour from node 0."""
    order = [0]
    left = set(range(1, len(dist)))
    while left:
        last = order[-1]
        nxt = min(left, key=lambda j: dist[last, j])
        order.append(nxt)
        left.remove(nxt)
    return order


def _two_opt_pass(dist: np.ndarray, order: list[int]) -> bool:
    """One 2-opt pass, in place: reverse ``order[i..j]`` where that shortens the open tour (whose
    end may move freely); returns whether a move was made."""
    m = len(order)
    improved = False
    for i in range(1, m - 1):
        for j in range(i + 1, m):
            a, b = order[i - 1], order[i]
            c = order[j]
            d = order[j + 1] if j + 1 < m else None
            before = dist[a, b] + (dist[c, d] if d is not None else 0.0)
            after = dist[a, c] + (dist[b, d] if d is not None else 0.0)
            if after < before - TOUR_IMPROVEMENT_TOL:
                order[i : j + 1] = order[i : j + 1][::-1]
                improved = True
    return improved


def _or_opt_pass(dist: np.ndarray, order: list[int]) -> tuple[list[int], bool]:
    """One or-opt pass: move single nodes to the best other position; returns the new order and
    whether a move was made."""
    improved = False
    for i in range(1, len(order)):
        base = _open_length(dist, order)
        node = order[i]
        rest = order[:i] + order[i + 1 :]
        best_len, best_pos = base, None
        for pos in range(1, len(rest) + 1):
            trial = [*rest[:pos], node, *rest[pos:]]
            tl = _open_length(dist, trial)
            if tl < best_len - TOUR_IMPROVEMENT_TOL:
                best_len, best_pos = tl, pos
        if best_pos is not None:
            order = [*rest[:best_pos], node, *rest[best_pos:]]
            improved = True
    return order, improved


def plan_viewpoint_tour(problem: Problem, options: TourOptions | None = None,
                        rng: np.random.Generator | None = None) -> PlanResult:
    """Plan an inspection path viewpoint-first (see the module docstring).

    Parameters
    ----------
    problem
        A problem with inspection points.
    options
        Budgets, target coverage, candidate counts, connection and smoothing budgets.
    rng
        The run's only source of randomness (default: a fresh unseeded generator).

    Returns
    -------
    PlanResult
        ``SOLVED`` when the target coverage was reached; otherwise ``TIMEOUT`` with the best path
        found, or ``FAILED`` without a path when the problem has no inspection points. ``extra``
        holds the first-solution time, the cost before post-processing, the points no
        configuration can see, and per-run figures.
    """
    options = options or TourOptions()
    rng = rng if rng is not None else np.random.default_rng()
    t0 = time.perf_counter()
    if problem.n_points == 0:
        return failed_result(problem, PLANNER_NAME, _jsonable(options), "the problem has no inspection points", t0)
    return _TourRun(problem, options, rng, t0).solve()


def _jsonable(options: TourOptions) -> TourOptions:
    """The options without the nested viewpoint options (not JSON-ready)."""
    return replace(options, viewpoint=None)


@dataclass
class _Best:
    """The best path found so far: the most coverage, then the lowest cost."""

    path: np.ndarray | None = None
    #: Its cost before post-processing (``joints`` metric).
    raw_cost: float = math.inf
    #: Its coverage fraction (``-1`` before the first tour).
    coverage: float = -1.0
    #: Seconds from the start of the run to the first path reaching the target coverage.
    first_solution_s: float | None = None


class _TourRun:
    """State of one viewpoint-tour run: the candidate pool, the best path, the round loop.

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
    """

    def __init__(self, problem: Problem, options: TourOptions, rng: np.random.Generator, t0: float) -> None:
        self.problem, self.options, self.rng, self.t0 = problem, options, rng, t0
        self.deadline = t0 + options.max_time_s
        self.arm, self.vis = problem.arm, problem.visibility
        self.n_pts = self.vis.n_points
        self.target_frac, self.needed_total = points_needed(problem, options.coverage)
        self.solver = get_solver(self.arm, problem.world, options.viewpoint or TOUR_VIEWPOINT)
        self.sampler = JointSpace(self.arm).sampler(rng)
        self.start = np.asarray(problem.start, dtype=float)
        self.start_seen = self.vis.seen(self.start)
        self.start_joints = self.arm.joint_positions(self.start)
        self.pool = _ViewpointPool(problem)
        #: Point -> why no configuration can see it (``None``: it may be seeable).
        self.unseeable_reasons = {i: self.solver.unreachable_reason(self.vis.points[i]) for i in range(self.n_pts)}
        #: The points the viewpoint solver is asked about: seeable, and not seen from the start.
        self.targets = np.array([i for i in range(self.n_pts)
                                 if self.unseeable_reasons[i] is None and not self.start_seen[i]], dtype=int)
        self.best = _Best()
        self.rounds, self.connections, self.rrt_connections, self.improve = 0, 0, 0, 0

    def solve(self) -> PlanResult:
        """Seed the candidates, then cover/tour/connect rounds until the budgets or the
        improvement rounds are used up."""
        self._seed_candidates()
        while self.rounds < self.options.max_iterations and time.perf_counter() < self.deadline:
            self.rounds += 1
            if self._round():
                break
        return self.finish()

    # ------------------------------------------------------------------ candidates
    def _seed_candidates(self) -> None:
        """Round-0 candidates: uniform samples (cheap, batched), then the viewpoint solver for each
        point no candidate sees yet — first referenced to the start, then to random
        configurations."""
        self._add_random(self.options.random_samples)
        for k in range(self.options.ik_per_point):
            missing = self.targets[~self.pool.seen[:, self.targets].any(axis=0)] if len(self.pool) else self.targets
            refs = np.repeat(self.start[None], len(missing), axis=0) if k == 0 else self._random_valid(len(missing))
            self._add_ik(missing, refs)

    def _more_candidates(self) -> None:
        """Candidates for the next round: viewpoints of the points no allowed candidate sees
        first, then of random others (random references), and uniform samples."""
        targets = self.targets
        if self.options.ik_per_round and len(targets):
            pool = self.pool
            missing = targets[~(pool.seen[:, targets] & ~pool.banned[:, None]).any(axis=0)]
            others = np.setdiff1d(targets, missing)
            count = min(self.options.ik_per_round, len(targets))
            pick = np.concatenate((self.rng.permutation(missing), self.rng.permutation(others)))[:count]
            self._add_ik(pick, self._random_valid(len(pick)))
        self._add_random(self.options.random_samples)

    def _add_ik(self, targets: np.ndarray, refs: np.ndarray) -> int:
        """Viewpoints of ``targets`` referenced to ``refs`` (one per target; targets past the end
        of ``refs`` are skipped); returns how many were found."""
        if len(refs) < len(targets):
            log.debug("only %d reference(s) for %d target(s)", len(refs), len(targets))
        found = []
        for t, ref in zip(targets[: len(refs)], refs):
            if time.perf_counter() >= self.deadline:
                break
            r = self.solver.solve(self.vis.points[t], q_ref=ref, rng=self.rng)
            if r.success:
                found.append(r.config)
        if found:
            self.pool.add(np.array(found))
        return len(found)

    def _add_random(self, count: int) -> None:
        """``count`` uniform samples; the valid ones that see something join the pool."""
        if count:
            qs = self.sampler.uniform(count)
            self.pool.add(qs[self.problem.validity.is_valid(qs)])

    def _random_valid(self, count: int) -> np.ndarray:
        """Up to ``count`` uniformly random valid configurations ``(k, n)`` (radians); ``k < count``
        only when :data:`MAX_VALID_BATCHES` batches held too few."""
        out = np.zeros((0, self.arm.n_joints))
        batches = 0
        while len(out) < count and batches < MAX_VALID_BATCHES:
            qs = self.sampler.uniform(max(MIN_VALID_BATCH, VALID_BATCH_PER_STATE * count))
            out = np.vstack((out, qs[self.problem.validity.is_valid(qs)]))
            batches += 1
        if len(out) < count:
            log.debug("found %d of %d random valid configurations in %d batches", len(out), count, batches)
        return out[:count]

    # ------------------------------------------------------------------ rounds
    def _round(self) -> bool:
        """One cover/tour/connect/post-process round, then more candidates; returns whether the
        run is over (the target is reached and the improvement rounds are used up)."""
        needed = min(self.needed_total, int((self.start_seen | self.pool.seen_by_any(allowed_only=True)).sum()))
        noise = 0.0 if self.rounds == 1 else RECOVER_NOISE
        chosen = _cover(self.pool, self.start_joints, needed, self.start_seen, self.rng, noise=noise)
        raw = self._connect_tour(chosen)
        raw_cost = path_cost(self.arm, raw, Metric.JOINTS)
        path = raw
        if self.options.smooth and len(raw) > DIRECT_WAYPOINTS:
            path, _ = shortcut_path(self.problem, raw, ShortcutOptions(max_time_s=self.options.smooth_time_s),
                                    self.rng)
        cov = float(self.vis.seen(path).any(axis=0).mean())
        self._keep_if_better(path, raw_cost, cov)
        reached = round(self.best.coverage * self.n_pts) >= self.needed_total
        if reached and self.best.first_solution_s is None:
            self.best.first_solution_s = time.perf_counter() - self.t0
        complete = round(cov * self.n_pts) >= needed  # this tour saw every point its cover promised
        if reached or (complete and needed < self.needed_total):
            if self.improve >= self.options.improve_rounds:
                return True
            self.improve += 1
        self._more_candidates()
        return False

    def _connect_tour(self, chosen: list[int]) -> np.ndarray:
        """The path from the start through the chosen candidates in tour order; a candidate that
        cannot be reached is skipped and banned (the next round re-covers its points)."""
        nodes = np.vstack((self.start[None], self.pool.configs[chosen])) if chosen else self.start[None]
        joints = self.arm.joint_positions(nodes)
        order = _tour(joints_distance_from_positions(joints[:, None], joints[None, :]))
        legs = [self.start[None]]
        here = 0  # tour node the path has reached
        for node in order[1:]:
            seg = self._connect(nodes[here], nodes[node])
            self.connections += 1
            if seg is None:
                self.pool.banned[chosen[node - 1]] = True
                log.debug("round %d: viewpoint %d unreachable; banned", self.rounds, chosen[node - 1])
                continue
            self.rrt_connections += len(seg) > DIRECT_WAYPOINTS
            legs.append(seg[1:])
            here = node
        return np.vstack(legs)

    def _connect(self, a: np.ndarray, b: np.ndarray) -> np.ndarray | None:
        """Waypoints from ``a`` to ``b`` (both included): the direct motion when valid, else
        RRT-Connect; ``None`` when no connection was found within the budgets."""
        problem = self.problem
        if problem.motion.motion_valid(a, b):
            return np.vstack((a, b))
        budget = min(self.options.connect_time_s, self.deadline - time.perf_counter())
        if budget <= 0:
            return None
        sub = problem.with_endpoints(a, Goal(position=problem.arm.end_effector(b), config=b))
        res = plan_connect(sub, ConnectOptions(max_time_s=budget, max_iterations=self.options.connect_iterations,
                                               goal_mode=GoalMode.CONFIG), self.rng)
        return res.path if res.solved else None

    def _keep_if_better(self, path: np.ndarray, raw_cost: float, cov: float) -> None:
        """Keep ``path`` when it covers more than the best path, or as much for less."""
        best = self.best
        if best.path is None or cov > best.coverage + COVERAGE_TIE_TOL or (
                abs(cov - best.coverage) <= COVERAGE_TIE_TOL
                and path_cost(self.arm, path, Metric.JOINTS) < path_cost(self.arm, best.path, Metric.JOINTS)):
            best.path, best.raw_cost, best.coverage = path, raw_cost, cov

    # ------------------------------------------------------------------ result
    def finish(self) -> PlanResult:
        """The result: the best path (the start alone when no round ran)."""
        path = self.best.path if self.best.path is not None else self.start[None].copy()
        n_seen = int((self.vis.first_seen(path) >= 0).sum())
        if n_seen >= self.needed_total:
            status, reason = Status.SOLVED, f"saw {n_seen}/{self.n_pts} points"
        else:
            status, reason = Status.TIMEOUT, self._shortfall(n_seen)
        unseeable = sorted(i for i, why in self.unseeable_reasons.items() if why is not None)
        return build_result(
            self.problem, PLANNER_NAME, _jsonable(self.options), status=status, reason=reason,
            started=self.t0, path=path, iterations=self.rounds, tree_size=len(self.pool), inspection=True,
            extra={"first_solution_s": self.best.first_solution_s, "raw_cost": self.best.raw_cost,
                   "candidates": len(self.pool), "connections": self.connections,
                   "rrt_connections": self.rrt_connections, "unseeable_points": unseeable,
                   "target_coverage": self.target_frac})

    def _shortfall(self, n_seen: int) -> str:
        """Why the target coverage was not reached."""
        seeable = self.start_seen | self.pool.seen_by_any()
        never = [i for i in range(self.n_pts) if not seeable[i]]
        if never:
            return f"saw {n_seen}/{self.n_pts} points; no viewpoint found for {never}"
        return f"saw {n_seen}/{self.n_pts} points before the budget ran out"
