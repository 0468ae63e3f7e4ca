"""Batched node samplers of a roadmap: uniform, focus, Gaussian (near obstacles) and bridge-test samples.

Every sampler draws a whole batch from the one ``numpy.random.Generator``; the samplers of a
growth batch validate their draws together, in ONE
:meth:`~planner.core.validity.ArmValidity.is_valid` call per round (:meth:`NodeSampler.collect`).
Uniform draws take joint 0 only over the arcs that keep joint 1 inside the world's bounds
(:func:`first_joint_arcs`: a quarter of the turn for a corner base), which conditions the draws
exactly, and are then screened by forward kinematics against the bounds (cheap, exact up to
round-off, and only a screen: the validity checker decides) before the expensive check.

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
from dataclasses import dataclass

import numpy as np

from planner.core.arm import TWO_PI, Arm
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
#: :func:`spread` compares every pair at once for at most this many states (else row by row).
SPREAD_MATRIX_ROWS = 256
#: Widening (radians) of every arc of joint-0 angles that keep joint 1 in the bounds, so
#: round-off in the arcs' ends never drops a feasible angle (the bounds screen still decides).
ARC_SLACK = 1e-6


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
        self._joint0_arcs: np.ndarray | None = None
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

    def collect(self, *wanted: Wanted) -> list[np.ndarray]:
        """The valid states of every request, up to its count each, validated together: ONE
        validity call per round for all requests still short of their count.

        Each request draws chunks of raw states (at most its ``max_draws``); its chunks follow its
        yield so far (a count rule: the seed alone decides them).
        """
        found: list[list[np.ndarray]] = [[] for _ in wanted]
        have, drawn = [0] * len(wanted), [0] * len(wanted)
        while not self.deadline.expired():
            live = [i for i, w in enumerate(wanted) if have[i] < w.count and drawn[i] < w.max_draws]
            if not live:
                break
            tests, finishes = [], []
            for i in live:
                chunk = _chunk(wanted[i], have[i], drawn[i])
                states, finish = wanted[i].draw(chunk)
                drawn[i] += chunk
                tests.append(states)
                finishes.append(finish)
            both = np.vstack(tests)
            ok = self.validity.is_valid(both) if len(both) else np.zeros(0, dtype=bool)
            at = 0
            for i, states, finish in zip(live, tests, finishes):
                found[i].append(finish(ok[at: at + len(states)]))
                have[i] += len(found[i][-1])
                at += len(states)
        return [_first(f, w.count, self.space.dimension) for f, w in zip(found, wanted)]

    def _uniform_draws(self, chunk: int) -> np.ndarray:
        q = self.rng.uniform(self.space.low, self.space.high, size=(chunk, self.space.dimension))
        self.draws += chunk
        return q

    @property
    def arcs(self) -> np.ndarray:
        """Joint-0 angles (``[lo, hi]`` rows) that can keep joint 1 in the bounds (see :func:`first_joint_arcs`)."""
        if self._joint0_arcs is None:
            self._joint0_arcs = first_joint_arcs(self.arm, (*self._lo, *self._hi), float(self.space.low[0]),
                                                 float(self.space.high[0]))
        return self._joint0_arcs

    def _uniform_in_arcs(self, chunk: int) -> np.ndarray:
        """Uniform draws with joint 0 uniform over :attr:`arcs` only: the draws of the whole
        space that the bounds screen keeps, conditioned exactly (joint 1 decides nothing else)."""
        q = self._uniform_draws(chunk)
        arcs = self.arcs
        if len(arcs) == 1 and arcs[0, 0] <= self.space.low[0] and arcs[0, 1] >= self.space.high[0]:
            return q
        length = arcs[:, 1] - arcs[:, 0]
        ends = np.cumsum(length)
        u = (q[:, 0] - self.space.low[0]) * (ends[-1] / (self.space.high[0] - self.space.low[0]))
        arc = np.minimum(np.searchsorted(ends, u, side="right"), len(arcs) - 1)
        q[:, 0] = np.minimum(arcs[arc, 0] + (u - (ends[arc] - length[arc])), arcs[arc, 1])
        return q

    def _screened(self, q: np.ndarray) -> tuple[np.ndarray, Callable[[np.ndarray], np.ndarray]]:
        """``q`` inside the bounds, to validate; the valid ones are the nodes."""
        q = q[self.in_bounds(q)]
        return q, lambda ok: q[ok]

    def uniform_wanted(self, count: int, max_draws: int) -> Wanted:
        """A request (see :meth:`collect`) for up to ``count`` valid states drawn uniformly.

        Joint 0 is drawn only over the angles that can keep joint 1 in the bounds (a quarter of
        the turn for a corner base): the same distribution of valid states for a quarter of the draws.
        """
        return Wanted(count, max_draws, lambda chunk: self._screened(self._uniform_in_arcs(chunk)))

    def uniform(self, count: int, max_draws: int) -> np.ndarray:
        """Up to ``count`` valid states drawn uniformly, at most ``max_draws`` raw draws: ``(m, n)``."""
        return self.collect(self.uniform_wanted(count, max_draws))[0]

    def gaussian_wanted(self, count: int, std: float, max_draws: int) -> Wanted:
        """A request for up to ``count`` valid states near obstacles (Gaussian sampler, ``std``
        radians per joint)."""

        def draw(chunk: int) -> tuple[np.ndarray, Callable[[np.ndarray], np.ndarray]]:
            a = self._uniform_draws(chunk)
            b = self.space.enforce_bounds(a + self.rng.normal(0.0, std, size=a.shape))
            self.draws += chunk
            # a pair with both states out of bounds cannot give a node: screen it cheaply
            keep = self.in_bounds(a) | self.in_bounds(b)
            a, b = a[keep], b[keep]

            def finish(ok: np.ndarray) -> np.ndarray:
                ok_a, ok_b = ok[: len(a)], ok[len(a):]
                return np.vstack((a[ok_a & ~ok_b], b[ok_b & ~ok_a]))

            return np.vstack((a, b)), finish

        return Wanted(count, max_draws, draw)

    def gaussian(self, count: int, std: float, max_draws: int) -> np.ndarray:
        """Up to ``count`` valid states near obstacles (Gaussian sampler, ``std`` radians per joint)."""
        return self.collect(self.gaussian_wanted(count, std, max_draws))[0]

    def around_wanted(self, centres: np.ndarray, count: int, std: float, max_draws: int) -> Wanted:
        """A request for up to ``count`` valid states ``c + N(0, std^2)`` around random rows ``c``
        of ``centres`` (none without centres)."""
        centres = np.atleast_2d(np.asarray(centres, dtype=float))

        def draw(chunk: int) -> tuple[np.ndarray, Callable[[np.ndarray], np.ndarray]]:
            c = centres[self.rng.integers(len(centres), size=chunk)]
            q = self.space.enforce_bounds(c + self.rng.normal(0.0, std, size=c.shape))
            self.draws += chunk
            return self._screened(q)

        return Wanted(count if len(centres) else 0, max_draws, draw)

    def around(self, centres: np.ndarray, count: int, std: float, max_draws: int) -> np.ndarray:
        """Up to ``count`` valid states ``c + N(0, std^2)`` around random rows ``c`` of ``centres``."""
        return self.collect(self.around_wanted(centres, count, std, max_draws))[0]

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
            # later chunks follow the yield so far, so that one more call usually ends it
            chunk = _next_chunk(count, max_draws, have, drawn, first=IK_CHUNK)
            rest = self.rng.uniform(self.space.low[2:], self.space.high[2:], size=(chunk, self.space.dimension - 2))
            self.draws += chunk
            drawn += chunk
            q = reach_states(self.arm, target, rest)
            q = q[self.space.satisfies_bounds(q)]
            q = q[self.validity.is_valid(q)] if len(q) else q
            found = [spread(np.vstack((*found, q)), count, min_separation, self.arm)]
            have = len(found[0])
        return _first(found, count, self.space.dimension)

    def bridge_wanted(self, count: int, std: float, max_draws: int) -> Wanted:
        """A request for up to ``count`` valid midpoints of invalid pairs ``(q, q + N(0, std^2))``
        (bridge test)."""

        def draw(chunk: int) -> tuple[np.ndarray, Callable[[np.ndarray], np.ndarray]]:
            a = self._uniform_draws(chunk)
            b = self.space.enforce_bounds(a + self.rng.normal(0.0, std, size=a.shape))
            self.draws += chunk
            mid = self.space.interpolate(a, b, 0.5)
            inside = self.in_bounds(mid)
            a, b, mid = a[inside], b[inside], mid[inside]
            m = len(a)
            return np.vstack((a, b, mid)), lambda ok: mid[~ok[:m] & ~ok[m: 2 * m] & ok[2 * m:]]

        return Wanted(count, max_draws, draw)

    def bridge(self, count: int, std: float, max_draws: int) -> np.ndarray:
        """Up to ``count`` valid midpoints of invalid pairs ``(q, q + N(0, std^2))`` (bridge test)."""
        return self.collect(self.bridge_wanted(count, std, max_draws))[0]


@dataclass(frozen=True)
class Wanted:
    """One request of :meth:`NodeSampler.collect`.

    Attributes
    ----------
    count
        Valid states wanted.
    max_draws
        Raw draws allowed (a count).
    draw
        ``draw(chunk) -> (states, finish)``: draws ``chunk`` raw states, returns the states to
        validate and ``finish(valid_mask) -> nodes``.
    """

    count: int
    max_draws: int
    draw: Callable[[int], tuple[np.ndarray, Callable[[np.ndarray], np.ndarray]]]


def _chunk(wanted: Wanted, have: int, drawn: int) -> int:
    """Raw draws of a request's next chunk (:func:`_next_chunk`)."""
    return _next_chunk(wanted.count, wanted.max_draws, have, drawn)


def _next_chunk(count: int, max_draws: int, have: int, drawn: int, first: int | None = None) -> int:
    """Raw draws of the next chunk toward ``count`` states, ``have`` found in ``drawn`` draws so
    far: ``first`` (default twice the need) first, then what the yield so far says is needed
    (with :data:`CHUNK_MARGIN`), within the chunk limits and the ``max_draws`` left."""
    need = count - have
    if drawn == 0:
        guess = 2 * need if first is None else first
    elif have == 0:
        guess = 2 * drawn
    else:
        guess = math.ceil(CHUNK_MARGIN * need * drawn / have)
    return min(max(MIN_CHUNK, guess), DRAW_CHUNK, max_draws - drawn)


def first_joint_arcs(arm: Arm, box: tuple[float, float, float, float], low: float, high: float) -> np.ndarray:
    """Joint-0 angles in ``[low, high]`` (radians) that put joint 1 (the end of link 0) inside
    ``box`` ``(xmin, ymin, xmax, ymax)``: disjoint arcs ``(K, 2)`` (``[lo, hi]`` rows, sorted),
    each widened by :data:`ARC_SLACK`; the whole range when none is found (then nothing passes
    the bounds screen anyway).

    The circle of joint 1 crosses the box's four lines at up to eight angles; between two
    consecutive crossings it is wholly inside or outside, which its midpoint tells.
    """
    xmin, ymin, xmax, ymax = box
    (bx, by), radius = arm.base, float(arm.links[0])
    cuts: list[float] = []
    for line, centre, trig in ((xmin, bx, np.arccos), (xmax, bx, np.arccos), (ymin, by, np.arcsin),
                               (ymax, by, np.arcsin)):
        c = (line - centre) / radius
        if abs(c) <= 1.0:
            a = float(trig(c))
            cuts += [a, -a] if trig is np.arccos else [a, math.pi - a]
    base = (np.array(cuts) - arm.base_angle + math.pi) % TWO_PI - math.pi  # crossings, mod a turn
    turns = np.arange(math.floor((low - math.pi) / TWO_PI), math.ceil((high + math.pi) / TWO_PI) + 1)
    q = (base[:, None] + TWO_PI * turns[None, :]).ravel()
    q = np.unique(np.concatenate(([low, high], q[(q > low) & (q < high)])))
    mid = 0.5 * (q[:-1] + q[1:])
    x, y = bx + radius * np.cos(arm.base_angle + mid), by + radius * np.sin(arm.base_angle + mid)
    inside = (x >= xmin) & (x <= xmax) & (y >= ymin) & (y <= ymax)
    arcs: list[list[float]] = []
    for lo, hi, keep in zip(q[:-1], q[1:], inside):
        if not keep:
            continue
        if arcs and arcs[-1][1] >= lo - ARC_SLACK:
            arcs[-1][1] = float(hi)
        else:
            arcs.append([float(lo), float(hi)])
    if not arcs:
        return np.array([[low, high]])
    out = np.array(arcs)
    out[:, 0] = np.maximum(out[:, 0] - ARC_SLACK, low)
    out[:, 1] = np.minimum(out[:, 1] + ARC_SLACK, high)
    return out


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
    far = None
    if len(q) <= SPREAD_MATRIX_ROWS:  # every pair at once (the same numbers as row by row)
        d = joint_delta(arm, q[:, None, :], q[None, :, :])
        far = (d * d).sum(axis=2) >= min_separation * min_separation
    while len(kept) < count and alive.any():
        i = int(np.argmax(alive))
        kept.append(i)
        if far is not None:
            alive &= far[i]
        else:
            d = joint_delta(arm, q[i], q)
            alive &= (d * d).sum(axis=1) >= min_separation * min_separation
    return q[kept]


def _first(parts: list[np.ndarray], count: int, dimension: int) -> np.ndarray:
    """The first ``count`` rows of the stacked ``parts`` (``(0, dimension)`` when empty)."""
    if not parts:
        return np.zeros((0, dimension))
    return np.vstack(parts)[:count]
