"""k-nearest neighbours of arm configurations under a planning metric, with a k-d tree.

``cspace`` is the Euclidean distance on the joint torus, which a k-d tree with a periodic box
searches directly and exactly; ``joints`` and ``ee`` are no Minkowski distance, but each has a
Euclidean *embedding* whose distance never exceeds it (and is within a small factor of it):

``joints``
    the positions of joints 1..n (end effector included), flattened: the Euclidean norm of the
    stacked differences is at most the metric, the sum of their norms;
``ee``
    the end-effector position: the embedding distance *is* the metric;
``cspace``
    no embedding needed: the tree searches the joint torus itself (:class:`CspaceIndex`: free
    joints periodic, a limited joint in a period longer than twice its range), which is exact.

For ``joints`` and ``ee``, :meth:`NeighbourIndex.nearest` asks the tree (``scipy.spatial.cKDTree``)
for ``CANDIDATE_FACTOR * k`` candidates by embedding distance, ranks them by the true metric and
keeps the best ``k``: exact for ``ee``; for ``joints`` the true ``k`` nearest among the candidates
(an exact search would need about 2^4 times more candidates in four joints, because the embedding
can undershoot the metric by up to ``sqrt(n)``; see ``scripts/bench_prm.py --recall`` for the
measured recall). Distances, and so edge weights, are always the true metric.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from planner.core.arm import Arm
from planner.core.metrics import Metric, joint_delta

#: Candidates asked of the k-d tree per wanted neighbour before the exact re-ranking (1.5: a
#: recall of about 0.94 of the true 10 nearest among 250 nodes of cluttered_motion, against 0.98
#: with 2, for a quarter less tree time).
CANDIDATE_FACTOR = 1.5


class MetricKeys:
    """The Euclidean embedding of a metric and the metric computed from it.

    Parameters
    ----------
    arm
        The arm (forward kinematics, which joints wrap).
    metric
        The planning metric.
    """

    def __init__(self, arm: Arm, metric: Metric) -> None:
        self.arm, self.metric = arm, Metric(metric)
        self._free = ~arm.limited

    def keys(self, q: np.ndarray) -> np.ndarray:
        """Embedding ``(B, D)`` of configurations ``(B, n)``."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        if self.metric is Metric.CSPACE:
            free = q[:, self._free]
            return np.hstack((np.cos(free), np.sin(free), q[:, ~self._free]))
        pts = self.arm.joint_positions(q)[:, 1:, :]
        if self.metric is Metric.EE:
            return pts[:, -1, :].copy()
        return pts.reshape(len(q), -1)

    def true_distance(self, qa: np.ndarray | None, ka: np.ndarray | None, qb: np.ndarray | None,
                      kb: np.ndarray | None) -> np.ndarray:
        """The metric between configurations (``qa``, ``qb``) with keys (``ka``, ``kb``); broadcasts.

        ``cspace`` needs only the configurations, ``joints`` and ``ee`` only the keys.
        """
        if self.metric is Metric.CSPACE:
            d = joint_delta(self.arm, qa, qb)
            return np.sqrt((d * d).sum(axis=-1))
        sq = ka - kb
        sq *= sq  # squared coordinate differences: np.hypot is several times slower
        if self.metric is Metric.EE:
            return np.sqrt(sq[..., 0] + sq[..., 1])
        return np.sqrt(sq[..., 0::2] + sq[..., 1::2]).sum(axis=-1)


class CspaceIndex:
    """Nearest configurations in the ``cspace`` metric: a KD-tree on a torus (free joints wrap
    with period 2 pi; a limited joint's period is more than twice its range, so it never wraps).

    Parameters
    ----------
    arm
        Supplies which joints are limited and their limits.
    configs
        The configurations ``(N, n)`` to search (radians; limited joints inside their limits).
    """

    def __init__(self, arm: Arm, configs: np.ndarray) -> None:
        limited = arm.limited
        span = np.where(limited, arm.upper - arm.lower, 0.0)
        self._offset = np.where(limited, -np.where(limited, arm.lower, 0.0), np.pi)
        self._box = np.where(limited, 2.0 * span + 1.0, 2.0 * np.pi)
        self.tree = cKDTree(self._map(configs), boxsize=self._box)

    def _map(self, qs: np.ndarray) -> np.ndarray:
        x = np.mod(np.atleast_2d(qs) + self._offset, self._box)
        return np.where(x >= self._box, 0.0, x)  # mod of a tiny negative rounds up to the period itself

    def query(self, qs: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Distances and indices ``(M, k)`` of the ``k`` nearest configurations to each of ``qs``
        ``(M, n)`` (nearest first; ``inf`` and ``N`` where there are fewer than ``k``)."""
        d, idx = self.tree.query(self._map(qs), k=k)
        return d.reshape(len(d), -1), idx.reshape(len(idx), -1)


class NeighbourIndex:
    """A k-d tree over fixed configurations answering k-nearest-neighbour queries.

    Parameters
    ----------
    keys
        The metric and its embedding.
    configs
        Indexed configurations ``(N, n)`` (radians).
    """

    def __init__(self, keys: MetricKeys, configs: np.ndarray) -> None:
        self.metric_keys = keys
        self.configs = np.asarray(configs, dtype=float)
        #: ``cspace``: the exact torus tree (no embedding keys needed).
        self.torus = CspaceIndex(keys.arm, self.configs) if keys.metric is Metric.CSPACE and len(self.configs) else None
        embed = len(self.configs) and self.torus is None
        self.keys = keys.keys(self.configs) if embed else np.zeros((0, 2))
        self.tree = cKDTree(self.keys) if embed else None

    def __len__(self) -> int:
        return len(self.configs)

    def distances(self, q: np.ndarray, keys: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """Metric from query rows ``q`` ``(B, n)`` (keys ``(B, D)``) to indexed points ``idx`` ``(B, m)``."""
        if self.metric_keys.metric is Metric.CSPACE:
            return self.metric_keys.true_distance(q[:, None, :], None, self.configs[idx], None)
        return self.metric_keys.true_distance(None, keys[:, None, :], None, self.keys[idx])

    def nearest(self, q: np.ndarray, k: int, self_rows: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The ``k`` nearest indexed points of each query row among its embedding candidates, nearest
        first (ties in the tree's order).

        Parameters
        ----------
        q
            Query configurations ``(B, n)``.
        k
            Neighbours wanted per row.
        self_rows
            For queries that are indexed points themselves: their indices ``(B,)`` (``q`` must be
            ``configs[self_rows]``); a point is not its own neighbour.

        Returns
        -------
        (numpy.ndarray, numpy.ndarray)
            Indices ``(B, k')`` and metric distances ``(B, k')``, ``k' = min(k, N - excluded)``;
            fewer than ``k'`` real neighbours are padded with distance ``inf``.
        """
        q = np.atleast_2d(np.asarray(q, dtype=float))
        n_excl = 0 if self_rows is None else 1
        k = min(k, len(self) - n_excl)
        if k <= 0 or (self.tree is None and self.torus is None):
            return np.zeros((len(q), 0), dtype=np.int64), np.zeros((len(q), 0))
        if self.torus is not None:  # exact: k (and the query point itself) are enough
            keys = q
            idx = self.torus.query(q, k + n_excl)[1].astype(np.int64)
        else:
            keys = self.metric_keys.keys(q) if self_rows is None else self.keys[self_rows]
            kc = min(len(self), math.ceil(k * CANDIDATE_FACTOR) + n_excl)
            idx = self.tree.query(keys, k=kc)[1].reshape(len(q), kc).astype(np.int64)
        d = self.distances(q, keys, idx)
        if self_rows is not None:
            d[idx == np.asarray(self_rows)[:, None]] = np.inf
        order = np.argsort(d, axis=1, kind="stable")[:, :k]  # ties: the tree's order
        best, best_d = np.take_along_axis(idx, order, 1), np.take_along_axis(d, order, 1)
        return best, best_d
