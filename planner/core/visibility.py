"""Which inspection points the end-effector camera sees, batched over configs and points.

A point ``p`` is seen from a configuration when

* it is within the camera range: ``|p - ee| <= range`` (no limit when the range is ``None``);
* it is inside the field of view: the bearing to ``p`` minus the end-effector heading,
  wrapped to ``[-pi, pi)``, lies within ``+-fov/2``. The course code compares unwrapped
  angles clipped at +-pi and so misses points whose bearing straddles +-pi; we wrap;
* the sight segment ``ee -> p`` touches no obstacle (obstacles are closed sets);
* with ``self_occlusion`` on, the sight segment also touches no link but the last one.

A point exactly at the end effector counts as seen.

Speed
-----
The occlusion test dominates with many points and obstacle edges, so it is screened before it
is run. Per call, for every configuration, each possible occluder (obstacle edge, and with
self-occlusion every link but the last) gets the interval of bearings it covers as seen from
the camera, widened by :data:`BEARING_SLACK`, entered in a table of :data:`BEARING_BINS`
bearing bins as bitsets over the occluders. A sight segment can touch an occluder only if its
bearing lies in that interval, and — for obstacle edges — only if its two ends are not strictly
on the same side of the edge's line; the sides of the inspection points do not depend on the
configuration and are computed once, at construction. The few (sight segment, occluder) pairs
left get the exact test of :func:`planner.core.geometry.segments_intersect` on the same numbers as
an unscreened test, so the answers are exactly those of testing every sight segment against every
occluder (closed segments: touching and collinear overlap block). The screen never drops a
touching pair: the slack is far above the rounding of the bearings, occluders closer to the
camera than :data:`NEAR_FRACTION` of the world's scale cover every bearing, and a side counts
as strict only when its magnitude exceeds :data:`SIDE_CERTAIN`. Calls where the screen would
cost more than it saves (few segment-occluder pairs, see :data:`SCREEN_MIN_TESTS` and
:data:`SCREEN_CELLS_PER_TEST`) skip it and test every pair. The obstacle-membership test of
the camera (a segment meeting no edge may lie inside an obstacle) is asked only for cameras
inside an obstacle's bounding box.

``scripts/bench_visibility.py`` measures the speed against the unscreened test.
"""

from __future__ import annotations

import math

import numpy as np

from planner.core.arm import Arm, wrap_angle
from planner.core.geometry import cross, point_segment_dist2, segments_intersect
from planner.core.world import World

#: Bearing bins around the camera in the per-configuration occluder table (a power of two
#: up to 64: bin arithmetic is done modulo it in 8-bit integers).
BEARING_BINS = 64
#: Slack added on both sides of an occluder's bearing interval (radians): far above the
#: rounding error of the bearings, below 1e-9 rad for occluders at least ``NEAR_FRACTION``
#: of the world's scale away.
BEARING_SLACK = 1e-8
#: Occluders closer to the camera than this fraction of the world's coordinate scale count as
#: covering every bearing (their bearing interval is ill-conditioned).
NEAR_FRACTION = 1e-6
#: A side value (cross product, squared workspace units) larger in magnitude than this is a
#: strict side: the product of two such values cannot round to zero, so two same-side ends
#: certainly fail the exact test's ``d1 * d2 <= 0``.
SIDE_CERTAIN = 1e-150

#: Below this many (sight segment, occluder) pairs in one call every pair gets the exact test:
#: the screen's fixed cost would exceed what it saves.
SCREEN_MIN_TESTS = 8192
#: The screen is also skipped when its tables (``BEARING_BINS`` x occluders, rounded up to a
#: word, per configuration) would have more than this many cells per exact test it could save:
#: few candidate segments per configuration, as with a short camera range.
SCREEN_CELLS_PER_TEST = 16

#: Bits per bitset word.
_WORD_BITS = 64


def _pack(flags: np.ndarray) -> np.ndarray:
    """Boolean ``(..., S)`` as bitsets ``(..., W)`` of ``uint64`` words, ``W = ceil(S / 64)``."""
    s = flags.shape[-1]
    words = -(-s // _WORD_BITS)
    padded = np.zeros((*flags.shape[:-1], words * _WORD_BITS), dtype=bool)
    padded[..., :s] = flags
    return np.packbits(padded, axis=-1, bitorder="little").view(np.uint64)


def _bearing_bin(theta: np.ndarray) -> np.ndarray:
    """Bin index in ``[0, BEARING_BINS)`` of bearings in ``[-pi, pi]`` (radians), unclipped above."""
    return np.floor((theta + math.pi) * (BEARING_BINS / (2.0 * math.pi))).astype(np.int64)


class _OcclusionScreen:
    """Which sight segments touch an occluder: bitset screen, then the exact test.

    Occluders are the obstacle edges, then (with ``self_occlusion``) links ``0 .. n-2``.

    Parameters
    ----------
    arm, world
        The robot and the obstacles.
    points
        Inspection points ``(P, 2)`` (workspace units).
    self_occlusion
        Whether the links are occluders.
    """

    def __init__(self, arm: Arm, world: World, points: np.ndarray, self_occlusion: bool) -> None:
        self.world = world
        self.points = points
        self.n_edges = world.n_edges
        self.n_links = arm.n_joints - 1 if self_occlusion else 0
        self.n_occluders = self.n_edges + self.n_links
        self._padded = -(-self.n_occluders // _WORD_BITS) * _WORD_BITS  # bits in whole words
        a, b = world.edge_a, world.edge_b
        self._ax, self._ay = a[:, 0], a[:, 1]
        self._sx, self._sy = b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]
        # no coordinate the screen meets is much larger than this (bounds, obstacles, the arm)
        scale = max(*(abs(v) for v in world.bounds), *world.size,
                    max(abs(v) for v in arm.base) + arm.reach)
        near = NEAR_FRACTION * scale
        self._near2 = near * near
        #: Obstacle bounding boxes widened by ``near``: a camera outside all of them is in no obstacle.
        self._box_lo = np.array([r.min(axis=0) - near for r in world.obstacles]).reshape(-1, 2)
        self._box_hi = np.array([r.max(axis=0) + near for r in world.obstacles]).reshape(-1, 2)
        #: Per point: strictly left / right of every edge line (bitsets over the occluders).
        self._point_left, self._point_right = self._sides(points)

    def _sides(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bitsets ``(K, W)``: points ``(K, 2)`` strictly left / right of each edge line.

        The side is ``segments_intersect``'s own expression (``d1`` for the segment's first
        end, ``d2`` for its second); link bits stay clear (links are never screened by side).
        """
        side = cross(self._sx, self._sy, xy[:, 0, None] - self._ax, xy[:, 1, None] - self._ay)
        pad = np.zeros((len(xy), self.n_links), dtype=bool)
        return (_pack(np.hstack((side > SIDE_CERTAIN, pad))),
                _pack(np.hstack((side < -SIDE_CERTAIN, pad))))

    def _in_obstacle(self, ee: np.ndarray) -> np.ndarray:
        """``world.in_obstacle(ee)`` for cameras ``(R, 2)``, asked only for those in an obstacle's box."""
        out = np.zeros(len(ee), dtype=bool)
        boxed = ((ee[:, None, :] >= self._box_lo) & (ee[:, None, :] <= self._box_hi)).all(axis=2).any(axis=1)
        if boxed.any():
            out[boxed] = self.world.in_obstacle(ee[boxed])
        return out

    def _occluders(self, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Occluder end points ``(R, S, 2)`` each, for configurations' joint positions ``(R, n + 1, 2)``."""
        r = len(joints)
        qa = np.concatenate((np.broadcast_to(self.world.edge_a, (r, self.n_edges, 2)),
                             joints[:, : self.n_links, :]), axis=1)
        qb = np.concatenate((np.broadcast_to(self.world.edge_b, (r, self.n_edges, 2)),
                             joints[:, 1 : self.n_links + 1, :]), axis=1)
        return qa, qb

    def _bearing_table(self, ee: np.ndarray, qa: np.ndarray, qb: np.ndarray) -> np.ndarray:
        """Per configuration and bearing bin, the occluders that may cover it: ``(R, BINS, W)``."""
        e = ee[:, None, :]
        ta = np.arctan2(qa[..., 1] - e[..., 1], qa[..., 0] - e[..., 0])
        tb = np.arctan2(qb[..., 1] - e[..., 1], qb[..., 0] - e[..., 0])
        span = wrap_angle(tb - ta)  # the occluder covers the shorter arc from ta by span
        lo = wrap_angle(ta + np.minimum(span, 0.0) - BEARING_SLACK)
        first = _bearing_bin(lo)
        extra = _bearing_bin(lo + np.abs(span) + 2.0 * BEARING_SLACK) - first  # bins after the first
        extra[point_segment_dist2(e, qa, qb) <= self._near2] = BEARING_BINS  # near: every bin
        # bin m is covered when it lies 0 .. extra bins after the first, counting around the
        # circle; padding occluders (up to a whole word) cover none
        r, s = first.shape
        f = np.zeros((r, self._padded), dtype=np.int8)
        f[:, :s] = first
        x = np.full((r, self._padded), -1, dtype=np.int8)
        x[:, :s] = np.minimum(extra, BEARING_BINS)
        after = (np.arange(BEARING_BINS, dtype=np.int8)[None, :, None] - f[:, None, :]) & (BEARING_BINS - 1)
        return np.packbits(after <= x[:, None, :], axis=-1, bitorder="little").view(np.uint64)

    def blocked(self, joints: np.ndarray, bearing: np.ndarray, bi: np.ndarray,
                pi: np.ndarray) -> np.ndarray:
        """Whether the sight segments ``ee[bi[k]] -> points[pi[k]]`` touch an occluder: ``(K,)``.

        ``joints`` are the configurations' joint positions ``(B, n + 1, 2)``, ``bearing`` the
        bearings ``(K,)`` of the segments (radians) and ``bi`` sorted, as from ``np.nonzero``.
        Small jobs (see :data:`SCREEN_MIN_TESTS`, :data:`SCREEN_CELLS_PER_TEST`) test every
        segment-occluder pair exactly.
        """
        ee = joints[:, -1, :]
        new_row = np.empty(len(bi), dtype=bool)
        new_row[0], new_row[1:] = True, bi[1:] != bi[:-1]
        rows = bi[new_row]  # the configurations with candidate segments
        local = np.cumsum(new_row) - 1  # their index among ``rows``, per segment
        ee_r = ee[rows]
        qa, qb = self._occluders(joints[rows])
        # a segment that meets no edge lies wholly inside or outside each obstacle
        hit = self._in_obstacle(ee_r)[local] if self.n_edges else np.zeros(len(bi), dtype=bool)
        tests = len(bi) * self.n_occluders
        cells = len(rows) * BEARING_BINS * self._padded
        if tests < SCREEN_MIN_TESTS or tests * SCREEN_CELLS_PER_TEST < cells:
            e, p = ee[bi, None, :], self.points[pi, None, :]
            return hit | segments_intersect(e, p, qa[local], qb[local]).any(axis=1)
        maybe = self._bearing_table(ee_r, qa, qb)[local, np.minimum(_bearing_bin(bearing), BEARING_BINS - 1)]
        if self.n_edges:
            left, right = self._sides(ee_r)
            maybe &= ~((left[local] & self._point_left[pi]) | (right[local] & self._point_right[pi]))
        cand = np.nonzero(maybe.any(axis=1) & ~hit)[0]
        if not len(cand):
            return hit
        flags = np.unpackbits(maybe[cand].view(np.uint8), axis=1, count=self.n_occluders,
                              bitorder="little").view(bool)

        def touches(k: np.ndarray, s: np.ndarray) -> np.ndarray:
            return segments_intersect(ee[bi[k]], self.points[pi[k]], qa[local[k], s], qb[local[k], s])

        # most screened segments do touch their first candidate: test it first, then the others
        # of the segments it did not block
        first = flags.argmax(axis=1)
        touch = touches(cand, first)
        hit[cand[touch]] = True
        flags[np.arange(len(cand)), first] = False
        c, s = np.nonzero(flags[~touch])
        if len(c):
            k = cand[~touch][c]
            hit[k[touches(k, s)]] = True
        return hit


class Visibility:
    """Batch visibility of fixed inspection points.

    Parameters
    ----------
    arm, world
        The robot (its camera model) and the workspace.
    points
        Inspection points ``(P, 2)`` (workspace units).
    self_occlusion
        Whether the robot's own links (all but the last) block the view; defaults to the
        arm's ``self_occlusion``.
    """

    def __init__(self, arm: Arm, world: World, points: np.ndarray,
                 self_occlusion: bool | None = None) -> None:
        self.arm = arm
        self.world = world
        self.points = np.asarray(points, dtype=float).reshape(-1, 2)
        self.self_occlusion = arm.self_occlusion if self_occlusion is None else self_occlusion
        self._buried = world.in_obstacle(self.points) if len(self.points) else np.zeros(0, bool)
        occluders = world.n_edges or (self.self_occlusion and arm.n_joints > 1)
        self._screen = (_OcclusionScreen(arm, world, self.points, self.self_occlusion)
                        if occluders and len(self.points) else None)

    @property
    def n_points(self) -> int:
        """Number of inspection points."""
        return len(self.points)

    def seen(self, q: np.ndarray) -> np.ndarray:
        """Boolean ``(B, P)`` (or ``(P,)`` for one config): which points each config sees."""
        q = np.asarray(q, dtype=float)
        if q.ndim == 1:
            return self.seen(q[None])[0]
        pts = self.arm.joint_positions(q)
        return self.seen_from(pts, self.arm.heading(q))

    def seen_from(self, joints: np.ndarray, heading: np.ndarray) -> np.ndarray:
        """As :meth:`seen`, from precomputed joint positions ``(B, n + 1, 2)`` and headings ``(B,)``."""
        cand, bearing = self._in_view(joints[:, -1, None, :], heading[:, None], self.points[None])
        cand &= ~self._buried[None, :]
        bi, pi = np.nonzero(cand)
        if len(bi) and self._screen is not None:
            blocked = self._screen.blocked(joints, bearing[bi, pi], bi, pi)
            cand[bi[blocked], pi[blocked]] = False
        return cand

    def sees(self, q: np.ndarray, rows: np.ndarray, points: np.ndarray) -> np.ndarray:
        """Whether configuration ``q[rows[k]]`` sees point ``points[k]``, for every pair ``k``.

        The same test as :meth:`seen` on just the pairs asked for (cheaper when each configuration
        is asked about a few points). ``q`` is ``(B, n)`` (radians), ``rows`` and ``points`` are
        index arrays of one length ``K``; returns ``(K,)`` booleans.
        """
        q = np.atleast_2d(np.asarray(q, dtype=float))
        rows, points = np.asarray(rows, dtype=int).ravel(), np.asarray(points, dtype=int).ravel()
        order = np.argsort(rows, kind="stable")  # the occlusion screen takes its rows sorted
        bi, pi = rows[order], points[order]
        joints = self.arm.joint_positions(q)
        ok, bearing = self._in_view(joints[bi, -1, :], self.arm.heading(q)[bi], self.points[pi])
        ok &= ~self._buried[pi]
        live = np.nonzero(ok)[0]
        if len(live) and self._screen is not None:
            ok[live[self._screen.blocked(joints, bearing[live], bi[live], pi[live])]] = False
        out = np.empty_like(ok)
        out[order] = ok
        return out

    def _in_view(self, ee: np.ndarray, heading: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Range and field of view, broadcast over cameras ``ee`` (``(..., 2)``), their headings
        (radians) and ``points`` (``(..., 2)``): whether each point is in view (a point at the
        camera always is), and its bearing from the camera (radians)."""
        dx, dy = points[..., 0] - ee[..., 0], points[..., 1] - ee[..., 1]
        dist2 = dx * dx + dy * dy
        r = self.arm.sensor_range
        bearing = np.arctan2(dy, dx)
        off = np.abs(wrap_angle(bearing - heading))
        return (dist2 <= r * r) & ((off <= 0.5 * self.arm.fov) | (dist2 == 0.0)), bearing

    def first_seen(self, configs: np.ndarray) -> np.ndarray:
        """For every point, the index of the first waypoint of a path that sees it (``-1``: none)."""
        rows = self.seen(np.atleast_2d(configs))
        return np.where(rows.any(axis=0), rows.argmax(axis=0), -1)

    def new_seen(self, configs: np.ndarray) -> list[list[int]]:
        """Per waypoint of a path, the indices of the points first seen there."""
        first = self.first_seen(configs)
        return [np.nonzero(first == k)[0].tolist() for k in range(len(np.atleast_2d(configs)))]

    def coverage(self, configs: np.ndarray) -> tuple[float, np.ndarray]:
        """Coverage of a path: fraction of points seen from at least one waypoint, and their indices."""
        if self.n_points == 0:
            return float("nan"), np.zeros(0, dtype=int)
        seen = self.seen(np.atleast_2d(configs)).any(axis=0)
        idx = np.nonzero(seen)[0]
        return len(idx) / self.n_points, idx
