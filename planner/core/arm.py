"""Planar n-link arm: forward kinematics and camera model, vectorised over batches.

Joint angles are relative to the previous link (the first one to the base heading), in
radians. All functions accept a single configuration of shape ``(n,)`` or a batch of shape
``(B, n)`` and return arrays with the matching leading shape.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

TWO_PI = 2.0 * math.pi

#: Course defaults (the homework arm the seed report was written for).
COURSE_LINKS = (80.0, 70.0, 40.0, 40.0)
COURSE_FOV = math.pi / 3.0
COURSE_RANGE = 60.0
#: Reach of the course arm (workspace units): the scale the algorithms' default lengths were set at.
COURSE_REACH = sum(COURSE_LINKS)


def wrap_angle(a: np.ndarray | float) -> np.ndarray | float:
    """Wrap angles to ``[-pi, pi)`` (radians)."""
    return (np.asarray(a) + math.pi) % TWO_PI - math.pi


def wrap_float(a: float) -> float:
    """Plain-float version of :func:`wrap_angle`, for per-state hot paths."""
    return (a + math.pi) % TWO_PI - math.pi


@dataclass(frozen=True)
class Arm:
    """An n-link planar arm with a camera on its end effector.

    Parameters
    ----------
    links
        Link lengths (workspace units), base to tip; all positive.
    base
        Base position ``(x, y)`` (workspace units).
    base_angle
        Heading of joint 0's zero direction (radians).
    fov
        Camera field of view (radians), centred on the end-effector heading.
    range
        Camera range (workspace units); ``None`` means unlimited.
    joint_limits
        Optional, one entry per joint: ``(lo, hi)`` (radians) for a limited joint, which never
        wraps, or ``None`` for a free joint, which rotates fully and wraps. A pair spanning a full
        turn is stored as ``None``; all-free limits are stored as ``None`` as a whole.
    self_occlusion
        Whether the arm's own links (all but the last) block the camera's view.
    """

    links: tuple[float, ...] = COURSE_LINKS
    base: tuple[float, float] = (0.0, 0.0)
    base_angle: float = 0.0
    fov: float = COURSE_FOV
    range: float | None = COURSE_RANGE
    joint_limits: tuple[tuple[float, float] | None, ...] | None = None
    self_occlusion: bool = False

    def __post_init__(self) -> None:
        links = tuple(float(v) for v in self.links)
        if not links:
            raise ValueError("an arm needs at least one link")
        if not all(math.isfinite(v) and v > 0.0 for v in links):
            raise ValueError(f"link lengths must be positive and finite, got {links}")
        object.__setattr__(self, "links", links)
        object.__setattr__(self, "base", (float(self.base[0]), float(self.base[1])))
        if not 0.0 < self.fov <= TWO_PI:
            raise ValueError(f"fov must be in (0, 2*pi], got {self.fov}")
        if self.range is not None and not self.range > 0.0:
            raise ValueError(f"range must be positive or None, got {self.range}")
        if self.joint_limits is not None:
            if len(self.joint_limits) != len(links):
                raise ValueError("joint_limits needs one entry ((lo, hi) or None) per joint")
            lims: list[tuple[float, float] | None] = []
            for entry in self.joint_limits:
                if entry is None:
                    lims.append(None)
                    continue
                lo, hi = float(entry[0]), float(entry[1])
                if not lo < hi:
                    raise ValueError(f"a joint limit needs lo < hi, got ({lo}, {hi})")
                lims.append(None if hi - lo >= TWO_PI else (lo, hi))
            object.__setattr__(self, "joint_limits", tuple(lims) if any(lims) else None)

    # ------------------------------------------------------------------ shape facts
    @property
    def n_joints(self) -> int:
        """Number of joints (= links)."""
        return len(self.links)

    @property
    def reach(self) -> float:
        """Maximum distance from the base to the end effector (workspace units)."""
        return float(sum(self.links))

    @property
    def lever_arms(self) -> np.ndarray:
        """``R[i]`` = length of the chain beyond joint ``i`` (workspace units).

        A rotation of joint ``i`` by ``d`` radians moves no point of the arm by more than
        ``|d| * R[i]``; this bounds the workspace motion of an interpolated joint move.
        """
        return np.cumsum(np.asarray(self.links)[::-1])[::-1].copy()

    @property
    def limited(self) -> np.ndarray:
        """Boolean mask ``(n,)`` of the joints that have limits (and so never wrap)."""
        if self.joint_limits is None:
            return np.zeros(self.n_joints, dtype=bool)
        return np.array([lim is not None for lim in self.joint_limits])

    @property
    def lower(self) -> np.ndarray:
        """Lower joint limits ``(n,)`` (radians); ``-inf`` for free joints."""
        if self.joint_limits is None:
            return np.full(self.n_joints, -math.inf)
        return np.array([-math.inf if lim is None else lim[0] for lim in self.joint_limits])

    @property
    def upper(self) -> np.ndarray:
        """Upper joint limits ``(n,)`` (radians); ``inf`` for free joints."""
        if self.joint_limits is None:
            return np.full(self.n_joints, math.inf)
        return np.array([math.inf if lim is None else lim[1] for lim in self.joint_limits])

    @property
    def sensor_range(self) -> float:
        """Camera range as a float (``inf`` when unlimited)."""
        return math.inf if self.range is None else float(self.range)

    # ------------------------------------------------------------------ kinematics
    def joint_positions(self, q: np.ndarray) -> np.ndarray:
        """Positions of the base, every joint and the end effector.

        Parameters
        ----------
        q
            Configurations, shape ``(n,)`` or ``(B, n)`` (radians).

        Returns
        -------
        numpy.ndarray
            Shape ``(n + 1, 2)`` or ``(B, n + 1, 2)`` (workspace units).
        """
        q = np.asarray(q, dtype=float)
        theta = self.base_angle + np.cumsum(q, axis=-1)
        links = np.asarray(self.links)
        steps = np.stack((links * np.cos(theta), links * np.sin(theta)), axis=-1)
        out = np.empty((*q.shape[:-1], q.shape[-1] + 1, 2))
        out[..., 0, :] = self.base
        np.cumsum(steps, axis=-2, out=out[..., 1:, :])
        out[..., 1:, :] += self.base
        return out

    def end_effector(self, q: np.ndarray) -> np.ndarray:
        """End-effector position, shape ``(2,)`` or ``(B, 2)`` (workspace units)."""
        return self.joint_positions(q)[..., -1, :]

    def pose_jacobian(self, positions: np.ndarray) -> np.ndarray:
        """Jacobians ``(B, 3, n)`` of the end-effector pose (x, y, unwrapped heading) with respect
        to the joint angles, from joint positions ``(B, n + 1, 2)`` (:meth:`joint_positions`):
        joint ``i`` turns the end effector about itself, ``d ee / d q_i = perp(ee - p_i)``, and
        the heading by 1."""
        lever = positions[:, -1:, :] - positions[:, :-1, :]  # (B, n, 2): from joint i to the end effector
        return np.stack((-lever[..., 1], lever[..., 0], np.ones(lever.shape[:-1])), axis=1)

    def heading(self, q: np.ndarray) -> np.ndarray:
        """End-effector (camera) heading wrapped to ``[-pi, pi)`` (radians)."""
        q = np.asarray(q, dtype=float)
        return wrap_angle(self.base_angle + q.sum(axis=-1))

    def joint_positions_one(self, q: list[float] | tuple[float, ...]) -> list[tuple[float, float]]:
        """Plain-float forward kinematics of one configuration (for per-state callbacks)."""
        x, y = self.base
        th = self.base_angle
        pts = [(x, y)]
        for length, a in zip(self.links, q):
            th += a
            x += length * math.cos(th)
            y += length * math.sin(th)
            pts.append((x, y))
        return pts

    def check_config_shape(self, q: np.ndarray) -> np.ndarray:
        """Return ``q`` as a float array of shape ``(B, n)``; raise ``ValueError`` otherwise."""
        q = np.asarray(q, dtype=float)
        if q.ndim == 1:
            q = q[None, :]
        if q.ndim != 2 or q.shape[1] != self.n_joints:
            raise ValueError(f"expected configurations with {self.n_joints} joints, got shape {q.shape}")
        return q
