"""Reference implementation of validity and visibility with shapely, one configuration at a time.

Slow and plain on purpose: it states the predicates of :mod:`planner.core.validity` and
:mod:`planner.core.visibility` in terms of shapely geometry so the fast code can be tested against
it. Not used by any planner.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from shapely.geometry import LineString, Point, Polygon, box

from planner.core.arm import Arm
from planner.core.validity import FOLD_TOLERANCE
from planner.core.world import World


def _joints(arm: Arm, q: Sequence[float]) -> list[tuple[float, float]]:
    pts = [arm.base]
    theta = arm.base_angle
    x, y = arm.base
    for length, a in zip(arm.links, q):
        theta += a
        x, y = x + length * math.cos(theta), y + length * math.sin(theta)
        pts.append((x, y))
    return pts


def links(arm: Arm, q: Sequence[float]) -> list[LineString]:
    """The arm's links as shapely segments."""
    p = _joints(arm, q)
    return [LineString([p[i], p[i + 1]]) for i in range(len(p) - 1)]


def polygons(world: World) -> list[Polygon]:
    """The world's obstacles as shapely polygons."""
    return [Polygon(r) for r in world.obstacles]


def is_valid(arm: Arm, world: World, q: Sequence[float]) -> bool:
    """Reference validity of one configuration (see :mod:`planner.core.validity` for the rules)."""
    if arm.joint_limits is not None and any(
        lim is not None and not lim[0] <= v <= lim[1] for v, lim in zip(q, arm.joint_limits)
    ):
        return False
    for v in q[1:]:
        rel = math.remainder(v, 2 * math.pi)
        if abs(abs(rel) - math.pi) <= FOLD_TOLERANCE:
            return False
    frame = box(*world.bounds)
    if not all(frame.covers(Point(p)) for p in _joints(arm, q)):
        return False
    segs = links(arm, q)
    for i in range(len(segs)):
        for j in range(i + 2, len(segs)):
            if segs[i].intersects(segs[j]):
                return False
    obstacles = polygons(world)
    return not any(seg.intersects(poly) for seg in segs for poly in obstacles)


def sees(arm: Arm, world: World, q: Sequence[float], point: Sequence[float],
         self_occlusion: bool = False) -> bool:
    """Reference visibility of one point from one configuration."""
    p = _joints(arm, q)
    ex, ey = p[-1]
    dx, dy = point[0] - ex, point[1] - ey
    dist = math.hypot(dx, dy)
    if arm.range is not None and dist > arm.range:
        return False
    if dist > 0.0:
        heading = arm.base_angle + sum(q)
        off = math.remainder(math.atan2(dy, dx) - heading, 2 * math.pi)
        if abs(off) > arm.fov / 2:
            return False
    sight = LineString([(ex, ey), tuple(point)]) if dist > 0.0 else Point(ex, ey)
    if any(sight.intersects(poly) for poly in polygons(world)):
        return False
    if self_occlusion:
        segs = links(arm, q)[:-1]
        if any(sight.intersects(s) for s in segs):
            return False
    return True
