"""Which inspection points the end-effector camera sees, batched over configs and points.

A point ``p`` is seen from a configuration when

* it is within the camera range: ``|p - ee| <= range`` (no limit when the range is ``None``);
* it is inside the field of view: the bearing to ``p`` minus the end-effector heading,
  wrapped to ``[-pi, pi)``, lies within ``+-fov/2``. The course code compares unwrapped
  angles clipped at +-pi and so misses points whose bearing straddles +-pi; we wrap;
* the sight segment ``ee -> p`` touches no obstacle (obstacles are closed sets);
* with ``self_occlusion`` on, the sight segment also touches no link but the last one.

A point exactly at the end effector counts as seen.
"""

from __future__ import annotations

import numpy as np

from planner.arm import Arm, wrap_angle
from planner.geometry import segments_intersect
from planner.world import World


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
        ee = joints[:, -1, :]
        d = self.points[None, :, :] - ee[:, None, :]
        dist2 = (d * d).sum(axis=-1)
        r = self.arm.sensor_range
        cand = dist2 <= r * r
        bearing = np.arctan2(d[..., 1], d[..., 0])
        off = np.abs(wrap_angle(bearing - heading[:, None]))
        cand &= (off <= 0.5 * self.arm.fov) | (dist2 == 0.0)
        cand &= ~self._buried[None, :]
        bi, pi = np.nonzero(cand)
        if len(bi) and self.world.n_edges:
            blocked = self.world.segments_blocked(ee[bi], self.points[pi])
            cand[bi[blocked], pi[blocked]] = False
            keep = ~blocked
            bi, pi = bi[keep], pi[keep]
        if len(bi) and self.self_occlusion and joints.shape[1] > 2:
            a, b = joints[bi, :-2, :], joints[bi, 1:-1, :]
            hit = segments_intersect(ee[bi, None, :], self.points[pi, None, :], a, b).any(axis=1)
            cand[bi[hit], pi[hit]] = False
        return cand

    def coverage(self, configs: np.ndarray) -> tuple[float, np.ndarray]:
        """Coverage of a path: fraction of points seen from at least one waypoint, and their indices."""
        if self.n_points == 0:
            return float("nan"), np.zeros(0, dtype=int)
        seen = self.seen(np.atleast_2d(configs)).any(axis=0)
        idx = np.nonzero(seen)[0]
        return len(idx) / self.n_points, idx
