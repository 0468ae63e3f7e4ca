"""A leg planner with true leg costs: a roadmap whose nodes are the configurations it is asked about.

:class:`RoadmapLegs` implements :class:`planner.inspection.legs.LegPlanner`. Every configuration
that reaches :meth:`RoadmapLegs.costs` or :meth:`RoadmapLegs.quick` and is not a node yet becomes
one: it is joined to its ``neighbours`` nearest nodes (the problem's cost metric,
:class:`planner.motion.neighbours.NeighbourIndex`) by the direct motions that are valid — all
new edges of a call checked in ONE certified motion check. A leg's cost is then its shortest-path
length in the roadmap (``inf`` between components), or with ``blend < 1`` an estimate between
that and the straight-line length (shortcutting later removes much of a roadmap path's detour),
and the leg itself is that shortest path, every motion already certified. Legs between
components fall back to the wrapped leg planner (default
:class:`~planner.inspection.legs.DirectOrConnect`); a path it finds becomes an edge, joining the
two components. :meth:`RoadmapLegs.add_path` takes a whole valid path in (the tour's best path).

For the viewpoint tour the nodes are its candidate viewpoints, so routing runs on roadmap costs
and a route is valid by construction. (A general PRM from :mod:`planner.motion` can take its
place through the same protocol.)
"""

from __future__ import annotations

import itertools
import logging

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import connected_components, dijkstra

from planner.core.budget import Deadline
from planner.core.config_ids import ConfigIds
from planner.core.metrics import distance
from planner.core.problem import Problem
from planner.inspection.legs import LegPlanner
from planner.motion.neighbours import MetricKeys, NeighbourIndex

log = logging.getLogger(__name__)

#: Nearest nodes every new node is joined to (when the direct motion is valid).
DEFAULT_NEIGHBOURS = 6
#: The first node (the tour's start) is joined to this many nearest nodes: every route starts
#: there, so its component matters most.
FIRST_NODE_NEIGHBOURS = 40
#: After nodes are added, every node of the first node's component, when that is not the
#: largest, is also tried against its this many nearest nodes of the largest component (nearest
#: neighbours alone leave dense clusters, e.g. samples around the start, cut off).
BRIDGE_NEIGHBOURS = 3


class RoadmapLegs:
    """A roadmap over the configurations asked about (see the module docstring).

    Parameters
    ----------
    problem
        Supplies the arm, the motion checker and the cost metric.
    fallback
        The leg planner for legs between components (its ``costs`` are not used).
    neighbours
        Nearest nodes every new node is joined to.
    blend
        A leg's estimate is its straight-line length plus this fraction of the roadmap's detour
        (shortest-path length minus straight-line length; ``1``: the shortest-path length).

    Attributes
    ----------
    edges_checked, edges_added
        Direct motions checked, and found valid, when nodes were added.
    """

    def __init__(self, problem: Problem, fallback: LegPlanner, neighbours: int = DEFAULT_NEIGHBOURS,
                 blend: float = 1.0) -> None:
        self.problem, self.fallback = problem, fallback
        self.use_neighbours(neighbours)
        if not 0.0 <= blend <= 1.0:
            raise ValueError(f"blend must be a fraction in [0, 1], got {blend}")
        self.blend = blend
        #: Every leg is a shortest path of the roadmap, whose costs price it (with ``blend < 1``
        #: as the same estimate the routing chose it by).
        self.prices_planned_legs = True
        self.nodes = np.zeros((0, problem.arm.n_joints))
        self._keys = MetricKeys(problem.arm, problem.cost_metric)
        self._index = ConfigIds()
        self._rows: list[np.ndarray] = []
        self._cols: list[np.ndarray] = []
        self._weights: list[np.ndarray] = []
        self._graph: csr_matrix | None = None
        self._dist: dict[int, np.ndarray] = {}
        self._pred: dict[int, np.ndarray] = {}
        #: Edges found by the fallback planner: ``(low id, high id) -> waypoints low -> high``.
        self._bridges: dict[tuple[int, int], np.ndarray] = {}
        self.edges_checked = self.edges_added = 0

    def __len__(self) -> int:
        return len(self.nodes)

    def use_neighbours(self, neighbours: int) -> None:
        """Join the nodes added from now on to ``neighbours`` nearest nodes (the nodes already
        in keep their edges, and gain those of the new nodes)."""
        if neighbours < 1:
            raise ValueError(f"neighbours must be >= 1, got {neighbours}")
        self.neighbours = neighbours

    @property
    def searched(self) -> int:
        """Legs the fallback planner found by a search (its counter)."""
        return self.fallback.searched

    @property
    def time_capped(self) -> int:
        """Fallback searches stopped by a time cap (its counter)."""
        return self.fallback.time_capped

    # ------------------------------------------------------------------ nodes and edges
    def node_ids(self, configs: np.ndarray) -> np.ndarray:
        """Node ids ``(k,)`` of configurations ``(k, n)``, adding the new ones (and their edges)."""
        configs = np.atleast_2d(np.asarray(configs, dtype=float))
        ids, fresh = self._index.intern(configs)
        if len(fresh):
            self._add(configs[fresh])
        return ids

    def _add(self, new: np.ndarray) -> None:
        """Append nodes and join each to its nearest nodes by the valid direct motions."""
        first = len(self.nodes)
        self.nodes = np.vstack((self.nodes, new))
        if len(self.nodes) < 2:
            return
        ids = first + np.arange(len(new))
        want = np.where(ids == 0, FIRST_NODE_NEIGHBOURS, self.neighbours)
        src, dst = self._nearest_pairs(new, ids, want)
        self._try_edges(src, dst)
        self._bridge()

    def _nearest_pairs(self, new: np.ndarray, ids: np.ndarray, want: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Node pairs ``(src, dst)`` joining every new node ``ids[k]`` to its ``want[k]`` nearest
        other nodes (:class:`planner.motion.neighbours.NeighbourIndex`); each pair once."""
        near, d = NeighbourIndex(self._keys, self.nodes).nearest(new, int(want.max()), self_rows=ids)
        k = near.shape[1]
        keep = np.isfinite(d) & (np.arange(k)[None, :] < want[:, None])
        src, dst = np.repeat(ids, k)[keep.ravel()], near.ravel()[keep.ravel()]
        pairs = np.unique(np.stack((np.minimum(src, dst), np.maximum(src, dst)), axis=1), axis=0)
        return pairs[:, 0], pairs[:, 1]

    def _try_edges(self, src: np.ndarray, dst: np.ndarray) -> None:
        """Check the direct motions ``src[k] -> dst[k]`` in one call; add the valid ones as edges."""
        if not len(src):
            return
        ok = self.problem.motion.motions_valid(self.nodes[src], self.nodes[dst])
        self.edges_checked += len(src)
        arm, metric = self.problem.arm, self.problem.cost_metric
        self._edges(src[ok], dst[ok], distance(arm, self.nodes[src[ok]], self.nodes[dst[ok]], metric))

    def _bridge(self) -> None:
        """Try the first node's component against its nearest nodes in the largest component."""
        _, labels = connected_components(self.graph(), directed=False)
        largest = np.bincount(labels).argmax()
        if labels[0] == largest:
            return
        outside, inside = np.flatnonzero(labels == labels[0]), np.flatnonzero(labels == largest)
        near = NeighbourIndex(self._keys, self.nodes[inside]).nearest(self.nodes[outside], BRIDGE_NEIGHBOURS)[0]
        self._try_edges(np.repeat(outside, near.shape[1]), inside[near.ravel()])

    def graph(self) -> csr_matrix:
        """The roadmap as a sparse symmetric-use adjacency matrix (edge weights: metric lengths)."""
        if self._graph is None:
            n = len(self.nodes)
            rows = np.concatenate(self._rows) if self._rows else np.zeros(0, dtype=int)
            cols = np.concatenate(self._cols) if self._cols else np.zeros(0, dtype=int)
            w = np.concatenate(self._weights) if self._weights else np.zeros(0)
            self._graph = coo_matrix((w, (rows, cols)), shape=(n, n)).tocsr()
        return self._graph

    def _edges(self, src: np.ndarray, dst: np.ndarray, weight: np.ndarray) -> None:
        """Add undirected edges; forget the shortest paths computed so far."""
        if len(src):
            self._rows.append(src)
            self._cols.append(dst)
            self._weights.append(np.maximum(weight, np.finfo(float).tiny))  # 0 would mean "no edge"
            self.edges_added += len(src)
        self._graph = None
        self._dist.clear()
        self._pred.clear()

    def _shortest(self, node: int) -> tuple[np.ndarray, np.ndarray]:
        """Shortest-path lengths and predecessors from ``node`` to every node (cached)."""
        if node not in self._dist:
            dist, pred = dijkstra(self.graph(), directed=False, indices=node, return_predecessors=True)
            self._dist[node], self._pred[node] = dist, pred
        return self._dist[node], self._pred[node]

    def _path(self, i: int, j: int) -> np.ndarray | None:
        """The shortest roadmap path from node ``i`` to node ``j`` (waypoints), or ``None``."""
        dist, pred = self._shortest(i)
        if not np.isfinite(dist[j]):
            return None
        chain = [j]
        while chain[-1] != i:
            chain.append(int(pred[chain[-1]]))
        chain.reverse()
        if not self._bridges:
            return self.nodes[chain]
        pieces = [self.nodes[chain[:1]]]
        for u, v in itertools.pairwise(chain):
            bridge = self._bridges.get((min(u, v), max(u, v)))
            if bridge is None:
                pieces.append(self.nodes[[v]])
            else:
                pieces.append((bridge if u < v else bridge[::-1])[1:])
        return np.vstack(pieces)

    def add_path(self, path: np.ndarray) -> bool:
        """Make a valid path's waypoints nodes and its motions edges (the caller vouches for them:
        every motion certified), so shortest paths can follow it; returns ``True``."""
        ids = self.node_ids(path)
        pairs = np.unique(np.sort(np.stack((ids[:-1], ids[1:]), axis=1), axis=1), axis=0)  # a motion once
        src, dst = pairs[:, 0], pairs[:, 1]
        graph = self.graph()
        known = (np.asarray(graph[src, dst]).ravel() != 0) | (np.asarray(graph[dst, src]).ravel() != 0)
        new = (src != dst) & ~known  # an edge twice would sum its weights
        arm, metric = self.problem.arm, self.problem.cost_metric
        self._edges(src[new], dst[new], distance(arm, self.nodes[src[new]], self.nodes[dst[new]], metric))
        return True

    # ------------------------------------------------------------------ the protocol
    def costs(self, sources: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """Leg estimates ``(k, m)``: the straight-line length plus ``blend`` times the roadmap's
        detour (``blend = 1``: the shortest-path length); ``inf`` between components."""
        src, dst = self.node_ids(sources), self.node_ids(targets)
        if len(src) <= len(dst):
            r = np.stack([self._shortest(int(s))[0][dst] for s in src]) if len(src) else np.zeros((0, len(dst)))
        else:
            r = np.stack([self._shortest(int(t))[0][src] for t in dst], axis=1)
        if self.blend == 1.0:
            return r
        arm, metric = self.problem.arm, self.problem.cost_metric
        finite = np.isfinite(r)
        d = np.minimum(distance(arm, self.nodes[src][:, None, :], self.nodes[dst][None, :, :], metric), r)
        return np.where(finite, d + self.blend * (np.where(finite, r, d) - d), r)

    def quick(self, sources: np.ndarray, targets: np.ndarray) -> list[np.ndarray | None]:
        """Roadmap paths where the two ends share a component, else ``None``."""
        src, dst = self.node_ids(sources), self.node_ids(targets)
        return [self._path(int(i), int(j)) for i, j in zip(src, dst)]

    def connect(self, a: np.ndarray, b: np.ndarray, deadline: Deadline) -> np.ndarray | None:
        """The roadmap path, else the fallback's leg (which then joins the two components)."""
        i, j = (int(x) for x in self.node_ids(np.vstack((a, b))))
        path = self._path(i, j)
        if path is not None:
            return path
        path = self.fallback.connect(a, b, deadline)
        if path is not None:
            self._edges(np.array([i]), np.array([j]), np.array([self.problem.path_cost(path)]))
            self._bridges[(min(i, j), max(i, j))] = path if i < j else path[::-1]
        return path
