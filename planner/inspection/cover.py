"""Candidate viewpoints of an inspection tour and the plain greedy set cover over them."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

#: ``costs(rows, cols) -> (len(rows), len(cols))``: estimated leg costs between pool candidates
#: given by index (the problem's cost metric).
PoolCosts = Callable[[np.ndarray, np.ndarray], np.ndarray]


class ViewpointPool:
    """Candidate viewpoints: configurations ``(C, n)`` (radians) and seen sets ``(C, P)``.

    Candidate 0 is the start (kept even when it sees nothing); every other candidate sees some
    point. Indices never change (the pool only grows), so a route stays meaningful across
    rounds. ``banned`` marks candidates a leg could not reach; routing skips them.

    Parameters
    ----------
    start
        The start configuration ``(n,)`` (radians).
    start_seen
        The points ``(P,)`` the start sees.
    """

    def __init__(self, start: np.ndarray, start_seen: np.ndarray) -> None:
        self.configs = np.asarray(start, dtype=float)[None].copy()
        self.seen = np.asarray(start_seen, dtype=bool)[None].copy()
        self.banned = np.zeros(1, dtype=bool)

    def __len__(self) -> int:
        return len(self.configs)

    def add(self, qs: np.ndarray, seen: np.ndarray) -> int:
        """Add the configurations ``(k, n)`` whose seen rows ``(k, P)`` are not empty; returns how
        many were added."""
        keep = seen.any(axis=1)
        if not keep.any():
            return 0
        self.configs = np.vstack((self.configs, qs[keep]))
        self.seen = np.vstack((self.seen, seen[keep]))
        self.banned = np.concatenate((self.banned, np.zeros(int(keep.sum()), dtype=bool)))
        return int(keep.sum())

    def indices(self, qs: np.ndarray, seen: np.ndarray) -> np.ndarray:
        """Pool indices ``(k,)`` of the configurations ``qs`` ``(k, n)`` seeing ``seen`` ``(k, P)``:
        the candidate equal to it, else a new candidate when it sees something, else ``-1``."""
        qs = np.asarray(qs, dtype=float)
        known = {c.tobytes(): i for i, c in enumerate(self.configs)}
        out = np.full(len(qs), -1, dtype=int)
        new_rows: list[int] = []
        sees = seen.any(axis=1)
        for k, q in enumerate(qs):
            key = q.tobytes()
            if key not in known and sees[k]:
                known[key] = len(self) + len(new_rows)
                new_rows.append(k)
            out[k] = known.get(key, -1)
        if new_rows:  # one append for all: every new row sees something, so all join, in order
            self.add(qs[new_rows], seen[new_rows])
        return out

    def allowed(self) -> np.ndarray:
        """Indices of the candidates routing may use (the start first)."""
        return np.flatnonzero(~self.banned)

    def seen_by_any(self, allowed_only: bool = False) -> np.ndarray:
        """Points ``(P,)`` some candidate sees (only the candidates not banned, if asked)."""
        seen = self.seen[~self.banned] if allowed_only else self.seen
        return seen.any(axis=0)


def jitter(score: np.ndarray, rng: np.random.Generator | None, noise: float) -> np.ndarray:
    """``score`` times independent factors uniform in ``[1 - noise, 1 + noise]`` (``noise`` in
    ``[0, 1)``, dimensionless; ``0`` or no ``rng``: ``score`` itself), so a greedy choice by score
    explores near-best alternatives; positive scores stay positive."""
    if noise <= 0.0 or rng is None:
        return score
    return score * rng.uniform(1.0 - noise, 1.0 + noise, size=score.shape)


def greedy_cover(seen: np.ndarray, costs: PoolCosts, candidates: np.ndarray, needed: int, fixed_cost: float,
                 rng: np.random.Generator | None = None, noise: float = 0.0) -> list[int]:
    """Greedy weighted set cover: the candidate with the most uncovered points per unit of
    (fixed cost + estimated travel from the nearest chosen one), until ``needed`` points.

    Parameters
    ----------
    seen
        Seen sets ``(C, P)`` of the whole pool.
    costs
        Leg-cost estimates between pool indices.
    candidates
        Pool indices that may be chosen, the start first (it is always "chosen").
    needed
        Points to cover, the start's included.
    fixed_cost
        Cost added to every candidate's travel (metric units), so a far candidate seeing many
        points can beat a near one seeing one.
    rng, noise
        Relative noise of the scores (dimensionless; ``0``: the plain greedy cover).

    Returns
    -------
    list[int]
        Chosen pool indices, the start first.
    """
    start, pool = int(candidates[0]), np.asarray(candidates[1:], dtype=int)
    covered = seen[start].copy()
    chosen = [start]
    near = costs(np.array([start]), pool)[0]
    alive = np.ones(len(pool), dtype=bool)
    while covered.sum() < needed and alive.any():
        gain = (seen[pool] & ~covered).sum(axis=1)
        score = jitter(gain / (fixed_cost + near), rng, noise)
        score[~alive | (gain == 0)] = -1.0
        best = int(np.argmax(score))
        if score[best] <= 0:
            break
        chosen.append(int(pool[best]))
        alive[best] = False
        covered |= seen[pool[best]]
        near = np.minimum(near, costs(pool[best : best + 1], pool)[0])
    return chosen
