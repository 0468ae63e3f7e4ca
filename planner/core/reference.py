"""Reference implementation of validity and visibility with shapely, one configuration at a time.

Slow and plain on purpose: it states the predicates of :mod:`planner.core.validity` and
:mod:`planner.core.visibility` in terms of shapely geometry so the fast code can be tested against
it, and :func:`check_motion` samples and certifies motions the same plain way for
``check_path(..., reference=True)``. Not used by any planner.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

from shapely.geometry import LineString, Point, Polygon, box

from planner.core.arm import Arm
from planner.core.validity import FOLD_TOLERANCE
from planner.core.world import World

#: How often :func:`check_motion` may halve an uncertified step before giving up.
MAX_BISECTIONS = 10


def joints(arm: Arm, q: Sequence[float]) -> list[tuple[float, float]]:
    """Joint positions, base first and end effector last (plain forward kinematics)."""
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
    p = joints(arm, q)
    return [LineString([p[i], p[i + 1]]) for i in range(len(p) - 1)]


def polygons(world: World) -> list[Polygon]:
    """The world's obstacles as shapely polygons (built once per world)."""
    return list(_polygons(world))


@functools.lru_cache(maxsize=32)
def _polygons(world: World) -> tuple[Polygon, ...]:
    return tuple(Polygon(r) for r in world.obstacles)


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
    if not all(frame.covers(Point(p)) for p in joints(arm, q)):
        return False
    segs = links(arm, q)
    for i in range(len(segs)):
        for j in range(i + 2, len(segs)):
            if segs[i].intersects(segs[j]):
                return False
    obstacles = _polygons(world)
    return not any(seg.intersects(poly) for seg in segs for poly in obstacles)


def sees(arm: Arm, world: World, q: Sequence[float], point: Sequence[float],
         self_occlusion: bool = False) -> bool:
    """Reference visibility of one point from one configuration."""
    p = joints(arm, q)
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
    if any(sight.intersects(poly) for poly in _polygons(world)):
        return False
    if self_occlusion:
        segs = links(arm, q)[:-1]
        if any(sight.intersects(s) for s in segs):
            return False
    return True


# ---------------------------------------------------------------------- diagnosis and motions
# Why a configuration is invalid, the clearance of a valid one, and sampled, certified motions:
# plain per-configuration shapely code that shares nothing with ArmValidity, MotionChecker or
# Visibility, for ``check_path(..., reference=True)`` and for naming what a path hits.
class IssueKind(str, Enum):
    """What is wrong with a path (see :class:`planner.core.pathcheck.PathIssue`)."""

    #: The path has no waypoints.
    EMPTY = "empty"
    #: Waypoint 0 is not the problem's start.
    START = "start"
    #: The base lies inside an obstacle.
    BASE = "base"
    #: A limited joint lies outside its limits.
    JOINT_LIMIT = "joint-limit"
    #: Two adjacent links fold onto each other (relative angle +-pi).
    FOLD = "fold"
    #: A joint lies outside the world bounds.
    OUT_OF_BOUNDS = "out-of-bounds"
    #: Two non-adjacent links touch.
    SELF_CONTACT = "self-contact"
    #: A link touches an obstacle.
    OBSTACLE = "obstacle"
    #: No sampled state collides but the motion could not be certified collision-free.
    UNCERTIFIED = "uncertified"
    #: The fast checker rejected it and the reference finds nothing (an inconsistency).
    INVALID = "invalid"


@dataclass(frozen=True)
class StateIssue:
    """Why one configuration is invalid: the kind, what is involved, and a one-line text."""

    kind: IssueKind
    text: str
    joint: int | None = None
    obstacle: int | None = None
    links: tuple[int, int] | None = None
    clearance: float | None = None


@dataclass(frozen=True)
class Nearest:
    """What a configuration's clearance is measured to: an obstacle, the border or a link pair."""

    clearance: float
    obstacle: int | None = None
    links: tuple[int, int] | None = None

    @property
    def text(self) -> str:
        """``"passes within X of obstacle K"`` (or of the world border, or links i and j)."""
        if self.obstacle is not None:
            return f"passes within {self.clearance:.3g} of obstacle {self.obstacle}"
        if self.links is not None:
            i, j = self.links
            return f"links {i} and {j} pass within {2 * self.clearance:.3g} of each other"
        return f"passes within {self.clearance:.3g} of the world border"


@dataclass(frozen=True)
class MotionVerdict:
    """The reference check of one motion.

    Attributes
    ----------
    issue
        The first problem (a fold, a colliding sampled state, or an uncertified step), ``None``
        when the motion is certified.
    t
        Fraction of the motion where ``issue`` was found (``None`` without one).
    nearest
        The smallest clearance over every checked state and what it is measured to.
    states
        Number of states checked.
    """

    issue: StateIssue | None
    t: float | None
    nearest: Nearest
    states: int


def state_issue(arm: Arm, world: World, q: Sequence[float]) -> StateIssue | None:
    """Why ``q`` is invalid (the first rule it breaks, in :func:`is_valid`'s order), or ``None``."""
    q = [float(v) for v in q]
    if any(poly.contains(Point(arm.base)) for poly in _polygons(world)):
        return StateIssue(IssueKind.BASE, "the base lies in an obstacle")
    if arm.joint_limits is not None:
        for j, (v, lim) in enumerate(zip(q, arm.joint_limits)):
            if lim is not None and not lim[0] <= v <= lim[1]:
                return StateIssue(IssueKind.JOINT_LIMIT, f"joint {j} angle {v:.4g} is outside its limits "
                                  f"[{lim[0]:.4g}, {lim[1]:.4g}]", joint=j)
    for j in range(1, len(q)):
        if abs(abs(math.remainder(q[j], 2 * math.pi)) - math.pi) <= FOLD_TOLERANCE:
            return StateIssue(IssueKind.FOLD, f"links {j - 1} and {j} fold onto each other", joint=j,
                              links=(j - 1, j))
    frame = box(*world.bounds)
    for j, p in enumerate(joints(arm, q)):
        if not frame.covers(Point(p)):
            return StateIssue(IssueKind.OUT_OF_BOUNDS, f"joint {j} at ({p[0]:.6g}, {p[1]:.6g}) is out of bounds",
                              joint=j)
    segs = links(arm, q)
    for i in range(len(segs)):
        for j in range(i + 2, len(segs)):
            if segs[i].intersects(segs[j]):
                return StateIssue(IssueKind.SELF_CONTACT, f"links {i} and {j} collide", links=(i, j))
    for j, seg in enumerate(segs):  # link by link, like ArmValidity.first_problem
        for k, poly in enumerate(_polygons(world)):
            if seg.intersects(poly):
                return StateIssue(IssueKind.OBSTACLE, f"link {j} touches obstacle {k}", joint=j, obstacle=k)
    return None


def clearance(arm: Arm, world: World, q: Sequence[float]) -> Nearest:
    """Clearance of a VALID configuration: the smallest of the distance from the arm to every
    obstacle, from every joint but the base to the border, and half the distance between any
    two non-adjacent links (workspace units), and what it is measured to."""
    xmin, ymin, xmax, ymax = world.bounds
    best = Nearest(math.inf)
    for x, y in joints(arm, q)[1:]:
        d = min(x - xmin, xmax - x, y - ymin, ymax - y)
        if d < best.clearance:
            best = Nearest(d)
    segs = links(arm, q)
    for i in range(len(segs)):
        for j in range(i + 2, len(segs)):
            d = 0.5 * segs[i].distance(segs[j])
            if d < best.clearance:
                best = Nearest(d, links=(i, j))
    for k, poly in enumerate(_polygons(world)):
        d = min(seg.distance(poly) for seg in segs)
        if d < best.clearance:
            best = Nearest(d, obstacle=k)
    return best


def joint_motion(arm: Arm, a: Sequence[float], b: Sequence[float]) -> list[float]:
    """Per-joint turn of the motion ``a -> b`` (radians): free joints the shortest arc, limited
    joints the plain difference."""
    out = []
    for j, (x, y) in enumerate(zip(a, b)):
        limited = arm.joint_limits is not None and arm.joint_limits[j] is not None
        d = float(y) - float(x)
        out.append(d if limited else math.remainder(d, 2 * math.pi))
    return out


def fold_crossing(arm: Arm, a: Sequence[float], b: Sequence[float]) -> int | None:
    """The first relative joint (1..n-1) whose angle reaches an odd multiple of pi during the
    motion ``a -> b`` (links ``j - 1`` and ``j`` fold onto each other), or ``None``.

    Joint ``j`` moves from ``a[j]`` to ``a[j] + d[j]`` (see :func:`joint_motion`); it folds when
    that closed interval holds ``pi + 2 pi k`` for some integer ``k``.
    """
    d = joint_motion(arm, a, b)
    for j in range(1, len(d)):
        lo, hi = sorted((float(a[j]), float(a[j]) + d[j]))
        k = math.ceil((lo - FOLD_TOLERANCE - math.pi) / (2 * math.pi))
        if math.pi + 2 * math.pi * k <= hi + FOLD_TOLERANCE:
            return j
    return None


def _lever_arms(arm: Arm) -> list[float]:
    return [sum(arm.links[j:]) for j in range(len(arm.links))]


def check_motion(arm: Arm, world: World, a: Sequence[float], b: Sequence[float], resolution: float,
                 max_bisections: int = MAX_BISECTIONS) -> MotionVerdict:
    """Reference check of the motion ``a -> b``: the analytic fold test, then states sampled so
    that no arm point moves more than ``resolution`` (workspace units) between two, each checked
    with :func:`state_issue`; every step between valid states is certified when the clearances of
    its ends add up to more than the step's displacement bound, or bisected (up to
    ``max_bisections`` times) until it is.
    """
    fold = fold_crossing(arm, a, b)
    if fold is not None:
        issue = StateIssue(IssueKind.FOLD, f"joint {fold} folds through +-pi (links {fold - 1} and {fold} fold "
                           "onto each other)", joint=fold, links=(fold - 1, fold))
        return MotionVerdict(issue, None, Nearest(math.inf), 0)
    run = _MotionRun(arm, world, a, b)
    steps = max(1, math.ceil(run.bound / resolution))
    ends = []
    for k in range(steps + 1):
        near = run.at(k / steps)
        if run.issue is not None:
            return run.verdict()
        ends.append(near)
    # (t0, t1, nearest at t0, nearest at t1, depth) of the steps still to certify
    stack = [(k / steps, (k + 1) / steps, ends[k], ends[k + 1], 0) for k in range(steps)]
    while stack:
        t0, t1, n0, n1, depth = stack.pop()
        if n0.clearance + n1.clearance > run.bound * (t1 - t0) or run.bound == 0.0:
            continue
        if depth >= max_bisections:
            run.issue, run.t = uncertified(min(n0, n1, key=_clear)), t0
            return run.verdict()
        tm = 0.5 * (t0 + t1)
        mid = run.at(tm)
        if run.issue is not None:
            return run.verdict()
        stack.extend([(t0, tm, n0, mid, depth + 1), (tm, t1, mid, n1, depth + 1)])
    return run.verdict()


def uncertified(near: Nearest) -> StateIssue:
    """The issue of a step that could not be certified, ``near`` its closest approach."""
    return StateIssue(IssueKind.UNCERTIFIED, f"could not certify: {near.text}", obstacle=near.obstacle,
                      links=near.links, clearance=float(near.clearance))


def _clear(n: Nearest) -> float:
    return n.clearance


class _MotionRun:
    """States of one motion checked by :func:`check_motion`: the first issue and the nearest
    approach so far."""

    def __init__(self, arm: Arm, world: World, a: Sequence[float], b: Sequence[float]) -> None:
        self.arm, self.world = arm, world
        self.a = [float(v) for v in a]
        self.d = joint_motion(arm, a, b)
        self.bound = sum(abs(x) * r for x, r in zip(self.d, _lever_arms(arm)))
        self.nearest = Nearest(math.inf)
        self.issue: StateIssue | None = None
        self.t: float | None = None
        self.states = 0

    def at(self, t: float) -> Nearest:
        """Check the state a fraction ``t`` along; sets :attr:`issue` when it is invalid."""
        self.states += 1
        q = [x + t * dx for x, dx in zip(self.a, self.d)]
        issue = state_issue(self.arm, self.world, q)
        if issue is not None:
            self.issue, self.t = issue, t
            return Nearest(0.0)
        near = clearance(self.arm, self.world, q)
        self.nearest = min(self.nearest, near, key=_clear)
        return near

    def verdict(self) -> MotionVerdict:
        return MotionVerdict(self.issue, self.t, self.nearest, self.states)


def sees_all(arm: Arm, world: World, configs: Sequence[Sequence[float]], points: Sequence[Sequence[float]],
             self_occlusion: bool = False) -> list[int]:
    """Indices of the ``points`` seen from at least one configuration (reference :func:`sees`)."""
    pts = [(float(p[0]), float(p[1])) for p in points]
    unseen = set(range(len(pts)))
    for q in configs:
        for i in sorted(unseen):
            if sees(arm, world, q, pts[i], self_occlusion):
                unseen.discard(i)
        if not unseen:
            break
    return sorted(set(range(len(pts))) - unseen)
