"""Vectorised planar segment primitives (closed segments, broadcasting over leading axes).

Points are arrays whose last axis has length 2. Every predicate treats segments as closed
sets: touching counts as intersecting.
"""

from __future__ import annotations

import numpy as np


def cross(ax: np.ndarray, ay: np.ndarray, bx: np.ndarray, by: np.ndarray) -> np.ndarray:
    """z-component of the 2-D cross product ``a x b``."""
    return ax * by - ay * bx


def segments_intersect(p1: np.ndarray, p2: np.ndarray, q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Whether closed segments ``p1p2`` and ``q1q2`` share a point.

    The orientation test decides every non-collinear case; the bounding-box overlap
    settles the collinear (and degenerate, zero-length) ones.
    """
    p1, p2, q1, q2 = (np.asarray(v, dtype=float) for v in (p1, p2, q1, q2))
    rx, ry = p2[..., 0] - p1[..., 0], p2[..., 1] - p1[..., 1]
    sx, sy = q2[..., 0] - q1[..., 0], q2[..., 1] - q1[..., 1]
    d1 = cross(sx, sy, p1[..., 0] - q1[..., 0], p1[..., 1] - q1[..., 1])
    d2 = cross(sx, sy, p2[..., 0] - q1[..., 0], p2[..., 1] - q1[..., 1])
    d3 = cross(rx, ry, q1[..., 0] - p1[..., 0], q1[..., 1] - p1[..., 1])
    d4 = cross(rx, ry, q2[..., 0] - p1[..., 0], q2[..., 1] - p1[..., 1])
    straddle = (d1 * d2 <= 0.0) & (d3 * d4 <= 0.0)
    box = (
        (np.minimum(p1[..., 0], p2[..., 0]) <= np.maximum(q1[..., 0], q2[..., 0]))
        & (np.minimum(q1[..., 0], q2[..., 0]) <= np.maximum(p1[..., 0], p2[..., 0]))
        & (np.minimum(p1[..., 1], p2[..., 1]) <= np.maximum(q1[..., 1], q2[..., 1]))
        & (np.minimum(q1[..., 1], q2[..., 1]) <= np.maximum(p1[..., 1], p2[..., 1]))
    )
    return straddle & box


def point_segment_dist2(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Squared distance from points ``p`` to closed segments ``ab``."""
    p, a, b = (np.asarray(v, dtype=float) for v in (p, a, b))
    dx, dy = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
    wx, wy = p[..., 0] - a[..., 0], p[..., 1] - a[..., 1]
    den = dx * dx + dy * dy
    t = np.clip(np.divide(wx * dx + wy * dy, den, out=np.zeros(np.broadcast(wx, den).shape),
                          where=den > 0.0), 0.0, 1.0)
    ex, ey = wx - t * dx, wy - t * dy
    return ex * ex + ey * ey


def segment_segment_dist(p1: np.ndarray, p2: np.ndarray, q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Distance between closed segments ``p1p2`` and ``q1q2`` (0 where they intersect)."""
    d2 = np.minimum(
        np.minimum(point_segment_dist2(p1, q1, q2), point_segment_dist2(p2, q1, q2)),
        np.minimum(point_segment_dist2(q1, p1, p2), point_segment_dist2(q2, p1, p2)),
    )
    return np.where(segments_intersect(p1, p2, q1, q2), 0.0, np.sqrt(d2))


def points_in_polygon(points: np.ndarray, ring: np.ndarray) -> np.ndarray:
    """Even-odd test: whether ``points (..., 2)`` lie strictly inside the open ring ``(k, 2)``.

    Points exactly on the boundary may go either way; callers that treat obstacles as
    closed sets test the boundary separately with :func:`segments_intersect`.
    """
    points = np.asarray(points, dtype=float)
    a = np.asarray(ring, dtype=float)
    b = np.roll(a, -1, axis=0)
    px, py = points[..., 0, None], points[..., 1, None]
    straddle = (a[:, 1] > py) != (b[:, 1] > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_at = a[:, 0] + (py - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    crossings = straddle & (px < x_at)
    return (crossings.sum(axis=-1) % 2) == 1
