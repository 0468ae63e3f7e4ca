"""Batched node samplers of a roadmap: uniform, focus, Gaussian (near obstacles) and bridge-test samples.

Every sampler draws a whole batch from the one ``numpy.random.Generator`` and validates it in
ONE :meth:`~planner.core.validity.ArmValidity.is_valid` call. Uniform draws are first screened by
forward kinematics against the world's bounds (cheap, exact up to round-off, and only a screen:
the validity checker decides), which on a corner-based arm rejects about nine draws in ten before
the expensive check.

Focus samples are Gaussian around given states (a query's start and goal states), so a goal deep
in a pocket gets roadmap nodes next to it. Gaussian samples (Boor, Overmars and van der Stappen's
Gaussian sampler) keep the valid state of a pair ``(q, q + N(0, std^2))`` with exactly one valid
state: nodes close to obstacles. Bridge-test samples (Hsu et al.) keep the valid midpoint of an
invalid pair: nodes inside narrow passages.
"""

from __future__ import annotations

import numpy as np

from planner.core.budget import Deadline
from planner.core.validity import ArmValidity
from planner.motion.space import JointSpace

#: Raw draws per uniform batch (a chunk, so that the draw sequence depends on the seed only).
DRAW_CHUNK = 4096
#: Round-off slack (workspace units) of the bounds screen; the validity checker decides exactly.
BOUNDS_SLACK = 1e-9


class NodeSampler:
    """Draws valid roadmap nodes in batches.

    Parameters
    ----------
    space
        The joint space (ranges of the joints, wrapping).
    validity
        The state checker of the problem.
    rng
        The only source of randomness.
    deadline
        Checked between chunks of draws (a cap; counts decide otherwise).
    """

    def __init__(self, space: JointSpace, validity: ArmValidity, rng: np.random.Generator,
                 deadline: Deadline | None = None) -> None:
        self.space, self.validity, self.rng = space, validity, rng
        self.deadline = deadline or Deadline()
        self.arm = space.arm
        xmin, ymin, xmax, ymax = validity.world.bounds
        self._lo = np.array([xmin, ymin]) - BOUNDS_SLACK
        self._hi = np.array([xmax, ymax]) + BOUNDS_SLACK
        self._base = np.asarray(self.arm.base, dtype=float)
        #: Raw states drawn so far (a cost counter).
        self.draws = 0

    def in_bounds(self, q: np.ndarray) -> np.ndarray:
        """Whether every joint position of states ``(B, n)`` lies in the world's bounds: ``(B,)``.

        Forward kinematics joint by joint on the states still inside, so most of a corner-based
        arm's draws are dropped after one cosine and sine.
        """
        q = np.asarray(q, dtype=float)
        base_inside = bool(((self._base >= self._lo) & (self._base <= self._hi)).all())
        alive = np.arange(len(q) if base_inside else 0)
        x = np.full(len(alive), self._base[0])
        y = np.full(len(alive), self._base[1])
        th = np.full(len(alive), self.arm.base_angle)
        for j, length in enumerate(self.arm.links):
            th = th + q[alive, j]
            x = x + length * np.cos(th)
            y = y + length * np.sin(th)
            inside = (x >= self._lo[0]) & (x <= self._hi[0]) & (y >= self._lo[1]) & (y <= self._hi[1])
            alive, x, y, th = alive[inside], x[inside], y[inside], th[inside]
        out = np.zeros(len(q), dtype=bool)
        out[alive] = True
        return out

    def _raw(self, count: int) -> np.ndarray:
        """``count`` uniform draws over the joint ranges, screened by the bounds test."""
        q = self.rng.uniform(self.space.low, self.space.high, size=(count, self.space.dimension))
        self.draws += count
        return q[self.in_bounds(q)]

    def uniform(self, count: int, max_draws: int) -> np.ndarray:
        """Up to ``count`` valid states drawn uniformly, at most ``max_draws`` raw draws: ``(m, n)``."""
        found: list[np.ndarray] = []
        have = drawn = 0
        while have < count and drawn < max_draws and not self.deadline.expired():
            chunk = min(DRAW_CHUNK, max_draws - drawn)
            q = self._raw(chunk)
            drawn += chunk
            q = q[self.validity.is_valid(q)] if len(q) else q
            found.append(q)
            have += len(q)
        return _first(found, count, self.space.dimension)

    def gaussian(self, count: int, std: float, max_draws: int) -> np.ndarray:
        """Up to ``count`` valid states near obstacles (Gaussian sampler, ``std`` radians per joint)."""
        found: list[np.ndarray] = []
        have = drawn = 0
        while have < count and drawn < max_draws and not self.deadline.expired():
            chunk = min(DRAW_CHUNK, max_draws - drawn)
            a = self.rng.uniform(self.space.low, self.space.high, size=(chunk, self.space.dimension))
            b = self.space.enforce_bounds(a + self.rng.normal(0.0, std, size=a.shape))
            self.draws += 2 * chunk
            drawn += chunk
            # a pair with both states out of bounds cannot give a node: screen it cheaply
            keep = self.in_bounds(a) | self.in_bounds(b)
            a, b = a[keep], b[keep]
            ok = self.validity.is_valid(np.vstack((a, b))) if len(a) else np.zeros(0, dtype=bool)
            ok_a, ok_b = ok[: len(a)], ok[len(a):]
            found.append(np.vstack((a[ok_a & ~ok_b], b[ok_b & ~ok_a])))
            have += len(found[-1])
        return _first(found, count, self.space.dimension)

    def around(self, centres: np.ndarray, count: int, std: float, max_draws: int) -> np.ndarray:
        """Up to ``count`` valid states ``c + N(0, std^2)`` around random rows ``c`` of ``centres``."""
        centres = np.atleast_2d(np.asarray(centres, dtype=float))
        found: list[np.ndarray] = []
        have = drawn = 0
        while have < count and drawn < max_draws and len(centres) and not self.deadline.expired():
            chunk = min(DRAW_CHUNK, max_draws - drawn)
            c = centres[self.rng.integers(len(centres), size=chunk)]
            q = self.space.enforce_bounds(c + self.rng.normal(0.0, std, size=c.shape))
            self.draws += chunk
            drawn += chunk
            q = q[self.in_bounds(q)]
            q = q[self.validity.is_valid(q)] if len(q) else q
            found.append(q)
            have += len(q)
        return _first(found, count, self.space.dimension)

    def bridge(self, count: int, std: float, max_draws: int) -> np.ndarray:
        """Up to ``count`` valid midpoints of invalid pairs ``(q, q + N(0, std^2))`` (bridge test)."""
        found: list[np.ndarray] = []
        have = drawn = 0
        while have < count and drawn < max_draws and not self.deadline.expired():
            chunk = min(DRAW_CHUNK, max_draws - drawn)
            a = self.rng.uniform(self.space.low, self.space.high, size=(chunk, self.space.dimension))
            b = self.space.enforce_bounds(a + self.rng.normal(0.0, std, size=a.shape))
            self.draws += 2 * chunk
            drawn += chunk
            mid = self.space.interpolate(a, b, 0.5)
            inside = self.in_bounds(mid)
            a, b, mid = a[inside], b[inside], mid[inside]
            ok = self.validity.is_valid(np.vstack((a, b, mid))) if len(a) else np.zeros(0, dtype=bool)
            m = len(a)
            found.append(mid[~ok[:m] & ~ok[m: 2 * m] & ok[2 * m:]])
            have += len(found[-1])
        return _first(found, count, self.space.dimension)


def _first(parts: list[np.ndarray], count: int, dimension: int) -> np.ndarray:
    """The first ``count`` rows of the stacked ``parts`` (``(0, dimension)`` when empty)."""
    if not parts:
        return np.zeros((0, dimension))
    return np.vstack(parts)[:count]
