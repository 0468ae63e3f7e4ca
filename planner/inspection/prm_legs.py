"""A leg planner on the motion roadmap: tour legs and leg costs from one lazy PRM of the world.

:class:`PrmLegs` implements :class:`planner.inspection.legs.LegPlanner` on one
:class:`planner.motion.roadmap.Roadmap` of the problem's (arm, world, cost metric), built on first
use (or passed in, e.g. loaded from a ``planner roadmap build`` file) and shared by every leg of
the run, so what one leg learns about the roadmap's edges every later leg reuses.

Every configuration the tour asks about is *attached* to its ``attach`` nearest roadmap nodes
(the problem's cost metric) by lazy edges: when attached they get only the cheap eager checks
(folding, ``eager_points`` states; one call per batch), the certified check waits until a search
uses them, and what a search learns about them is kept. The attached configurations are nodes
of the searched graph too (``hubs``): the tour's candidates densify the roadmap where the tour
goes (cluttered_inspection: tour cost -3.5 %, 10 seeds).

``costs(sources, targets)``
    The length of the shortest roadmap path ``source -> attach node -> ... -> attach node ->
    target`` over every edge not known to be invalid (true metric lengths, one multi-source
    Dijkstra for all source rows, from the sources' own nodes; without hubs from a virtual node
    per source joined to its attach nodes), or the
    straight line where that is shorter and the two are closer than the roadmap's resolution
    at either end (the distance to its farthest attach node: the direct edge a PRM would have
    made, unless known invalid); for a pair already joined (a valid direct motion, or a leg a
    search found), the cost of the leg returned; ``inf`` between components. Never below the
    straight-line distance. :attr:`Estimate.LINE` reports straight lines instead.
``quick(sources, targets)``
    The direct motions (one batched motion check), then for each leg that fails a lazy roadmap
    search of at most ``quick_searches`` Dijkstra rounds (each one batched screen and one
    batched certified motion check). A leg a search found is shortcut (``shortcut_rounds``).
``connect(a, b, deadline)``
    :meth:`quick`, then (while the deadline lasts) a lazy search of ``connect_searches`` rounds;
    when the roadmap does not join them, it grows (a batch of ``grow_scale`` times the roadmap's
    counts, focused on ``a`` and ``b``) and searches again, ``grow_batches`` times at most.

Every random choice (the roadmap's samples) comes from the one generator passed in, and the work
is bounded by counts (roadmap batches, searches), so the seed decides the legs; the deadline only
caps connect's searches and growth (:attr:`PrmLegs.time_capped` counts when it bound).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from enum import Enum

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from planner.core.budget import Deadline
from planner.core.checks import require_counts
from planner.core.config_ids import ConfigIds
from planner.core.metrics import distance
from planner.core.problem import Problem
from planner.motion.lazy_graph import (
    INVALID,
    UNKNOWN,
    VALID_FORWARD,
    EdgeTests,
    LazyGraph,
    LazyStats,
    lazy_shortest,
)
from planner.motion.roadmap import MIN_WEIGHT, Roadmap, RoadmapOptions, eager_invalid, folds
from planner.post.shortcut import ShortcutOptions, shortcut_path

log = logging.getLogger(__name__)

#: Interior states of an edge's motion the cheap screen tests (fractions of the motion), before
#: the certified check.
SCREEN_FRACTIONS = (0.25, 0.5, 0.75)
#: Source rows per block of a cost matrix (bounds the ``(rows, targets, attach)`` temporary).
COST_BLOCK = 64
#: Cached Dijkstra rows at most (one per source configuration; all dropped when the graph changes).
MAX_CACHED_ROWS = 4096
#: Options of a fresh roadmap for the tour: half the nodes per batch of
#: :class:`~planner.motion.roadmap.RoadmapOptions`' defaults (the tour's legs are short and the
#: roadmap grows where a leg needs it), 15 neighbours instead of 10 (shorter paths, so estimates
#: nearer the legs really travelled: cluttered_inspection tour cost -7 %, 10 seeds).
TOUR_ROADMAP = RoadmapOptions(samples=500, gaussian=250, bridge=50, neighbours=15)
#: Time cap of one leg's shortcutting (seconds): a safety net, its rounds decide.
SHORTCUT_TIME_S = 2.0
#: Waypoints of a direct motion (its two ends).
DIRECT_WAYPOINTS = 2


class Estimate(str, Enum):
    """What :meth:`PrmLegs.costs` reports for pairs not joined yet."""

    #: The lazy roadmap path length (true path costs; ``inf`` between components).
    ROADMAP = "roadmap"
    #: The straight-line distance, as :class:`~planner.inspection.legs.DirectOrConnect` does
    #: (the roadmap then only plans the legs).
    LINE = "line"


@dataclass(frozen=True)
class PrmLegOptions:
    """Options of :class:`PrmLegs`.

    Attributes
    ----------
    roadmap
        Growth and search options of a fresh roadmap (its ``metric`` is replaced by the
        problem's cost metric); ``None``: :data:`TOUR_ROADMAP`. Not used with a roadmap passed in.
    attach
        Nearest roadmap nodes every configuration is attached to (lazy edges).
    quick_searches
        Dijkstra rounds of one leg's lazy search in :meth:`PrmLegs.quick` (each certifies the
        candidate path in one batched check); the bound that keeps ``quick`` cheap.
    connect_searches
        Dijkstra rounds of one leg's lazy search in :meth:`PrmLegs.connect`, per roadmap batch.
    grow_batches
        Growth batches :meth:`PrmLegs.connect` may add when the roadmap does not join a leg.
    grow_scale
        Size of such a batch relative to the roadmap options' counts (dimensionless, ``> 0``).
    shortcut_rounds
        Random shortcut rounds on every leg a roadmap search found (greedy passes always run;
        the leg's cost is then what :meth:`PrmLegs.costs` reports for the pair). ``0``: greedy
        only, as the tour shortcuts its whole path anyway (on cluttered_inspection 4 rounds cost
        a quarter of the run time for the same final cost, 10 seeds).
    estimate
        The cost estimate of pairs not joined yet (joined pairs always cost their leg).
    eager_points
        Evenly spaced states of every attach edge checked when a configuration is attached (one
        validity call per batch of configurations, with the fold test); an edge failing them is
        invalid from the start, so the estimates do not run through walls (``0``: fully lazy).
    hubs
        Every attached configuration is a node of the searched graph, so paths (and estimates)
        may pass through the tour's other configurations by their attach edges and by the direct
        motions found valid between them (``False``: only the two ends of a leg are).
    """

    roadmap: RoadmapOptions | None = None
    attach: int = 15
    quick_searches: int = 4
    connect_searches: int = 200
    grow_batches: int = 2
    grow_scale: float = 0.5
    shortcut_rounds: int = 0
    estimate: Estimate = Estimate.ROADMAP
    eager_points: int = 3
    hubs: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "estimate", Estimate(self.estimate))
        require_counts(self, ("attach", "connect_searches"), 1)
        require_counts(self, ("quick_searches", "grow_batches", "shortcut_rounds", "eager_points"), 0)
        if not self.grow_scale > 0.0:
            raise ValueError(f"grow_scale must be positive, got {self.grow_scale}")
        if self.roadmap is not None and not isinstance(self.roadmap, RoadmapOptions):
            raise ValueError(f"roadmap must be RoadmapOptions or None, got {type(self.roadmap).__name__}")


class PrmLegs:
    """Tour legs and leg costs from one lazy roadmap (see the module docstring).

    Parameters
    ----------
    problem
        Supplies the arm, the world, the checkers and the cost metric.
    options
        Attachment, search and growth budgets; ``None``: the defaults.
    rng
        Source of the roadmap's samples (build and growth); the run's one generator.
    roadmap
        A roadmap of this problem's arm and world in its cost metric (e.g. from
        :func:`planner.motion.roadmap.load_roadmap`); ``None``: one is built on first use.

    Attributes
    ----------
    direct, quick_joined, searched, grown, failed, time_capped
        Counters: legs joined by the direct motion, by :meth:`quick`'s bounded roadmap search,
        by :meth:`connect`'s longer search (growing the roadmap if need be); growth batches,
        connections that failed, connections a deadline stopped.
    """

    def __init__(self, problem: Problem, options: PrmLegOptions | None = None,
                 rng: np.random.Generator | None = None, roadmap: Roadmap | None = None) -> None:
        if roadmap is not None and roadmap.metric is not problem.cost_metric:
            raise ValueError(f"the roadmap plans in {roadmap.metric.value}, the problem's cost metric is "
                             f"{problem.cost_metric.value}")
        self.problem = problem
        self.options = options or PrmLegOptions()
        self.rng = rng if rng is not None else np.random.default_rng()
        self._roadmap = roadmap
        n, k = problem.arm.n_joints, self.options.attach
        self._ids = ConfigIds()
        self._configs = np.zeros((0, n))
        # attachment of every known configuration: nearest roadmap nodes, metric lengths, edge statuses
        self._att_idx = np.zeros((0, k), dtype=np.int64)
        self._att_w = np.zeros((0, k))
        self._att_status = np.zeros((0, k), dtype=np.int8)
        #: Direct motions checked: configuration id -> {other id: valid}.
        self._direct: dict[int, dict[int, bool]] = {}
        #: Legs joined: configuration id -> {other id: the cost of the leg returned}.
        self._known: dict[int, dict[int, float]] = {}
        # links: direct motions between configurations known valid (hub edges), by id pair
        self._lk_pairs = np.zeros((0, 2), dtype=np.int64)
        self._lk_w = np.zeros(0)
        self._lk_status = np.zeros(0, dtype=np.int8)
        self._lk_keys: set[tuple[int, int]] = set()
        self._rows: dict[int, np.ndarray] = {}
        self._matrix: sp.csr_matrix | None = None
        self.stats = LazyStats()
        self.direct = self.quick_joined = self.searched = self.grown = self.failed = self.time_capped = 0
        #: Its estimates are roadmap lengths, not the shortcut legs it returns: the tour prices
        #: the legs it planned itself.
        self.prices_planned_legs = False

    # ------------------------------------------------------------------ the roadmap
    @property
    def roadmap(self) -> Roadmap:
        """The roadmap (built with one batch on first use)."""
        if self._roadmap is None:
            opts = replace(self.options.roadmap or TOUR_ROADMAP, metric=self.problem.cost_metric)
            self._roadmap = Roadmap.build(self.problem, opts, self.rng)
            log.debug("leg roadmap: %d nodes, %d edges", len(self._roadmap), len(self._roadmap.pairs))
        return self._roadmap

    def _grow(self, focus: np.ndarray, deadline: Deadline) -> None:
        """One growth batch focused on ``focus``; every attachment is recomputed."""
        self.roadmap.grow(deadline, focus=focus, scale=self.options.grow_scale)
        self.grown += 1
        if len(self._configs):
            self._att_idx, self._att_w, self._att_status = self._attach(self._configs)
        self._changed()

    def _changed(self) -> None:
        """Forget what depends on the edges' statuses (the search graph and its Dijkstra rows)."""
        self._matrix = None
        self._rows.clear()

    def _attach(self, configs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The ``attach`` nearest roadmap nodes ``(B, attach)`` of ``configs``, their distances
        (``inf`` where the roadmap has fewer nodes) and the edges' statuses after the eager checks."""
        k = self.options.attach
        idx, d = self.roadmap.index.nearest(configs, k)
        pad = k - idx.shape[1]
        if pad:
            idx = np.pad(idx, ((0, 0), (0, pad)))
            d = np.pad(d, ((0, 0), (0, pad)), constant_values=np.inf)
        status = np.full(idx.shape, UNKNOWN, dtype=np.int8)
        live = np.flatnonzero(np.isfinite(d).ravel())
        if len(live):
            qa = self.roadmap.nodes[idx.ravel()[live]]
            qb = np.repeat(configs, k, axis=0)[live]
            status.flat[live[self._eager_invalid(qa, qb)]] = INVALID
        return idx, d, status

    def _eager_invalid(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Which motions ``a -> b`` ``(E, n)`` are invalid for sure (:func:`eager_invalid` with
        ``options.eager_points``)."""
        return eager_invalid(self.problem, self.roadmap.space, a, b, self.options.eager_points)

    def ids(self, configs: np.ndarray) -> np.ndarray:
        """Ids ``(B,)`` of configurations ``(B, n)``; new ones are attached (one neighbour query)."""
        configs = np.atleast_2d(np.asarray(configs, dtype=float))
        ids, fresh = self._ids.intern(configs)
        if len(fresh):
            new = configs[fresh]
            idx, d, status = self._attach(new)
            self._configs = np.vstack((self._configs, new))
            self._att_idx = np.vstack((self._att_idx, idx))
            self._att_w = np.vstack((self._att_w, d))
            self._att_status = np.vstack((self._att_status, status))
            if self.options.hubs:
                self._changed()
        return ids

    # ------------------------------------------------------------------ costs
    def _graph_matrix(self) -> sp.csr_matrix:
        """The roadmap's edges not known to be invalid, both directions (cached)."""
        if self._matrix is None:
            rm = self.roadmap
            keep = rm.status != INVALID
            p, w = rm.pairs[keep], rm.weight[keep]
            n = len(rm)
            self._matrix = sp.csr_matrix((np.concatenate((w, w)), (np.concatenate((p[:, 0], p[:, 1])),
                                                                   np.concatenate((p[:, 1], p[:, 0])))), shape=(n, n))
        return self._matrix

    def _attach_weights(self, ids: np.ndarray) -> np.ndarray:
        """Attach-edge lengths ``(B, attach)`` of configurations ``ids`` (``inf`` where invalid)."""
        return np.where(self._att_status[ids] == INVALID, np.inf, self._att_w[ids])

    def _attach_edges(self) -> tuple[np.ndarray, np.ndarray]:
        """Every attach edge ``(A, 2)`` as (roadmap node, ``N`` + configuration id), and its
        position in the flattened attachment arrays ``(A,)``."""
        n = len(self.roadmap)
        flat = np.flatnonzero(np.isfinite(self._att_w).ravel())
        owner = flat // self.options.attach
        return np.stack((self._att_idx.ravel()[flat], n + owner), axis=1), flat

    def _hub_edges(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The edges on ``N + M`` nodes beyond the roadmap's: every attach edge, then every link;
        their weights, their statuses, and the attach edges' flat positions."""
        att, flat = self._attach_edges()
        pairs = np.vstack((att, self._lk_pairs + len(self.roadmap)))
        weight = np.concatenate((np.maximum(self._att_w.ravel()[flat], MIN_WEIGHT), self._lk_w))
        return pairs, weight, np.concatenate((self._att_status.ravel()[flat], self._lk_status)), flat

    def _add_links(self, ia: np.ndarray, ib: np.ndarray, weight: np.ndarray) -> None:
        """Direct motions ``ia[k] -> ib[k]`` known valid become hub edges (certified that way)."""
        new = []
        for k, (i, j) in enumerate(zip(ia.tolist(), ib.tolist())):
            key = (min(i, j), max(i, j))
            if i != j and key not in self._lk_keys:
                self._lk_keys.add(key)
                new.append(k)
        if new and self.options.hubs:
            self._lk_pairs = np.vstack((self._lk_pairs, np.stack((ia[new], ib[new]), axis=1)))
            self._lk_w = np.concatenate((self._lk_w, np.maximum(weight[new], MIN_WEIGHT)))
            self._lk_status = np.concatenate((self._lk_status, np.full(len(new), VALID_FORWARD, dtype=np.int8)))
            self._changed()

    def add_path(self, path: np.ndarray) -> bool:
        """Take the motions of a valid path (e.g. the tour's best path, certified) in as known
        legs: its waypoints become configurations, its motions links and known leg costs;
        returns ``True``."""
        path = np.atleast_2d(np.asarray(path, dtype=float))
        ids = self.ids(path)
        keep = ids[:-1] != ids[1:]
        line = distance(self.problem.arm, path[:-1][keep], path[1:][keep], self.problem.cost_metric)
        self._note_direct(ids[:-1][keep], ids[1:][keep], np.ones(int(keep.sum()), dtype=bool), np.atleast_1d(line))
        return True

    def _hub_matrix(self) -> sp.csr_matrix:
        """The roadmap's edges, every attach edge and every link not known to be invalid, both
        directions, on ``N + M`` nodes (cached)."""
        if self._matrix is None:
            rm = self.roadmap
            extra, extra_w, extra_status, _ = self._hub_edges()
            pairs = np.vstack((rm.pairs, extra))
            w = np.concatenate((rm.weight, extra_w))
            keep = np.concatenate((rm.status, extra_status)) != INVALID
            p, w = pairs[keep], w[keep]
            size = len(rm) + len(self._configs)
            self._matrix = sp.csr_matrix((np.concatenate((w, w)), (np.concatenate((p[:, 0], p[:, 1])),
                                                                   np.concatenate((p[:, 1], p[:, 0])))),
                                         shape=(size, size))
        return self._matrix

    def _dist_rows(self, ids: np.ndarray) -> np.ndarray:
        """Lazy shortest-path lengths ``(B, N)`` from configurations ``ids`` to every roadmap node
        (``(B, N + M)``, every configuration too, with :attr:`PrmLegOptions.hubs`): the missing
        rows in one multi-source Dijkstra (without hubs, a virtual node per configuration)."""
        missing = np.array(sorted({int(i) for i in ids} - self._rows.keys()), dtype=np.int64)
        if len(missing) and self.options.hubs:
            n = len(self.roadmap)
            dist = np.atleast_2d(dijkstra(self._hub_matrix(), directed=True, indices=n + missing))
            if len(self._rows) + len(missing) > MAX_CACHED_ROWS:
                self._rows.clear()
            self._rows.update(zip(missing.tolist(), dist))
        elif len(missing):
            graph, n = self._graph_matrix(), len(self.roadmap)
            w = self._attach_weights(missing)
            ok = np.isfinite(w)
            rows = np.repeat(np.arange(len(missing)), w.shape[1])[ok.ravel()] + n
            link = sp.csr_matrix((np.maximum(w[ok], MIN_WEIGHT), (rows, self._att_idx[missing][ok])),
                                 shape=(n + len(missing), n + len(missing)))
            aug = sp.block_diag((graph, sp.csr_matrix((len(missing), len(missing))))).tocsr() + link
            dist = np.atleast_2d(dijkstra(aug, directed=True, indices=np.arange(n, n + len(missing))))[:, :n]
            if len(self._rows) + len(missing) > MAX_CACHED_ROWS:
                self._rows.clear()
            self._rows.update(zip(missing.tolist(), dist))
        return np.stack([self._rows[int(i)] for i in ids])

    def costs(self, sources: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """Roadmap path lengths ``(k, m)`` in the problem's cost metric (see the module docstring)."""
        a, b = np.atleast_2d(sources), np.atleast_2d(targets)
        if len(a) > len(b):
            return self.costs(b, a).T
        ia, ib = self.ids(a), self.ids(b)
        line = distance(self.problem.arm, a[:, None, :], b[None, :, :], self.problem.cost_metric)
        if self.options.estimate is Estimate.LINE:
            out = line
        else:
            out = self._roadmap_costs(ia, ib)
            # pairs closer than the roadmap's resolution at either end: the direct edge, lazily (as
            # if both were roadmap nodes joined to their nearest neighbours)
            near = line <= np.maximum(self._radius(ia)[:, None], self._radius(ib)[None, :])
            out = np.where(near, np.minimum(out, line), out)
        where = {int(j): c for c, j in enumerate(ib)}
        for r, i in enumerate(ia.tolist()):
            for j, ok in self._direct.get(i, {}).items():
                c = where.get(j)
                if c is not None and not ok and out[r, c] == line[r, c]:
                    out[r, c] = self._roadmap_costs(ia[r: r + 1], ib[c: c + 1])[0, 0]
            for j, cost in self._known.get(i, {}).items():
                c = where.get(j)
                if c is not None:
                    out[r, c] = cost
        out[ia[:, None] == ib[None, :]] = 0.0
        return out

    def _radius(self, ids: np.ndarray) -> np.ndarray:
        """Distance ``(B,)`` from configurations ``ids`` to their farthest attach node."""
        w = self._att_w[ids]
        return np.where(np.isfinite(w), w, 0.0).max(axis=1, initial=0.0)

    def _roadmap_costs(self, ia: np.ndarray, ib: np.ndarray) -> np.ndarray:
        """Lazy roadmap path lengths ``(k, m)`` between configurations ``ia`` and ``ib``."""
        if self.options.hubs:
            return self._dist_rows(ia)[:, len(self.roadmap) + ib] if len(ia) else np.zeros((0, len(ib)))
        tw, tidx = self._attach_weights(ib), self._att_idx[ib]
        out = np.empty((len(ia), len(ib)))
        for lo in range(0, len(ia), COST_BLOCK):
            rows = self._dist_rows(ia[lo: lo + COST_BLOCK])
            out[lo: lo + COST_BLOCK] = (rows[:, tidx] + tw[None]).min(axis=2) if tidx.shape[1] else np.inf
        return out

    # ------------------------------------------------------------------ legs
    def _note_direct(self, ia: np.ndarray, ib: np.ndarray, ok: np.ndarray, cost: np.ndarray) -> None:
        for i, j, v, c in zip(ia.tolist(), ib.tolist(), ok.tolist(), cost.tolist()):
            self._direct.setdefault(i, {})[j] = v
            self._direct.setdefault(j, {})[i] = v
            if v:
                self._note_leg(i, j, c)
        self._add_links(ia[ok], ib[ok], cost[ok])

    def _note_leg(self, i: int, j: int, cost: float) -> None:
        self._known.setdefault(i, {})[j] = cost
        self._known.setdefault(j, {})[i] = cost

    def quick(self, sources: np.ndarray, targets: np.ndarray) -> list[np.ndarray | None]:
        """The direct motions where valid (one check), else lazy roadmap searches of at most
        ``quick_searches`` rounds each."""
        a, b = np.atleast_2d(sources), np.atleast_2d(targets)
        if not len(a):
            return []
        ia, ib = self.ids(a), self.ids(b)
        todo = np.array([self._direct.get(i, {}).get(j) is not False for i, j in zip(ia.tolist(), ib.tolist())])
        ok = np.zeros(len(a), dtype=bool)
        if todo.any():
            ok[todo] = self.problem.motion.motions_valid(a[todo], b[todo])
            line = distance(self.problem.arm, a[todo], b[todo], self.problem.cost_metric)
            self._note_direct(ia[todo], ib[todo], ok[todo], line)
        self.direct += int(ok.sum())
        out: list[np.ndarray | None] = [np.vstack((a[k], b[k])) if ok[k] else None for k in range(len(a))]
        if self.options.quick_searches:
            for k in np.flatnonzero(~ok):
                out[k] = self._leg(int(ia[k]), int(ib[k]), self.options.quick_searches, Deadline())
                self.quick_joined += out[k] is not None
        return out

    def connect(self, a: np.ndarray, b: np.ndarray, deadline: Deadline) -> np.ndarray | None:
        """:meth:`quick`, else (while ``deadline`` lasts) lazy searches, growing the roadmap at most
        ``grow_batches`` times; ``None`` when no path was found."""
        seg = self.quick(a[None], b[None])[0]
        if seg is not None or deadline.expired():
            return seg
        i, j = (int(x) for x in self.ids(np.vstack((a, b))))
        for batch in range(self.options.grow_batches + 1):
            if batch:
                self._grow(np.vstack((a, b)), deadline)
            seg = self._leg(i, j, self.options.connect_searches, deadline)
            if seg is not None:
                self.searched += 1
                return seg
            if deadline.expired():
                self.time_capped += 1
                return None
        self.failed += 1
        log.debug("leg not connected after %d growth batches", self.options.grow_batches)
        return None

    def _leg(self, i: int, j: int, max_searches: int, deadline: Deadline) -> np.ndarray | None:
        """A lazy roadmap search from configuration ``i`` to ``j``, its path shortcut; the leg's
        cost is noted for :meth:`costs`."""
        path = self._search(i, j, max_searches, deadline)
        if path is None:
            return None
        cap = min(SHORTCUT_TIME_S, deadline.remaining())
        if len(path) > DIRECT_WAYPOINTS and cap > 0.0:
            sub = self.problem.with_endpoints(path[0], None)
            short, stats = shortcut_path(sub, path, ShortcutOptions(max_rounds=self.options.shortcut_rounds,
                                                                    max_time_s=cap), self.rng, deadline=deadline)
            self.time_capped += bool(stats.budget_hit)
            if self.problem.path_cost(short) < self.problem.path_cost(path):
                path = short
        self._note_leg(i, j, self.problem.path_cost(path))
        return path

    def _search(self, i: int, j: int, max_searches: int, deadline: Deadline) -> np.ndarray | None:
        """Lazy shortest path from configuration ``i`` to ``j`` through the roadmap (attach edges
        included, the direct motion not); what it learns about the edges is kept."""
        if self.options.hubs:
            return self._search_hubs(i, j, max_searches, deadline)
        rm = self.roadmap
        n, e, k = len(rm), len(rm.pairs), self.options.attach
        ends = np.array([i, j])
        w = self._att_w[ends]
        keep = np.isfinite(w).ravel()
        extra = np.stack((self._att_idx[ends].ravel(), np.repeat(np.array([n, n + 1]), k)), axis=1)[keep]
        status = np.concatenate((rm.status, self._att_status[ends].ravel()[keep]))
        graph = LazyGraph(n + 2, np.vstack((rm.pairs, extra)), np.concatenate((rm.weight, np.maximum(w.ravel()[keep],
                          MIN_WEIGHT))), status, rm.layout().extended(n + 2, e, extra))
        states = np.vstack((rm.nodes, self._configs[ends]))
        stats = LazyStats()
        nodes = lazy_shortest(graph, n, np.array([n + 1]), self._tests(graph, states), max_searches, deadline, stats,
                              rm.options.screen_around)
        rm.learn(graph)
        learned = self._att_status[ends].ravel()
        learned[keep] = graph.status[e:]
        self._att_status[ends] = learned.reshape(2, k)
        self._count(stats)
        self._changed()
        return None if nodes is None else states[nodes].copy()

    def _search_hubs(self, i: int, j: int, max_searches: int, deadline: Deadline) -> np.ndarray | None:
        """:meth:`_search` on the roadmap with every configuration as a node."""
        rm = self.roadmap
        n, e = len(rm), len(rm.pairs)
        extra, extra_w, extra_status, flat = self._hub_edges()
        status = np.concatenate((rm.status, extra_status))
        graph = LazyGraph(n + len(self._configs), np.vstack((rm.pairs, extra)), np.concatenate((rm.weight, extra_w)),
                          status, rm.layout().extended(n + len(self._configs), e, extra))
        states = np.vstack((rm.nodes, self._configs))
        stats = LazyStats()
        nodes = lazy_shortest(graph, n + i, np.array([n + j]), self._tests(graph, states), max_searches, deadline,
                              stats, rm.options.screen_around)
        rm.learn(graph)
        self._att_status.flat[flat] = graph.status[e: e + len(flat)]
        self._lk_status = graph.status[e + len(flat):].copy()
        self._count(stats)
        self._changed()
        return None if nodes is None else states[nodes].copy()

    def _tests(self, graph: LazyGraph, states: np.ndarray) -> EdgeTests:
        """The screen (fold test and :data:`SCREEN_FRACTIONS` states, one call) and the certified
        motion check of ``graph``'s edges; ``states`` are its nodes."""
        problem = self.problem
        space = self.roadmap.space

        def ends(edges: np.ndarray, forward: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            p = graph.pairs[edges]
            return states[np.where(forward, p[:, 0], p[:, 1])], states[np.where(forward, p[:, 1], p[:, 0])]

        def screen(edges: np.ndarray, forward: np.ndarray) -> np.ndarray:
            qa, qb = ends(edges, forward)
            ok = ~folds(problem.arm, qa, qb)
            t = np.repeat(np.asarray(SCREEN_FRACTIONS)[None], len(qa), axis=0).ravel()
            mid = space.interpolate(np.repeat(qa, len(SCREEN_FRACTIONS), axis=0),
                                    np.repeat(qb, len(SCREEN_FRACTIONS), axis=0), t)
            return ok & problem.validity.is_valid(mid).reshape(len(qa), -1).all(axis=1)

        def certify(edges: np.ndarray, forward: np.ndarray) -> np.ndarray:
            return problem.motion.motions_valid(*ends(edges, forward))

        return EdgeTests(screen=screen, certify=certify)

    def _count(self, stats: LazyStats) -> None:
        self.stats.searches += stats.searches
        self.stats.edges_checked += stats.edges_checked
        self.stats.edges_screened += stats.edges_screened
        self.stats.edges_invalid += stats.edges_invalid
