"""A reusable lazy roadmap of one (arm, world, metric): many queries, saved and loaded as ``.npz``.

A :class:`Roadmap` holds valid nodes (uniform, Gaussian and bridge-test samples, see
:mod:`planner.motion.roadmap_sampling`) and the edges of their exact ``k`` nearest neighbours
under the planning metric (:mod:`planner.motion.neighbours`), each with a status: unknown, valid
or invalid. Edges are certified only when a shortest path uses them
(:mod:`planner.motion.lazy_graph`), and what a query learns stays in the roadmap, so later
queries get cheaper. Queries attach their configurations as temporary nodes, connected to their
``k`` nearest roadmap nodes and directly to each other.

Leg interface (what a tour planner needs to join its viewpoints):

* :meth:`Roadmap.connect` ``(a, b, deadline) -> path | None``: a certified path from ``a`` to
  ``b`` (both ends exactly), or ``None``.
* :meth:`Roadmap.costs` ``(configs) -> (k, k)``: the cost of the shortest certified roadmap path
  between every pair of configurations in the planning metric (``inf`` where there is none).

Persistence: :meth:`Roadmap.save` writes an ``.npz`` atomically; :func:`load_roadmap` reads it
back for a problem and refuses, with an :class:`~planner.files.errors.InputError`, a file that is
not a roadmap or that was built for another arm, world, metric or motion checker (each is hashed).
"""

from __future__ import annotations

import hashlib
import heapq
import json
import logging
import math
import zipfile
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from planner.core.arm import Arm, wrap_angle
from planner.core.budget import Deadline
from planner.core.checks import require_counts
from planner.core.metrics import Metric, along, joint_delta
from planner.core.motion_check import MotionChecker, MotionOptions
from planner.core.problem import Problem
from planner.files.atomic import atomic_output
from planner.files.errors import InputError
from planner.motion.lazy_graph import (
    CERTIFIED,
    INVALID,
    SCREENED,
    STATUSES,
    UNKNOWN,
    VALID,
    VALID_BACKWARD,
    VALID_FORWARD,
    AttachedSearch,
    Attachment,
    EdgeTests,
    Layout,
    LazyGraph,
    LazyStats,
    MotionTests,
    lazy_all_pairs,
    walk,
)
from planner.motion.neighbours import MetricKeys, NeighbourIndex
from planner.motion.roadmap_sampling import NodeSampler
from planner.motion.run import check_step
from planner.motion.space import JointSpace

log = logging.getLogger(__name__)

#: Version of the ``.npz`` layout written by :meth:`Roadmap.save`.
FORMAT_VERSION = 1
#: Smallest edge weight (metric units): ``csgraph`` needs positive weights.
MIN_WEIGHT = 1e-12
#: Bits of the lower node index in an edge key (``i << KEY_SHIFT | j``).
KEY_SHIFT = 32
#: A certification batch with fewer states than this (at the checker's resolution) starts deeper
#: in the checker's bisection, up to ``RoadmapOptions.certify_refine`` times finer (see
#: :meth:`Roadmap._certify_motions`).
SMALL_CERTIFY_STATES = 128
#: A query of at most this many configurations (the start and one goal: a leg) screens its
#: temporary edges whole when it attaches them, in one call; larger ones check their midpoints.
FULL_SCREEN_CONFIGS = 2
#: :meth:`Roadmap.certified_tree` runs Dijkstra in plain Python up to this many certified edges.
SMALL_TREE_EDGES = 64
#: No limit on the screen states of a motion (see :meth:`Roadmap._screen_limited`).
UNLIMITED = np.iinfo(np.int64).max
#: Parts of a roadmap's signature, each hashed separately so a refusal names what changed.
SIGNATURE_PARTS = ("arm", "world", "metric", "motion")
#: Arrays every roadmap file holds, with their dtype kinds.
_ARRAYS = {"nodes": "f", "pairs": "i", "weight": "f", "status": "i"}


@dataclass(frozen=True)
class RoadmapOptions:
    """How a roadmap grows and searches.

    Attributes
    ----------
    samples
        Valid uniform nodes added per growth batch.
    gaussian
        Valid Gaussian nodes (near obstacles) added per batch.
    bridge
        Valid bridge-test nodes (in narrow passages) added per batch.
    focus
        Valid nodes drawn around the focus states of a batch (a query's start and goal states;
        see :meth:`Roadmap.grow`).
    gaussian_std
        Standard deviation of the Gaussian sampler's offsets (radians per joint).
    bridge_std
        Standard deviation of the bridge test's offsets (radians per joint).
    focus_std
        Standard deviation of the focus samples' offsets (radians per joint).
    neighbours
        Nearest neighbours (planning metric) each node is connected to.
    max_draws
        Raw draws allowed per wanted node of a sampler before it gives up (a count).
    max_searches
        Dijkstra searches (each followed by one batched edge check) per query.
    screen_resolution
        Before an edge is certified, its motion's states every this many workspace units of its
        displacement bound are screened with the cheap state check (one call per search round);
        ``None``: the motion checker's resolution (the screen then tests exactly the states the
        certified check starts from).
    screen_around
        The screen of a candidate path also takes every unknown edge at its nodes (one call
        either way; spares later searches the invalid edges next to the path).
    eager_points
        States of every new edge (evenly spaced inside it) checked when the edge is made, all in
        one validity call per growth batch; an edge failing there is invalid before any search
        (``0``: none, fully lazy). On the cluttered maps the midpoint alone rejects about two
        thirds of the non-folding edges that are invalid, for one state each, instead of
        finding them one search at a time.
    certify_refine
        A query certifies a small batch of motions starting up to this many times finer in the
        motion checker's own bisection (``>= 1``; ``< 2``: never; the same verdict, fewer rounds;
        see :meth:`Roadmap._certify_motions`).
    coarse_points
        With ``screen_around``, the unknown edges next to a candidate path (not on it) get at
        most this many of their screen states (``0``: all of them, and they count as screened).
    metric
        The planning metric (neighbours and edge weights).
    """

    samples: int = 1000
    gaussian: int = 500
    bridge: int = 100
    focus: int = 50
    gaussian_std: float = 0.15
    bridge_std: float = 0.5
    focus_std: float = 0.3
    neighbours: int = 10
    max_draws: int = 200
    max_searches: int = 500
    screen_resolution: float | None = None
    screen_around: bool = True
    eager_points: int = 1
    certify_refine: float = 4.0
    coarse_points: int = 4
    metric: Metric = Metric.JOINTS

    def __post_init__(self) -> None:
        object.__setattr__(self, "metric", Metric(self.metric))
        require_counts(self, ("samples", "gaussian", "bridge", "focus", "eager_points"), 0)
        if self.samples + self.gaussian + self.bridge < 1:
            raise ValueError("a roadmap batch needs at least one node (samples + gaussian + bridge >= 1)")
        if not (self.certify_refine >= 1.0 and math.isfinite(self.certify_refine)):
            raise ValueError(f"certify_refine must be a finite factor >= 1, got {self.certify_refine}")
        require_counts(self, ("neighbours", "max_draws", "max_searches"), 1)
        if self.screen_resolution is not None and not self.screen_resolution > 0.0:
            raise ValueError(f"screen_resolution must be positive workspace units, got {self.screen_resolution}")
        check_step(self.gaussian_std)
        check_step(self.bridge_std)
        check_step(self.focus_std)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {**asdict(self), "metric": self.metric.value}


def signature(problem: Problem, metric: Metric) -> dict[str, str]:
    """SHA-256 of what a roadmap's nodes and edge statuses depend on, part by part.

    ``arm``: link lengths, base, base heading, joint limits; ``world``: bounds and obstacles;
    ``metric``: the planning metric; ``motion``: the motion checker's resolution and bisections.
    Camera, start, goal and inspection points do not matter.
    """
    arm, world, mo = problem.arm, problem.world, problem.motion_options
    parts = {
        "arm": {"links": list(arm.links), "base": list(arm.base), "base_angle": arm.base_angle,
                "joint_limits": None if arm.joint_limits is None else
                [None if lim is None else list(lim) for lim in arm.joint_limits]},
        "world": {"bounds": list(world.bounds), "obstacles": [np.asarray(r).tolist() for r in world.obstacles]},
        "metric": Metric(metric).value,
        "motion": {"resolution": mo.resolution, "max_subdivisions": mo.max_subdivisions},
    }
    return {k: hashlib.sha256(json.dumps(v, sort_keys=True).encode()).hexdigest() for k, v in parts.items()}


@dataclass
class QueryOutcome:
    """What one :meth:`Roadmap.query` did."""

    #: Certified path ``(N, n)`` (start first), or ``None``.
    path: np.ndarray | None
    #: Index of the goal configuration reached (``-1``: a roadmap node passing the goal test).
    goal: int = -1
    #: The path's nodes in the query graph (roadmap nodes ``< len(roadmap)``, then the start,
    #: then the goal configurations).
    nodes: np.ndarray | None = None
    stats: LazyStats = field(default_factory=LazyStats)


class Roadmap:
    """A lazy PRM roadmap of one problem's arm, world and metric.

    Parameters
    ----------
    problem
        Gives the arm, the world and the checkers (start, goal and points are not used).
    options
        Growth and search options.
    rng
        Source of all randomness of the growth batches.
    """

    def __init__(self, problem: Problem, options: RoadmapOptions, rng: np.random.Generator) -> None:
        self.problem, self.options, self.rng = problem, options, rng
        self.space = JointSpace(problem.arm)
        self.metric_keys = MetricKeys(problem.arm, options.metric)
        n = problem.arm.n_joints
        self.nodes = np.zeros((0, n))
        self.pairs = np.zeros((0, 2), dtype=np.int64)
        self.weight = np.zeros(0)
        self.status = np.zeros(0, dtype=np.int8)
        self.index = NeighbourIndex(self.metric_keys, self.nodes)
        #: Growth batches so far.
        self.batches = 0
        #: Work of all queries so far.
        self.stats = LazyStats()
        self._cached_layout: tuple[np.ndarray, Layout] | None = None
        self._cached_base: LazyGraph | None = None

    @classmethod
    def build(cls, problem: Problem, options: RoadmapOptions | None = None,
              rng: np.random.Generator | None = None, deadline: Deadline | None = None) -> Roadmap:
        """A roadmap with one growth batch."""
        roadmap = cls(problem, options or RoadmapOptions(), rng if rng is not None else np.random.default_rng())
        roadmap.grow(deadline)
        return roadmap

    def __len__(self) -> int:
        return len(self.nodes)

    @property
    def metric(self) -> Metric:
        """The planning metric."""
        return self.options.metric

    # ------------------------------------------------------------------ growth
    def grow(self, deadline: Deadline | None = None, focus: np.ndarray | None = None, scale: float = 1.0) -> int:
        """Add one batch of nodes and connect them to their nearest neighbours; returns the count added.

        ``focus`` (states ``(F, n)``, e.g. a query's start and goal states) adds ``options.focus``
        nodes drawn around them (``options.focus_std``). ``scale`` multiplies every count of the batch.
        """
        o = self.options
        sampler = NodeSampler(self.space, self.problem.validity, self.rng, deadline)
        count = {name: round(getattr(o, name) * scale) for name in ("samples", "focus", "gaussian", "bridge")}
        wanted = [sampler.uniform_wanted(count["samples"], count["samples"] * o.max_draws)]
        if count["focus"] and focus is not None and len(focus):
            wanted.append(sampler.around_wanted(focus, count["focus"], o.focus_std, count["focus"] * o.max_draws))
        if count["gaussian"]:
            wanted.append(sampler.gaussian_wanted(count["gaussian"], o.gaussian_std, count["gaussian"] * o.max_draws))
        if count["bridge"]:
            wanted.append(sampler.bridge_wanted(count["bridge"], o.bridge_std, count["bridge"] * o.max_draws))
        added = np.vstack(sampler.collect(*wanted))  # one validity call per round for all samplers
        first = len(self.nodes)
        self.nodes = np.vstack((self.nodes, added))
        self.batches += 1
        self._connect_nodes(first)
        log.debug("roadmap batch %d: +%d nodes (%d raw draws), %d nodes, %d edges",
                  self.batches, len(added), sampler.draws, len(self.nodes), len(self.pairs))
        return len(added)

    def _connect_nodes(self, first: int) -> None:
        """Rebuild the index; connect every node from ``first`` on to its nearest neighbours among
        all nodes (as a PRM does when it adds a node), keeping every known edge and status."""
        self.index = NeighbourIndex(self.metric_keys, self.nodes)
        rows = np.arange(first, len(self.nodes))
        idx, d = self.index.nearest(self.nodes[rows], self.options.neighbours, self_rows=rows)
        i = np.repeat(rows.astype(np.int64), idx.shape[1])
        j, w = idx.ravel(), d.ravel()
        keep = np.isfinite(w)
        i, j, w = i[keep], j[keep], w[keep]
        lo, hi = np.minimum(i, j), np.maximum(i, j)
        keys = np.concatenate((_edge_keys(self.pairs), (lo << KEY_SHIFT) | hi))
        weight = np.concatenate((self.weight, np.maximum(w, MIN_WEIGHT)))
        status = np.concatenate((self.status, np.full(len(w), UNKNOWN, dtype=np.int8)))
        keys, first = np.unique(keys, return_index=True)  # known edges come first and win
        self.pairs = np.stack((keys >> KEY_SHIFT, keys & ((1 << KEY_SHIFT) - 1)), axis=1)
        self.weight, self.status = weight[first], status[first]
        fresh = np.flatnonzero(first >= len(self.status) - len(w))
        a, b = self.nodes[self.pairs[fresh, 0]], self.nodes[self.pairs[fresh, 1]]
        self.status[fresh[self._eager_invalid(a, b)]] = INVALID

    def _eager_invalid(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Which new edges ``a -> b`` ``(E, n)`` are invalid by the checks made when an edge is
        made (:func:`eager_invalid` with ``options.eager_points``)."""
        return eager_invalid(self.problem, self.space, a, b, self.options.eager_points)

    def certify(self, deadline: Deadline | None = None, chunk: int = 4096) -> int:
        """Certify every uncertified edge both ways (offline, for a multi-query roadmap): screen
        then certified motion check, ``chunk`` edges per call; stops early at ``deadline``.
        Returns the number of edges certified valid."""
        deadline = deadline or Deadline()
        graph = LazyGraph(len(self.nodes), self.pairs, self.weight, self.status)
        tests = self._tests(graph, self.nodes)
        stats = LazyStats()
        for forward in (True, False):
            todo = np.flatnonzero(~np.isin(self.status, (INVALID, VALID, VALID_FORWARD if forward else VALID_BACKWARD)))
            for lo in range(0, len(todo), chunk):
                if deadline.expired():
                    break
                edges = todo[lo: lo + chunk]
                fwd = np.full(len(edges), forward)
                _ok = tests.screen(edges, fwd)
                graph.invalidate(edges[~_ok])
                edges, fwd = edges[_ok], fwd[_ok]
                ok = tests.certify(edges, fwd)
                stats.edges_checked += len(edges)
                stats.edges_invalid += int((~ok).sum()) + int((~_ok).sum())
                st = self.status[edges[ok]]
                other = VALID_BACKWARD if forward else VALID_FORWARD
                self.status[edges[ok]] = np.where(st == other, VALID, VALID_FORWARD if forward else VALID_BACKWARD)
                graph.invalidate(edges[~ok])
        self._count(stats)
        return int((self.status == VALID).sum())

    # ------------------------------------------------------------------ queries
    def layout(self) -> Layout:
        """The CSR layout of the roadmap's own edges (cached until the edges change)."""
        if self._cached_layout is None or self._cached_layout[0] is not self.pairs:
            self._cached_layout = (self.pairs, Layout.of(len(self.nodes), self.pairs))
        return self._cached_layout[1]

    def _graph(self, configs: np.ndarray, direct: np.ndarray) -> tuple[LazyGraph, np.ndarray]:
        """The roadmap plus ``configs`` as temporary nodes ``N..N+m-1``, linked to their nearest
        roadmap nodes and along the temporary pairs ``direct`` ``(P, 2)`` (local indices)."""
        n, m = len(self.nodes), len(configs)
        idx, d = self.index.nearest(configs, self.options.neighbours)
        t = np.repeat(np.arange(n, n + m, dtype=np.int64), idx.shape[1])
        tmp_pairs, tmp_w = [np.stack((idx.ravel(), t), axis=1)], [d.ravel()]
        if len(direct):
            tmp_pairs.append(np.asarray(direct, dtype=np.int64) + n)
            mk, qa, qb = self.metric_keys, configs[direct[:, 0]], configs[direct[:, 1]]
            tmp_w.append(mk.true_distance(qa, mk.keys(qa), qb, mk.keys(qb)))
        extra, extra_w = np.vstack(tmp_pairs), np.concatenate(tmp_w)
        keep = np.isfinite(extra_w)
        extra, extra_w = extra[keep], np.maximum(extra_w[keep], MIN_WEIGHT)
        layout = self.layout().extended(n + m, len(self.pairs), extra)
        states = np.vstack((self.nodes, configs))
        status = np.full(len(extra), UNKNOWN, dtype=np.int8)
        if self.options.eager_points:  # the cheap checks of new edges, one call
            status[self._eager_invalid(states[extra[:, 0]], states[extra[:, 1]])] = INVALID
        graph = LazyGraph(n + m, np.vstack((self.pairs, extra)), np.concatenate((self.weight, extra_w)),
                          np.concatenate((self.status, status)), layout)
        return graph, states

    def _tests(self, graph: LazyGraph, states: np.ndarray) -> EdgeTests:
        """The batched screen and certified check of ``graph``'s edges (``states``: all its nodes)."""

        def ends(edges: np.ndarray, forward: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            p = graph.pairs[edges]
            return states[np.where(forward, p[:, 0], p[:, 1])], states[np.where(forward, p[:, 1], p[:, 0])]

        def screen(edges: np.ndarray, forward: np.ndarray) -> np.ndarray:
            return self._screen_motions(*ends(edges, forward))

        def certify(edges: np.ndarray, forward: np.ndarray) -> np.ndarray:
            return self.problem.motion.motions_valid(*ends(edges, forward))

        return EdgeTests(screen=screen, certify=certify)

    def _certify_motions(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """The certified check of motions ``a -> b`` ``(M, n)`` each, in ONE call: ``(M,)``.

        A small batch (fewer than :data:`SMALL_CERTIFY_STATES` states at the checker's
        resolution, e.g. a query's two attachments on a certified roadmap) starts ``j`` levels
        down the checker's own bisection: every step the checker would take is handed to it as
        ``2**j`` equal pieces, checked with ``j`` fewer subdivisions (``2**j`` at most
        ``options.certify_refine``). The finest level is the checker's, and a step the checker
        certifies has certified halves (the clearance changes by at most the displacement), so
        the verdict is the checker's; the bisection takes ``j`` fewer rounds — each a validity
        call on a few states, which is what a small batch costs.
        """
        motion, mo = self.problem.motion, self.problem.motion_options
        if not len(a):
            return motion.motions_valid(a, b)
        steps = np.maximum(1, np.ceil(motion.displacement_bound(a, b) / mo.resolution)).astype(np.int64)
        room = min(self.options.certify_refine, SMALL_CERTIFY_STATES / float(steps.sum()))
        levels = min(math.floor(math.log2(room)) if room >= 2.0 else 0, mo.max_subdivisions)
        if levels == 0:
            return motion.motions_valid(a, b)
        pieces = steps << levels
        owner = np.repeat(np.arange(len(a)), pieces)
        first = np.concatenate(([0], np.cumsum(pieces)[:-1]))
        k = np.arange(len(owner)) - first[owner]
        lo = self.space.interpolate(a[owner], b[owner], k / pieces[owner])
        hi = self.space.interpolate(a[owner], b[owner], (k + 1) / pieces[owner])
        lo[first], hi[first + pieces - 1] = a, b  # the motions' own ends, exactly
        checker = MotionChecker(self.problem.validity, MotionOptions(resolution=mo.resolution,
                                                                     max_subdivisions=mo.max_subdivisions - levels))
        return np.logical_and.reduceat(checker.motions_valid(lo, hi), first)

    def _screen_motions(self, a: np.ndarray, b: np.ndarray, coarse: np.ndarray | None = None) -> np.ndarray:
        """The screen of motions ``a -> b`` ``(M, n)`` each: folding, then the states every
        ``screen_resolution`` of the displacement bound (midpoints first unless every edge's
        midpoint was checked when it was made), one validity call per stage: ``(M,)``. Motions
        of the mask ``coarse`` get at most ``options.coarse_points`` evenly spaced states."""
        if coarse is None:
            return self._screen_limited(a, b, None)
        return self._screen_limited(a, b, np.where(coarse, self.options.coarse_points, UNLIMITED))

    def _screen_limited(self, a: np.ndarray, b: np.ndarray, limit: np.ndarray | None) -> np.ndarray:
        """:meth:`_screen_motions` with at most ``limit[k]`` evenly spaced states of motion ``k``
        (``(M,)``; ``None``: no limit). The joint motions are computed once for every stage
        (:func:`~planner.core.metrics.along` and the motion checker's bound take them)."""
        validity, arm = self.problem.validity, self.problem.arm
        resolution = self.options.screen_resolution or self.problem.motion_options.resolution
        delta = joint_delta(arm, a, b)
        ok = ~folds(arm, a, b, delta)
        mid = np.flatnonzero(ok)
        if len(mid) and not self.options.eager_points:
            ok[mid] = validity.is_valid(along(arm, a[mid], delta[mid], 0.5))
        live = np.flatnonzero(ok)
        bound = self.problem.motion.displacement_bound(a[live], b[live], delta[live])
        m = np.maximum(np.ceil(bound / resolution).astype(np.int64) - 1, 0)
        if limit is not None:
            m = np.minimum(m, limit[live])
        owner = np.repeat(live, m)
        if len(owner):
            first = np.concatenate(([0], np.cumsum(m)[:-1]))
            local = np.arange(len(owner)) - np.repeat(first, m)
            t = (local + 1) / (np.repeat(m, m) + 1)
            states = along(arm, a[owner], delta[owner], t)
            np.logical_and.at(ok, owner, validity.is_valid(states))
        return ok

    def learn(self, graph: LazyGraph) -> None:
        """Keep what a search graph learned about the roadmap's own edges (its first edges are
        the roadmap's, in order, e.g. extended with a query's temporary edges)."""
        self.status = graph.status[: len(self.status)].copy()

    def query(self, start: np.ndarray, goals: np.ndarray, deadline: Deadline | None = None,
              goal_test: Callable[[np.ndarray], np.ndarray] | None = None) -> QueryOutcome:
        """The shortest certified roadmap path from ``start`` to any of ``goals``.

        Parameters
        ----------
        start
            Start configuration ``(n,)`` (radians), valid.
        goals
            Goal configurations ``(G, n)`` (radians), valid.
        deadline
            Stops the lazy search when it expires (the outcome then has no path).
        goal_test
            Optional ``test(configs) -> mask``: roadmap nodes passing it are goals too.

        Returns
        -------
        QueryOutcome
            The path (``start`` first, a goal last; every motion certified in path order) or
            ``None``, and the work done.
        """
        deadline = deadline or Deadline()
        goals = np.atleast_2d(np.asarray(goals, dtype=float))
        n = len(self.nodes)
        states = np.vstack((self.nodes, np.asarray(start, dtype=float)[None], goals))
        targets = np.flatnonzero(goal_test(self.nodes)) if goal_test is not None and n else np.zeros(0, np.int64)
        stats = LazyStats()
        tests = MotionTests(screen=self._screen_motions, certify=self._certify_motions,
                            coarse=self.options.coarse_points > 0)
        search = AttachedSearch(self._base(), states, self._attachment(states[n:]), len(goals), targets, tests, stats)
        nodes = search.run(self.options.max_searches, deadline, self.options.screen_around)
        self._count(stats)
        if nodes is None:
            return QueryOutcome(None, stats=stats)
        return QueryOutcome(states[nodes].copy(), goal=int(nodes[-1]) - n - 1 if nodes[-1] > n else -1,
                            nodes=nodes, stats=stats)

    def _base(self) -> LazyGraph:
        """The roadmap's own edges as a graph sharing :attr:`status` (cached while the edge and
        status arrays are the same objects; re-synchronised with the statuses on every call)."""
        cached = self._cached_base
        if cached is None or cached.pairs is not self.pairs or cached.status is not self.status:
            cached = self._cached_base = LazyGraph(len(self.nodes), self.pairs, self.weight, self.status,
                                                   self.layout())
        else:
            cached.resync()
        return cached

    def _attachment(self, configs: np.ndarray) -> Attachment:
        """The temporary edges of a query's ``configs`` (the start, then the goals): each to its
        ``k`` nearest roadmap nodes, and the start to every goal; one screen call: a leg's (one
        goal) whole screen, else the eager states, and ``coarse_points`` states of the direct
        motions (so that the first search does not spend itself on a blocked direct motion)."""
        n, m = len(self.nodes), len(configs)
        idx, d = self.index.nearest(configs, self.options.neighbours)
        k = idx.shape[1]
        goals = np.arange(n + 1, n + m)
        mk, qa, qb = self.metric_keys, configs[:1], configs[1:]
        tail = np.concatenate((np.full(k, n), idx[1:].ravel(), np.full(m - 1, n))).astype(np.int64)
        head = np.concatenate((idx[0], np.repeat(goals, k), goals)).astype(np.int64)
        weight = np.concatenate((d.ravel(), mk.true_distance(qa, mk.keys(qa), qb, mk.keys(qb)).ravel()))
        keep = np.isfinite(weight)
        tail, head, weight = tail[keep], head[keep], np.maximum(weight[keep], MIN_WEIGHT)
        states = np.vstack((self.nodes, configs))
        # a leg's few edges get the whole screen now; with many goals, the direct motions (long,
        # and in clutter nearly always blocked) the coarse screen, the others the eager states
        full = m <= FULL_SCREEN_CONFIGS
        o = self.options
        limit = np.where(full, UNLIMITED, np.where(head > n, max(o.coarse_points, o.eager_points), o.eager_points))
        ok = self._screen_limited(states[tail], states[head], limit)
        status = np.where(ok, SCREENED if full else UNKNOWN, INVALID).astype(np.int8)
        return Attachment(tail=tail, head=head, weight=weight, status=status)

    def _count(self, stats: LazyStats) -> None:
        self.stats.searches += stats.searches
        self.stats.edges_checked += stats.edges_checked
        self.stats.edges_screened += stats.edges_screened
        self.stats.edges_invalid += stats.edges_invalid

    def connect(self, a: np.ndarray, b: np.ndarray, deadline: Deadline | None = None) -> np.ndarray | None:
        """Leg interface: a certified path ``(N, n)`` from ``a`` to ``b`` through the roadmap, or ``None``.

        The path starts at ``a`` and ends at ``b`` exactly (the direct motion when it is valid and
        shortest). Does not grow the roadmap; ``None`` when the roadmap does not connect them
        (within ``options.max_searches`` searches or before ``deadline``).
        """
        return self.query(a, np.asarray(b, dtype=float)[None], deadline).path

    def costs(self, configs: np.ndarray, deadline: Deadline | None = None) -> np.ndarray:
        """Leg interface: true path costs ``(k, k)`` between configurations ``(k, n)``.

        Entry ``(i, j)`` is the length, in the planning metric, of the shortest roadmap path from
        ``configs[i]`` to ``configs[j]`` whose every edge is certified (the direct motion is one
        candidate); ``inf`` where none is found; ``0`` on the diagonal. Symmetric. Lazily
        validated in one batched motion check per round for all pairs; if the search is cut
        short (``options.max_searches`` rounds or ``deadline``), pairs whose path is not fully
        certified are ``inf``.
        """
        configs = np.atleast_2d(np.asarray(configs, dtype=float))
        k = len(configs)
        iu, ju = np.triu_indices(k, 1)
        graph, _ = self._graph(configs, np.stack((iu, ju), axis=1))
        n = len(self.nodes)
        stats = LazyStats()
        nodes = np.arange(n, n + k)
        cost, pred, certified = lazy_all_pairs(graph, nodes, self._tests(graph, np.vstack((self.nodes, configs))),
                                               self.options.max_searches, deadline or Deadline(), stats)
        if not certified:
            cost = _certified_costs(graph, nodes, cost, pred)
        self.learn(graph)
        self._count(stats)
        np.fill_diagonal(cost, 0.0)
        return cost

    # ------------------------------------------------------------------ persistence
    def save(self, path: str | Path) -> None:
        """Write the roadmap (nodes, edges, statuses, options, signature, generator state) as ``.npz``, atomically."""
        meta = {"version": FORMAT_VERSION, "signature": signature(self.problem, self.metric),
                "options": self.options.to_dict(), "batches": self.batches,
                "rng_state": self.rng.bit_generator.state}
        with atomic_output(path) as tmp, open(tmp, "wb") as fh:
            np.savez_compressed(fh, nodes=self.nodes, pairs=self.pairs, weight=self.weight, status=self.status,
                                meta=np.array(json.dumps(meta)))

    def certified_tree(self, root: int) -> tuple[np.ndarray, np.ndarray]:
        """The shortest-path tree from roadmap node ``root`` over the certified edges.

        Returns
        -------
        (numpy.ndarray, numpy.ndarray)
            The reached node indices ``(V,)`` (``root`` first, by distance) and each one's parent
            as a position in that array (``-1`` for the root).
        """
        keep = np.flatnonzero(np.isin(self.status, CERTIFIED))
        if len(keep) > SMALL_TREE_EDGES:
            return self._certified_tree_scipy(root, keep)
        # few certified edges (a query's path or two): Dijkstra in plain Python
        adjacent: dict[int, list[tuple[int, float]]] = {}
        for (u, v), w in zip(self.pairs[keep].tolist(), self.weight[keep].tolist()):
            adjacent.setdefault(u, []).append((v, w))
            adjacent.setdefault(v, []).append((u, w))
        dist, pred, heap = {root: 0.0}, {root: -1}, [(0.0, root)]
        while heap:
            d, u = heapq.heappop(heap)
            if d > dist[u]:
                continue
            for v, w in adjacent.get(u, ()):
                if d + w < dist.get(v, math.inf):
                    dist[v], pred[v] = d + w, u
                    heapq.heappush(heap, (d + w, v))
        order = sorted(dist, key=lambda u: (dist[u], u))  # by distance, ties by index
        position = {u: k for k, u in enumerate(order)}
        return (np.array(order, dtype=np.int64),
                np.array([position[pred[u]] if pred[u] >= 0 else -1 for u in order], dtype=np.int64))

    def _certified_tree_scipy(self, root: int, keep: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`certified_tree` over the certified edges ``keep`` with ``csgraph``."""
        n, (i, j) = len(self.nodes), self.pairs[keep].T
        matrix = sp.csr_matrix((np.concatenate((self.weight[keep], self.weight[keep])),
                                (np.concatenate((i, j)), np.concatenate((j, i)))), shape=(n, n))
        matrix.sort_indices()  # columns in order, as in the search graphs
        dist, pred = dijkstra(matrix, directed=True, indices=root, return_predecessors=True)
        reached = np.flatnonzero(np.isfinite(dist))
        order = reached[np.argsort(dist[reached], kind="stable")]
        position = np.full(n, -1, dtype=np.int64)
        position[order] = np.arange(len(order))
        parents = np.where(pred[order] >= 0, position[np.maximum(pred[order], 0)], -1)
        return order, parents

    @property
    def certified_edges(self) -> int:
        """Edges certified (in at least one direction)."""
        return int(np.isin(self.status, CERTIFIED).sum())


def _certified_costs(graph: LazyGraph, nodes: np.ndarray, cost: np.ndarray, pred: np.ndarray) -> np.ndarray:
    """``cost`` with ``inf`` wherever the Dijkstra path between two nodes has an uncertified edge."""
    out = np.full_like(cost, np.inf)
    for i in range(len(nodes)):
        for j in range(len(nodes)):
            if i != j and np.isfinite(cost[i, j]):
                edges, _ = graph.edges_of(walk(pred[i], int(nodes[j])))
                if np.isin(graph.status[edges], CERTIFIED).all():
                    out[i, j] = out[j, i] = cost[i, j]
    return out


def folds(arm: Arm, a: np.ndarray, b: np.ndarray, delta: np.ndarray | None = None) -> np.ndarray:
    """Whether the motions ``a -> b`` turn a relative joint (1..n-1) through +-pi: ``(M,)``.

    Two adjacent links then fold onto each other, so the motion checker rejects the motion
    (the same test as :class:`planner.core.motion_check.MotionChecker`); exact and cheap.
    ``delta``: the joint motions ``joint_delta(arm, a, b)`` when already known.
    """
    if a.shape[1] < 2:
        return np.zeros(len(a), dtype=bool)
    start = wrap_angle(a[:, 1:])
    end = start + (joint_delta(arm, a, b) if delta is None else delta)[:, 1:]
    return ((end >= math.pi) | (end <= -math.pi) | (start == -math.pi)).any(axis=1)


def eager_invalid(problem: Problem, space: JointSpace, a: np.ndarray, b: np.ndarray, points: int) -> np.ndarray:
    """Which motions ``a -> b`` ``(E, n)`` are invalid for sure by the cheap checks made when an
    edge is made: folding (:func:`folds`), or an invalid state among ``points`` evenly spaced
    interior states (one validity call): ``(E,)``."""
    delta = joint_delta(problem.arm, a, b)
    bad = folds(problem.arm, a, b, delta)
    live = np.flatnonzero(~bad)
    if points and len(live):
        t = np.arange(1, points + 1) / (points + 1)
        states = along(problem.arm, a[live, None, :], delta[live, None, :], t[None, :])
        ok = problem.validity.is_valid(states.reshape(-1, a.shape[1])).reshape(len(live), points).all(axis=1)
        bad[live[~ok]] = True
    return bad


def _edge_keys(pairs: np.ndarray) -> np.ndarray:
    return (pairs[:, 0].astype(np.int64) << KEY_SHIFT) | pairs[:, 1].astype(np.int64)


def load_roadmap(path: str | Path, problem: Problem, metric: Metric | str | None = None) -> Roadmap:
    """Read a roadmap written by :meth:`Roadmap.save` for ``problem``.

    Parameters
    ----------
    path
        The ``.npz`` file.
    problem
        The problem to plan on: its arm, world and motion checker must be the roadmap's.
    metric
        The planning metric wanted (default: the problem's cost metric); the roadmap must have it.

    Raises
    ------
    InputError
        The file is missing, not a roadmap, malformed, of another format version, or was built
        for another arm, world, metric or motion checker (the message names which).
    """
    if not Path(path).is_file():
        raise InputError(path, "", "cannot read file (no such file)")
    if not zipfile.is_zipfile(path):
        raise InputError(path, "", "not a roadmap file (expected an .npz written by `planner roadmap build`)")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: np.array(data[name]) for name in (*_ARRAYS, "meta") if name in data.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise InputError(path, "", f"not a readable roadmap file ({exc})") from None
    meta = _read_meta(path, arrays)
    opts = _read_options(path, meta)
    _check_signature(path, meta, signature(problem, problem.cost_metric if metric is None else Metric(metric)))
    _check_arrays(path, arrays, problem.arm.n_joints)
    rng = np.random.default_rng()
    try:
        rng.bit_generator.state = meta["rng_state"]
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(path, "meta.rng_state", f"bad generator state ({exc})") from None
    roadmap = Roadmap(problem, opts, rng)
    roadmap.nodes = arrays["nodes"].astype(float)
    roadmap.pairs = arrays["pairs"].astype(np.int64)
    roadmap.weight = arrays["weight"].astype(float)
    roadmap.status = arrays["status"].astype(np.int8)
    roadmap.batches = int(meta.get("batches", 0))
    roadmap.index = NeighbourIndex(roadmap.metric_keys, roadmap.nodes)
    return roadmap


def _read_meta(path: str | Path, arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    missing = [name for name in (*_ARRAYS, "meta") if name not in arrays]
    if missing:
        raise InputError(path, missing[0], "missing: not a roadmap file (write one with `planner roadmap build`)")
    try:
        meta = json.loads(str(arrays["meta"]))
    except ValueError as exc:
        raise InputError(path, "meta", f"not valid JSON ({exc})") from None
    if not isinstance(meta, dict) or meta.get("version") != FORMAT_VERSION:
        version = meta.get("version") if isinstance(meta, dict) else None
        raise InputError(path, "meta.version", f"roadmap format {version!r} is not {FORMAT_VERSION}")
    return meta


def _read_options(path: str | Path, meta: dict[str, Any]) -> RoadmapOptions:
    try:
        return RoadmapOptions(**meta["options"])
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(path, "meta.options", f"bad roadmap options ({exc})") from None


def _check_signature(path: str | Path, meta: dict[str, Any], expected: dict[str, str]) -> None:
    stored = meta.get("signature")
    if not isinstance(stored, dict):
        raise InputError(path, "meta.signature", "missing")
    for part in SIGNATURE_PARTS:
        if stored.get(part) != expected[part]:
            raise InputError(path, f"signature.{part}",
                             f"the roadmap was built for another {part} (hash {str(stored.get(part))[:12]} != "
                             f"{expected[part][:12]} of this problem): rebuild it with `planner roadmap build`")


def _check_arrays(path: str | Path, arrays: dict[str, np.ndarray], n_joints: int) -> None:
    for name, kind in _ARRAYS.items():
        if arrays[name].dtype.kind not in (kind, "u" if kind == "i" else kind):
            raise InputError(path, name, f"expected a {kind} array, got dtype {arrays[name].dtype}")
    nodes, pairs = arrays["nodes"], arrays["pairs"]
    if nodes.ndim != 2 or nodes.shape[1] != n_joints or not np.isfinite(nodes).all():
        raise InputError(path, "nodes", f"expected finite configurations (N, {n_joints}), got shape {nodes.shape}")
    e = len(pairs)
    if pairs.ndim != 2 or pairs.shape[1] != 2 or (e and (pairs.min() < 0 or pairs.max() >= len(nodes))):
        raise InputError(path, "pairs", f"expected node index pairs (E, 2) below {len(nodes)}")
    if arrays["weight"].shape != (e,) or arrays["status"].shape != (e,):
        raise InputError(path, "weight", f"expected {e} edge weights and statuses")
    if e and not (np.isfinite(arrays["weight"]).all() and (arrays["weight"] > 0).all()):
        raise InputError(path, "weight", "edge weights must be finite and positive")
    if e and not np.isin(arrays["status"], STATUSES).all():
        raise InputError(path, "status", f"edge statuses must be in {STATUSES}")
