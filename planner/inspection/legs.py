"""Legs of an inspection tour: how two viewpoints are joined, and what that is estimated to cost.

The tour planner (:mod:`planner.inspection.tour`) sees leg planning only through the small
:class:`LegPlanner` protocol, so a roadmap (e.g. a PRM with true shortest-path costs) can replace
the default without touching the cover or the routing:

``connect(a, b, deadline)``
    Waypoints ``(L, n)`` from ``a`` to ``b`` (both included, ``L >= 2``), every motion between
    consecutive waypoints collision-free; ``None`` when no connection was found before the
    deadline or within the planner's own counts. With an expired deadline it makes only its
    cheap, bounded attempts (milliseconds), never a search.
``quick(sources, targets)``
    Only the cheap, bounded attempts (milliseconds: a direct motion, a roadmap query) on many
    legs ``sources[k] -> targets[k]`` at once, batch-vectorised: a list of waypoint arrays or
    ``None``. The tour uses it to validate a route's legs lazily before it pays for more;
    ``connect`` makes the same attempts first.
``costs(sources, targets)``
    Estimated leg costs ``(k, m)`` from every source configuration to every target, in the
    problem's cost metric (symmetric in its two arguments, ``>= 0``, finite or ``inf`` for
    "known not to connect"). Routing calls it with a few tour nodes against thousands of
    candidates, so it must be batch-vectorised.
``add_path(path)``
    Take a valid path (every motion certified: the tour's best path) in as known legs, so
    later estimates and legs can follow it; returns whether the planner keeps such paths (a
    roadmap does; :class:`DirectOrConnect` does not).
``prices_planned_legs``
    Whether ``costs`` already prices every leg ``connect`` and ``quick`` returned at its true
    cost (a roadmap whose every leg is a shortest path); otherwise the tour overrides the
    estimates of the legs it has planned with their true costs.
``searched``, ``time_capped``
    Counters: legs found by a search, and searches a time cap stopped.

:class:`DirectOrConnect` is the default: the straight-line distance in the problem's metric as
the estimate; the direct motion when it is valid, else the cheapest valid detour through one
of a few random via configurations near the midpoint (one batched motion check), else
bidirectional RRT-Connect, shortcut.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from planner.core.budget import Deadline
from planner.core.checks import require_counts
from planner.core.metrics import distance
from planner.core.problem import Goal, Problem
from planner.core.result import Status
from planner.motion.connect import ConnectOptions, plan_connect
from planner.motion.goals import GoalMode
from planner.motion.space import JointSpace
from planner.post.shortcut import ShortcutOptions, shortcut_path

log = logging.getLogger(__name__)

#: Waypoints of a direct motion (its two ends).
DIRECT_WAYPOINTS = 2


@runtime_checkable
class LegPlanner(Protocol):
    """Joins two configurations and estimates leg costs (see the module docstring)."""

    def connect(self, a: np.ndarray, b: np.ndarray, deadline: Deadline) -> np.ndarray | None:
        """Waypoints ``(L, n)`` from ``a`` to ``b`` (radians), or ``None``."""
        ...

    def quick(self, sources: np.ndarray, targets: np.ndarray) -> list[np.ndarray | None]:
        """The cheap attempts on many legs ``sources[k] -> targets[k]`` at once."""
        ...

    def costs(self, sources: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """Estimated costs ``(k, m)`` from ``sources`` ``(k, n)`` to ``targets`` ``(m, n)``."""
        ...

    def add_path(self, path: np.ndarray) -> bool:
        """Take a valid path ``(N, n)`` in as known legs; returns whether the planner kept it."""
        ...

    prices_planned_legs: bool
    searched: int
    time_capped: int


@dataclass(frozen=True)
class LegOptions:
    """Options of :class:`DirectOrConnect`.

    Attributes
    ----------
    connect_iterations
        Iteration budget of one RRT-Connect connection (the count that decides the result).
    connect_time_s
        Time cap of one RRT-Connect connection (seconds): a safety net, far above what the
        iteration budget takes, so that the count decides (the run's deadline still stops it).
    shortcut_rounds
        Random shortcut rounds on every RRT-Connect leg (``0``: none; greedy passes always run).
    via_samples
        Random via configurations tried when the direct motion is invalid (``0``: none).
    via_sigma
        Spread of the via configurations around the midpoint, as a fraction of the leg's
        cspace length (dimensionless; per joint, normal).
    """

    connect_iterations: int = 300
    connect_time_s: float = 10.0
    shortcut_rounds: int = 20
    via_samples: int = 24
    via_sigma: float = 0.35

    def __post_init__(self) -> None:
        require_counts(self, ("via_samples", "shortcut_rounds"), 0)
        require_counts(self, ("connect_iterations",), 1)
        if not self.via_sigma >= 0.0:
            raise ValueError(f"via_sigma must be >= 0, got {self.via_sigma}")
        if not self.connect_time_s > 0.0:
            raise ValueError(f"connect_time_s must be positive seconds, got {self.connect_time_s}")


def cheapest_vias(problem: Problem, a: np.ndarray, b: np.ndarray, vias: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The cheapest valid detour ``a[k] -> m -> b[k]`` of every leg over its via candidates.

    Parameters
    ----------
    problem
        Supplies the checkers and the cost metric.
    a, b
        Leg ends ``(K, n)`` (radians).
    vias
        Via candidates ``(K, V, n)`` (radians) of every leg.

    Returns
    -------
    cost
        ``(K,)`` in the problem's metric; ``inf`` where no candidate gives two valid motions.
    via
        ``(K, n)`` the cheapest valid candidate (radians; the first of equal ones), ``nan`` rows
        where none is valid.
    """
    k_legs, count, n = vias.shape
    cost, via = np.full(k_legs, np.inf), np.full((k_legs, n), np.nan)
    if not (k_legs and count):
        return cost, via
    m = vias.reshape(-1, n)
    src, dst = np.repeat(a, count, axis=0), np.repeat(b, count, axis=0)
    ok = problem.validity.is_valid(m)
    for ends in ((src, m), (m, dst)):  # the second motion only where the state and the first are valid
        live = np.flatnonzero(ok)
        ok[live] = problem.motion.motions_valid(ends[0][live], ends[1][live])
    metric, arm = problem.cost_metric, problem.arm
    through = np.where(ok, distance(arm, src, m, metric) + distance(arm, m, dst, metric), np.inf).reshape(k_legs, count)
    best = through.argmin(axis=1)
    found = np.isfinite(through[np.arange(k_legs), best])
    cost[found] = through[found, best[found]]
    via[found] = vias[found, best[found]]
    return cost, via


class DirectOrConnect:
    """The default leg planner: the direct motion when it is valid, else a one-via detour, else
    RRT-Connect (shortcut).

    Parameters
    ----------
    problem
        Supplies the arm, the motion checker and the cost metric.
    options
        Via and RRT-Connect budgets.
    rng
        Source of the via configurations and of RRT-Connect's samples.

    Attributes
    ----------
    direct, via, searched, failed, time_capped
        Counters: legs joined directly, through a via configuration, by RRT-Connect, searches
        that failed, RRT-Connect runs stopped by a time cap rather than by their iteration count.
    """

    #: Its estimates are straight lines: the tour prices the legs it planned itself.
    prices_planned_legs = False

    def __init__(self, problem: Problem, options: LegOptions, rng: np.random.Generator) -> None:
        self.problem, self.options, self.rng = problem, options, rng
        self.space = JointSpace(problem.arm)
        self.direct = self.via = self.searched = self.failed = self.time_capped = 0

    def add_path(self, path: np.ndarray) -> bool:
        """Nothing to keep (every estimate is a straight line): returns ``False``."""
        return False

    def costs(self, sources: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """Straight-line distances ``(k, m)`` in the problem's cost metric."""
        a, b = np.atleast_2d(sources), np.atleast_2d(targets)
        return distance(self.problem.arm, a[:, None, :], b[None, :, :], self.problem.cost_metric)

    def quick(self, sources: np.ndarray, targets: np.ndarray) -> list[np.ndarray | None]:
        """The direct motions ``sources[k] -> targets[k]`` where valid (one motion check), else
        ``None``."""
        a, b = np.atleast_2d(sources), np.atleast_2d(targets)
        ok = self.problem.motion.motions_valid(a, b) if len(a) else np.zeros(0, dtype=bool)
        self.direct += int(ok.sum())
        return [np.vstack((a[k], b[k])) if ok[k] else None for k in range(len(a))]

    def connect(self, a: np.ndarray, b: np.ndarray, deadline: Deadline) -> np.ndarray | None:
        """:meth:`quick`, else a one-via detour, else (while the deadline lasts) an RRT-Connect
        path, or ``None``."""
        seg = self.quick(a[None], b[None])[0]
        if seg is None and self.options.via_samples:
            seg = self._via(a[None], b[None])[0]
            self.via += seg is not None
        if seg is not None or deadline.expired():
            return seg
        problem = self.problem
        sub = problem.with_endpoints(a, Goal(position=problem.arm.end_effector(b), config=b))
        opts = ConnectOptions(max_time_s=self.options.connect_time_s, max_iterations=self.options.connect_iterations,
                              goal_mode=GoalMode.CONFIG, metric=problem.cost_metric)
        res = plan_connect(sub, opts, self.rng, deadline=deadline)
        if res.solved:
            self.searched += 1
            return self._shorten(sub, res.path, deadline)
        self.failed += 1
        if res.status is Status.TIMEOUT and "iteration budget" not in res.reason:
            self.time_capped += 1
        log.debug("leg not connected: %s", res.reason)
        return None

    def _via(self, a: np.ndarray, b: np.ndarray) -> list[np.ndarray | None]:
        """For every leg ``a[k] -> b[k]``, the cheapest valid path ``a -> m -> b`` over random via
        configurations ``m`` near the midpoint (``None`` when none is valid; :func:`cheapest_vias`)."""
        count, space = self.options.via_samples, self.space
        d = space.delta(a, b)
        spread = self.options.via_sigma * np.sqrt((d * d).sum(axis=1))
        mid = space.interpolate(a, b, 0.5)
        m = space.enforce_bounds(mid[:, None, :] + self.rng.normal(size=(len(a), count, a.shape[1]))
                                 * spread[:, None, None])
        cost, via = cheapest_vias(self.problem, a, b, m)
        return [np.vstack((a[k], via[k], b[k])) if np.isfinite(cost[k]) else None for k in range(len(a))]

    def _shorten(self, sub: Problem, path: np.ndarray, deadline: Deadline) -> np.ndarray:
        """A searched leg shortcut (no points to keep: ``sub`` has none); kept when cheaper in the
        problem's metric."""
        cap = min(self.options.connect_time_s, deadline.remaining())
        if len(path) <= DIRECT_WAYPOINTS or cap <= 0.0:
            return path
        opts = ShortcutOptions(max_rounds=self.options.shortcut_rounds, max_time_s=cap)
        short, _ = shortcut_path(sub, path, opts, self.rng, deadline=deadline)
        return short if self.problem.path_cost(short) < self.problem.path_cost(path) else path
