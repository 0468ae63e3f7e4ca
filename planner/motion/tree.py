"""A growing search tree over preallocated numpy arrays, with brute-force nearest neighbours.

Each vertex stores its configuration, its parent and the *key* its metric compares, so a
nearest-neighbour query is one vectorised expression over all vertices:

``joints``
    the positions of joints 1..n (end effector included): the distance is the sum of the
    Euclidean distances between corresponding points;
``ee``
    the end-effector position alone (the same formula with one point);
``cspace``
    the configuration itself: the norm of the shortest-arc joint difference.
"""

from __future__ import annotations

import numpy as np

from planner.core.metrics import Metric
from planner.core.result import Tree
from planner.motion.space import JointSpace

#: Initial number of preallocated vertices; storage doubles when full.
INITIAL_CAPACITY = 1024
#: Floor of the extension-success estimate used by :func:`speculation_depth`.
MIN_SUCCESS_ESTIMATE = 0.02


def speculation_depth(vertices: int, iterations: int) -> int:
    """How many upcoming iterations a tree planner can precompute against its current tree.

    With ``V`` vertices and a fraction ``s`` of iterations adding one, ``K`` iterations add
    about ``s K`` vertices, each the nearest vertex of a later sample with chance about
    ``1 / V``; ``K = sqrt(2 V / s)`` keeps the expected number of invalidated precomputations
    near one per batch.
    """
    success = max(vertices / max(iterations, 1), MIN_SUCCESS_ESTIMATE)
    return 1 + int(np.sqrt(2.0 * vertices / success))


class SearchTree:
    """Vertices, parents and nearest-neighbour keys of one search tree.

    Parameters
    ----------
    space
        The configuration space (defines wrapping and the forward kinematics of the keys).
    metric
        The metric of :meth:`nearest`.
    capacity
        Vertices preallocated (grows automatically).
    """

    def __init__(self, space: JointSpace, metric: Metric = Metric.JOINTS,
                 capacity: int = INITIAL_CAPACITY) -> None:
        self.space = space
        self.metric = Metric(metric)
        self.size = 0
        n = space.dimension
        cap = max(1, int(capacity))
        self._configs = np.empty((cap, n))
        self._parents = np.empty(cap, dtype=np.int64)
        width = {Metric.JOINTS: n, Metric.EE: 1, Metric.CSPACE: n}[self.metric]
        self._kx = np.empty((cap, width))
        self._ky = np.empty((cap, width))
        self._wrap = ~space.limited

    def __len__(self) -> int:
        return self.size

    @property
    def configs(self) -> np.ndarray:
        """Vertex configurations ``(V, n)`` (a view; do not modify)."""
        return self._configs[: self.size]

    @property
    def parents(self) -> np.ndarray:
        """Parent index of every vertex ``(V,)``; roots have ``-1`` (a view)."""
        return self._parents[: self.size]

    # ------------------------------------------------------------------ keys
    def keys(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest-neighbour keys of configurations ``(B, n)``: two arrays ``(B, w)``."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        if self.metric is Metric.CSPACE:
            return q, q
        pts = self.space.arm.joint_positions(q)
        pts = pts[:, 1:, :] if self.metric is Metric.JOINTS else pts[:, -1:, :]
        return pts[..., 0], pts[..., 1]

    def _key_distance(self, ax: np.ndarray, ay: np.ndarray, bx: np.ndarray, by: np.ndarray) -> np.ndarray:
        """Distances between broadcast keys (last axis: key components)."""
        if self.metric is Metric.CSPACE:
            d = bx - ax
            d = np.where(self._wrap, (d + np.pi) % (2.0 * np.pi) - np.pi, d)
            return np.sqrt((d * d).sum(axis=-1))
        dx, dy = bx - ax, by - ay
        return np.sqrt(dx * dx + dy * dy).sum(axis=-1)

    # ------------------------------------------------------------------ growth
    def _grow(self, needed: int) -> None:
        cap = len(self._configs)
        if needed <= cap:
            return
        new_cap = max(needed, 2 * cap)
        for name in ("_configs", "_parents", "_kx", "_ky"):
            old = getattr(self, name)
            arr = np.empty((new_cap, *old.shape[1:]), dtype=old.dtype)
            arr[: self.size] = old[: self.size]
            setattr(self, name, arr)

    def add(self, q: np.ndarray, parent: int) -> int:
        """Add one vertex with parent index ``parent`` (``-1`` for a root); return its index."""
        return int(self.add_chain(np.asarray(q, dtype=float)[None, :], parent)[0])

    def add_chain(self, qs: np.ndarray, parent: int) -> np.ndarray:
        """Add vertices ``qs`` ``(k, n)`` as a chain hanging from ``parent``; return their indices.

        ``qs[0]``'s parent is ``parent``, ``qs[i]``'s is ``qs[i - 1]``.
        """
        qs = np.atleast_2d(np.asarray(qs, dtype=float))
        k = len(qs)
        s = self.size
        self._grow(s + k)
        idx = np.arange(s, s + k)
        self._configs[s : s + k] = qs
        self._parents[s] = parent
        self._parents[s + 1 : s + k] = idx[:-1]
        kx, ky = self.keys(qs)
        self._kx[s : s + k] = kx
        self._ky[s : s + k] = ky
        self.size = s + k
        return idx

    def add_roots(self, qs: np.ndarray) -> np.ndarray:
        """Add every row of ``qs`` as a root; return their indices."""
        qs = np.atleast_2d(np.asarray(qs, dtype=float))
        idx = self.add_chain(qs, -1)
        self._parents[idx] = -1
        return idx

    # ------------------------------------------------------------------ queries
    def nearest(self, q: np.ndarray) -> tuple[int, float]:
        """Index of the vertex nearest to ``q`` ``(n,)`` and its distance."""
        idx, dist = self.nearest_many(np.asarray(q, dtype=float)[None, :])
        return int(idx[0]), float(dist[0])

    def nearest_many(self, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest vertex of each query ``(K, n)``: indices ``(K,)`` and distances ``(K,)``.

        Ties go to the lowest index (the oldest vertex).
        """
        kx, ky = self.keys(qs)
        return self.nearest_keys(kx, ky)

    def nearest_keys(self, kx: np.ndarray, ky: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`nearest_many` from precomputed query keys (see :meth:`keys`)."""
        if self.size == 0:
            raise ValueError("the tree is empty")
        d = self._key_distance(self._kx[None, : self.size], self._ky[None, : self.size],
                               kx[:, None, :], ky[:, None, :])
        idx = d.argmin(axis=1)
        return idx, d[np.arange(len(idx)), idx]

    def distances_from(self, index: int, kx: np.ndarray, ky: np.ndarray) -> np.ndarray:
        """Distances from vertex ``index`` to query keys ``(K, w)``: ``(K,)``."""
        return self._key_distance(self._kx[index], self._ky[index], kx, ky)

    def min_distances_from(self, indices: np.ndarray, kx: np.ndarray, ky: np.ndarray) -> np.ndarray:
        """Distance from each query key ``(K, w)`` to the nearest of vertices ``indices``: ``(K,)``."""
        idx = np.asarray(indices, dtype=np.int64)
        d = self._key_distance(self._kx[idx][:, None], self._ky[idx][:, None], kx[None], ky[None])
        return d.min(axis=0)

    def set_parent(self, index: int, parent: int) -> None:
        """Re-parent vertex ``index`` (rewiring); the caller keeps the tree acyclic."""
        self._parents[index] = parent

    def distances_to_all(self, index: int) -> np.ndarray:
        """Distances from vertex ``index`` to every vertex ``(V,)`` (itself included, 0)."""
        return self._key_distance(self._kx[index], self._ky[index], self._kx[: self.size], self._ky[: self.size])

    def path_to(self, index: int) -> np.ndarray:
        """Configurations from the root to vertex ``index``, root first: ``(k, n)``."""
        chain = []
        i = int(index)
        while i >= 0:
            chain.append(i)
            i = int(self._parents[i])
        return self._configs[chain[::-1]].copy()

    def to_tree(self) -> Tree:
        """A copy as a :class:`planner.core.result.Tree` (for results and pictures)."""
        return Tree(configs=self.configs.copy(), parents=self.parents.copy())
