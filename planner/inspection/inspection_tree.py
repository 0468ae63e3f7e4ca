"""The inspection RRT's tree: vertices that carry the set of points seen on the way from the root.

Each vertex holds a configuration and ``I(v)``, the inspection points seen from some vertex on
the tree path root -> v, as a Python-int bitset (bit ``i`` = point ``i``). A vertex ``x``
hanging from ``p`` gets ``I(x) = I(p) | seen(x)``. The *best* vertex has the most points, then
the lowest cost-to-come, priced in the tree's cost metric (the problem's
:attr:`~planner.core.problem.Problem.cost_metric`; it need not be the metric of the
nearest-vertex queries).
"""

from __future__ import annotations

import math
from enum import Enum

import numpy as np

from planner.core.metrics import Metric, distance
from planner.motion.space_information import SpaceInformation
from planner.motion.tree import SearchTree


class Rewire(str, Enum):
    """Rewiring of the ``ceil(log n)`` nearest vertices after each addition."""

    #: No rewiring.
    NONE = "none"
    #: Re-parent a neighbour when the path through the new vertex is strictly shorter and sees
    #: at least as many points.
    V1 = "v1"
    #: As V1, and also re-parent a leaf whose path through the new vertex sees strictly more.
    V2 = "v2"


def bits_of(seen_row: np.ndarray) -> int:
    """Bitset (Python int, bit i = point i) of a boolean row ``(P,)``."""
    return int.from_bytes(np.packbits(seen_row, bitorder="little").tobytes(), "little")


def mask_of(bits: int, n: int) -> np.ndarray:
    """Boolean row ``(n,)`` of a bitset (the inverse of :func:`bits_of`)."""
    raw = np.frombuffer(bits.to_bytes((n + 7) // 8, "little"), dtype=np.uint8)
    return np.unpackbits(raw, bitorder="little")[:n].astype(bool)


def indices_of(bits: int) -> list[int]:
    """Point indices of a bitset, ascending."""
    out, i = [], 0
    while bits:
        if bits & 1:
            out.append(i)
        bits >>= 1
        i += 1
    return out


class InspectionTree:
    """A :class:`SearchTree` plus per-vertex seen sets, counts and costs-to-come.

    Parameters
    ----------
    si
        The run's state space, checkers and sampler.
    metric
        Metric of the nearest-vertex queries.
    root
        Root configuration ``(n,)`` (radians).
    root_bits
        Points already seen at the root (bitset).
    cost_metric
        Metric of the costs-to-come (the problem's cost metric; units of that metric).
    """

    def __init__(self, si: SpaceInformation, metric: Metric, root: np.ndarray, root_bits: int,
                 cost_metric: Metric = Metric.JOINTS) -> None:
        self.si = si
        self.cost_metric = Metric(cost_metric)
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
        """Add a chain of vertices hanging from ``parent``; returns their indices.

        ``seen_bits[k]`` is the bitset of the points seen from ``qs[k]`` itself.
        """
        qs = np.atleast_2d(np.asarray(qs, dtype=float))
        froms = np.vstack((self.tree.configs[parent][None], qs[:-1]))
        steps = np.atleast_1d(distance(self.si.arm, froms, qs, self.cost_metric))
        idx = self.tree.add_chain(qs, parent)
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
        near = self._rewire_candidates(v)
        if not len(near):
            return 0
        q = self.tree.configs[v]
        ok = self.si.motions_valid(np.repeat(q[None], len(near), axis=0), self.tree.configs[near])
        d = np.atleast_1d(distance(self.si.arm, q, self.tree.configs[near], self.cost_metric))
        moved = 0
        for u, good, d_u in zip(near.tolist(), ok.tolist(), d.tolist()):
            if not good or self._is_ancestor(u, v):
                continue
            new_cost = self.cost[v] + d_u
            new_bits = self.bits[v] | seen_of[u]
            new_count = new_bits.bit_count()
            shorter = new_cost < self.cost[u] and new_count >= self.count[u]
            leaf_more = variant is Rewire.V2 and not self.children[u] and new_count > self.count[u]
            if shorter or leaf_more:
                self._reparent(u, v)
                self._refresh(u, new_cost, new_bits, seen_of)
                moved += 1
        return moved

    def _rewire_candidates(self, v: int) -> np.ndarray:
        """The ``ceil(log n)`` nearest vertices of ``v`` in the nearest-vertex metric (its parent
        and itself excluded), nearest first."""
        n = len(self.tree)
        k = max(1, math.ceil(math.log(n))) if n > 1 else 0
        if k == 0:
            return np.zeros(0, dtype=int)
        d = self.tree.distances_to_all(v)
        d[v] = math.inf
        d[self.tree.parents[v]] = math.inf
        near = np.argsort(d, kind="stable")[:k]
        return near[np.isfinite(d[near])]

    def _reparent(self, u: int, v: int) -> None:
        """Hang ``u`` from ``v`` (bookkeeping only; :meth:`_refresh` updates the figures)."""
        old = int(self.tree.parents[u])
        self.children[old].remove(u)
        self.children[v].append(u)
        self.tree.set_parent(u, v)

    def _is_ancestor(self, u: int, v: int) -> bool:
        """Whether ``u`` lies on the tree path root -> ``v``."""
        i = v
        while i >= 0:
            if i == u:
                return True
            i = int(self.tree.parents[i])
        return False

    def _refresh(self, u: int, cost: float, bits: int, seen_of: dict[int, int]) -> None:
        """Set ``u``'s cost and set and propagate them to its subtree (each vertex below keeps
        the points seen from its own configuration), then update the best vertex."""
        delta = cost - self.cost[u]
        stack = [(u, bits)]
        subtree = []
        while stack:
            w, b = stack.pop()
            subtree.append(w)
            self.bits[w] = b
            self.count[w] = b.bit_count()
            self.cost[w] = cost if w == u else self.cost[w] + delta
            for c in self.children[w]:
                stack.append((c, b | seen_of[c]))
        if self.best in subtree:  # the best may have lost points: search every vertex
            self.best = max(range(len(self.tree)), key=lambda i: (self.count[i], -self.cost[i]))
            return
        for w in subtree:  # only the subtree changed
            if self._better(w, self.best):
                self.best = w

    def path_to(self, v: int) -> np.ndarray:
        """Configurations ``(k, n)`` of the tree path root -> ``v``."""
        return self.tree.path_to(v)
