"""The shared count check of the options dataclasses."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from planner.core.checks import require_counts
from planner.inspection.tour import TourOptions
from planner.motion.roadmap import RoadmapOptions


@dataclass
class _Opts:
    a: object = 1
    b: object = 0


@pytest.mark.parametrize(("a", "b", "bad"), [(0, 0, "a"), (True, 0, "a"), (1, -1, "b"), (1, False, "b")])
def test_the_first_bad_count_is_named(a, b, bad):
    opts = _Opts(a, b)
    with pytest.raises(ValueError, match=rf"^{bad} must be an integer >= "):
        require_counts(opts, ("a",), 1)
        require_counts(opts, ("b",), 0)


def test_counts_at_their_least_pass():
    require_counts(_Opts(1, 0), ("a",), 1)
    require_counts(_Opts(1, 0), ("b",), 0)


@pytest.mark.parametrize(("cls", "field", "value"), [
    (TourOptions, "route_moves", -1), (TourOptions, "tour_passes", 0),
    (RoadmapOptions, "focus", True), (RoadmapOptions, "neighbours", 0)])
def test_options_use_it(cls, field, value):
    with pytest.raises(ValueError, match=rf"^{field} must be an integer >= "):
        cls(**{field: value})
