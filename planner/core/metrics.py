"""Distances between arm configurations.

Three metrics, as in the seed report:

``ee``
    Euclidean distance between end-effector positions (the seed's d1; workspace units).
``joints``
    Sum over joints 1..n (end effector included) of the Euclidean distance between
    corresponding joint positions (the seed's d2, the default cost; workspace units).
``cspace``
    Euclidean norm of the joint difference (radians); free joints take the wrapped,
    shortest-arc difference, limited joints the plain one.
"""

from __future__ import annotations

from enum import Enum

import numpy as np

from planner.core.arm import Arm, wrap_angle


class Metric(str, Enum):
    """Configuration-distance metric."""

    EE = "ee"
    JOINTS = "joints"
    CSPACE = "cspace"


def joint_delta(arm: Arm, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Joint motion from ``a`` to ``b`` (radians), broadcasting over leading axes.

    Free joints move along the shortest arc (wrapped difference in ``[-pi, pi)``); joints
    with limits move linearly inside their interval and never wrap.
    """
    d = np.asarray(b, dtype=float) - np.asarray(a, dtype=float)
    if arm.joint_limits is None:
        return wrap_angle(d)
    return np.where(arm.limited, d, wrap_angle(d))


def interpolate(arm: Arm, a: np.ndarray, b: np.ndarray, t: np.ndarray | float) -> np.ndarray:
    """Configurations a fraction ``t`` of the way from ``a`` to ``b`` (see :func:`joint_delta`).

    ``t`` broadcasts against the leading axes; free joints are wrapped to ``[-pi, pi)``.
    """
    return along(arm, a, joint_delta(arm, a, b), t)


def along(arm: Arm, a: np.ndarray, delta: np.ndarray, t: np.ndarray | float) -> np.ndarray:
    """:func:`interpolate` from the joint motions ``delta = joint_delta(arm, a, b)`` when they are
    already at hand (the same numbers)."""
    a = np.asarray(a, dtype=float)
    t = np.asarray(t, dtype=float)
    q = a + (t[..., None] * delta if t.ndim else t * delta)
    return normalise(arm, q)


def normalise(arm: Arm, q: np.ndarray) -> np.ndarray:
    """Wrap free joints to ``[-pi, pi)``; leave limited joints as they are."""
    q = np.asarray(q, dtype=float)
    if arm.joint_limits is None:
        return wrap_angle(q)
    return np.where(arm.limited, q, wrap_angle(q))


def joints_distance_from_positions(pa: np.ndarray, pb: np.ndarray) -> np.ndarray:
    """``joints`` metric from precomputed joint positions ``(..., n + 1, 2)``."""
    diff = np.asarray(pa)[..., 1:, :] - np.asarray(pb)[..., 1:, :]
    return np.sqrt((diff * diff).sum(axis=-1)).sum(axis=-1)


def distance(arm: Arm, a: np.ndarray, b: np.ndarray, metric: Metric = Metric.JOINTS) -> np.ndarray:
    """Distance between configurations under ``metric``.

    ``a`` and ``b`` broadcast: one pair ``(n,)``/``(n,)`` gives a scalar, one against many
    ``(n,)``/``(B, n)`` gives ``(B,)``.
    """
    metric = Metric(metric)
    if metric is Metric.CSPACE:
        d = joint_delta(arm, a, b)
        return np.sqrt((d * d).sum(axis=-1))
    pa, pb = arm.joint_positions(a), arm.joint_positions(b)
    if metric is Metric.EE:
        diff = pa[..., -1, :] - pb[..., -1, :]
        return np.sqrt((diff * diff).sum(axis=-1))
    return joints_distance_from_positions(pa, pb)


def path_cost(arm: Arm, configs: np.ndarray, metric: Metric = Metric.JOINTS) -> float:
    """Sum of ``metric`` distances between consecutive waypoints of a path ``(N, n)``."""
    configs = np.asarray(configs, dtype=float)
    if len(configs) < 2:
        return 0.0
    return float(distance(arm, configs[:-1], configs[1:], metric).sum())
