"""Segment primitives: known answers and agreement with shapely on random segments."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from random_worlds import NEAR, finite, near_touch
from shapely.geometry import LineString, Point, Polygon

from planner.core.geometry import point_segment_dist2, points_in_polygon, segment_segment_dist, segments_intersect

coord = st.floats(-100.0, 100.0, **finite)
point = st.tuples(coord, coord)

P = np.array


@pytest.mark.parametrize(
    ("p1", "p2", "q1", "q2", "expected"),
    [
        ((0, 0), (2, 2), (0, 2), (2, 0), True),  # proper crossing
        ((0, 0), (1, 1), (1, 1), (2, 0), True),  # shared endpoint
        ((0, 0), (2, 0), (1, 0), (1, 5), True),  # T: endpoint on the other segment
        ((0, 0), (2, 0), (1, 1e-9), (1, 5), False),  # T, just short
        ((0, 0), (2, 0), (1, 0), (3, 0), True),  # collinear, overlapping
        ((0, 0), (1, 0), (2, 0), (3, 0), False),  # collinear, apart
        ((0, 0), (1, 1), (2, 2), (3, 3), False),  # collinear diagonal, apart
        ((0, 0), (2, 0), (0, 1), (2, 1), False),  # parallel
        ((1, 0), (1, 0), (0, 0), (2, 0), True),  # zero-length segment on the other
        ((1, 1), (1, 1), (0, 0), (2, 0), False),  # zero-length segment off the other
        ((1, 1), (1, 1), (1, 1), (1, 1), True),  # two identical points
    ],
)
def test_segments_intersect_known(p1, p2, q1, q2, expected) -> None:
    args = [P(v, dtype=float) for v in (p1, p2, q1, q2)]
    assert bool(segments_intersect(*args)) is expected
    assert bool(segments_intersect(args[2], args[3], args[0], args[1])) is expected  # symmetric
    assert bool(segments_intersect(args[1], args[0], args[3], args[2])) is expected  # orientation


def test_segments_intersect_broadcasts() -> None:
    p1 = np.zeros((3, 1, 2))
    p2 = np.array([[[2.0, 2.0]], [[-2.0, -2.0]], [[2.0, 0.0]]])
    q1, q2 = np.array([[0.0, 2.0], [5.0, 5.0]]), np.array([[2.0, 0.0], [6.0, 6.0]])
    out = segments_intersect(p1, p2, q1, q2)
    assert out.shape == (3, 2)
    assert out.tolist() == [[True, False], [False, False], [True, False]]


def test_point_segment_distance_known() -> None:
    a, b = P([0.0, 0.0]), P([10.0, 0.0])
    assert point_segment_dist2(P([5.0, 3.0]), a, b) == pytest.approx(9.0)  # above the middle
    assert point_segment_dist2(P([13.0, 4.0]), a, b) == pytest.approx(25.0)  # beyond b
    assert point_segment_dist2(P([-3.0, 0.0]), a, b) == pytest.approx(9.0)  # before a
    assert point_segment_dist2(P([2.0, 2.0]), a, a) == pytest.approx(8.0)  # degenerate segment


def test_segment_segment_distance_known() -> None:
    o = P([0.0, 0.0])
    assert segment_segment_dist(o, P([10.0, 0.0]), P([0.0, 2.0]), P([10.0, 2.0])) == pytest.approx(2.0)
    assert segment_segment_dist(o, P([2.0, 2.0]), P([0.0, 2.0]), P([2.0, 0.0])) == 0.0
    assert segment_segment_dist(o, P([1.0, 0.0]), P([4.0, 4.0]), P([4.0, 9.0])) == pytest.approx(5.0)


def test_points_in_polygon_known() -> None:
    # a non-convex "U" polygon
    ring = P([[0, 0], [3, 0], [3, 3], [2, 3], [2, 1], [1, 1], [1, 3], [0, 3]], dtype=float)
    pts = P([[0.5, 2.0], [1.5, 2.0], [2.5, 2.0], [1.5, 0.5], [4.0, 1.0], [-1.0, 1.0]])
    assert points_in_polygon(pts, ring).tolist() == [True, False, True, True, False, False]


@given(p1=point, p2=point, q1=point, q2=point)
def test_segments_intersect_agrees_with_shapely(p1, p2, q1, q2) -> None:
    # skip only near-touching pairs, where the truth is ambiguous in floating point
    s = [P(v, dtype=float)[None] for v in (p1, p2, q1, q2)]
    assume(not near_touch(*s))
    assume(min(np.hypot(*np.subtract(p1, p2)), np.hypot(*np.subtract(q1, q2))) > NEAR)
    truth = LineString([p1, p2]).intersects(LineString([q1, q2]))
    assert bool(segments_intersect(P(p1), P(p2), P(q1), P(q2))) is truth


@given(p=point, a=point, b=point)
def test_point_segment_distance_agrees_with_shapely(p, a, b) -> None:
    assume(np.hypot(a[0] - b[0], a[1] - b[1]) > NEAR)  # shapely fails on sub-1e-100 segments
    truth = Point(p).distance(LineString([a, b]))
    assert np.sqrt(point_segment_dist2(P(p), P(a), P(b))) == pytest.approx(truth, rel=1e-9, abs=1e-9)


@given(p1=point, p2=point, q1=point, q2=point)
def test_segment_distance_agrees_with_shapely(p1, p2, q1, q2) -> None:
    s = [P(v, dtype=float)[None] for v in (p1, p2, q1, q2)]
    assume(not near_touch(*s))
    assume(min(np.hypot(*np.subtract(p1, p2)), np.hypot(*np.subtract(q1, q2))) > NEAR)
    truth = LineString([p1, p2]).distance(LineString([q1, q2]))
    got = segment_segment_dist(P(p1), P(p2), P(q1), P(q2))
    assert got == pytest.approx(truth, rel=1e-9, abs=1e-9)


@given(pts=st.lists(point, min_size=10, max_size=10), angles=st.lists(
    st.floats(0.3, 1.0, **finite), min_size=5, max_size=9))
def test_points_in_polygon_agrees_with_shapely(pts, angles) -> None:
    # a star-shaped simple polygon around the origin
    theta = np.cumsum(angles) / np.sum(angles) * 2 * np.pi
    radius = 20.0 + 60.0 * np.asarray(angles)
    ring = np.stack([radius * np.cos(theta), radius * np.sin(theta)], axis=1)
    poly = Polygon(ring)
    boundary = poly.exterior
    kept = [p for p in pts if boundary.distance(Point(p)) > NEAR]
    assume(kept)
    got = points_in_polygon(P(kept, dtype=float), ring)
    assert got.tolist() == [poly.contains(Point(p)) for p in kept]
