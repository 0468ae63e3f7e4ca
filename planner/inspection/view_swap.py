"""View swaps: a large-neighbourhood search on a covering path.

The tour chooses its viewpoints and their order on *estimated* leg costs; once its path is built
and shortcut, the true costs are known and a stretch of the path often sees little that only it
sees. A *window* is a run of up to ``max_window`` consecutive waypoints ``P[i:j]`` (``j`` may be
the path's end: an open path's tail); ``U`` are the points that no waypoint outside the window
sees. A *swap* replaces the window by one configuration ``c`` seeing all of ``U``:
``P[i-1] -> c -> P[j]`` (or ``P[i-1] -> c`` at the tail), each leg the direct motion or, when
that collides, a motion through one *via* state sampled about the leg's middle. The replacement
``c`` is a candidate of the tour's pool or a *local* sample about the window's direct motion
``P[i-1] -> P[j]`` (at the tail ``P[i-1] -> P[-1]``), where a cheap replacement lies. One pass:

1. every window with a non-empty ``U``, its local samples (validity, then only the pairs
   ``(sample, point of U)`` through :meth:`planner.core.visibility.Visibility.sees`);
2. per window the ``per_window`` replacements cheapest by their straight-line legs, when that
   beats the window;
3. all their legs checked in one batch (:func:`leg_costs`), the true gains;
4. swaps applied greedily by true gain, no swap removing a waypoint another one removes or
   joins (two may join the same one), each kept only when the path still sees every point it
   saw (one batched visibility call per swap).

Every swap shortens the path in the problem's cost metric and keeps every point seen; the
certified motion checker passes every new motion. Between passes the caller shortcuts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planner.core.checks import require_counts
from planner.core.metrics import distance, joint_delta, normalise
from planner.core.problem import Problem
from planner.inspection.legs import cheapest_vias

#: A swap must shorten the path by more than this (the metric's unit): round-off is no gain.
MIN_GAIN = 1e-6


@dataclass(frozen=True)
class SwapOptions:
    """Options of :func:`swap_pass`.

    Attributes
    ----------
    max_window
        Most consecutive waypoints one swap replaces.
    local_samples
        Local samples per window: uniform along its direct motion plus a normal perturbation.
    local_sigmas
        Standard deviations of that perturbation (radians, per joint), equally likely.
    per_window
        Replacements per window whose legs are checked (the cheapest by straight-line legs).
    vias
        Via states tried for a leg whose direct motion collides.
    via_sigmas
        Standard deviations of the via states about the leg's middle (radians, per joint),
        cycled over the ``vias``.

    Measured with a prototype of the pass on iris_like (held-out seeds 10-19, each tour stopped
    after 6 s, then 4 s of passes; two runs sharing the machine): windows of 4 gave a final cost
    median of 12.90 rad, 3 gave 13.14 and 6 gave 12.99; without tail windows 13.48; 16
    replacements with 8 vias 12.90-12.97, 30 with 24 vias (slower passes) 13.07; 256 local
    samples 13.13 against 12.97 for 128.
    """

    max_window: int = 4
    local_samples: int = 128
    local_sigmas: tuple[float, ...] = (0.1, 0.25, 0.5)
    per_window: int = 16
    vias: int = 8
    via_sigmas: tuple[float, ...] = (0.15, 0.4, 0.8)

    def __post_init__(self) -> None:
        require_counts(self, ("max_window", "per_window"), 1)
        require_counts(self, ("local_samples", "vias"), 0)
        for name in ("local_sigmas", "via_sigmas"):
            v = tuple(float(s) for s in getattr(self, name))
            if not v or not all(s >= 0.0 and math.isfinite(s) for s in v):
                raise ValueError(f"{name} must be one or more finite radians >= 0, got {getattr(self, name)}")
            object.__setattr__(self, name, v)


@dataclass(frozen=True)
class SwapStats:
    """What one :func:`swap_pass` did.

    Attributes
    ----------
    windows
        Windows with points only they see (the others are the shortcut's business).
    proposals
        Replacements whose legs were checked.
    swaps
        Swaps applied.
    gain
        Cost taken off the path (the problem's metric).
    """

    windows: int = 0
    proposals: int = 0
    swaps: int = 0
    gain: float = 0.0


@dataclass(frozen=True)
class _Proposal:
    """Replace ``path[i:j]``, whose motions cost ``old`` (the metric's unit), by ``config``."""

    old: float
    i: int
    j: int
    config: np.ndarray


@dataclass(frozen=True)
class _Swap:
    """Replace ``path[i:j]`` by ``rows`` (the new configuration and its legs' vias), gaining ``gain``."""

    gain: float
    i: int
    j: int
    rows: np.ndarray


def leg_costs(problem: Problem, a: np.ndarray, b: np.ndarray, options: SwapOptions,
              rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """The cheapest valid way of every leg ``a[k] -> b[k]`` (``(K, n)``, radians): direct, else
    through the best of ``options.vias`` via states about the leg's middle
    (:func:`planner.inspection.legs.cheapest_vias`).

    Returns
    -------
    cost
        ``(K,)`` in the problem's metric; ``inf`` where neither the direct motion nor a via works.
    via
        ``(K, n)`` via states (radians); ``nan`` rows for direct legs and legs without a way.
    """
    k, n = a.shape
    metric, arm = problem.cost_metric, problem.arm
    cost = np.full(k, np.inf)
    via = np.full((k, n), np.nan)
    if not k:
        return cost, via
    direct = problem.motion.motions_valid(a, b)
    cost[direct] = distance(arm, a[direct], b[direct], metric)
    blocked = np.nonzero(~direct)[0]
    if not (len(blocked) and options.vias):
        return cost, via
    sigma = np.resize(np.asarray(options.via_sigmas), options.vias)
    middle = a[blocked] + 0.5 * joint_delta(arm, a[blocked], b[blocked])
    v = middle[:, None, :] + sigma[None, :, None] * rng.standard_normal((len(blocked), options.vias, n))
    cost[blocked], via[blocked] = cheapest_vias(problem, a[blocked], b[blocked],
                                                normalise(arm, v.reshape(-1, n)).reshape(v.shape))
    return cost, via


def swap_pass(problem: Problem, path: np.ndarray, candidates: np.ndarray, candidate_seen: np.ndarray,
              options: SwapOptions, rng: np.random.Generator) -> tuple[np.ndarray, SwapStats]:
    """One pass of view swaps on ``path``.

    Parameters
    ----------
    problem
        Supplies the arm, the checkers, the visibility and the cost metric.
    path
        Waypoints ``(N, n)`` (radians) of a valid path; the first stays.
    candidates, candidate_seen
        Replacement configurations ``(C, n)`` (radians; valid) and the points each sees ``(C, P)``
        (e.g. the tour's pool).
    options
        The pass's counts.
    rng
        Source of the local samples and the vias.

    Returns
    -------
    path
        The new waypoints: valid, never longer in the problem's metric, seeing every point the
        input saw.
    stats
        Windows, proposals, swaps and the gain.
    """
    path = np.asarray(path, dtype=float)
    if len(path) < 2:
        return path, SwapStats()
    return _Pass(problem, path, candidates, candidate_seen, options, rng).run()


class _Pass:
    """The data of one :func:`swap_pass`: the path's views, its windows and their proposals."""

    def __init__(self, problem: Problem, path: np.ndarray, candidates: np.ndarray, candidate_seen: np.ndarray,
                 options: SwapOptions, rng: np.random.Generator) -> None:
        self.problem, self.path, self.options, self.rng = problem, path, options, rng
        self.candidates, self.candidate_seen = candidates, candidate_seen
        self.views = problem.visibility.seen(path)
        self.count = self.views.sum(axis=0)
        self.steps = distance(problem.arm, path[:-1], path[1:], problem.cost_metric)

    def run(self) -> tuple[np.ndarray, SwapStats]:
        """Windows, proposals, their legs, the swaps applied."""
        windows = self.windows()
        local, local_ok = self.local_samples(windows)
        swaps, proposals = self.realise([p for w, (i, j, only) in enumerate(windows)
                                         for p in self.proposals(i, j, only, local[w], local_ok[w])])
        path, applied = self.apply(swaps)
        return path, SwapStats(len(windows), proposals, len(applied), float(sum(s.gain for s in applied)))

    def windows(self) -> list[tuple[int, int, np.ndarray]]:
        """``(i, j, only)``: every window ``path[i:j]`` of up to ``max_window`` waypoints (``j`` up
        to the path's length) with points ``only`` it sees."""
        m, out = len(self.path), []
        for i in range(1, m):
            for j in range(i + 1, min(m, i + self.options.max_window) + 1):
                only = np.nonzero((self.views[i:j].sum(axis=0) == self.count) & (self.count > 0))[0]
                if len(only):
                    out.append((i, j, only))
        return out

    def _ends(self, i: int, j: int) -> tuple[np.ndarray, np.ndarray | None]:
        """The waypoints a replacement of ``path[i:j]`` joins (``None`` after it at the tail)."""
        return self.path[i - 1], (self.path[j] if j < len(self.path) else None)

    def local_samples(self, windows: list[tuple[int, int, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
        """Per window, ``local_samples`` configurations ``(W, L, n)`` about its direct motion, and
        whether each is valid and sees all the window's ``only`` points ``(W, L)``."""
        o, arm = self.options, self.problem.arm
        n_w, n_l = len(windows), o.local_samples
        if not (n_l and n_w):
            return np.zeros((n_w, 0, arm.n_joints)), np.zeros((n_w, 0), dtype=bool)
        a = np.array([self.path[i - 1] for i, _, _ in windows])
        b = np.array([self.path[min(j, len(self.path) - 1)] for _, j, _ in windows])
        t = self.rng.uniform(0.0, 1.0, (n_w, n_l, 1))
        sigma = self.rng.choice(np.asarray(o.local_sigmas), (n_w, n_l, 1))
        noise = sigma * self.rng.standard_normal((n_w, n_l, arm.n_joints))
        q = normalise(arm, (a[:, None] + t * joint_delta(arm, a, b)[:, None] + noise).reshape(-1, arm.n_joints))
        ok = self.problem.validity.is_valid(q)
        # only the pairs (valid sample, point only its window sees), in one call
        sizes = np.array([len(w[2]) for w in windows])
        flat = np.concatenate([w[2] for w in windows])          # every window's points, in a row
        starts = np.cumsum(sizes) - sizes
        live = np.nonzero(ok)[0]
        per = sizes[live // n_l]                                  # pairs of each valid sample
        rows = np.repeat(live, per)
        rank = np.arange(len(rows)) - np.repeat(np.cumsum(per) - per, per)  # 0, 1, .. within a sample
        points = flat[np.repeat(starts[live // n_l], per) + rank]
        ok[np.unique(rows[~self.problem.visibility.sees(q, rows, points)])] = False
        return q.reshape(n_w, n_l, -1), ok.reshape(n_w, n_l)

    def proposals(self, i: int, j: int, only: np.ndarray, local: np.ndarray, local_ok: np.ndarray) -> list[_Proposal]:
        """The ``per_window`` replacements of ``path[i:j]`` cheapest by straight-line legs, when
        that beats the window."""
        arm, metric = self.problem.arm, self.problem.cost_metric
        before, after = self._ends(i, j)
        old = float(self.steps[i - 1:j].sum())  # the tail's window has no step after it
        pool = self.candidates[self.candidate_seen[:, only].all(axis=1)]
        c = np.vstack((pool, local[local_ok]))
        if not len(c):
            return []
        new = distance(arm, np.broadcast_to(before, c.shape), c, metric)
        if after is not None:
            new = new + distance(arm, c, np.broadcast_to(after, c.shape), metric)
        best = np.argsort(new)[: self.options.per_window]
        return [_Proposal(old, i, j, c[k]) for k in best if old - new[k] > MIN_GAIN]

    def _legs(self, p: _Proposal) -> list[tuple[np.ndarray, np.ndarray]]:
        """The new legs of ``p``: into its replacement and, but at the tail, out of it."""
        before, after = self._ends(p.i, p.j)
        return [(before, p.config)] + ([] if after is None else [(p.config, after)])

    def realise(self, proposals: list[_Proposal]) -> tuple[list[_Swap], int]:
        """Check every proposal's legs in one batch; the swaps that still gain, with their vias,
        and how many proposals were checked."""
        legs = [self._legs(p) for p in proposals]
        owner = np.repeat(np.arange(len(proposals)), [len(x) for x in legs])
        n = self.problem.arm.n_joints
        a = np.array([leg[0] for x in legs for leg in x]).reshape(-1, n)
        b = np.array([leg[1] for x in legs for leg in x]).reshape(-1, n)
        cost, via = leg_costs(self.problem, a, b, self.options, self.rng)
        total = np.bincount(owner, weights=cost, minlength=len(proposals))
        first = np.cumsum([len(x) for x in legs]) - [len(x) for x in legs]  # each proposal's first leg
        out = []
        for k, p in enumerate(proposals):
            if p.old - total[k] <= MIN_GAIN:  # also every proposal with a leg that has no way
                continue
            mine = via[first[k]:first[k] + len(legs[k])]
            rows = [mine[0], p.config, *mine[1:]]
            out.append(_Swap(p.old - float(total[k]), p.i, p.j,
                             np.array([r for r in rows if not np.isnan(r).any()]).reshape(-1, n)))
        return out, len(proposals)

    def apply(self, swaps: list[_Swap]) -> tuple[np.ndarray, list[_Swap]]:
        """The swaps by gain, each apart from the ones kept (it removes none of the waypoints they
        remove or join, and joins none they remove), kept when the path still sees every point
        it saw."""
        need = self.count > 0
        kept: list[_Swap] = []
        path = self.path
        # waypoints a kept swap removes, and those its legs join (two swaps may share the latter)
        removed = np.zeros(len(self.path) + 1, dtype=bool)
        joined = np.zeros(len(self.path) + 1, dtype=bool)
        for s in sorted(swaps, key=lambda s: -s.gain):
            inside, ends = slice(s.i, s.j), [s.i - 1, s.j]
            if removed[inside].any() or joined[inside].any() or removed[ends].any():
                continue
            trial = _replace(self.path, [*kept, s])
            if (self.problem.visibility.seen(trial).any(axis=0) >= need).all():
                kept.append(s)
                removed[inside], joined[ends] = True, True
                path = trial
        return path, kept


def _replace(path: np.ndarray, swaps: list[_Swap]) -> np.ndarray:
    """``path`` with every (non-overlapping) swap's window replaced by its rows."""
    out = list(path)
    for s in sorted(swaps, key=lambda s: -s.i):
        out[s.i:s.j] = list(s.rows)
    return np.array(out)


__all__ = ["SwapOptions", "SwapStats", "leg_costs", "swap_pass"]
