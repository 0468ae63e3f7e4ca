"""Batched node samplers of a roadmap: uniform, focus, Gaussian (near obstacles) and bridge-test samples.

Every sampler draws a whole batch from the one ``numpy.random.Generator`` and validates it in
ONE :meth:`~planner.core.validity.ArmValidity.is_valid` call. Uniform draws are first screened by
forward kinematics against the world's bounds (cheap, exact up to round-off, and only a screen:
the validity checker decides), which on a corner-based arm rejects about nine draws in ten before
the expensive check.

Focus samples are Gaussian around given states (a query's start and goal states), so a goal deep
in a pocket gets roadmap nodes next to it. Goal states of a position goal come from closed-form
inverse kinematics (:meth:`NodeSampler.reaching`): joints 2..n-1 drawn uniformly, joints 0 and 1
solved exactly (both elbow branches), so a batch of candidates costs two validity-free
trigonometric passes and one validity call. Gaussian samples (Boor, Overmars and van der Stappen's
Gaussian sampler) keep the valid state of a pair ``(q, q + N(0, std^2))`` with exactly one valid
state: nodes close to obstacles. Bridge-test samples (Hsu et al.) keep the valid midpoint of an
invalid pair: nodes inside narrow passages.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from planner.core.arm import Arm
from planner.core.budget import Deadline
from planner.core.metrics import joint_delta, normalise
from planner.core.validity import ArmValidity
from planner.motion.space import JointSpace

#: Largest and smallest chunk of raw draws validated in one call.
DRAW_CHUNK, MIN_CHUNK = 4096, 64
#: A chunk after the first asks for this many times the draws the yield so far says are needed.
CHUNK_MARGIN = 1.25
#: Round-off slack (workspace units) of the bounds screen; the validity checker decides exactly.
BOUNDS_SLACK = 1e-9
#: Closed-form IK candidates (each gives two elbow branches) drawn per validity call.
IK_CHUNK = 256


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

    def _collect(self, count: int, max_draws: int, draw: Callable[[int], np.ndarray]) -> np.ndarray:
        """Up to ``count`` states from repeated ``draw(chunk)`` calls (each returns the valid states
        of ``chunk`` draws), at most ``max_draws`` draws; the chunks follow the yield so far
        (a count rule: the seed alone decides them)."""
        found: list[np.ndarray] = []
        have = drawn = 0
        while have < count and drawn < max_draws and not self.deadline.expired():
            need = count - have
            if drawn == 0:
                guess = 2 * need
            elif have == 0:
                guess = 2 * drawn
            else:
                guess = math.ceil(CHUNK_MARGIN * need * drawn / have)
            chunk = min(max(MIN_CHUNK, guess), DRAW_CHUNK, max_draws - drawn)
            found.append(draw(chunk))
            drawn += chunk
            have += len(found[-1])
        return _first(found, count, self.space.dimension)

    def _uniform_draws(self, chunk: int) -> np.ndarray:
        q = self.rng.uniform(self.space.low, self.space.high, size=(chunk, self.space.dimension))
        self.draws += chunk
        return q

    def uniform(self, count: int, max_draws: int) -> np.ndarray:
        """Up to ``count`` valid states drawn uniformly, at most ``max_draws`` raw draws: ``(m, n)``."""

        def draw(chunk: int) -> np.ndarray:
            q = self._uniform_draws(chunk)
            q = q[self.in_bounds(q)]
            return q[self.validity.is_valid(q)] if len(q) else q

        return self._collect(count, max_draws, draw)

    def gaussian(self, count: int, std: float, max_draws: int) -> np.ndarray:
        """Up to ``count`` valid states near obstacles (Gaussian sampler, ``std`` radians per joint)."""

        def draw(chunk: int) -> np.ndarray:
            a = self._uniform_draws(chunk)
            b = self.space.enforce_bounds(a + self.rng.normal(0.0, std, size=a.shape))
            self.draws += chunk
            # a pair with both states out of bounds cannot give a node: screen it cheaply
            keep = self.in_bounds(a) | self.in_bounds(b)
            a, b = a[keep], b[keep]
            ok = self.validity.is_valid(np.vstack((a, b))) if len(a) else np.zeros(0, dtype=bool)
            ok_a, ok_b = ok[: len(a)], ok[len(a):]
            return np.vstack((a[ok_a & ~ok_b], b[ok_b & ~ok_a]))

        return self._collect(count, max_draws, draw)

    def around(self, centres: np.ndarray, count: int, std: float, max_draws: int) -> np.ndarray:
        """Up to ``count`` valid states ``c + N(0, std^2)`` around random rows ``c`` of ``centres``."""
        centres = np.atleast_2d(np.asarray(centres, dtype=float))
        if not len(centres):
            return np.zeros((0, self.space.dimension))

        def draw(chunk: int) -> np.ndarray:
            c = centres[self.rng.integers(len(centres), size=chunk)]
            q = self.space.enforce_bounds(c + self.rng.normal(0.0, std, size=c.shape))
            self.draws += chunk
            q = q[self.in_bounds(q)]
            return q[self.validity.is_valid(q)] if len(q) else q

        return self._collect(count, max_draws, draw)

    def reaching(self, position: np.ndarray, count: int, max_draws: int, min_separation: float) -> np.ndarray:
        """Up to ``count`` valid states whose end effector is exactly at ``position`` ``(2,)``
        (workspace units), pairwise at least ``min_separation`` apart (radians, cspace norm), in
        the order drawn: ``(m, n)``. Closed form (see :func:`reach_states`), at most ``max_draws``
        draws of joints 2..n-1 (each gives two candidates); ``(0, n)`` for a one-link arm or an
        unreachable position."""
        if self.space.dimension < 2:
            return np.zeros((0, self.space.dimension))
        target = np.asarray(position, dtype=float)
        found: list[np.ndarray] = []
        have = drawn = 0
        while have < count and drawn < max_draws and not self.deadline.expired():
            chunk = min(IK_CHUNK, max_draws - drawn)
            rest = self.rng.uniform(self.space.low[2:], self.space.high[2:], size=(chunk, self.space.dimension - 2))
            self.draws += chunk
            drawn += chunk
            q = reach_states(self.arm, target, rest)
            q = q[self.space.satisfies_bounds(q)]
            q = q[self.validity.is_valid(q)] if len(q) else q
            found = [spread(np.vstack((*found, q)), count, min_separation, self.arm)]
            have = len(found[0])
        return _first(found, count, self.space.dimension)

    def bridge(self, count: int, std: float, max_draws: int) -> np.ndarray:
        """Up to ``count`` valid midpoints of invalid pairs ``(q, q + N(0, std^2))`` (bridge test)."""

        def draw(chunk: int) -> np.ndarray:
            a = self._uniform_draws(chunk)
            b = self.space.enforce_bounds(a + self.rng.normal(0.0, std, size=a.shape))
            self.draws += chunk
            mid = self.space.interpolate(a, b, 0.5)
            inside = self.in_bounds(mid)
            a, b, mid = a[inside], b[inside], mid[inside]
            ok = self.validity.is_valid(np.vstack((a, b, mid))) if len(a) else np.zeros(0, dtype=bool)
            m = len(a)
            return mid[~ok[:m] & ~ok[m: 2 * m] & ok[2 * m:]]

        return self._collect(count, max_draws, draw)


def reach_states(arm: Arm, target: np.ndarray, rest: np.ndarray) -> np.ndarray:
    """Configurations ``(2B, n)`` putting the end effector exactly at ``target``, given joints
    2..n-1 ``rest`` ``(B, n - 2)`` (radians): both elbow branches of joint 1 (rows ``0..B-1`` and
    ``B..2B-1``), joint 0 then turning the chain onto the target; rows where no joint-1 angle
    reaches are dropped. Free joints wrapped to ``[-pi, pi)``; joint limits are not applied.

    In link 1's frame the chain beyond joint 1 ends at ``v = L1 + sum_k L_k e^{i(q_2 + .. + q_k)}``
    (complex numbers), so ``|L0 + e^{i q1} v| = r`` (``r``: the target's distance from the base)
    fixes ``cos(q1 + arg v)``.
    """
    links = np.asarray(arm.links)
    heading = np.concatenate((np.zeros((len(rest), 1)), np.cumsum(rest, axis=1)), axis=1)
    v = (links[1:] * np.exp(1j * heading)).sum(axis=1)
    offset = complex(target[0] - arm.base[0], target[1] - arm.base[1])
    r, mag = abs(offset), np.abs(v)
    with np.errstate(divide="ignore", invalid="ignore"):
        c = (r * r - links[0] ** 2 - mag * mag) / (2.0 * links[0] * mag)
    keep = np.abs(c) <= 1.0
    v, c, rest = v[keep], c[keep], rest[keep]
    branch = np.arccos(c)
    q1 = np.concatenate((branch, -branch)) - np.tile(np.angle(v), 2)
    tip = links[0] + np.exp(1j * q1) * np.tile(v, 2)
    q0 = np.angle(offset) - np.angle(tip) - arm.base_angle
    return normalise(arm, np.column_stack((q0, q1, np.tile(rest, (2, 1)))))


def spread(q: np.ndarray, count: int, min_separation: float, arm: Arm) -> np.ndarray:
    """Up to ``count`` rows of ``q`` kept greedily in order, each at least ``min_separation``
    (radians, cspace norm) from every row kept before it (one vectorised pass per kept row)."""
    if len(q) < 2 or min_separation <= 0.0:
        return q[:count]
    alive = np.ones(len(q), dtype=bool)
    kept: list[int] = []
    while len(kept) < count and alive.any():
        i = int(np.argmax(alive))
        kept.append(i)
        d = joint_delta(arm, q[i], q)
        alive &= (d * d).sum(axis=1) >= min_separation * min_separation
    return q[kept]


def _first(parts: list[np.ndarray], count: int, dimension: int) -> np.ndarray:
    """The first ``count`` rows of the stacked ``parts`` (``(0, dimension)`` when empty)."""
    if not parts:
        return np.zeros((0, dimension))
    return np.vstack(parts)[:count]
