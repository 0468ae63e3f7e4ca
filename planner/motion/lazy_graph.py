"""Lazy shortest paths on a roadmap graph: edges are validated only when a shortest path uses them.

A :class:`LazyGraph` holds undirected edges with their weights and a status each (unknown,
screened, valid, invalid). :func:`lazy_shortest` repeats: Dijkstra (``scipy.sparse.csgraph``) on
the edges not known to be invalid → the shortest path to any target → its unknown edges go
through the cheap *screen* (a necessary test: sampled states) in one call; if all pass, its
uncertified edges go through the certified motion check in ONE batched call; invalid
edges leave the graph. It stops when the shortest path has only valid edges (the answer) or no
path is left. The screen makes most failing rounds cost a state check instead of a certified
motion check. :func:`lazy_all_pairs` does the same for the shortest paths between every pair of
a set of nodes, checking the edges of all of them in one call per stage and round.
:class:`AttachedSearch` answers a query on a roadmap's own (cached) graph without rebuilding it:
the query's temporary edges (start and goal attachments, direct motions) stay apart, one
multi-source Dijkstra from the goals runs on the roadmap's CSR matrix with the goals' rows
appended, and the start picks its best attachment from the distances.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from planner.core.budget import Deadline

#: Edge status: not checked yet.
UNKNOWN = 0
#: Edge status: its motion from its first node to its second was certified.
VALID_FORWARD = 1
#: Edge status: passed the screen, not certified yet.
SCREENED = 2
#: Edge status: its motion from its second node to its first was certified.
VALID_BACKWARD = 3
#: Edge status: its motions both ways were certified.
VALID = 4
#: Edge status: its motion collides.
INVALID = -1
#: Every edge status.
STATUSES = (INVALID, UNKNOWN, VALID_FORWARD, SCREENED, VALID_BACKWARD, VALID)
#: Statuses of certified edges (in at least one direction).
CERTIFIED = (VALID_FORWARD, VALID_BACKWARD, VALID)

#: ``check(edge_ids, forward) -> ok``: test the motions of edges ``edge_ids`` ``(m,)``,
#: each from its first node to its second (``forward``) or back: boolean ``(m,)``.
EdgeCheck = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True, eq=False)
class Layout:
    """The sorted CSR structure of an undirected edge set (both directions of every edge).

    Attributes
    ----------
    n_nodes
        Number of nodes (rows).
    indptr, indices
        CSR row pointers and column indices, columns sorted within each row.
    entry_edge
        Edge id of every entry.
    """

    n_nodes: int
    indptr: np.ndarray
    indices: np.ndarray
    entry_edge: np.ndarray

    @classmethod
    def of(cls, n_nodes: int, pairs: np.ndarray) -> Layout:
        """The layout of edges ``pairs`` ``(E, 2)`` (no duplicates, no self-loops) on ``n_nodes`` nodes."""
        e = len(pairs)
        rows = np.concatenate((pairs[:, 0], pairs[:, 1])).astype(np.int64)
        cols = np.concatenate((pairs[:, 1], pairs[:, 0])).astype(np.int64)
        order = np.argsort(rows * n_nodes + cols)  # distinct keys: row-major, columns sorted
        indptr = np.zeros(n_nodes + 1, dtype=np.int64)
        np.cumsum(np.bincount(rows, minlength=n_nodes), out=indptr[1:])
        return cls(n_nodes, indptr, cols[order], np.tile(np.arange(e, dtype=np.int64), 2)[order])

    def extended(self, n_nodes: int, first_id: int, pairs: np.ndarray) -> Layout:
        """This layout with ``n_nodes - self.n_nodes`` new nodes and edges ``pairs`` (ids from
        ``first_id``), each touching a new node; no sorting of the old entries (O(entries))."""
        ids = np.arange(first_id, first_id + len(pairs), dtype=np.int64)
        rows = np.concatenate((pairs[:, 0], pairs[:, 1]))
        cols = np.concatenate((pairs[:, 1], pairs[:, 0]))
        eids = np.concatenate((ids, ids))
        order = np.argsort(rows.astype(np.int64) * n_nodes + cols)  # distinct keys: row-major, columns sorted
        rows, cols, eids = rows[order], cols[order], eids[order]
        old = rows < self.n_nodes  # new columns come after every old one in an old row
        at = self.indptr[rows[old] + 1]
        indices = np.concatenate((np.insert(self.indices, at, cols[old]), cols[~old]))
        entry_edge = np.concatenate((np.insert(self.entry_edge, at, eids[old]), eids[~old]))
        counts = np.bincount(rows, minlength=n_nodes)
        counts[: self.n_nodes] += np.diff(self.indptr)
        indptr = np.concatenate(([0], np.cumsum(counts)))
        return Layout(n_nodes, indptr, indices, entry_edge)


class LazyGraph:
    """Undirected weighted edges with lazy validity, as a CSR matrix for ``csgraph``.

    Parameters
    ----------
    n_nodes
        Number of nodes.
    pairs
        Edges ``(E, 2)``, node indices, no duplicates and no self-loops.
    weight
        Edge weights ``(E,)`` (the planning metric), finite and positive.
    status
        Edge status ``(E,)`` (one of :data:`STATUSES`); updated in place.
    layout
        The CSR layout of ``pairs`` when already known (see :meth:`Layout.extended`).
    """

    def __init__(self, n_nodes: int, pairs: np.ndarray, weight: np.ndarray, status: np.ndarray,
                 layout: Layout | None = None) -> None:
        self.n_nodes, self.pairs, self.weight, self.status = n_nodes, pairs, weight, status
        lay = layout if layout is not None else Layout.of(n_nodes, pairs)
        #: Edge id of every CSR entry.
        self.entry_edge = lay.entry_edge
        # the two CSR entries of every edge (first and last occurrence; O(entries))
        positions = np.arange(len(lay.entry_edge))
        self._edge_entries = np.empty((len(pairs), 2), dtype=np.int64)
        self._edge_entries[lay.entry_edge[::-1], 0] = positions[::-1]
        self._edge_entries[lay.entry_edge, 1] = positions
        self._entry_key = np.repeat(np.arange(n_nodes, dtype=np.int64), np.diff(lay.indptr)) * n_nodes + lay.indices
        data = np.where(status[self.entry_edge] == INVALID, np.inf, weight[self.entry_edge])
        self.matrix = sp.csr_matrix((data, lay.indices, lay.indptr), shape=(n_nodes, n_nodes))

    def resync(self) -> None:
        """Take every edge whose status is invalid out of the searched graph (after the status
        array, which may be shared, was changed elsewhere); O(entries)."""
        np.copyto(self.matrix.data, np.where(self.status[self.entry_edge] == INVALID, np.inf,
                                             self.weight[self.entry_edge]))

    def invalidate(self, edges: np.ndarray) -> None:
        """Mark ``edges`` invalid and take them out of the searched graph."""
        self.status[edges] = INVALID
        self.matrix.data[self._edge_entries[edges].ravel()] = np.inf

    def edges_of(self, path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Edge ids of the consecutive node pairs of ``path`` and whether each is traversed forward."""
        keys = path[:-1].astype(np.int64) * self.n_nodes + path[1:]
        edges = self.entry_edge[np.searchsorted(self._entry_key, keys)]
        return edges, self.pairs[edges, 0] == path[:-1]

    def edges_at(self, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Every edge at ``nodes`` (ids, with repeats) and whether it leaves the node forward."""
        ptr = self.matrix.indptr
        lo, hi = ptr[nodes], ptr[nodes + 1]
        count = hi - lo
        owner = np.repeat(nodes, count)
        pos = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count) + np.repeat(lo, count)
        edges = self.entry_edge[pos]
        return edges, self.pairs[edges, 0] == owner

    def trees(self, sources: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Dijkstra from every source: distances and predecessors, ``(S, N)`` each."""
        dist, pred = dijkstra(self.matrix, directed=True, indices=sources, return_predecessors=True)
        return np.atleast_2d(dist), np.atleast_2d(pred)


def walk(pred: np.ndarray, target: int) -> np.ndarray:
    """The node path from a Dijkstra tree's source to ``target`` (``pred``: one row of predecessors)."""
    out = [target]
    while pred[out[-1]] >= 0:
        out.append(int(pred[out[-1]]))
    return np.array(out[::-1], dtype=np.int64)


@dataclass
class LazyStats:
    """Work of the lazy searches (counters)."""

    #: Dijkstra searches run.
    searches: int = 0
    #: Edge motions certified (valid or not).
    edges_checked: int = 0
    #: Edges screened (valid or not).
    edges_screened: int = 0
    #: Edges found invalid.
    edges_invalid: int = 0


@dataclass(frozen=True)
class EdgeTests:
    """The two edge tests of a lazy search (see :data:`EdgeCheck`).

    Attributes
    ----------
    screen
        Cheap necessary test (``False`` is final: the edge is invalid).
    certify
        The certified motion check (decides).
    """

    screen: EdgeCheck
    certify: EdgeCheck


def _test(graph: LazyGraph, edges: np.ndarray, forward: np.ndarray, todo: tuple[int, ...], test: EdgeCheck,
          stats: LazyStats, certify: bool) -> bool:
    """Run ``test`` once on the distinct ``edges`` whose status is in ``todo``; passing edges are
    marked screened (or certified in the direction tested), failing ones are invalidated.
    Returns whether none failed."""
    pick = np.isin(graph.status[edges], todo)
    edges, forward = edges[pick], forward[pick]
    if not len(edges):
        return True
    edges, first = np.unique(edges, return_index=True)
    ok = test(edges, forward[first])
    if certify:
        stats.edges_checked += len(edges)
    else:
        stats.edges_screened += len(edges)
    stats.edges_invalid += int((~ok).sum())
    if certify:
        graph.status[edges[ok]] = np.where(forward[first][ok], VALID_FORWARD, VALID_BACKWARD)
    else:
        graph.status[edges[ok]] = SCREENED
    if ok.all():
        return True
    graph.invalidate(edges[~ok])
    return False


def _check(graph: LazyGraph, edges: np.ndarray, forward: np.ndarray, tests: EdgeTests, stats: LazyStats,
           nodes: np.ndarray | None = None) -> bool:
    """Screen the unknown ``edges`` (and, with ``nodes``, every unknown edge at those nodes: the
    same call costs little more and spares later searches the invalid edges next to the path),
    then certify every uncertified one of ``edges`` in one call; whether all of them are valid."""
    s_edges, s_forward = edges, forward
    if nodes is not None:
        near, near_fwd = graph.edges_at(nodes)
        s_edges, s_forward = np.concatenate((edges, near)), np.concatenate((forward, near_fwd))
    _test(graph, s_edges, s_forward, (UNKNOWN,), tests.screen, stats, certify=False)
    if (graph.status[edges] == INVALID).any():
        return False
    return _test(graph, edges, forward, (UNKNOWN, SCREENED), tests.certify, stats, certify=True)


def certify_path(graph: LazyGraph, path: np.ndarray, tests: EdgeTests, stats: LazyStats) -> bool:
    """Certify the edges of node ``path`` (all of them certified one way) in the direction the
    path takes where that is not certified yet (ONE call, usually empty). Returns whether the
    whole path is certified in its own direction; failing edges are invalidated."""
    edges, forward = graph.edges_of(path)
    st = graph.status[edges]
    done = (st == VALID) | (forward & (st == VALID_FORWARD)) | (~forward & (st == VALID_BACKWARD))
    todo, fwd = edges[~done], forward[~done]
    if not len(todo):
        return True
    todo, first = np.unique(todo, return_index=True)
    ok = tests.certify(todo, fwd[first])
    stats.edges_checked += len(todo)
    stats.edges_invalid += int((~ok).sum())
    graph.status[todo[ok]] = VALID
    graph.invalidate(todo[~ok])
    return bool(ok.all())


def lazy_shortest(graph: LazyGraph, source: int, targets: np.ndarray, tests: EdgeTests,
                  max_searches: int, deadline: Deadline, stats: LazyStats,
                  screen_around: bool = True) -> np.ndarray | None:
    """Shortest path of valid edges from ``source`` to the nearest of ``targets``, lazily.

    Returns the node path (``source`` first; every motion certified in the path's direction), or
    ``None`` when no path is left, after ``max_searches`` Dijkstra searches, or when ``deadline``
    expires. ``screen_around``: the screen also takes every unknown edge at the path's nodes.
    """
    targets = np.asarray(targets, dtype=np.int64)
    for _ in range(max_searches):
        if deadline.expired():
            return None
        dist, pred = graph.trees(np.array([source]))
        stats.searches += 1
        best = int(targets[np.argmin(dist[0, targets])])
        if not np.isfinite(dist[0, best]):
            return None
        path = walk(pred[0], best)
        around = path if screen_around else None
        if _check(graph, *graph.edges_of(path), tests, stats, around) and certify_path(graph, path, tests, stats):
            return path
    return None


def lazy_all_pairs(graph: LazyGraph, nodes: np.ndarray, tests: EdgeTests, max_searches: int,
                   deadline: Deadline, stats: LazyStats) -> tuple[np.ndarray, np.ndarray, bool]:
    """Shortest valid-edge path costs between every pair of ``nodes``, lazily.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray, bool)
        Costs ``(k, k)`` (``inf`` for pairs without a path), the predecessor rows ``(k, N)`` of
        the final Dijkstra trees, and whether every finite cost is certified (``False`` when
        ``max_searches`` or the deadline cut the search short: some costs are then lower bounds).
    """
    nodes = np.asarray(nodes, dtype=np.int64)
    for _ in range(max_searches):
        dist, pred = graph.trees(nodes)
        stats.searches += 1
        cost = dist[:, nodes]
        edges, forward = [], []
        for i in range(len(nodes)):
            for j in range(i + 1, len(nodes)):
                if np.isfinite(cost[i, j]):
                    e, f = graph.edges_of(walk(pred[i], int(nodes[j])))
                    edges.append(e)
                    forward.append(f)
        if not edges or _check(graph, np.concatenate(edges), np.concatenate(forward), tests, stats):
            return np.minimum(cost, cost.T), pred, True
        if deadline.expired():
            break
    return np.minimum(cost, cost.T), pred, False


#: ``test(a, b) -> ok``: test the motions ``a[k] -> b[k]`` (states ``(m, n)`` each): boolean ``(m,)``.
MotionTest = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class MotionTests:
    """The motion tests of :class:`AttachedSearch` (``screen`` necessary, ``certify`` decides).

    With ``coarse``, the screen is called as ``screen(a, b, coarse=mask)``: the motions of
    ``mask`` (the unknown roadmap edges next to a candidate path, not on it) get only a few of
    their states checked — enough to drop most invalid ones for a fraction of the states — and
    stay unknown when they pass.
    """

    screen: Callable[..., np.ndarray]
    certify: MotionTest
    coarse: bool = False


@dataclass
class Attachment:
    """A query's temporary edges, each oriented the way every path uses it (``tail -> head``).

    Query node numbering: roadmap nodes ``0..N-1``, the start ``N``, goal ``g`` at ``N + 1 + g``.
    Three kinds: start attachments ``N -> j``, goal attachments ``j -> N + 1 + g`` and direct
    motions ``N -> N + 1 + g``. ``status`` is :data:`UNKNOWN`, :data:`SCREENED`,
    :data:`VALID_FORWARD` (certified ``tail -> head``) or :data:`INVALID`.
    """

    tail: np.ndarray
    head: np.ndarray
    weight: np.ndarray
    status: np.ndarray


class AttachedSearch:
    """Lazy shortest path from a query's start to its nearest goal on a roadmap graph that is not
    rebuilt (see the module docstring).

    Parameters
    ----------
    base
        The roadmap's own edges (its status array is the roadmap's: what the search learns stays).
    states
        Configurations of every query node ``(N + 1 + G, n)``.
    temp
        The query's temporary edges.
    n_goals
        Number of goal configurations ``G``.
    goal_nodes
        Roadmap nodes that count as goals too.
    tests
        The screen and the certified check of motions.
    stats
        Counters, updated.
    """

    def __init__(self, base: LazyGraph, states: np.ndarray, temp: Attachment, n_goals: int, goal_nodes: np.ndarray,
                 tests: MotionTests, stats: LazyStats) -> None:
        self.base, self.states, self.temp, self.tests, self.stats = base, states, temp, tests, stats
        self.n, self.n_goals = base.n_nodes, n_goals
        self.sources = np.concatenate((np.arange(self.n, self.n + n_goals), np.asarray(goal_nodes, dtype=np.int64)))
        self._coarse_done = np.zeros(len(base.pairs), dtype=bool)
        self._t_coarse_done = np.zeros(len(temp.tail), dtype=bool)
        self._searched: sp.csr_matrix | None = None
        self._goal_rows = np.zeros(0, dtype=np.int64)

    def run(self, max_searches: int, deadline: Deadline, screen_around: bool = True) -> np.ndarray | None:
        """The certified node path (query numbering, start first), or ``None`` when no path is
        left, after ``max_searches`` searches, or when ``deadline`` expires."""
        for _ in range(max_searches):
            if deadline.expired():
                return None
            found = self._candidate()
            if found is None:
                return None
            nodes, inner, temp_ids = found
            edges, forward = self.base.edges_of(inner) if len(inner) > 1 else (np.zeros(0, np.int64),
                                                                                 np.zeros(0, bool))
            if self._screen(edges, forward, temp_ids, inner if screen_around else None, nodes[-1]) and \
                    self._certify(edges, forward, temp_ids):
                return nodes
        return None

    def _matrix(self) -> sp.csr_matrix:
        """The roadmap's matrix with a row per goal holding its attachments (outgoing only; an
        invalid one weighs ``inf``): built once, its weights re-synchronised on every call."""
        t, n, g = self.temp, self.n, self.n_goals
        m = self.base.matrix
        if self._searched is None:
            pick = np.flatnonzero(t.tail < n)
            rows = t.head[pick] - n - 1
            order = np.argsort(rows, kind="stable")
            self._goal_rows, rows = pick[order], rows[order]
            indptr = np.concatenate((m.indptr, m.indptr[-1] + np.cumsum(np.bincount(rows, minlength=g))))
            self._searched = sp.csr_matrix((np.concatenate((m.data, t.weight[self._goal_rows])),
                                            np.concatenate((m.indices, t.tail[self._goal_rows])), indptr),
                                           shape=(n + g, n + g))
        data, pick = self._searched.data, self._goal_rows
        np.copyto(data[: len(m.data)], m.data)
        data[len(m.data):] = np.where(t.status[pick] == INVALID, np.inf, t.weight[pick])
        return self._searched

    def _candidate(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The shortest path through live edges: query nodes, its roadmap part, its temporary edges."""
        t, n = self.temp, self.n
        dist, pred, _ = dijkstra(self._matrix(), directed=True, indices=self.sources, min_only=True,
                                 return_predecessors=True)
        self.stats.searches += 1
        start = np.flatnonzero((t.tail == n) & (t.status != INVALID))
        via = t.head[start]
        cost = t.weight[start] + np.where(via < n, dist[np.minimum(via, n - 1)] if n else np.inf, 0.0)
        if not len(start) or not np.isfinite(cost.min()):
            return None
        first = int(start[np.argmin(cost)])
        if t.head[first] > n:  # the direct motion
            return np.array([n, t.head[first]]), np.zeros(0, dtype=np.int64), np.array([first])
        chain = [int(t.head[first])]
        while pred[chain[-1]] >= 0:
            chain.append(int(pred[chain[-1]]))
        if chain[-1] < n:  # a roadmap node passing the goal test
            inner = np.array(chain, dtype=np.int64)
            return np.concatenate(([n], inner)), inner, np.array([first])
        goal = chain[-1] + 1  # goal row n + g -> query node n + 1 + g
        inner = np.array(chain[:-1], dtype=np.int64)
        last = int(np.flatnonzero((t.tail == inner[-1]) & (t.head == goal))[0])
        return np.concatenate(([n], inner, [goal])), inner, np.array([first, last])

    def _ends(self, edges: np.ndarray, forward: np.ndarray, temp_ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p = self.base.pairs[edges]
        tail = np.concatenate((np.where(forward, p[:, 0], p[:, 1]), self.temp.tail[temp_ids]))
        head = np.concatenate((np.where(forward, p[:, 1], p[:, 0]), self.temp.head[temp_ids]))
        return self.states[tail], self.states[head]

    def _screen(self, edges: np.ndarray, forward: np.ndarray, temp_ids: np.ndarray, around: np.ndarray | None,
                goal: int) -> bool:
        """Screen the path's unknown edges (with ``around``: also every unknown roadmap edge at those
        nodes and every unknown temporary edge at the start and at the goal reached, coarsely with
        ``tests.coarse``, each once per search) in one call; whether every path edge passed."""
        t, base = self.temp, self.base
        r_edges, r_fwd, t_ids = edges, forward, temp_ids
        if around is not None:
            near, near_fwd = base.edges_at(around)
            r_edges, r_fwd = np.concatenate((edges, near)), np.concatenate((forward, near_fwd))
            t_ids = np.flatnonzero((t.tail == self.n) | (t.head == goal))  # holds temp_ids
        r_edges, first = np.unique(r_edges, return_index=True)
        r_fwd = r_fwd[first]
        r_pick, t_pick = base.status[r_edges] == UNKNOWN, t.status[t_ids] == UNKNOWN
        coarse, t_coarse = np.zeros(len(r_edges), dtype=bool), np.zeros(len(t_ids), dtype=bool)
        if self.tests.coarse:  # next to the path: a few states, once per search
            coarse, t_coarse = ~np.isin(r_edges, edges), ~np.isin(t_ids, temp_ids)
            r_pick &= ~(coarse & self._coarse_done[r_edges])
            t_pick &= ~(t_coarse & self._t_coarse_done[t_ids])
        r_edges, r_fwd, coarse = r_edges[r_pick], r_fwd[r_pick], coarse[r_pick]
        t_ids, t_coarse = t_ids[t_pick], t_coarse[t_pick]
        if len(r_edges) + len(t_ids):
            a, b = self._ends(r_edges, r_fwd, t_ids)
            mask = np.concatenate((coarse, t_coarse))
            ok = self.tests.screen(a, b, coarse=mask) if self.tests.coarse else self.tests.screen(a, b)
            self.stats.edges_screened += len(ok)
            self.stats.edges_invalid += int((~ok).sum())
            r_ok, t_ok = ok[: len(r_edges)], ok[len(r_edges):]
            base.status[r_edges[r_ok & ~coarse]] = SCREENED
            self._coarse_done[r_edges[coarse]] = True
            base.invalidate(r_edges[~r_ok])
            self._t_coarse_done[t_ids[t_coarse]] = True
            t.status[t_ids[~t_ok]] = INVALID
            t.status[t_ids[t_ok & ~t_coarse]] = SCREENED
        return not ((base.status[edges] == INVALID).any() or (t.status[temp_ids] == INVALID).any())

    def _certify(self, edges: np.ndarray, forward: np.ndarray, temp_ids: np.ndarray) -> bool:
        """Certify the path's edges not yet certified in its direction, in ONE call; whether all are."""
        t, base = self.temp, self.base
        st = base.status[edges]
        done = (st == VALID) | (forward & (st == VALID_FORWARD)) | (~forward & (st == VALID_BACKWARD))
        r_edges, r_fwd = edges[~done], forward[~done]
        t_ids = temp_ids[t.status[temp_ids] != VALID_FORWARD]
        if not len(r_edges) + len(t_ids):
            return True
        ok = self.tests.certify(*self._ends(r_edges, r_fwd, t_ids))
        self.stats.edges_checked += len(ok)
        self.stats.edges_invalid += int((~ok).sum())
        r_ok, t_ok = ok[: len(r_edges)], ok[len(r_edges):]
        st = base.status[r_edges[r_ok]]
        mine = np.where(r_fwd[r_ok], VALID_FORWARD, VALID_BACKWARD)
        other = np.where(r_fwd[r_ok], VALID_BACKWARD, VALID_FORWARD)
        base.status[r_edges[r_ok]] = np.where(st == other, VALID, mine)
        base.invalidate(r_edges[~r_ok])
        t.status[t_ids] = np.where(t_ok, VALID_FORWARD, INVALID)
        return bool(ok.all())
