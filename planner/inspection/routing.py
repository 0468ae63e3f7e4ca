"""Routing an inspection tour: which candidate viewpoints to visit, and in which order.

Two methods (:class:`RouteMethod`), both on estimated leg costs in the problem's cost metric:

``GREEDY``
    Greedy weighted set cover (:func:`planner.inspection.cover.greedy_cover`), then an open
    tour from the start through the chosen viewpoints: nearest neighbour, 2-opt and or-opt.
``COVER_SEARCH`` (default)
    Cover and tour as ONE optimisation, a covering-tour local search: a tour is built by
    greedy insertion (the candidate with the most new points per unit of fixed cost plus
    cheapest-insertion cost goes in at its cheapest position), then improved by moves that
    keep the coverage target — drop a redundant viewpoint, replace one viewpoint by another
    candidate inserted wherever it is cheapest, merge two viewpoints (at most :data:`MERGE_SPAN`
    apart) into one — each followed by 2-opt and or-opt. The feasibility of every replacement
    for every tour node is one matrix product (candidates x points x tour nodes), the insertion
    costs one vectorised expression.
"""

from __future__ import annotations

import itertools
import logging
from enum import Enum

import numpy as np

from planner.core.budget import Deadline
from planner.inspection.cover import PoolCosts, greedy_cover, jitter

log = logging.getLogger(__name__)

#: Merge moves join two tour viewpoints at most this many positions apart.
MERGE_SPAN = 3
#: Smallest estimated decrease (metric units, relative to the tour length) a move must bring to
#: be taken, so rounding noise cannot make the local search cycle.
MOVE_REL_TOL = 1e-9


class RouteMethod(str, Enum):
    """How the tour's viewpoints and their order are chosen (see the module docstring)."""

    GREEDY = "greedy"
    COVER_SEARCH = "cover-search"


# ---------------------------------------------------------------------- open tours
def open_length(dist: np.ndarray, order: list[int] | np.ndarray) -> float:
    """Length of the open tour ``order`` under the matrix ``dist``."""
    o = np.asarray(order, dtype=int)
    return float(dist[o[:-1], o[1:]].sum()) if len(o) > 1 else 0.0


def nearest_neighbour_tour(dist: np.ndarray) -> list[int]:
    """The nearest-neighbour open tour from node 0 over all nodes of ``dist``."""
    order = [0]
    left = np.ones(len(dist), dtype=bool)
    left[0] = False
    while left.any():
        row = np.where(left, dist[order[-1]], np.inf)
        nxt = int(np.argmin(row))
        order.append(nxt)
        left[nxt] = False
    return order


def two_opt_pass(dist: np.ndarray, order: list[int]) -> bool:
    """One 2-opt pass in place: reverse ``order[i..j]`` where that shortens the open tour (its end
    moves freely); returns whether a move was made."""
    m, tol = len(order), MOVE_REL_TOL * (1.0 + open_length(dist, order))
    improved = False
    for i in range(1, m - 1):
        for j in range(i + 1, m):
            a, b, c = order[i - 1], order[i], order[j]
            d = order[j + 1] if j + 1 < m else None
            before = dist[a, b] + (dist[c, d] if d is not None else 0.0)
            after = dist[a, c] + (dist[b, d] if d is not None else 0.0)
            if after < before - tol:
                order[i : j + 1] = order[i : j + 1][::-1]
                improved = True
    return improved


def or_opt_pass(dist: np.ndarray, order: list[int]) -> tuple[list[int], bool]:
    """One or-opt pass: move single nodes to their cheapest other position; returns the new
    order and whether a move was made."""
    improved = False
    tol = MOVE_REL_TOL * (1.0 + open_length(dist, order))
    i = 1
    while i < len(order):
        node, rest = order[i], order[:i] + order[i + 1 :]
        saving = removal_saving(dist, order, i)
        cost, pos = cheapest_insertion(dist[node], dist, rest)
        if cost < saving - tol:
            order = [*rest[:pos], node, *rest[pos:]]
            improved = True
        i += 1
    return order, improved


def removal_saving(dist: np.ndarray, order: list[int], i: int) -> float:
    """How much shorter the open tour gets without ``order[i]`` (``i >= 1``)."""
    p, node = order[i - 1], order[i]
    if i == len(order) - 1:
        return float(dist[p, node])
    nx = order[i + 1]
    return float(dist[p, node] + dist[node, nx] - dist[p, nx])


def cheapest_insertion(to_node: np.ndarray, dist: np.ndarray, order: list[int]) -> tuple[float, int]:
    """Cheapest insertion of one node into the open tour ``order`` (never before the start):
    ``(added length, position)``; ``to_node[j]`` is the node's distance to tour node ``j``."""
    o = np.asarray(order, dtype=int)
    added = np.append(to_node[o[:-1]] + to_node[o[1:]] - dist[o[:-1], o[1:]], to_node[o[-1]])
    pos = int(np.argmin(added))
    return float(added[pos]), pos + 1


def improve_tour(dist: np.ndarray, order: list[int], max_passes: int) -> list[int]:
    """2-opt and or-opt passes until neither improves (at most ``max_passes`` of each)."""
    for _ in range(max_passes):
        improved = two_opt_pass(dist, order)
        order, moved = or_opt_pass(dist, order)
        if not (improved or moved):
            break
    return order


# ---------------------------------------------------------------------- greedy method
def route_greedy(seen: np.ndarray, costs: PoolCosts, candidates: np.ndarray, needed: int, fixed_cost: float,
                 max_passes: int, rng: np.random.Generator | None = None, noise: float = 0.0) -> list[int]:
    """Greedy set cover, then nearest neighbour + 2-opt + or-opt; pool indices, start first."""
    chosen = np.array(greedy_cover(seen, costs, candidates, needed, fixed_cost, rng, noise), dtype=int)
    dist = costs(chosen, chosen)
    return [int(chosen[k]) for k in improve_tour(dist, nearest_neighbour_tour(dist), max_passes)]


# ---------------------------------------------------------------------- cover search
class CoverSearch:
    """The covering-tour local search of :attr:`RouteMethod.COVER_SEARCH` over one candidate set.

    Parameters
    ----------
    seen
        Seen sets ``(C_pool, P)`` of the whole pool.
    costs
        Leg-cost estimates between pool indices.
    candidates
        Pool indices the route may use, the start first.
    needed
        Points the route should cover (the start's included); capped at what the candidates
        can cover together.
    fixed_cost
        Cost added to every candidate's insertion cost in the constructive step (metric units).
    max_passes
        2-opt / or-opt passes after every move, at most.
    """

    def __init__(self, seen: np.ndarray, costs: PoolCosts, candidates: np.ndarray, needed: int,
                 fixed_cost: float, max_passes: int) -> None:
        self.pool_index = np.asarray(candidates, dtype=int)
        self.seen = seen[self.pool_index]
        self.seen_f = self.seen.astype(np.float32)
        self._costs = costs
        self.target = min(needed, int(self.seen.any(axis=0).sum()))
        self.fixed_cost, self.max_passes = fixed_cost, max_passes
        self._cols: dict[int, np.ndarray] = {}
        self.moves = 0

    # ---------------------------------------------------------- helpers (local indices)
    def column(self, node: int) -> np.ndarray:
        """Estimated costs ``(C,)`` from every candidate to local candidate ``node`` (cached)."""
        col = self._cols.get(node)
        if col is None:
            col = self._costs(self.pool_index, self.pool_index[node : node + 1])[:, 0]
            self._cols[node] = col
        return col

    def tour_matrix(self, order: list[int]) -> np.ndarray:
        """Costs ``(C, k)`` from every candidate to the tour nodes, in tour order."""
        return np.stack([self.column(n) for n in order], axis=1)

    def node_dist(self, order: list[int]) -> tuple[np.ndarray, list[int]]:
        """The ``(k, k)`` cost matrix of the tour nodes and the tour as positions ``0..k-1``."""
        cols = self.tour_matrix(order)
        return cols[np.asarray(order)], list(range(len(order)))

    def length(self, order: list[int]) -> float:
        """Estimated length of the open tour ``order`` (local indices)."""
        dist, pos = self.node_dist(order)
        return open_length(dist, pos)

    def covered(self, order: list[int]) -> np.ndarray:
        """Points ``(P,)`` the tour's viewpoints see."""
        return self.seen[np.asarray(order)].any(axis=0)

    @staticmethod
    def insertion_costs(cols: np.ndarray, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Cheapest insertion of every candidate into a tour: ``cols`` ``(C, k)`` are the costs to
        its nodes in tour order, ``edges`` ``(k - 1,)`` its leg costs; returns the added lengths
        ``(C,)`` and the positions ``(C,)`` (``1..k``)."""
        added = np.concatenate((cols[:, :-1] + cols[:, 1:] - edges[None, :], cols[:, -1:]), axis=1)
        pos = added.argmin(axis=1)
        return added[np.arange(len(added)), pos], pos + 1

    @staticmethod
    def edges(cols: np.ndarray, order: list[int]) -> np.ndarray:
        """Leg costs ``(k - 1,)`` of the tour ``order`` whose cost columns are ``cols`` ``(C, k)``."""
        return cols[np.asarray(order[:-1], dtype=int), np.arange(1, len(order))]

    def tighten(self, order: list[int]) -> list[int]:
        """2-opt and or-opt on the tour (the start stays first)."""
        dist, pos = self.node_dist(order)
        return [order[k] for k in improve_tour(dist, pos, self.max_passes)]

    # ---------------------------------------------------------- construction
    def build(self, order: list[int] | None = None, rng: np.random.Generator | None = None,
              noise: float = 0.0) -> list[int]:
        """Greedy insertion until the target, from ``order`` (local indices, start first) or from
        the start alone; with ``rng`` and ``noise`` the scores are jittered
        (:func:`~planner.inspection.cover.jitter`), a diversified construction."""
        order = list(order) if order else [0]
        covered = self.covered(order)
        while covered.sum() < self.target:
            gain = self.seen_f @ (~covered).astype(np.float32)
            cols = self.tour_matrix(order)
            added, pos = self.insertion_costs(cols, self.edges(cols, order))
            score = np.where(gain > 0, jitter(gain / (self.fixed_cost + np.maximum(added, 0.0)), rng, noise), -1.0)
            best = int(np.argmax(score))
            if score[best] <= 0:
                break
            order.insert(int(pos[best]), best)
            covered |= self.seen[best]
        return self.tighten(order)

    # ---------------------------------------------------------- moves
    def drop_redundant(self, order: list[int]) -> tuple[list[int], bool]:
        """Drop viewpoints the target does not need, largest saving first."""
        dropped = False
        while len(order) > 1:
            counts = self.seen[np.asarray(order)].sum(axis=0)
            dist, pos = self.node_dist(order)
            best_i, best_saving = None, 0.0
            for i in range(1, len(order)):
                if int(((counts - self.seen[order[i]]) > 0).sum()) >= self.target:
                    saving = removal_saving(dist, pos, i)
                    if best_i is None or saving > best_saving:
                        best_i, best_saving = i, saving
            if best_i is None:
                break
            order = order[:best_i] + order[best_i + 1 :]
            dropped = True
        return order, dropped

    def best_move(self, order: list[int]) -> tuple[float, list[int]] | None:
        """The best replace (one viewpoint out, one candidate in) or merge (two out, one in)
        move: ``(estimated gain, new order)``, or ``None`` when none shortens the tour."""
        o = np.asarray(order)
        counts = self.seen[o].sum(axis=0)
        base_len = self.length(order)
        removals = [(i,) for i in range(1, len(order))] + [
            (i, j) for i, j in itertools.combinations(range(1, len(order)), 2) if j - i <= MERGE_SPAN]
        if not removals:
            return None
        uncovered = np.stack([(counts - self.seen[o[list(r)]].sum(axis=0)) <= 0 for r in removals], axis=1)
        new_counts = self.seen_f @ uncovered.astype(np.float32)  # (C, R)
        base_counts = (~uncovered).sum(axis=0)
        feasible = base_counts[None, :] + new_counts >= self.target - 0.5
        feasible[o, :] = False
        cols = self.tour_matrix(order)
        best: tuple[float, list[int]] | None = None
        tol = MOVE_REL_TOL * (1.0 + base_len)
        for r_idx in np.flatnonzero(feasible.any(axis=0)):
            keep = [k for k in range(len(order)) if k not in removals[r_idx]]
            reduced = [order[k] for k in keep]
            sub = cols[:, keep]
            edges = self.edges(sub, reduced)
            saving = base_len - float(edges.sum())
            added, pos = self.insertion_costs(sub, edges)
            gain = np.where(feasible[:, r_idx], saving - added, -np.inf)
            c = int(np.argmax(gain))
            if gain[c] > tol and (best is None or gain[c] > best[0]):
                best = (float(gain[c]), [*reduced[: pos[c]], c, *reduced[pos[c]:]])
        return best

    def search(self, order: list[int], max_moves: int, deadline: Deadline | None) -> list[int]:
        """Drop, replace and merge moves (each followed by 2-opt / or-opt) until none improves,
        ``max_moves`` were made, or the deadline expires."""
        order, _ = self.drop_redundant(order)
        while self.moves < max_moves and not (deadline is not None and deadline.expired()):
            move = self.best_move(order)
            if move is None:
                break
            self.moves += 1
            order, _ = self.drop_redundant(self.tighten(move[1]))
        return order

    def to_pool(self, order: list[int]) -> list[int]:
        """Local indices -> pool indices."""
        return [int(self.pool_index[k]) for k in order]

    def to_local(self, pool_order: list[int]) -> list[int]:
        """Pool indices -> local indices (nodes not among the candidates are left out; the start
        stays first)."""
        where = {int(p): k for k, p in enumerate(self.pool_index)}
        return [0] + [where[p] for p in pool_order[1:] if p in where and where[p] != 0]


def route_cover_search(seen: np.ndarray, costs: PoolCosts, candidates: np.ndarray, needed: int,
                       fixed_cost: float, max_passes: int, max_moves: int, warm: list[int] | None = None,
                       deadline: Deadline | None = None, rng: np.random.Generator | None = None,
                       noise: float = 0.0) -> list[int]:
    """Covering-tour local search from a greedy-insertion tour (its scores jittered by ``noise``
    with ``rng``: a diversified start, see :meth:`CoverSearch.build`) and, if given, from the
    warm route ``warm`` (pool indices, start first, repaired to the target); the shorter result
    in pool indices, start first."""
    cs = CoverSearch(seen, costs, candidates, needed, fixed_cost, max_passes)
    starts = [cs.build(rng=rng, noise=noise)]
    if warm:
        starts.append(cs.build(cs.to_local(warm)))
    results = [cs.search(s, max_moves, deadline) for s in starts]
    lengths = [cs.length(r) for r in results]
    best = results[int(np.argmin(lengths))]
    log.debug("cover search: %d moves, %d viewpoints, estimated length %.3f", cs.moves, len(best) - 1, min(lengths))
    return cs.to_pool(best)
