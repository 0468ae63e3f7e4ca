"""The order a planner's anytime log must keep, checked the same way by every tour test."""

from __future__ import annotations

import itertools


def assert_ranked_progress(progress: list[list[float]], target: float | None = None) -> None:
    """Times non-decreasing; every entry ranks above the one before it: more coverage (counted up
    to ``target`` when one is given), or as much at a lower cost."""
    times = [e[0] for e in progress]
    assert times == sorted(times)
    for (_, c0, k0), (_, c1, k1) in itertools.pairwise(progress):
        if target is not None:
            c0, c1 = min(c0, target), min(c1, target)
        assert c1 > c0 or (c1 == c0 and k1 < k0)
