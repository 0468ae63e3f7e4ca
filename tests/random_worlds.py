"""Hypothesis strategies for random arms and worlds, and near-degeneracy detectors.

The fast predicates and the shapely reference may disagree only where the truth is ambiguous in
floating point: a joint or vertex within :data:`NEAR` of a segment, a joint within :data:`NEAR`
of the border, a relative angle within :data:`NEAR` of +-pi (a fold), a point within
:data:`NEAR_ANGLE` radians of the edge of the field of view or within :data:`NEAR` of the range.
The agreement tests skip exactly those cases (and nothing else); the detectors below are plain
numpy, independent of the code under test.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import strategies as st
from shapely.geometry import Polygon

from planner.core.arm import Arm
from planner.core.world import World

#: Distance (workspace units) below which touching vs. not touching is ambiguous.
NEAR = 1e-7
#: Angle (radians) from the field-of-view edge below which "inside" is ambiguous.
NEAR_ANGLE = 1e-9

finite = {"allow_nan": False, "allow_infinity": False}


def _between(draw: st.DrawFn, lo: float, hi: float) -> float:
    return lo + draw(st.floats(0.0, 1.0, **finite)) * (hi - lo)


@st.composite
def boxes(draw: st.DrawFn, bounds: tuple[float, float, float, float]) -> np.ndarray:
    """An axis-aligned box inside ``bounds``."""
    xmin, ymin, xmax, ymax = bounds
    w = _between(draw, 1.0, 0.5 * (xmax - xmin))
    h = _between(draw, 1.0, 0.5 * (ymax - ymin))
    x0 = _between(draw, xmin, xmax - w)
    y0 = _between(draw, ymin, ymax - h)
    return np.array([[x0, y0], [x0 + w, y0], [x0 + w, y0 + h], [x0, y0 + h]])


@st.composite
def triangles(draw: st.DrawFn, bounds: tuple[float, float, float, float]) -> np.ndarray:
    """A non-degenerate triangle inside ``bounds``."""
    xmin, ymin, xmax, ymax = bounds
    pts = np.array([[_between(draw, xmin, xmax), _between(draw, ymin, ymax)] for _ in range(3)])
    (ax, ay), (bx, by), (cx, cy) = pts
    area = 0.5 * abs((bx - ax) * (cy - ay) - (by - ay) * (cx - ax))
    scale = (xmax - xmin) * (ymax - ymin)
    if area < 1e-3 * scale:
        # a sliver: widen it by moving the third vertex off the line through the first two
        pts[2] = [0.5 * (xmin + xmax), 0.5 * (ymin + ymax)]
        (cx, cy) = pts[2]
        area = 0.5 * abs((bx - ax) * (cy - ay) - (by - ay) * (cx - ax))
    if area < 1e-6 * scale:
        pts = np.array([[xmin, ymin], [xmax, ymin], [xmin, ymax]])
    return pts


@st.composite
def star_polygons(draw: st.DrawFn, bounds: tuple[float, float, float, float]) -> np.ndarray:
    """A simple (possibly non-convex) polygon: vertices at increasing angles around a centre."""
    xmin, ymin, xmax, ymax = bounds
    cx, cy = _between(draw, xmin, xmax), _between(draw, ymin, ymax)
    r_max = min(cx - xmin, xmax - cx, cy - ymin, ymax - cy)
    k = draw(st.integers(3, 9))
    gaps = np.array([_between(draw, 0.2, 1.0) for _ in range(k)])
    angles = _between(draw, -math.pi, math.pi) + np.cumsum(gaps) / gaps.sum() * 2.0 * math.pi
    radii = np.array([_between(draw, 0.15, 1.0) for _ in range(k)]) * max(r_max, 1.0)
    radii = np.minimum(radii, r_max) if r_max > 0 else radii
    ring = np.stack([cx + radii * np.cos(angles), cy + radii * np.sin(angles)], axis=1)
    ring = np.clip(ring, [xmin, ymin], [xmax, ymax])
    return ring


@st.composite
def worlds(draw: st.DrawFn, max_obstacles: int = 5) -> World:
    """Random bounds and up to ``max_obstacles`` boxes, triangles and simple polygons inside them."""
    xmin, ymin = draw(st.floats(-100.0, 100.0, **finite)), draw(st.floats(-100.0, 100.0, **finite))
    w, h = draw(st.floats(50.0, 400.0, **finite)), draw(st.floats(50.0, 400.0, **finite))
    bounds = (xmin, ymin, xmin + w, ymin + h)
    shape = st.one_of(boxes(bounds), triangles(bounds), star_polygons(bounds))
    rings = draw(st.lists(shape, max_size=max_obstacles))
    rings = [r for r in rings if Polygon(r).is_valid and Polygon(r).area > 1e-6]
    return World(bounds, tuple(rings))


@st.composite
def arms(draw: st.DrawFn, world: World, max_links: int = 6) -> Arm:
    """A random arm based anywhere inside ``world`` (possibly inside an obstacle)."""
    xmin, ymin, xmax, ymax = world.bounds
    n = draw(st.integers(1, max_links))
    links = tuple(draw(st.floats(5.0, 100.0, **finite)) for _ in range(n))
    base = (_between(draw, xmin, xmax), _between(draw, ymin, ymax))
    limits = None
    if draw(st.booleans()):
        limits = tuple(
            draw(st.one_of(st.none(), st.tuples(st.floats(-3.0, -0.1, **finite),
                                                st.floats(0.1, 3.0, **finite))))
            for _ in range(n)
        )
    rng = draw(st.one_of(st.none(), st.floats(10.0, 200.0, **finite)))
    return Arm(links=links, base=base, base_angle=draw(st.floats(-math.pi, math.pi, **finite)),
               fov=draw(st.floats(0.1, 2.0 * math.pi, **finite)), range=rng, joint_limits=limits,
               self_occlusion=draw(st.booleans()))


def configs(n: int, count: int = 8) -> st.SearchStrategy[list[list[float]]]:
    """Lists of up to ``count`` configurations of ``n`` joints (radians, beyond one turn too)."""
    angle = st.floats(-2.0 * math.pi, 2.0 * math.pi, **finite)
    return st.lists(st.lists(angle, min_size=n, max_size=n), min_size=1, max_size=count)


# ---------------------------------------------------------------------- degeneracy detectors
def _point_seg_dist(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from points ``p`` to segments ``ab`` (broadcasting, plain formula)."""
    ab = b - a
    den = (ab * ab).sum(-1)
    t = np.clip(((p - a) * ab).sum(-1) / np.where(den > 0, den, 1.0), 0.0, 1.0)
    e = p - (a + t[..., None] * ab)
    return np.sqrt((e * e).sum(-1))


def near_touch(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> bool:
    """Whether some endpoint of segments ``p`` / ``q`` lies within :data:`NEAR` of the other set.

    ``p0, p1`` are ``(S, 2)``, ``q0, q1`` ``(E, 2)``; every pair is considered. When this is
    False no pair changes its intersection status under perturbations smaller than ``NEAR/2``.
    """
    if len(p0) == 0 or len(q0) == 0:
        return False
    P0, P1 = p0[:, None, :], p1[:, None, :]
    Q0, Q1 = q0[None, :, :], q1[None, :, :]
    d = np.minimum(np.minimum(_point_seg_dist(P0, Q0, Q1), _point_seg_dist(P1, Q0, Q1)),
                   np.minimum(_point_seg_dist(Q0, P0, P1), _point_seg_dist(Q1, P0, P1)))
    return bool((d < NEAR).any())


def edges(world: World) -> tuple[np.ndarray, np.ndarray]:
    """All obstacle edges of ``world`` as start and end points ``(E, 2)``."""
    if not world.obstacles:
        return np.zeros((0, 2)), np.zeros((0, 2))
    return (np.concatenate(world.obstacles),
            np.concatenate([np.roll(r, -1, axis=0) for r in world.obstacles]))


def validity_ambiguous(arm: Arm, world: World, q: list[float]) -> bool:
    """Whether the validity of ``q`` is ambiguous in floating point (see the module docstring)."""
    pts = np.array(arm.joint_positions_one(q))
    xmin, ymin, xmax, ymax = world.bounds
    x, y = pts[1:, 0], pts[1:, 1]
    border = np.minimum(np.minimum(np.abs(x - xmin), np.abs(x - xmax)),
                        np.minimum(np.abs(y - ymin), np.abs(y - ymax)))
    if (border < NEAR).any():
        return True
    rel = np.array([math.remainder(v, 2.0 * math.pi) for v in q[1:]])
    if (np.abs(np.abs(rel) - math.pi) < NEAR).any():
        return True
    a, b = pts[:-1], pts[1:]
    ea, eb = edges(world)
    if near_touch(a, b, ea, eb):
        return True
    n = len(a)
    return any(near_touch(a[i : i + 1], b[i : i + 1], a[i + 2 :], b[i + 2 :]) for i in range(n))


def sight_ambiguous(arm: Arm, world: World, q: list[float], point: np.ndarray) -> bool:
    """Whether seeing ``point`` from ``q`` is ambiguous in floating point."""
    pts = np.array(arm.joint_positions_one(q))
    ee = pts[-1]
    d = np.asarray(point, dtype=float) - ee
    dist = math.hypot(d[0], d[1])
    if dist < NEAR or (arm.range is not None and abs(dist - arm.range) < NEAR):
        return True
    off = abs(math.remainder(math.atan2(d[1], d[0]) - arm.base_angle - sum(q), 2.0 * math.pi))
    if abs(off - 0.5 * arm.fov) < NEAR_ANGLE:
        return True
    s0, s1 = ee[None, :], np.asarray(point, dtype=float)[None, :]
    ea, eb = edges(world)
    if near_touch(s0, s1, ea, eb):
        return True
    return arm.self_occlusion and near_touch(s0, s1, pts[:-2], pts[1:-1])
