"""Configuration validity of an arm in a world, vectorised over batches of configurations.

A configuration is valid when

* every joint position (base and end effector included) lies inside the bounds (border
  included);
* no link touches or crosses an obstacle (obstacles are closed sets);
* no two non-adjacent links touch, and no two adjacent links fold onto each other (the
  relative joint angle is +-pi, within :data:`FOLD_TOLERANCE`);
* limited joints lie inside their limits.

:class:`ArmValidity` is the fast batch implementation; :mod:`planner.core.reference` holds a plain
shapely implementation of the same predicates that the tests compare it against.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from planner.core.arm import Arm, wrap_angle
from planner.core.world import World

#: Two adjacent links fold onto each other when their relative angle is within this of +-pi
#: (radians).
FOLD_TOLERANCE = 1e-9

#: Batches are processed in chunks of this many configurations to stay in cache.
CHUNK = 4096

#: Obstacle edges per broad-phase group (consecutive edges of one ring).
EDGE_GROUP = 4

Point = tuple[float, float]


class ArmValidity:
    """Validity and clearance of configurations of ``arm`` in ``world``.

    Obstacle edges are tested in groups of :data:`EDGE_GROUP` consecutive edges of one ring: a
    link is compared exactly only with the edges of the groups whose bounding box meets its own
    (a broad phase that changes no answer, since touching segments have touching boxes). Arrays
    keep their long axis (configurations, links) last, so numpy's inner loops stay long.

    Parameters
    ----------
    arm, world
        The robot and its workspace.
    """

    def __init__(self, arm: Arm, world: World) -> None:
        self.arm = arm
        self.world = world
        n = arm.n_joints
        pairs = [(i, j) for i in range(n) for j in range(i + 2, n)]
        self._pair_i = np.array([p[0] for p in pairs], dtype=int)
        self._pair_j = np.array([p[1] for p in pairs], dtype=int)
        groups: list[list[int]] = []
        start = 0
        for ring in world.obstacles:
            k = len(ring)
            for s in range(0, k, EDGE_GROUP):
                idx = list(range(start + s, start + min(s + EDGE_GROUP, k)))
                groups.append(idx + [idx[-1]] * (EDGE_GROUP - len(idx)))  # a repeated edge is harmless
            start += k
        slots = np.array(groups, dtype=int).reshape(-1, EDGE_GROUP).T  # (EDGE_GROUP, G)
        slot_a, slot_b = world.edge_a[slots], world.edge_b[slots]  # (EDGE_GROUP, G, 2)
        #: Per group slot: edge start, end, direction and inverse squared length, ``(EDGE_GROUP, G)``.
        self._sax, self._say = slot_a[..., 0].copy(), slot_a[..., 1].copy()
        self._sbx, self._sby = slot_b[..., 0].copy(), slot_b[..., 1].copy()
        self._sdx, self._sdy = self._sbx - self._sax, self._sby - self._say
        self._sinv = _inverse(self._sdx * self._sdx + self._sdy * self._sdy)
        ends = np.concatenate((slot_a, slot_b))
        #: Group bounding boxes, each coordinate ``(G, 1)`` to broadcast against links.
        self._glo_x, self._glo_y = ends[..., 0].min(axis=0)[:, None], ends[..., 1].min(axis=0)[:, None]
        self._ghi_x, self._ghi_y = ends[..., 0].max(axis=0)[:, None], ends[..., 1].max(axis=0)[:, None]
        #: The same groups as plain floats for :meth:`first_problem`: owner, box, edges.
        self._groups_py: list[tuple[int, float, float, float, float, list[tuple[Point, Point]]]] = []
        for g in range(slots.shape[1]):
            edges = [((float(a[0]), float(a[1])), (float(b[0]), float(b[1])))
                     for a, b in zip(slot_a[:, g], slot_b[:, g])]
            box = (float(self._glo_x[g, 0]), float(self._glo_y[g, 0]),
                   float(self._ghi_x[g, 0]), float(self._ghi_y[g, 0]))
            self._groups_py.append((int(world.edge_owner[slots[0, g]]), *box, list(dict.fromkeys(edges))))
        self.base_blocked = bool(world.in_obstacle(np.asarray(arm.base)))
        if arm.joint_limits is not None:
            self._lo, self._hi = arm.lower, arm.upper
        else:
            self._lo = self._hi = None

    # ------------------------------------------------------------------ batch API
    def is_valid(self, q: np.ndarray) -> np.ndarray:
        """Validity of configurations ``(B, n)`` (or one ``(n,)``): boolean ``(B,)`` (or scalar)."""
        q = np.asarray(q, dtype=float)
        if q.ndim == 1:
            return bool(self.is_valid(q[None])[0])
        out = np.empty(len(q), dtype=bool)
        for s in range(0, len(q), CHUNK):
            out[s : s + CHUNK] = self._valid_chunk(q[s : s + CHUNK], self.arm.joint_positions(q[s : s + CHUNK]))
        return out

    def check(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Validity and clearance of configurations ``(B, n)``.

        Returns
        -------
        valid : numpy.ndarray
            Boolean ``(B,)``.
        clearance : numpy.ndarray
            ``(B,)`` workspace units: the smallest of the distance from the arm to every
            obstacle, from every joint but the base to the bounds' border, and half the distance between
            any two non-adjacent links; 0 where invalid. No point of the arm can move by less
            than this and reach a collision.
        """
        q = np.asarray(q, dtype=float)
        valid = np.empty(len(q), dtype=bool)
        clear = np.zeros(len(q))
        for s in range(0, len(q), CHUNK):
            qc = q[s : s + CHUNK]
            pts = self.arm.joint_positions(qc)
            v = self._valid_chunk(qc, pts)
            valid[s : s + CHUNK] = v
            idx = np.nonzero(v)[0]
            if len(idx):
                clear[s + idx] = self._clearance_chunk(pts[idx])
        return valid, clear

    # ------------------------------------------------------------------ internals
    def _valid_chunk(self, q: np.ndarray, pts: np.ndarray) -> np.ndarray:
        """Validity of ``q`` with joint positions ``pts``; each costlier test only runs on the
        configurations that passed the cheaper ones."""
        if self.base_blocked:
            return np.zeros(len(q), dtype=bool)
        ok = self.world.in_bounds(pts).all(axis=1)
        if self._lo is not None:
            ok &= ((q >= self._lo) & (q <= self._hi)).all(axis=1)
        if q.shape[1] > 1:
            ok &= ~(np.abs(np.abs(wrap_angle(q[:, 1:])) - math.pi) <= FOLD_TOLERANCE).any(axis=1)
        idx = np.nonzero(ok)[0]
        if len(idx) and len(self._pair_i):
            hit = _hits(*self._link_pairs(pts[idx])).any(axis=0)
            ok[idx[hit]] = False
            idx = idx[~hit]
        if len(idx) and self.world.n_edges:
            ok[idx[self._links_hit_obstacles(pts[idx])]] = False
        return ok

    def _link_pairs(self, pts: np.ndarray) -> tuple[np.ndarray, ...]:
        """Coordinates of the non-adjacent link pairs of arms ``(B, n + 1, 2)``: the first links'
        ``x0, y0, x1, y1`` and the second links' ``ax, ay, bx, by``, ``(P, B)`` each."""
        x, y = pts[:, :, 0].T, pts[:, :, 1].T  # (n + 1, B)
        i, j = self._pair_i, self._pair_j
        return x[i], y[i], x[i + 1], y[i + 1], x[j], y[j], x[j + 1], y[j + 1]

    def _near_groups(self, pts: np.ndarray, margin2: np.ndarray | None) -> tuple[np.ndarray, ...]:
        """Links and edge groups whose boxes are closer than ``sqrt(margin2)`` (``(B,)``), or
        touch when ``margin2`` is None.

        Returns the link start and end points ``(M, 2)``, the group indices ``(M,)`` and the
        configuration indices ``(M,)`` of the ``M`` near pairs.
        """
        n = pts.shape[1] - 1
        p0 = pts[:, :-1].reshape(-1, 2)
        p1 = pts[:, 1:].reshape(-1, 2)
        lo_x, hi_x = np.minimum(p0[:, 0], p1[:, 0]), np.maximum(p0[:, 0], p1[:, 0])
        lo_y, hi_y = np.minimum(p0[:, 1], p1[:, 1]), np.maximum(p0[:, 1], p1[:, 1])
        if margin2 is None:
            near = ((lo_x <= self._ghi_x) & (hi_x >= self._glo_x)
                    & (lo_y <= self._ghi_y) & (hi_y >= self._glo_y))  # (G, B * n)
        else:
            gx = np.maximum(np.maximum(self._glo_x - hi_x, lo_x - self._ghi_x), 0.0)
            gy = np.maximum(np.maximum(self._glo_y - hi_y, lo_y - self._ghi_y), 0.0)
            near = gx * gx + gy * gy < np.repeat(margin2, n)
        gi, link = np.nonzero(near)
        return p0[link], p1[link], gi, link // n

    def _links_hit_obstacles(self, pts: np.ndarray) -> np.ndarray:
        """Whether any link of each arm ``(B, n + 1, 2)`` touches any obstacle edge."""
        p0, p1, gi, owner = self._near_groups(pts, None)
        out = np.zeros(len(pts), dtype=bool)
        if len(gi):
            x0, y0, x1, y1 = p0[:, 0].copy(), p0[:, 1].copy(), p1[:, 0].copy(), p1[:, 1].copy()
            # every edge of each group at once: (EDGE_GROUP, M) against the M links
            hit = _hits(x0, y0, x1, y1, self._sax[:, gi], self._say[:, gi], self._sbx[:, gi],
                        self._sby[:, gi]).any(axis=0)
            out[owner[hit]] = True
        return out

    def _clearance_chunk(self, pts: np.ndarray) -> np.ndarray:
        """Clearance (see :meth:`check`) of VALID arms ``(B, n + 1, 2)``."""
        xmin, ymin, xmax, ymax = self.world.bounds
        x, y = pts[:, 1:, 0], pts[:, 1:, 1]  # the base never moves
        clear = np.minimum(np.minimum(x - xmin, xmax - x), np.minimum(y - ymin, ymax - y)).min(axis=1)
        if len(self._pair_i):
            # valid arms: non-adjacent links do not meet, so their distance is the end points'
            clear = np.minimum(clear, 0.5 * np.sqrt(_apart_segments_d2(*self._link_pairs(pts))).min(axis=0))
        if self.world.n_edges:
            # only groups closer to a link than the clearance so far can lower it
            p0, p1, gi, owner = self._near_groups(pts, clear * clear)
            if len(gi):
                x0, y0, x1, y1 = p0[:, 0].copy(), p0[:, 1].copy(), p1[:, 0].copy(), p1[:, 1].copy()
                lx, ly = x1 - x0, y1 - y0
                linv = _inverse(lx * lx + ly * ly)
                # every edge of each group at once, (EDGE_GROUP, M); valid arms do not touch
                # obstacles, so the closest points include an end point of the link or the edge
                ax, ay, dx, dy = self._sax[:, gi], self._say[:, gi], self._sdx[:, gi], self._sdy[:, gi]
                inv, bx, by = self._sinv[:, gi], self._sbx[:, gi], self._sby[:, gi]
                d2 = np.minimum(np.minimum(_point_seg_d2(x0, y0, ax, ay, dx, dy, inv),
                                           _point_seg_d2(x1, y1, ax, ay, dx, dy, inv)),
                                np.minimum(_point_seg_d2(ax, ay, x0, y0, lx, ly, linv),
                                           _point_seg_d2(bx, by, x0, y0, lx, ly, linv))).min(axis=0)
                nearest = np.full(len(pts), np.inf)
                np.minimum.at(nearest, owner, d2)
                clear = np.minimum(clear, np.sqrt(nearest))
        return clear

    # ------------------------------------------------------------------ one state
    def is_valid_one(self, q: Sequence[float]) -> bool:
        """Validity of ONE configuration with plain Python floats (for per-state callbacks)."""
        return self.first_problem(q) is None

    def first_problem(self, q: Sequence[float]) -> str | None:
        """Why one configuration is invalid, in words, or ``None`` when it is valid."""
        q = [float(v) for v in q]
        if self.base_blocked:
            return "the base lies in an obstacle"
        if self.arm.joint_limits is not None:
            for j, (v, lim) in enumerate(zip(q, self.arm.joint_limits)):
                if lim is not None and not lim[0] <= v <= lim[1]:
                    lo, hi = lim
                    return f"joint {j} angle {v:.4g} is outside its limits [{lo:.4g}, {hi:.4g}]"
        for j in range(1, len(q)):
            w = (q[j] + math.pi) % (2.0 * math.pi) - math.pi
            if abs(abs(w) - math.pi) <= FOLD_TOLERANCE:
                return f"links {j - 1} and {j} fold onto each other"
        pts = self.arm.joint_positions_one(q)
        xmin, ymin, xmax, ymax = self.world.bounds
        for j, (x, y) in enumerate(pts):
            if not (xmin <= x <= xmax and ymin <= y <= ymax):
                return f"joint {j} at ({x:.6g}, {y:.6g}) is out of bounds"
        n = len(q)
        for i in range(n):
            for j in range(i + 2, n):
                if _seg_hit(pts[i], pts[i + 1], pts[j], pts[j + 1]):
                    return f"links {i} and {j} collide"
        for j in range(n):
            p0, p1 = pts[j], pts[j + 1]
            lo_x, hi_x = min(p0[0], p1[0]), max(p0[0], p1[0])
            lo_y, hi_y = min(p0[1], p1[1]), max(p0[1], p1[1])
            for owner, g_lo_x, g_lo_y, g_hi_x, g_hi_y, edges in self._groups_py:
                if lo_x > g_hi_x or hi_x < g_lo_x or lo_y > g_hi_y or hi_y < g_lo_y:
                    continue  # the same broad phase as the batch test
                for a, b in edges:
                    if _seg_hit(p0, p1, a, b):
                        return f"link {j} touches obstacle {owner}"
        return None


def _orient(ax: float, ay: float, bx: float, by: float, cx: float, cy: float) -> float:
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


def _seg_hit(p1: tuple[float, float], p2: tuple[float, float],
             q1: tuple[float, float], q2: tuple[float, float]) -> bool:
    """Plain-float closed-segment intersection (same rule as :func:`segments_intersect`)."""
    if (max(p1[0], p2[0]) < min(q1[0], q2[0]) or max(q1[0], q2[0]) < min(p1[0], p2[0])
            or max(p1[1], p2[1]) < min(q1[1], q2[1]) or max(q1[1], q2[1]) < min(p1[1], p2[1])):
        return False
    d1 = _orient(q1[0], q1[1], q2[0], q2[1], p1[0], p1[1])
    d2 = _orient(q1[0], q1[1], q2[0], q2[1], p2[0], p2[1])
    if d1 * d2 > 0.0:
        return False
    d3 = _orient(p1[0], p1[1], p2[0], p2[1], q1[0], q1[1])
    d4 = _orient(p1[0], p1[1], p2[0], p2[1], q2[0], q2[1])
    return d3 * d4 <= 0.0


# ---------------------------------------------------------------------- 1-D array kernels
# The batch tests above gather candidate pairs into contiguous 1-D coordinate arrays and use
# these kernels, the same rules as :mod:`planner.core.geometry` without its broadcasting overhead.
def _inverse(v: np.ndarray) -> np.ndarray:
    """``1 / v`` where ``v > 0``, else 0 (for squared lengths of possibly degenerate segments)."""
    return np.divide(1.0, v, out=np.zeros_like(v), where=v > 0.0)


def _point_seg_d2(px: np.ndarray, py: np.ndarray, ax: np.ndarray, ay: np.ndarray, dx: np.ndarray,
                  dy: np.ndarray, inv: np.ndarray) -> np.ndarray:
    """Squared distance from points ``p`` to segments ``a -> a + d`` (``inv = 1 / |d|^2``)."""
    wx, wy = px - ax, py - ay
    t = np.minimum(np.maximum((wx * dx + wy * dy) * inv, 0.0), 1.0)
    ex, ey = wx - t * dx, wy - t * dy
    return ex * ex + ey * ey


def _apart_segments_d2(x0: np.ndarray, y0: np.ndarray, x1: np.ndarray, y1: np.ndarray, ax: np.ndarray,
                       ay: np.ndarray, bx: np.ndarray, by: np.ndarray) -> np.ndarray:
    """Squared distance between closed segments ``(x0, y0)-(x1, y1)`` and ``a-b`` that do not
    meet: the smallest end-point-to-segment distance (the numbers of
    :func:`planner.core.geometry.segment_segment_dist`)."""
    rx, ry, sx, sy = x1 - x0, y1 - y0, bx - ax, by - ay
    r2, s2 = rx * rx + ry * ry, sx * sx + sy * sy
    return np.minimum(np.minimum(_point_seg_d2_div(x0, y0, ax, ay, sx, sy, s2),
                                 _point_seg_d2_div(x1, y1, ax, ay, sx, sy, s2)),
                      np.minimum(_point_seg_d2_div(ax, ay, x0, y0, rx, ry, r2),
                                 _point_seg_d2_div(bx, by, x0, y0, rx, ry, r2)))


def _point_seg_d2_div(px: np.ndarray, py: np.ndarray, ax: np.ndarray, ay: np.ndarray, dx: np.ndarray,
                      dy: np.ndarray, den: np.ndarray) -> np.ndarray:
    """Squared distance from points ``p`` to segments ``a -> a + d`` (``den = |d|^2``), dividing
    as :func:`planner.core.geometry.point_segment_dist2` does."""
    wx, wy = px - ax, py - ay
    t = np.clip(np.divide(wx * dx + wy * dy, den, out=np.zeros(np.broadcast(wx, den).shape), where=den > 0.0),
                0.0, 1.0)
    ex, ey = wx - t * dx, wy - t * dy
    return ex * ex + ey * ey


def _hits(x0: np.ndarray, y0: np.ndarray, x1: np.ndarray, y1: np.ndarray, ax: np.ndarray,
          ay: np.ndarray, bx: np.ndarray, by: np.ndarray) -> np.ndarray:
    """Whether closed segments ``(x0, y0)-(x1, y1)`` and ``a-b`` meet (as :func:`segments_intersect`)."""
    rx, ry, sx, sy = x1 - x0, y1 - y0, bx - ax, by - ay
    d1 = sx * (y0 - ay) - sy * (x0 - ax)
    d2 = sx * (y1 - ay) - sy * (x1 - ax)
    d3 = rx * (ay - y0) - ry * (ax - x0)
    d4 = rx * (by - y0) - ry * (bx - x0)
    return ((d1 * d2 <= 0.0) & (d3 * d4 <= 0.0)
            & (np.minimum(x0, x1) <= np.maximum(ax, bx)) & (np.minimum(ax, bx) <= np.maximum(x0, x1))
            & (np.minimum(y0, y1) <= np.maximum(ay, by)) & (np.minimum(ay, by) <= np.maximum(y0, y1)))
