"""The workspace: an axis-aligned rectangle of bounds and polygon obstacles (closed sets)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from planner.core.geometry import point_segment_dist2, points_in_polygon, segments_intersect


def open_ring(vertices: Sequence[Sequence[float]] | np.ndarray) -> np.ndarray:
    """Vertices of a polygon ring as ``(k, 2)`` floats without a repeated closing vertex.

    A ring may be given open or closed (first vertex repeated); both mean the same polygon.
    """
    ring = np.asarray(vertices, dtype=float).reshape(-1, 2)
    if len(ring) >= 2 and np.array_equal(ring[0], ring[-1]):
        ring = ring[:-1]
    return ring


@dataclass(frozen=True, eq=False)
class World:
    """Rectangle bounds and polygon obstacles.

    Parameters
    ----------
    bounds
        ``(xmin, ymin, xmax, ymax)`` (workspace units); points on the border are inside.
    obstacles
        Polygon rings, each ``(k, 2)`` with ``k >= 3``, open or closed. Obstacles are closed
        sets: touching one counts as a collision.
    """

    bounds: tuple[float, float, float, float]
    obstacles: tuple[np.ndarray, ...] = ()
    #: Edge start points ``(E, 2)``, all obstacles concatenated ring by ring.
    edge_a: np.ndarray = field(init=False, repr=False)
    #: Edge end points ``(E, 2)``.
    edge_b: np.ndarray = field(init=False, repr=False)
    #: Obstacle index of every edge ``(E,)``.
    edge_owner: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        xmin, ymin, xmax, ymax = (float(v) for v in self.bounds)
        if not (xmin < xmax and ymin < ymax):
            raise ValueError(f"bounds need xmin < xmax and ymin < ymax, got {self.bounds}")
        object.__setattr__(self, "bounds", (xmin, ymin, xmax, ymax))
        rings = tuple(open_ring(r) for r in self.obstacles)
        for i, r in enumerate(rings):
            if len(r) < 3:
                raise ValueError(f"obstacle {i} has {len(r)} distinct vertices; at least 3 needed")
        object.__setattr__(self, "obstacles", rings)
        if rings:
            a = np.concatenate(rings)
            b = np.concatenate([np.roll(r, -1, axis=0) for r in rings])
            owner = np.concatenate([np.full(len(r), i) for i, r in enumerate(rings)])
        else:
            a = b = np.zeros((0, 2))
            owner = np.zeros(0, dtype=int)
        object.__setattr__(self, "edge_a", a)
        object.__setattr__(self, "edge_b", b)
        object.__setattr__(self, "edge_owner", owner)

    @property
    def n_edges(self) -> int:
        """Total number of obstacle edges."""
        return len(self.edge_a)

    @property
    def size(self) -> tuple[float, float]:
        """Width and height of the bounds (workspace units)."""
        xmin, ymin, xmax, ymax = self.bounds
        return xmax - xmin, ymax - ymin

    def in_bounds(self, points: np.ndarray) -> np.ndarray:
        """Whether points ``(..., 2)`` lie inside the bounds (border included)."""
        p = np.asarray(points, dtype=float)
        xmin, ymin, xmax, ymax = self.bounds
        return (p[..., 0] >= xmin) & (p[..., 0] <= xmax) & (p[..., 1] >= ymin) & (p[..., 1] <= ymax)

    def in_obstacle(self, points: np.ndarray) -> np.ndarray:
        """Whether points ``(..., 2)`` lie in any obstacle (boundary included)."""
        p = np.asarray(points, dtype=float)
        inside = np.zeros(p.shape[:-1], dtype=bool)
        for ring in self.obstacles:
            inside |= points_in_polygon(p, ring)
        if self.n_edges:
            on_edge = point_segment_dist2(p[..., None, :], self.edge_a, self.edge_b) == 0.0
            inside |= on_edge.any(axis=-1)
        return inside

    def segments_blocked(self, p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
        """Whether closed segments ``p0 -> p1`` (``(..., 2)`` each) touch any obstacle."""
        p0 = np.asarray(p0, dtype=float)
        p1 = np.asarray(p1, dtype=float)
        if not self.n_edges:
            return np.zeros(np.broadcast_shapes(p0.shape, p1.shape)[:-1], dtype=bool)
        hit = segments_intersect(p0[..., None, :], p1[..., None, :], self.edge_a, self.edge_b)
        # A segment meeting no edge lies wholly inside or wholly outside each obstacle.
        return hit.any(axis=-1) | self.in_obstacle(p0)
