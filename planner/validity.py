"""Configuration validity of an arm in a world, vectorised over batches of configurations.

A configuration is valid when

* every joint position (base and end effector included) lies inside the bounds (border
  included);
* no link touches or crosses an obstacle (obstacles are closed sets);
* no two non-adjacent links touch, and no two adjacent links fold onto each other (the
  relative joint angle is +-pi, within :data:`FOLD_TOLERANCE`);
* limited joints lie inside their limits.

:class:`ArmValidity` is the fast batch implementation; :mod:`planner.reference` holds a plain
shapely implementation of the same predicates that the tests compare it against.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from planner.arm import Arm, wrap_angle
from planner.geometry import point_segment_dist2, segment_segment_dist, segments_intersect
from planner.world import World

#: Two adjacent links fold onto each other when their relative angle is within this of +-pi
#: (radians).
FOLD_TOLERANCE = 1e-9

#: Batches are processed in chunks of this many configurations to stay in cache.
CHUNK = 2048


class ArmValidity:
    """Validity and clearance of configurations of ``arm`` in ``world``.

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
        a, b = world.edge_a, world.edge_b
        self._ax, self._ay = a[:, 0].copy(), a[:, 1].copy()
        self._dx, self._dy = (b - a)[:, 0].copy(), (b - a)[:, 1].copy()
        self._k = self._dx * self._ay - self._dy * self._ax
        # index of the edge starting where edge e ends (rings are stored consecutively)
        nxt = np.arange(world.n_edges) + 1
        start = 0
        for ring in world.obstacles:
            nxt[start + len(ring) - 1] = start
            start += len(ring)
        self._next = nxt
        self._ex_lo = np.minimum(a, b)
        self._ex_hi = np.maximum(a, b)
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
        clear = np.empty(len(q))
        for s in range(0, len(q), CHUNK):
            qc = q[s : s + CHUNK]
            pts = self.arm.joint_positions(qc)
            v = self._valid_chunk(qc, pts)
            valid[s : s + CHUNK] = v
            c = self._clearance_chunk(pts)
            clear[s : s + CHUNK] = np.where(v, c, 0.0)
        return valid, clear

    # ------------------------------------------------------------------ internals
    def _valid_chunk(self, q: np.ndarray, pts: np.ndarray) -> np.ndarray:
        if self.base_blocked:
            return np.zeros(len(q), dtype=bool)
        ok = self.world.in_bounds(pts).all(axis=1)
        if self._lo is not None:
            ok &= ((q >= self._lo) & (q <= self._hi)).all(axis=1)
        if q.shape[1] > 1:
            ok &= ~(np.abs(np.abs(wrap_angle(q[:, 1:])) - math.pi) <= FOLD_TOLERANCE).any(axis=1)
        if len(self._pair_i):
            hit = segments_intersect(
                pts[:, self._pair_i], pts[:, self._pair_i + 1], pts[:, self._pair_j], pts[:, self._pair_j + 1]
            )
            ok &= ~hit.any(axis=1)
        if self.world.n_edges:
            ok &= ~self._links_hit_obstacles(pts)
        return ok

    def _links_hit_obstacles(self, pts: np.ndarray) -> np.ndarray:
        """Whether any link of each arm ``(B, n + 1, 2)`` touches any obstacle edge."""
        px, py = pts[..., 0], pts[..., 1]
        # side of every joint relative to every edge line: (B, n + 1, E)
        side = py[..., None] * self._dx - px[..., None] * self._dy - self._k
        d1, d2 = side[:, :-1], side[:, 1:]
        lx, ly = px[:, 1:] - px[:, :-1], py[:, 1:] - py[:, :-1]
        c = lx * py[:, :-1] - ly * px[:, :-1]
        # side of every edge start vertex relative to every link line: (B, n, E)
        o_a = lx[..., None] * self._ay - ly[..., None] * self._ax - c[..., None]
        o_b = o_a[..., self._next]
        hit = (d1 * d2 <= 0.0) & (o_a * o_b <= 0.0)
        if hit.any():
            # collinear link and edge: they meet only if their boxes overlap
            bi, li, ei = np.nonzero(hit & (d1 == 0.0) & (d2 == 0.0))
            if len(bi):
                p0, p1 = pts[bi, li], pts[bi, li + 1]
                lo, hi = np.minimum(p0, p1), np.maximum(p0, p1)
                apart = ((lo > self._ex_hi[ei]) | (hi < self._ex_lo[ei])).any(axis=1)
                hit[bi[apart], li[apart], ei[apart]] = False
        return hit.any(axis=(1, 2))

    def _clearance_chunk(self, pts: np.ndarray) -> np.ndarray:
        xmin, ymin, xmax, ymax = self.world.bounds
        x, y = pts[:, 1:, 0], pts[:, 1:, 1]  # the base never moves
        clear = np.minimum(np.minimum(x - xmin, xmax - x), np.minimum(y - ymin, ymax - y)).min(axis=1)
        if self.world.n_edges:
            a, b = self.world.edge_a, self.world.edge_b
            joint_edge = point_segment_dist2(pts[:, :, None, :], a, b).min(axis=(1, 2))
            vert_link = point_segment_dist2(a, pts[:, :-1, None, :], pts[:, 1:, None, :]).min(axis=(1, 2))
            clear = np.minimum(clear, np.sqrt(np.minimum(joint_edge, vert_link)))
        if len(self._pair_i):
            dist = segment_segment_dist(
                pts[:, self._pair_i], pts[:, self._pair_i + 1], pts[:, self._pair_j], pts[:, self._pair_j + 1]
            )
            clear = np.minimum(clear, 0.5 * dist.min(axis=1))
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
                return f"joint {j} at ({x:.2f}, {y:.2f}) is out of bounds"
        n = len(q)
        for i in range(n):
            for j in range(i + 2, n):
                if _seg_hit(pts[i], pts[i + 1], pts[j], pts[j + 1]):
                    return f"links {i} and {j} collide"
        edges = self._edge_list()
        for j in range(n):
            p0, p1 = pts[j], pts[j + 1]
            for owner, a, b in edges:
                if _seg_hit(p0, p1, a, b):
                    return f"link {j} touches obstacle {owner}"
        return None

    def _edge_list(self) -> list[tuple[int, tuple[float, float], tuple[float, float]]]:
        cached = getattr(self, "_edges_py", None)
        if cached is None:
            cached = [
                (int(o), (float(a[0]), float(a[1])), (float(b[0]), float(b[1])))
                for o, a, b in zip(self.world.edge_owner, self.world.edge_a, self.world.edge_b)
            ]
            self._edges_py = cached
        return cached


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
