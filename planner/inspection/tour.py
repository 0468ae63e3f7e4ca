"""Viewpoint-first inspection planner, anytime: samples -> cover + tour -> legs -> shortcut, in rounds.

The inspection RRT explores blindly and must revisit regions; this planner first chooses where
to look (after Englot & Hover's redundant roadmaps with set cover and a tour), and has a valid
best path from its first round on:

1. **Candidates.** Perturbations of the start and a batch of uniform valid samples (batched
   visibility is cheap), then *frontier* samples: steps from the candidates the start can reach
   toward uniform targets (an RRT's Voronoi bias), so the reachable set grows outward. Later
   rounds add more of each, perturbations of the best route's viewpoints, and viewpoint IK
   (:mod:`planner.inspection.viewpoint`) for the points no candidate sees yet, cheapest first
   (the point nearest to a route viewpoint's camera, referenced to that viewpoint).
2. **Legs.** A :class:`~planner.inspection.legs.LegPlanner` prices and joins legs.
   :attr:`LegMode.AUTO` picks, from how many of the first uniform samples became candidates,
   the candidate roadmap (:mod:`planner.inspection.candidate_roadmap`: true shortest-path costs, paths
   valid by construction) for dense pools, or legs on one lazy motion roadmap of the world
   (:mod:`planner.inspection.prm_legs`: true roadmap path costs) for sparse, cluttered ones; the
   direct motion / via / RRT-Connect planner (:mod:`planner.inspection.legs`, straight-line
   estimates) on request.
3. **Route.** Which candidates to visit and in which order, as one optimisation in the scene's
   cost metric (:mod:`planner.inspection.routing`, :class:`~planner.inspection.routing.RouteMethod`),
   warm-started from the best route so far, over the candidates the start can reach. Leg costs
   come from the leg planner, replaced by the true cost of every leg already planned (the
   roadmap's own estimates hold its legs: every planned leg is one of its edges); the route's
   new legs are tried cheaply in one batch and the route is re-planned while some of
   them fail (lazily, those legs priced :data:`LAZY_PENALTY` times their estimate).
4. **Connect.** The path is built leg by leg and every prefix that beats the best path becomes
   the best path, so a cancelled run returns what it had. A viewpoint that cannot be reached is
   skipped (banned when a search for it failed).
5. **Shortcut.** Coverage-preserving shortcutting (:mod:`planner.post.shortcut`, with pull
   edits) of every improving path after the first round's, on the run's deadline (a cancel stops
   it at once); kept when it lowers the cost in the scene's metric. With the roadmap, the best
   path is *adopted*: its waypoints join the pool and its motions the roadmap, and the next
   route starts from it, so later rounds improve on the shortcut path rather than re-derive it.
6. **Swap and diversify.** In the last ``swap_share`` of the run's time, once the coverage is
   final, every round that changed the best path is followed by a phase of view swaps on it
   (:mod:`planner.inspection.view_swap`: a stretch of the path replaced by one pool candidate or
   local sample that sees what only that stretch sees, on true leg costs), each pass shortcut;
   the result is adopted like a shortcut path. A run that ends on its counts gets one phase at
   its end. In the same window the rounds are *diversified*: each routes afresh with a jittered
   construction (another order of the regions on the grown pool), and its shortcut path, when
   close to the best path's cost, gets a phase of its own. From the second round on, the
   viewers of the points few candidates see are perturbed (*rare-point samples*), so such a
   point gets viewers nearer the rest of the tour.
7. **Anytime.** Rounds until ``max_iterations``, or, once the coverage is final, more than
   ``improve_rounds`` rounds in a row without a better path; every improvement goes into
   ``extra["progress"]``. A path is better when it sees more points up to the target coverage,
   or as many (counted so) at a lower cost: the route needs only the target's points, and past
   the target a cheaper path beats one that sees more.

By default every stage is bounded by counts (samples, IK solves, routing moves, RRT-Connect
iterations, shortcut rounds), so the seed alone decides the result; ``max_time_s`` and the
caller's deadline are caps (``extra["budget_hit"] == "time"`` when one binds).
"""

from __future__ import annotations

import itertools
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from enum import Enum
from functools import cached_property

import numpy as np

from planner.core.budget import Deadline, resolve
from planner.core.checks import require_counts
from planner.core.metrics import distance
from planner.core.problem import Problem
from planner.core.result import PlanResult, Status
from planner.inspection.candidate_roadmap import RoadmapLegs
from planner.inspection.cover import ViewpointPool
from planner.inspection.coverage import points_needed
from planner.inspection.legs import DirectOrConnect, LegOptions, LegPlanner
from planner.inspection.prm_legs import PrmLegOptions, PrmLegs
from planner.inspection.routing import RouteMethod, route_cover_search, route_greedy
from planner.inspection.view_swap import SwapOptions, swap_pass
from planner.inspection.viewpoint import ViewpointOptions, ViewpointSolver, get_solver, reasons_unseeable
from planner.motion.neighbours import CspaceIndex
from planner.motion.roadmap import Roadmap
from planner.motion.run import ProgressLog, build_result, check_budgets, failed_result, time_reason
from planner.motion.space import JointSpace
from planner.post.shortcut import ShortcutOptions, shortcut_path

log = logging.getLogger(__name__)

class LegMode(str, Enum):
    """The tour's leg planner when none is passed in."""

    #: :attr:`ROADMAP` when at least :data:`AUTO_ROADMAP_RATE` of the first uniform samples became
    #: candidates (a dense pool makes a cheap roadmap, and the straight-line estimates of a
    #: cluttered, self-colliding arm are unreliable), else :attr:`PRM` (a sparse pool: the world's
    #: own roadmap joins its candidates).
    AUTO = "auto"
    #: :class:`~planner.inspection.legs.DirectOrConnect`: straight-line estimates; the direct
    #: motion, a one-via detour, or RRT-Connect.
    DIRECT = "direct"
    #: :class:`~planner.inspection.candidate_roadmap.RoadmapLegs` over the candidates (true costs), with
    #: DirectOrConnect between its components.
    ROADMAP = "roadmap"
    #: :class:`~planner.inspection.prm_legs.PrmLegs`: one lazy motion roadmap of the world
    #: (:class:`planner.motion.roadmap.Roadmap`), true roadmap path costs, grown where a leg needs it.
    PRM = "prm"


#: Fraction of the first uniform samples that must become candidates for :attr:`LegMode.AUTO` to
#: pick the candidate roadmap (dimensionless): the iris-like scene has about 0.3, the snake 0.08, the
#: cluttered inspection problem 0.009, the room 0.002; below it the motion roadmap's legs reached
#: full coverage 1.3x (room), 2.3x (snake) and 3.0x (cluttered, where RRT-Connect legs reached it
#: on 3 of 8 seeds) sooner than the alternatives, at 0.71-1.05x their cost.
AUTO_ROADMAP_RATE = 0.15

#: Name of this planner in results and path files.
PLANNER_NAME = "viewpoint-tour"
#: Fixed cost of a viewpoint in the cover, as a fraction of the median estimated leg cost from
#: the start to the candidates (dimensionless), so a far candidate seeing many points can beat a
#: near one seeing one, in any metric.
COVER_FIXED_FRACTION = 0.2
#: Relative noise of the greedy cover's scores in the improvement rounds (dimensionless).
RECOVER_NOISE = 0.3
#: First round after which rare-point samples are added, so the first rounds (the race for
#: coverage) stay as they were; from round 0 on gave a final cost median within the noise of it
#: on iris_like (13.77 against 13.25 rad, seeds 10-29).
RARE_FROM_ROUND = 2
#: Waypoints of a direct motion (its two ends): a longer leg came from a search.
DIRECT_WAYPOINTS = 2
#: Factor on the estimated cost of a leg the cheap attempts could not join, or that the leg
#: planner prices ``inf`` (dimensionless): the router avoids it unless a point needs it.
LAZY_PENALTY = 100.0
#: Most candidates one routing considers: the best by points seen per unit of distance to the
#: best route, plus the best few for every point (so every coverable point stays coverable).
ROUTE_MAX_CANDIDATES = 1500
#: Candidates kept per point on top of :data:`ROUTE_MAX_CANDIDATES`.
ROUTE_PER_POINT = 2
#: An already expired deadline: the leg planner's cheap attempts only.
CHEAP_ONLY = Deadline.until(0.0)
#: Standard deviations (radians, per joint) of the start's perturbations, equally many each.
START_SCALES = (0.05, 0.1, 0.2, 0.4)
#: Coverage first: while the candidates see more than this fraction of the points that the best
#: path misses, and the last round gained coverage, a round neither solves
#: viewpoint IK nor shortcuts its path (each can take 0.2 to 0.6 s a round); the next route
#: collects those points sooner. On iris_like (10 seeds, 10 s) the runs with 80 % of the
#: viewable points within 1 s went from 6 to 9, at a final cost median of 14.82 rad against 15.15
#: (two 10-seed runs each); on the obstacle-seed-11 scene the 5 s minimum rose from 95.2 to 99.0 %
#: at 15.8 rad against 14.9 (seed 7's scene: unchanged).
COVERAGE_FIRST_GAP = 0.02

#: Viewpoint-solver options of the tour when none are given: few starts per point (a point that
#: fails is retried later; a point nothing can see must not eat the budget).
TOUR_VIEWPOINT = ViewpointOptions(max_starts=2, max_time_s=5.0)


@dataclass(frozen=True)
class TourOptions:
    """Options of :func:`plan_viewpoint_tour`.

    Attributes
    ----------
    max_time_s
        Wall-clock cap (seconds) of the whole run: a safety net far above what the rounds take
        (6-10 s for iris_like's rounds, under 1.5 s for the room), so that the rounds decide
        and a seed gives the same path on a busy machine; ``--time-limit`` is the way to bound a run.
    max_iterations
        Rounds at most (route, legs, shortcut, more candidates); the count that ends long runs.
    coverage
        Target fraction of the points in ``(0, 1]``; ``None``: the problem's target. Paths rank
        by the points they see up to the target, then by cost: once a path reaches the target,
        the run looks for cheaper paths that also reach it, not for more points
        (:class:`~planner.motion.run.ProgressLog`).
    improve_rounds
        Stop after more than this many rounds in a row that did not improve the best path, once
        its coverage is final (the target, or all the run can still hope for).
    min_improvement
        Relative cost decrease (fraction) under which a round at the same coverage does not
        count as an improvement for :attr:`improve_rounds` (it is still kept).
    first_samples, random_samples
        Uniform samples of the first round and of every later round.
    start_samples
        Perturbations of the start before the first round, at the scales
        :data:`START_SCALES` (short first legs; a start hugging an obstacle gets neighbours).
    frontier_samples
        Frontier samples per batch: steps from the candidates the start can reach toward
        uniform targets (with :attr:`LegMode.ROADMAP` this grows the start's component like an
        RRT).
    frontier_sigma
        Length of those steps (radians, cspace norm).
    first_frontier_batches, frontier_batches
        Frontier batches before the first route, and per later round.
    local_samples
        Perturbations of the best route's viewpoints per round.
    local_sigma
        Standard deviation of those perturbations (radians, per joint).
    ik_per_point
        Viewpoint solves per point over the whole run, at most.
    ik_per_round
        Viewpoint solves per round, at most, from round ``ik_from_round`` on.
    ik_from_round
        First round after which viewpoint IK runs (uniform samples are far cheaper per point
        found; IK is for the points they keep missing).
    route
        Cover + tour method.
    route_moves
        Local-search moves per routing, at most (:attr:`RouteMethod.COVER_SEARCH`).
    lazy_rounds
        Re-routings per round after the cheap leg attempts found legs of the route that they
        cannot join (those legs are then priced :data:`LAZY_PENALTY` times their estimate).
    tour_passes
        2-opt / or-opt passes per tour improvement, at most.
    leg_mode
        The leg planner when none is passed to :func:`plan_viewpoint_tour`.
    roadmap_neighbours
        Nearest candidates every candidate is joined to while the coverage is not final
        (:attr:`LegMode.ROADMAP`): few, so the first rounds are quick.
    roadmap_final_neighbours
        The same from the first time the coverage is final on (it stays, should later candidates
        see more): the cost then depends on how true the legs are (a
        k-nearest roadmap approaches the shortest legs for ``k`` about ``e (1 + 1/d) log n``,
        26 for 3000 candidates in 5-D). On iris_like (10 s, 10 seeds, two runs sharing the
        machine) 24 gave a final cost median of 13.88 rad, maximum 14.81, against 14.68 and
        19.10 with 6 throughout, at the same coverage over time; 16 gave 13.91, 32 about the same.
    roadmap_connect_iterations
        RRT-Connect iteration budget of one search between roadmap components
        (:attr:`LegMode.ROADMAP`; the roadmap and the frontier samples join most components for
        free, so a long search mostly delays the next round: on the iris-like scene 300
        iterations kept the first second at about 65 % of the viewable points).
    roadmap_blend
        Where a roadmap leg's estimate lies between its straight-line length (``0``) and its
        shortest-path length (``1``): shortcutting removes much of a roadmap path's detours, so
        the shortest path over-prices a leg (fraction).
    searches_per_round
        Legs per round the leg planner may search for (RRT-Connect) when its cheap attempts fail
        (a viewpoint whose search fails is banned, one left without a search is skipped), and
        searches per round toward candidates the start cannot reach yet.
    connect_time_s, connect_iterations
        Time cap (seconds; a safety net, the run's deadline also stops it) and iteration budget (the
        count that decides) of one RRT-Connect leg.
    leg_shortcut_rounds
        Random shortcut rounds on every RRT-Connect leg.
    smooth
        Shortcut each round's path (coverage-preserving).
    smooth_rounds, roadmap_smooth_rounds
        Shortcut rounds per round's path, at most, with direct legs and with the roadmap (its
        legs are roadmap paths with more to take out; on the iris-like scene 60 rounds gave a
        final cost about 7 % lower than 20 at 10 s). With direct or PRM legs the post-processing
        shortens the final path again, so 10 rounds (with :attr:`swap_shortcut_rounds` 10 and
        :attr:`swap_patience` 1) took room_inspection's command from 2.77 to 2.49 s (median wall,
        50 seeds, interleaved with 20, 20, 2) at a final joints cost of 316.3 against 318.9.
    smooth_pull_share
        Share of the shortcut candidates that are pull edits (:attr:`ShortcutOptions.pull_share`:
        a waypoint moves toward the straight motion between its neighbours).
    smooth_time_s
        Time cap of one round's shortcutting (seconds); a safety net: the rounds decide, and a
        cancel stops it at once (it shares the run's deadline).
    swap_share
        Share of the run's time (``max_time_s`` or the caller's deadline, whichever is first) at
        its end in which, once the coverage is final, every round that changed the best path is
        followed by a phase of view swaps on it (:mod:`planner.inspection.view_swap`; fraction,
        0: none). A run that ends on its counts first gets one phase at its end, when its
        coverage is final (a phase never trades coverage for cost). On iris_like
        (held-out seeds 10-19, 10 s, two runs sharing the machine) 0.4 gave a final cost median
        of 13.24 rad against 14.21 without, 0.3 gave 13.29 and 0.6 13.75; ``bench_tour.py`` on a
        quiet machine gave 13.19-13.49 in three runs (14.19 without), before the diversified
        rounds (which share the window). The clock decides when such a
        phase starts (below 1), so a run with one is marked as cut by time; 1 puts every round in
        the window (count-bounded and reproducible).
    swap_passes, swap_patience
        Passes of one phase at most, and passes in a row without a swap that end it (on
        iris_like a phase ran 7-21 passes, so 50 is a cap, not the rule; short phases leave
        time for more diversified rounds: see :attr:`diversify_noise`). With patience 1 and
        :attr:`swap_shortcut_rounds` 10 (2 and 20 before) iris_like's final cost median was
        11.62 rad against 11.97 (seeds 10-19, 10 s, paired runs): within the noise.
    swap_shortcut_rounds
        Shortcut rounds after every pass of a phase that swapped (its new legs and vias detour).
    diversify_noise
        In the last ``swap_share`` of the run's time, once the coverage is final, every round
        routes afresh: no warm start from the best route, the greedy construction's scores
        jittered by this relative noise (:func:`~planner.inspection.cover.jitter`,
        dimensionless in ``[0, 1)``), so the round
        tries another *basin* (order of the regions) on the grown pool; its shortcut path gets a
        swap phase of its own when within :attr:`challenger_ratio` of the best path's cost.
        ``0``: rounds warm-start from the best route throughout. The basin the first rounds
        pick decided most of the cost (on iris_like, the same scene, 10.8-20 rad over seeds).
        :attr:`RouteMethod.COVER_SEARCH` only (the greedy route is jittered every round). With
        the rare-point samples and the shorter phases, iris_like (seeds 10-29, 10 s, runs in
        pairs) went from a final cost median of 14.10-14.15 rad to 12.88; without the rare-point
        samples 13.9, with only the shorter phases 14.4, a noise of 0.8 the same as 0.5 (these
        three with diversified rounds from the final coverage on, not only in the window; the
        run-to-run spread of such a median is about 0.4 rad).
    challenger_ratio
        A diversified round's shortcut path costing at most this many times the best path's
        cost gets its swap phase (on iris_like a phase lowered such paths by 4-10 %).
    rare_viewers, rare_samples, rare_sigma
        Every round adds ``rare_samples`` perturbations (``rare_sigma`` radians per joint) of
        the candidates that see the *rare* points, those fewer than ``rare_viewers`` allowed
        candidates see (but one does), shared evenly between the points: a point behind an
        obstacle seen from one awkward configuration gets viewers nearer the rest of the tour.
        From round :data:`RARE_FROM_ROUND` on (only once the coverage is final, the final cost
        median on iris_like was 14.2 rad against 13.8).
    swap
        Options of every pass.
    viewpoint
        Viewpoint-solver options; ``None``: :data:`TOUR_VIEWPOINT`.
    """

    max_time_s: float = 60.0
    max_iterations: int = 10
    coverage: float | None = None
    improve_rounds: int = 0
    min_improvement: float = 0.02
    first_samples: int = 300
    random_samples: int = 300
    start_samples: int = 200
    frontier_samples: int = 200
    frontier_sigma: float = 0.4
    first_frontier_batches: int = 2
    frontier_batches: int = 3
    local_samples: int = 200
    local_sigma: float = 0.3
    ik_per_point: int = 1
    ik_per_round: int = 8
    ik_from_round: int = 2
    route: RouteMethod = RouteMethod.COVER_SEARCH
    route_moves: int = 50
    lazy_rounds: int = 2
    tour_passes: int = 20
    leg_mode: LegMode = LegMode.AUTO
    roadmap_neighbours: int = 6
    roadmap_final_neighbours: int = 24
    roadmap_connect_iterations: int = 100
    roadmap_blend: float = 0.5
    searches_per_round: int = 2
    connect_time_s: float = 10.0
    connect_iterations: int = 300
    leg_shortcut_rounds: int = 4
    smooth: bool = True
    smooth_rounds: int = 10
    roadmap_smooth_rounds: int = 30
    smooth_pull_share: float = 0.5
    smooth_time_s: float = 5.0
    swap_share: float = 0.4
    swap_passes: int = 50
    swap_patience: int = 1
    swap_shortcut_rounds: int = 10
    diversify_noise: float = 0.5
    challenger_ratio: float = 1.3
    rare_viewers: int = 30
    rare_samples: int = 600
    rare_sigma: float = 0.25
    swap: SwapOptions = field(default_factory=SwapOptions)
    viewpoint: ViewpointOptions | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        check_budgets(self.max_time_s, self.max_iterations)
        object.__setattr__(self, "route", RouteMethod(self.route))
        object.__setattr__(self, "leg_mode", LegMode(self.leg_mode))
        if self.coverage is not None and not 0.0 < self.coverage <= 1.0:
            raise ValueError(f"coverage must be in (0, 1], got {self.coverage}")
        require_counts(self, ("improve_rounds", "first_samples", "random_samples", "start_samples",
                              "local_samples", "frontier_samples", "first_frontier_batches", "frontier_batches",
                              "ik_per_round", "route_moves", "lazy_rounds", "searches_per_round", "smooth_rounds",
                              "roadmap_smooth_rounds", "swap_passes", "swap_shortcut_rounds", "rare_samples"), 0)
        require_counts(self, ("ik_per_point", "tour_passes", "ik_from_round", "roadmap_neighbours",
                              "roadmap_final_neighbours", "roadmap_connect_iterations", "swap_patience",
                              "rare_viewers"), 1)
        if not 0.0 <= self.min_improvement < 1.0:
            raise ValueError(f"min_improvement must be a fraction in [0, 1), got {self.min_improvement}")
        if not (self.local_sigma >= 0.0 and self.frontier_sigma >= 0.0 and self.rare_sigma >= 0.0):
            raise ValueError("local_sigma, frontier_sigma and rare_sigma must be >= 0 radians")
        if not 0.0 <= self.diversify_noise < 1.0:
            raise ValueError(f"diversify_noise must be a fraction in [0, 1), got {self.diversify_noise}")
        if not self.challenger_ratio >= 1.0:
            raise ValueError(f"challenger_ratio must be >= 1, got {self.challenger_ratio}")
        if not 0.0 <= self.swap_share <= 1.0:
            raise ValueError(f"swap_share must be a fraction in [0, 1], got {self.swap_share}")
        if not isinstance(self.swap, SwapOptions):
            raise ValueError(f"swap must be SwapOptions, got {type(self.swap).__name__}")
        if not self.smooth_time_s > 0:
            raise ValueError(f"smooth_time_s must be positive seconds, got {self.smooth_time_s}")
        self.legs  # noqa: B018 (checks the leg options)

    @property
    def legs(self) -> LegOptions:
        """Options of the default leg planner."""
        return LegOptions(self.connect_iterations, self.connect_time_s, self.leg_shortcut_rounds)


def plan_viewpoint_tour(problem: Problem, options: TourOptions | None = None,
                        rng: np.random.Generator | None = None, deadline: Deadline | None = None,
                        legs: LegPlanner | None = None) -> PlanResult:
    """Plan an inspection path viewpoint-first, anytime (see the module docstring).

    Parameters
    ----------
    problem
        A problem with inspection points; paths are priced in its cost metric.
    options
        Counts, caps, target coverage, routing method.
    rng
        The run's only source of randomness (default: a fresh unseeded generator).
    deadline
        The caller's deadline (also capped at ``options.max_time_s``); cancelling it makes the
        run return its best path at once.
    legs
        Leg planner; ``None``: the one ``options.leg_mode`` names, on ``rng``.

    Returns
    -------
    PlanResult
        ``SOLVED`` when the target coverage was reached; otherwise ``TIMEOUT`` with the best path
        found, or ``FAILED`` without a path when the problem has no inspection points. ``extra``
        holds ``progress`` (``[t_s, coverage, cost]`` of every improvement), the first-solution
        time, the cost before shortcutting, the points no configuration can see, ``budget_hit``
        when a time cap bound, and per-run figures.
    """
    options = options or TourOptions()
    rng = rng if rng is not None else np.random.default_rng()
    t0 = time.perf_counter()
    if problem.n_points == 0:
        return failed_result(problem, PLANNER_NAME, _jsonable(options), "the problem has no inspection points", t0)
    return _TourRun(problem, options, rng, t0, resolve(deadline, options.max_time_s), legs).solve()


def runner_with(roadmap: Roadmap) -> Callable[..., PlanResult]:
    """A registry-style runner ``(problem, options, rng, deadline=None) -> PlanResult``: the tour
    with :attr:`LegMode.PRM` legs on ``roadmap`` (e.g. one read with
    :func:`planner.motion.roadmap.load_roadmap`), so repeated tours in one world share it."""

    def run(problem: Problem, options: TourOptions | None = None, rng: np.random.Generator | None = None,
            deadline: Deadline | None = None) -> PlanResult:
        rng = rng if rng is not None else np.random.default_rng()
        return plan_viewpoint_tour(problem, options, rng, deadline, legs=PrmLegs(problem, None, rng, roadmap=roadmap))

    return run


def _jsonable(options: TourOptions) -> TourOptions:
    """The options without the nested viewpoint options (not JSON-ready)."""
    return replace(options, viewpoint=None)


@dataclass
class _Best:
    """The best path so far: the most coverage up to the target, then the lowest cost (the problem's
    metric)."""

    path: np.ndarray | None = None
    seen: np.ndarray | None = None
    #: The cost of the round's path it came from, before shortcutting.
    raw_cost: float | None = None
    #: Seconds from the start of the run to the first path reaching the target coverage.
    first_solution_s: float | None = None


class _LegCache:
    """Legs already planned, by pool index pair: their waypoints and true cost, both ways."""

    def __init__(self) -> None:
        self.paths: dict[tuple[int, int], np.ndarray] = {}
        #: pool index -> {other pool index: true leg cost}
        self.known: dict[int, dict[int, float]] = {}
        self.cheap_failed: set[tuple[int, int]] = set()

    def get(self, i: int, j: int) -> np.ndarray | None:
        """The leg ``i -> j`` if planned (either way), else ``None``."""
        if (i, j) in self.paths:
            return self.paths[(i, j)]
        back = self.paths.get((j, i))
        return None if back is None else back[::-1]

    def put(self, i: int, j: int, path: np.ndarray, cost: float) -> None:
        """Store the leg ``i -> j`` and its true cost."""
        self.paths[(i, j)] = path
        self.known.setdefault(i, {})[j] = cost
        self.known.setdefault(j, {})[i] = cost

    def penalise(self, i: int, j: int, cost: float) -> None:
        """Record that the cheap attempts could not join ``i`` and ``j``: price the leg ``cost``."""
        self.known.setdefault(i, {})[j] = cost
        self.known.setdefault(j, {})[i] = cost

    def tried(self, i: int, j: int) -> bool:
        """Whether the leg planner's cheap attempts (all of them) already failed on ``i``-``j``."""
        return (min(i, j), max(i, j)) in self.cheap_failed

    def mark_tried(self, i: int, j: int) -> None:
        """Note that the cheap attempts on ``i``-``j`` were made."""
        self.cheap_failed.add((min(i, j), max(i, j)))

    def knows(self, i: int, j: int) -> bool:
        """Whether the leg ``i``-``j`` was planned or tried cheaply."""
        return j in self.known.get(i, {})

    def override(self, matrix: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """``matrix`` ``(len(rows), len(cols))`` with the true cost of every planned leg."""
        small, big, transpose = (cols, rows, True) if len(cols) <= len(rows) else (rows, cols, False)
        if not self.known:
            return matrix
        where = {int(p): k for k, p in enumerate(big)}
        for s_pos, s in enumerate(small):
            for other, cost in self.known.get(int(s), {}).items():
                b_pos = where.get(other)
                if b_pos is not None:
                    matrix[(b_pos, s_pos) if transpose else (s_pos, b_pos)] = cost
        return matrix


class _TourRun:
    """State of one viewpoint-tour run: the pool, the leg cache, the best path, the round loop.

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
        The run's deadline (already capped at ``options.max_time_s``).
    legs
        The leg planner; ``None``: chosen by ``options.leg_mode`` after the first samples.
    """

    def __init__(self, problem: Problem, options: TourOptions, rng: np.random.Generator, t0: float,
                 deadline: Deadline, legs: LegPlanner | None) -> None:
        self.problem, self.options, self.rng, self.t0 = problem, options, rng, t0
        self.deadline = deadline
        self.legs: LegPlanner = legs if legs is not None else DirectOrConnect(problem, options.legs, rng)
        self._choose_legs = legs is None
        self.leg_mode = LegMode.DIRECT if legs is None else None
        self.arm, self.vis = problem.arm, problem.visibility
        self.n_pts = self.vis.n_points
        self.target_frac, self.needed_total = points_needed(problem, options.coverage)
        self.space = JointSpace(self.arm)
        self.sampler = self.space.sampler(rng)
        self.start = np.asarray(problem.start, dtype=float)
        self.pool = ViewpointPool(self.start, self.vis.seen(self.start))
        self.cache = _LegCache()
        #: Coverage counts up to the target: past it, a cheaper path that still reaches it is better.
        self.best, self.log = _Best(), ProgressLog(t0, target=self.needed_total / max(1, self.n_pts))
        self.route: list[int] = []  # the route (pool indices) of the best round so far
        self.rounds = self.connections = self.ik_solves = 0
        self.searches_left = 0
        self.time_hit = False
        self.fixed_cost: float | None = None
        #: Whether the last round raised the best path's coverage.
        self.last_gain = True
        #: The best path the last swap phase ended on, and the phases, passes and swaps so far.
        self.swapped: np.ndarray | None = None
        self.swaps = {"phases": 0, "passes": 0, "swaps": 0}
        #: Diversified rounds so far (:attr:`TourOptions.diversify_noise`).
        self.diversified = 0

    @property
    def roadmap_legs(self) -> RoadmapLegs | None:
        """The candidate roadmap when this run chose it (:attr:`LegMode.ROADMAP`), else ``None``."""
        legs = self.legs
        return legs if self.leg_mode is LegMode.ROADMAP and isinstance(legs, RoadmapLegs) else None

    @cached_property
    def solver(self) -> ViewpointSolver:
        """The viewpoint solver (built on first use: the first round needs none)."""
        return get_solver(self.arm, self.problem.world, self.options.viewpoint or TOUR_VIEWPOINT)

    @cached_property
    def unseeable_reasons(self) -> dict[int, str | None]:
        """Point -> why no configuration can see it (``None``: it may be seeable): the geometry's
        reasons, and those the viewpoint solver gives when it rejects a point unsolved."""
        reasons = reasons_unseeable(self.problem.validity, self.problem.world, self.vis.points)
        return dict(enumerate(reasons))

    @cached_property
    def ik_tries(self) -> np.ndarray:
        """Viewpoint solves per point so far (unseeable points count as used up)."""
        tries = np.zeros(self.n_pts, dtype=int)
        tries[[i for i, why in self.unseeable_reasons.items() if why is not None]] = self.options.ik_per_point
        return tries

    def coverage_final(self, seen: np.ndarray) -> bool:
        """Whether a path seeing ``seen`` has all the coverage the run can still hope for: the
        target, or every point some candidate sees while IK has no point left to try."""
        if int(seen.sum()) >= self.needed_total:
            return True
        covered = self.pool.seen_by_any(allowed_only=True)
        if (covered & ~seen).any():
            return False
        return not (~covered & (self.ik_tries < self.options.ik_per_point)).any()

    def expired(self) -> bool:
        """Whether the deadline passed (noted as a time cap that bound)."""
        if self.deadline.expired():
            self.time_hit = True
            return True
        return False

    def solve(self) -> PlanResult:
        """The first candidates, then rounds until the counts, the stall limit or the deadline."""
        self._offer(self.start[None].copy(), self.pool.seen[0].copy())
        self._add_near_start()
        before = len(self.pool)
        self._add_uniform(self.options.first_samples)
        if self._choose_legs:
            self._pick_legs((len(self.pool) - before) / max(1, self.options.first_samples))
        self._add_frontier(self.options.first_frontier_batches)
        stall = 0
        while self.rounds < self.options.max_iterations and not self.expired():
            self.rounds += 1
            stall = 0 if (self._diversified_round() if self._diversify_due() else self._round()) else stall + 1
            if self._swap_due(at_end=False) and self._swap_phase():
                stall = 0
            if self.expired() or (stall > self.options.improve_rounds and self.coverage_final(self.best.seen)):
                break
            self._more_candidates()
        if self._swap_due(at_end=True):
            self._swap_phase()
        return self.finish()

    def _swap_due(self, at_end: bool) -> bool:
        """Whether a swap phase runs now: the best path's coverage final, the path not swapped yet,
        time left, and (between rounds) the run in the last ``swap_share`` of its time."""
        o = self.options
        if (o.swap_share == 0.0 or not o.swap_passes or self.best.path is self.swapped
                or len(self.best.path) < DIRECT_WAYPOINTS or self.expired()
                or not self.coverage_final(self.best.seen)):
            return False
        return at_end or self._in_window()

    def _in_window(self) -> bool:
        """Whether the run is in the last ``swap_share`` of its time (swaps and diversified
        rounds); the clock decides, so (below 1) the run is marked as cut by time."""
        end = self.deadline.at  # finite: the run's deadline is capped at max_time_s
        inside = math.isfinite(end) and time.perf_counter() >= end - self.options.swap_share * (end - self.t0)
        self.time_hit = self.time_hit or (inside and self.options.swap_share < 1.0)
        return inside

    def _swap_phase(self) -> bool:
        """A phase of view swaps (:meth:`_swap_passes`) on the best path; the best path it leaves
        is adopted. Returns whether the best path got shorter by more than ``min_improvement``
        (the rounds' rule for an improvement)."""
        start = self.best.path
        start_cost = self.problem.path_cost(start)
        self._swap_passes(start, self.best.raw_cost)  # the phase shortens the round's path: its raw cost stays
        if self.best.path is not start and not self.expired():
            self.route = self._adopt(self.best.path, self.vis.seen(self.best.path))
        self.swapped = self.best.path
        return self.problem.path_cost(self.best.path) < (1.0 - self.options.min_improvement) * start_cost

    def _swap_passes(self, path: np.ndarray, raw_cost: float | None) -> None:
        """One phase on ``path``: view-swap passes (each that swapped followed by a shortcut)
        until ``swap_patience`` passes in a row swap nothing, ``swap_passes`` or the deadline;
        every path is offered (with the raw cost ``raw_cost`` of the round it came from)."""
        o = self.options
        idle = passes = 0
        while passes < o.swap_passes and idle < o.swap_patience and not self.expired():
            path, stats = swap_pass(self.problem, path, self.pool.configs, self.pool.seen, o.swap, self.rng)
            passes += 1
            self.swaps["swaps"] += stats.swaps
            idle = 0 if stats.swaps else idle + 1
            if not stats.swaps:
                continue
            if o.swap_shortcut_rounds:
                path = self._shortcut(path, o.swap_shortcut_rounds)  # the new legs and vias detour
            self._offer(path, self.vis.seen(path).any(axis=0), raw_cost)
        self.swaps["phases"] += 1
        self.swaps["passes"] += passes

    def _pick_legs(self, rate: float) -> None:
        """The leg planner of ``options.leg_mode``; ``rate`` is the fraction of the first uniform
        samples that became candidates (for :attr:`LegMode.AUTO`)."""
        mode = self.options.leg_mode
        if mode is LegMode.AUTO:
            mode = LegMode.ROADMAP if rate >= AUTO_ROADMAP_RATE else LegMode.PRM
        if mode is LegMode.ROADMAP:
            o = self.options
            fallback = DirectOrConnect(self.problem, replace(o.legs, connect_iterations=o.roadmap_connect_iterations),
                                       self.rng)
            self.legs = RoadmapLegs(self.problem, fallback, o.roadmap_neighbours, o.roadmap_blend)
        elif mode is LegMode.PRM:
            self.legs = PrmLegs(self.problem, PrmLegOptions(), self.rng)
        self.leg_mode = mode
        log.debug("legs: %s (%.3f of the first samples are candidates)", mode.value, rate)

    # ------------------------------------------------------------------ candidates
    def _add(self, qs: np.ndarray) -> int:
        """Add the valid configurations among ``qs`` that see something; returns how many."""
        if not len(qs):
            return 0
        qs = qs[self.problem.validity.is_valid(qs)]
        return self.pool.add(qs, self.vis.seen(qs)) if len(qs) else 0

    def _add_near_start(self) -> None:
        """:attr:`TourOptions.start_samples` perturbations of the start at :data:`START_SCALES`."""
        per = self.options.start_samples // len(START_SCALES)
        if per:
            self._add(np.vstack([self.sampler.gaussian(self.start, sigma, per) for sigma in START_SCALES]))

    def _add_frontier(self, batches: int) -> None:
        """``batches`` batches of frontier samples, each added before the next is drawn: toward
        every one of ``frontier_samples`` uniform targets, a step of ``frontier_sigma`` radians
        (cspace norm) from the nearest candidate the start can reach (finite leg cost) — the
        Voronoi bias of an RRT, so the reachable set grows outward."""
        o = self.options
        for _ in range(batches):
            if not o.frontier_samples or o.frontier_sigma == 0.0 or self.expired():
                return
            allowed = self.pool.allowed()
            reach = self.pool.configs[allowed[self._reachable(allowed)]]
            targets = self.sampler.uniform(o.frontier_samples)
            nearest = CspaceIndex(self.arm, reach).query(targets, 1)[1][:, 0]
            self._add(self.space.steer(reach[nearest], targets, o.frontier_sigma))

    def _add_uniform(self, count: int) -> None:
        """``count`` uniform samples."""
        if count:
            self._add(self.sampler.uniform(count))

    def _more_candidates(self) -> None:
        """Candidates for the next round: IK for uncovered points, perturbations of the best
        route's viewpoints, uniform samples (joined to more roadmap neighbours once the coverage
        is final)."""
        if self.roadmap_legs is not None and self.coverage_final(self.best.seen):  # one way: it stays
            self.roadmap_legs.use_neighbours(self.options.roadmap_final_neighbours)
        self._bridge()
        if self.rounds >= self.options.ik_from_round:
            self._add_ik()
        self._add_local()
        self._add_uniform(self.options.random_samples)
        self._add_frontier(self.options.frontier_batches)
        self._add_rare()

    def _add_local(self) -> None:
        """Gaussian perturbations of the best route's viewpoints (the start too while the route
        has no other)."""
        nodes = self.route[1:] or [0]
        if not nodes or not self.options.local_samples or self.options.local_sigma == 0.0:
            return
        per = max(1, self.options.local_samples // len(nodes))
        qs = np.vstack([self.sampler.gaussian(self.pool.configs[i], self.options.local_sigma, per) for i in nodes])
        self._add(qs)

    def _add_rare(self) -> None:
        """``rare_samples`` perturbations of the viewers of the rare points (seen by fewer than
        ``rare_viewers`` allowed candidates, and by one), shared evenly between the points, each
        about one of the point's viewers drawn at random; none before round
        :data:`RARE_FROM_ROUND`."""
        o = self.options
        if not o.rare_samples or o.rare_sigma == 0.0 or self.expired() or self.rounds < RARE_FROM_ROUND:
            return
        allowed = self.pool.allowed()
        seen = self.pool.seen[allowed]
        viewers = seen.sum(axis=0)
        rare = np.flatnonzero((viewers > 0) & (viewers < o.rare_viewers))
        if not len(rare):
            return
        per = max(1, o.rare_samples // len(rare))
        centres = np.vstack([self.pool.configs[self.rng.choice(allowed[seen[:, k]], size=per)] for k in rare])
        self._add(self.sampler.gaussian(centres, o.rare_sigma, len(centres)))

    def _pool_ahead(self) -> bool:
        """Whether the allowed candidates see more than :data:`COVERAGE_FIRST_GAP` of the points
        that the best path misses, while the last round still gained coverage (so the deferral
        ends once routing stops collecting them; coverage first: see the constant).

        Candidates the start cannot reach yet count too: the next round's samples usually join
        them to the start's roadmap component (counting only the reachable ones took the iris_like
        runs with 80 % at 1 s back from 9 to 7 of 10)."""
        if not self.last_gain:
            return False
        ahead = self.pool.seen_by_any(allowed_only=True) & ~self.best.seen
        return int(ahead.sum()) > COVERAGE_FIRST_GAP * len(ahead)

    def _add_ik(self) -> None:
        """Viewpoint IK for the points no allowed candidate sees, cheapest first: nearest (in the
        workspace) to the camera of a viewpoint of the best route, referenced to that viewpoint.
        None while the candidates are ahead of the best path (:meth:`_pool_ahead`)."""
        if self._pool_ahead():
            return
        covered = self.pool.seen_by_any(allowed_only=True)
        todo = np.flatnonzero(~covered & (self.ik_tries < self.options.ik_per_point))
        if not len(todo) or not self.options.ik_per_round:
            return
        refs = np.asarray(self.route or [0], dtype=int)
        ee = self.arm.end_effector(self.pool.configs[refs])
        gap = np.linalg.norm(self.vis.points[todo][:, None, :] - ee[None, :, :], axis=-1)
        ranked = np.argsort(gap.min(axis=1), kind="stable")[: self.options.ik_per_round]
        found = []
        for k in ranked:
            if self.expired():
                break
            point, ref = int(todo[k]), int(refs[int(np.argmin(gap[k]))])
            self.ik_tries[point] += 1
            self.ik_solves += 1
            r = self.solver.solve(self.vis.points[point], q_ref=self.pool.configs[ref], rng=self.rng,
                                  deadline=self.deadline)
            if r.success:
                found.append(r.config)
            elif (why := self.solver.unreachable_reason(self.vis.points[point])) is not None:
                self.unseeable_reasons[point] = why  # a reason only the solver knows (no valid sample)
                self.ik_tries[point] = self.options.ik_per_point
        if found:
            self._add(np.array(found))

    # ------------------------------------------------------------------ rounds
    def _round(self) -> bool:
        """One route / legs / shortcut round; returns whether it improved the best path: more
        coverage, or a cost lower by more than ``min_improvement``."""
        before_seen, before_cost = int(self.best.seen.sum()), self.problem.path_cost(self.best.path)
        order = self._settled_route()
        path, visited, seen = self._connect_route(order)
        raw_cost = self.problem.path_cost(path)
        self._offer(path, seen, raw_cost)
        # every better prefix was offered on the way: the round improved when the best path changed
        self.last_gain = self._gained(before_seen)
        improved = self.last_gain or self.problem.path_cost(self.best.path) < before_cost
        if improved or not self.route:
            self.route = visited
        final = self.coverage_final(seen)
        if (self.options.smooth and len(path) > DIRECT_WAYPOINTS and not self.expired()
                and ((improved and self.rounds > 1 and not self._pool_ahead()) or final)):
            smoothed = self._smooth(path, final)
            if smoothed is not path:
                views = self.vis.seen(smoothed)
                if self._offer(smoothed, views.any(axis=0), raw_cost):
                    improved = True
                    if not self.expired():  # adoption joins every new waypoint: no work past the deadline
                        self.route = self._adopt(smoothed, views)
        log.debug("round %d: %d viewpoints, %d candidates, best coverage %.3f cost %.3f", self.rounds,
                  len(visited) - 1, len(self.pool), float(self.best.seen.mean()),
                  self.problem.path_cost(self.best.path))
        return self._improved(before_seen, before_cost)

    def _improved(self, before_seen: int, before_cost: float) -> bool:
        """The rounds' rule for an improvement of the best path since it saw ``before_seen``
        points at ``before_cost``: more coverage, or a cost lower by more than ``min_improvement``."""
        return self._gained(before_seen) or (
            self.problem.path_cost(self.best.path) < (1.0 - self.options.min_improvement) * before_cost)

    def _counted(self, n_seen: int) -> int:
        """Points seen as the ranking counts them: up to the target (:class:`ProgressLog`)."""
        return min(n_seen, self.needed_total)

    def _gained(self, before_seen: int) -> bool:
        """Whether the best path sees more counted points than ``before_seen``."""
        return self._counted(int(self.best.seen.sum())) > self._counted(before_seen)

    def _diversify_due(self) -> bool:
        """Whether this round routes afresh (:attr:`TourOptions.diversify_noise`): the covering-tour
        search, the coverage of the best path final, the run in the last ``swap_share`` of its time."""
        o = self.options
        return (o.diversify_noise > 0.0 and o.swap_share > 0.0 and o.route is RouteMethod.COVER_SEARCH
                and self.coverage_final(self.best.seen) and self._in_window())

    def _diversified_round(self) -> bool:
        """A round on a fresh, jittered route (another basin than the best route's): its path is
        built and shortcut like a round's, and gets a swap phase of its own when it sees what the
        best path sees within ``challenger_ratio`` of its cost; the best path it leaves is
        adopted. Returns whether it improved the best path (the rounds' rule)."""
        o, problem = self.options, self.problem
        self.diversified += 1
        start, before_seen, before_cost = self.best.path, int(self.best.seen.sum()), problem.path_cost(self.best.path)
        path, visited, seen = self._connect_route(self._settled_route(diversify=True))
        raw_cost = problem.path_cost(path)
        self._offer(path, seen, raw_cost)
        if o.smooth and len(path) > DIRECT_WAYPOINTS and not self.expired():
            path = self._smooth(path, final=True)
            seen = self.vis.seen(path).any(axis=0)
            self._offer(path, seen, raw_cost)
        close = problem.path_cost(path) <= o.challenger_ratio * before_cost
        if o.swap_passes and close and self._counted(int(seen.sum())) >= self._counted(before_seen):
            self._swap_passes(path, raw_cost)
            if self.best.path is not start:
                self.swapped = self.best.path  # the phase's own end: no second phase on it
        self.last_gain = self._gained(before_seen)
        if self.best.path is start:
            return False
        self.route = visited
        if not self.expired():  # adoption joins every new waypoint: no work past the deadline
            self.route = self._adopt(self.best.path, self.vis.seen(self.best.path))
        return self._improved(before_seen, before_cost)

    def _pool_costs(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """Leg-cost estimates between pool candidates: the roadmap's (it holds every leg planned), or
        the leg planner's with the true costs of the legs already planned."""
        configs = self.pool.configs
        m = self.legs.costs(configs[rows], configs[cols])
        if not self.legs.prices_planned_legs:
            m = self.cache.override(m, rows, cols)
        bad = ~np.isfinite(m)
        if bad.any():  # no known way: the straight line, penalised (the route may still need it)
            r, c = np.nonzero(bad)
            m[r, c] = LAZY_PENALTY * distance(self.arm, configs[rows[r]], configs[cols[c]], self.problem.cost_metric)
        return m

    def _cover_fixed_cost(self, candidates: np.ndarray) -> float:
        """The cover's fixed cost per viewpoint (metric units), set from the first candidates."""
        if self.fixed_cost is None:
            d = self._pool_costs(candidates[:1], candidates[1:])[0] if len(candidates) > 1 else np.ones(1)
            d = d[np.isfinite(d)]
            self.fixed_cost = COVER_FIXED_FRACTION * float(np.median(d)) if len(d) else 1.0
        return self.fixed_cost

    def _settled_route(self, diversify: bool = False) -> list[int]:
        """Route (afresh and jittered with ``diversify``), try the route's new legs cheaply,
        re-route while some of them failed (at most ``lazy_rounds`` times)."""
        order = self._route(diversify)
        for _ in range(self.options.lazy_rounds):
            if self.expired() or not self._try_legs(order):
                break
            order = self._route(diversify)
        return order

    def _try_legs(self, order: list[int]) -> bool:
        """The leg planner's cheap attempts on the legs of ``order`` not tried yet (one batch);
        returns whether one of them failed (it is then penalised)."""
        todo = [(i, j) for i, j in itertools.pairwise(order) if not self.cache.knows(i, j)]
        if not todo:
            return False
        src, dst = np.array([t[0] for t in todo]), np.array([t[1] for t in todo])
        configs = self.pool.configs
        segs = self.legs.quick(configs[src], configs[dst])
        estimates = self.legs.costs(configs[src], configs[dst])[np.arange(len(todo)), np.arange(len(todo))]
        for (i, j), seg, est in zip(todo, segs, estimates):
            if seg is not None:
                self.cache.put(i, j, seg, self.problem.path_cost(seg))
            else:
                self.cache.penalise(i, j, LAZY_PENALTY * float(est))
        return any(seg is None for seg in segs)

    def _route_candidates(self) -> np.ndarray:
        """The candidates of this round's routing (pool indices, the start first): the allowed ones
        the start can reach (finite leg cost), all of them or the :data:`ROUTE_MAX_CANDIDATES`
        best by points seen per unit of distance to the best route plus the
        :data:`ROUTE_PER_POINT` best for every point."""
        allowed = self.pool.allowed()
        allowed = allowed[self._reachable(allowed)]
        if len(allowed) <= ROUTE_MAX_CANDIDATES:
            return allowed
        route = np.asarray(self.route or [0], dtype=int)
        near = self._pool_costs(allowed, route).min(axis=1)
        seen = self.pool.seen[allowed]
        score = seen.sum(axis=1) / (self._cover_fixed_cost(allowed) + near)
        keep = np.zeros(len(allowed), dtype=bool)
        keep[0] = True
        keep[np.argsort(-score, kind="stable")[:ROUTE_MAX_CANDIDATES]] = True
        per_point = np.where(seen, score[:, None], -1.0)
        for _ in range(ROUTE_PER_POINT):
            top = per_point.argmax(axis=0)
            has = per_point[top, np.arange(seen.shape[1])] > 0
            keep[top[has]] = True
            per_point[top, np.arange(seen.shape[1])] = -1.0
        return allowed[keep]

    def _reachable(self, candidates: np.ndarray) -> np.ndarray:
        """Which ``candidates`` (pool indices) the leg planner can reach from the start."""
        configs = self.pool.configs
        return np.isfinite(self.legs.costs(self.start[None], configs[candidates])[0])

    def _bridge(self) -> None:
        """Up to ``searches_per_round`` searches toward candidates the start cannot reach yet: the
        one seeing the most points no reachable candidate sees, from its nearest reachable
        candidate; a found leg joins them (a roadmap merges the two components), a failed one
        bans the target."""
        pool, configs = self.pool, self.pool.configs
        for _ in range(self.options.searches_per_round):
            allowed = pool.allowed()
            reach = self._reachable(allowed)
            if reach.all() or self.expired():
                return
            inside, outside = allowed[reach], allowed[~reach]
            gain = (pool.seen[outside] & ~pool.seen[inside].any(axis=0)).sum(axis=1)
            if gain.max() == 0:
                return
            target = int(outside[int(np.argmax(gain))])
            gap = distance(self.arm, configs[inside], configs[target], self.problem.cost_metric)
            source = int(inside[int(np.argmin(gap))])
            self.connections += 1
            seg = self.legs.connect(configs[source], configs[target], self.deadline.within(self.options.connect_time_s))
            if seg is None:
                pool.banned[target] = not self.expired()
            else:
                self.cache.put(source, target, seg, self.problem.path_cost(seg))

    def _route(self, diversify: bool = False) -> list[int]:
        """The route of this round: pool indices, the start first; with ``diversify`` (the
        covering-tour search) no warm start and a jittered construction."""
        o, pool = self.options, self.pool
        candidates = self._route_candidates()
        needed = min(self.needed_total, int(pool.seen[candidates].any(axis=0).sum()))
        fixed = self._cover_fixed_cost(candidates)
        if o.route is RouteMethod.GREEDY:
            noise = 0.0 if self.rounds == 1 else RECOVER_NOISE
            return route_greedy(pool.seen, self._pool_costs, candidates, needed, fixed, o.tour_passes, self.rng, noise)
        warm = None if diversify else [i for i in self.route if not pool.banned[i]]
        return route_cover_search(pool.seen, self._pool_costs, candidates, needed, fixed, o.tour_passes,
                                  o.route_moves, warm=warm, deadline=self.deadline,
                                  rng=self.rng if diversify else None, noise=o.diversify_noise if diversify else 0.0)

    def _connect_route(self, order: list[int]) -> tuple[np.ndarray, list[int], np.ndarray]:
        """The path through ``order`` leg by leg (every better prefix is offered as the best path);
        a viewpoint that cannot be reached is skipped and banned. Returns the path, the pool
        indices it visits and the points it sees."""
        pieces, seen, here, visited = [self.start[None]], self.pool.seen[0].copy(), 0, [0]
        self.searches_left = self.options.searches_per_round
        for node in order[1:]:
            if self.expired():
                break
            searched = self.searches_left
            seg = self._leg(here, node)
            if seg is None:
                if searched > self.searches_left and not self.expired():
                    self.pool.banned[node] = True
                    log.debug("round %d: viewpoint %d unreachable; banned", self.rounds, node)
                continue
            pieces.append(seg[1:])
            seen = seen | self.pool.seen[node]
            if len(seg) > DIRECT_WAYPOINTS:
                seen |= self.vis.seen(seg[1:-1]).any(axis=0)
            here = node
            visited.append(node)
            self._offer(np.vstack(pieces), seen)
        return np.vstack(pieces), visited, seen

    def _leg(self, i: int, j: int) -> np.ndarray | None:
        """The leg between pool candidates ``i`` and ``j``: cached, or the leg planner's cheap
        attempts, or (while this round's ``searches_per_round`` last) its full search; ``None``
        when none joined them."""
        seg = self.cache.get(i, j)
        if seg is not None:
            return seg
        configs = self.pool.configs
        if not self.cache.tried(i, j):
            seg = self.legs.connect(configs[i], configs[j], CHEAP_ONLY)
            self.cache.mark_tried(i, j)
        if seg is None and self.searches_left > 0 and not self.expired():
            self.searches_left -= 1
            self.connections += 1
            seg = self.legs.connect(configs[i], configs[j], self.deadline.within(self.options.connect_time_s))
        if seg is not None:
            self.cache.put(i, j, seg, self.problem.path_cost(seg))
        return seg

    def _smooth(self, path: np.ndarray, final: bool) -> np.ndarray:
        """Shortcut ``path`` (at most ``smooth_rounds`` rounds, ``roadmap_smooth_rounds`` with the
        roadmap once the coverage is ``final``, within the deadline); the result is kept when it
        lowers the cost in the problem's metric."""
        o = self.options
        return self._shortcut(path, o.roadmap_smooth_rounds if final and self.leg_mode is LegMode.ROADMAP
                              else o.smooth_rounds)

    def _shortcut(self, path: np.ndarray, rounds: int) -> np.ndarray:
        """``path`` shortcut for at most ``rounds`` rounds (``smooth_time_s`` and the deadline cap
        it; a time cap that binds is noted), or ``path`` itself when that is no shorter."""
        if len(path) <= DIRECT_WAYPOINTS or self.expired():
            return path
        o = self.options
        new, stats = shortcut_path(self.problem, path, ShortcutOptions(max_rounds=rounds, max_time_s=o.smooth_time_s,
                                                                       pull_share=o.smooth_pull_share),
                                   self.rng, deadline=self.deadline)
        self.time_hit = self.time_hit or stats.budget_hit
        return new if self.problem.path_cost(new) < self.problem.path_cost(path) else path

    def _adopt(self, path: np.ndarray, views: np.ndarray) -> list[int]:
        """The route through the best path's own waypoints (pool indices, the start first; ``views``
        ``(N, P)`` is what each sees), which join the pool, when the leg planner keeps the path's
        motions as known legs (``add_path``: a roadmap), so the next routing starts from this path
        at its true cost; otherwise the route the path was made from."""
        if not self.legs.add_path(path):
            return self.route
        ids = self.pool.indices(path, views)
        route = [0]
        for i in ids[1:]:
            if i > 0 and i not in route:
                route.append(int(i))
        return route

    def _offer(self, path: np.ndarray, seen: np.ndarray, raw_cost: float | None = None) -> bool:
        """Make ``path`` (seeing ``seen``) the best path if it beats it; returns whether it did."""
        if not self.log.record(float(seen.mean()), self.problem.path_cost(path)):
            return False
        best = self.best
        best.path, best.seen, best.raw_cost = path, seen.copy(), raw_cost
        if best.first_solution_s is None and int(seen.sum()) >= self.needed_total:
            best.first_solution_s = time.perf_counter() - self.t0
        return True

    # ------------------------------------------------------------------ result
    def finish(self) -> PlanResult:
        """The result: the best path (the start alone when nothing better was found)."""
        path = self.best.path
        n_seen = int(self.best.seen.sum())
        if n_seen >= self.needed_total:
            status, reason = Status.SOLVED, f"saw {n_seen}/{self.n_pts} points"
        else:
            status, reason = Status.TIMEOUT, self._shortfall(n_seen)
            if self.time_hit:
                reason = f"{time_reason(self.deadline, self.options.max_time_s)}; {reason}"
        unseeable = sorted(i for i, why in self.unseeable_reasons.items() if why is not None)
        legs = self.legs
        extra = {"first_solution_s": self.best.first_solution_s, "raw_cost": self.best.raw_cost,
                 "candidates": len(self.pool), "connections": self.connections,
                 "rrt_connections": legs.searched, "viewpoint_solves": self.ik_solves,
                 "route": self.options.route.value, "route_viewpoints": len(self.route) - 1,
                 "legs": None if self.leg_mode is None else self.leg_mode.value,
                 "unseeable_points": unseeable, "target_coverage": self.target_frac, "swaps": dict(self.swaps),
                 "diversified_rounds": self.diversified,
                 "progress": self.log.to_list()}
        if self.time_hit or legs.time_capped:
            extra["budget_hit"] = "time"
        return build_result(
            self.problem, PLANNER_NAME, _jsonable(self.options), status=status, reason=reason,
            started=self.t0, path=path, iterations=self.rounds, tree_size=len(self.pool), inspection=True,
            extra=extra)

    def _shortfall(self, n_seen: int) -> str:
        """Why the target coverage was not reached."""
        seeable = self.pool.seen_by_any()
        never = [i for i in range(self.n_pts) if not seeable[i]]
        if never:
            return f"saw {n_seen}/{self.n_pts} points; no viewpoint found for {never}"
        return f"saw {n_seen}/{self.n_pts} points before the budget ran out"
