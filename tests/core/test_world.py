"""The world: rings, bounds, obstacle membership and blocked segments."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from random_worlds import NEAR, edges, finite, near_touch, worlds
from shapely.geometry import LineString, Point

from planner.core import reference
from planner.core.arm import Arm
from planner.core.validity import ArmValidity
from planner.core.world import World, open_ring

SQUARE = np.array([[10.0, 10.0], [20.0, 10.0], [20.0, 20.0], [10.0, 20.0]])
CLOSED_SQUARE = np.vstack([SQUARE, SQUARE[:1]])
# a "C" opening to the right: its notch (15..20 x 13..17) is outside the polygon
C_SHAPE = np.array([[10, 10], [20, 10], [20, 13], [15, 13], [15, 17], [20, 17], [20, 20], [10, 20]],
                   dtype=float)


def test_open_ring_drops_a_repeated_closing_vertex() -> None:
    np.testing.assert_array_equal(open_ring(CLOSED_SQUARE), SQUARE)
    np.testing.assert_array_equal(open_ring(SQUARE), SQUARE)
    np.testing.assert_array_equal(open_ring(SQUARE.tolist()), SQUARE)


def test_closed_and_open_rings_mean_the_same_polygon() -> None:
    bounds = (0.0, 0.0, 100.0, 100.0)
    a, b = World(bounds, (C_SHAPE,)), World(bounds, (np.vstack([C_SHAPE, C_SHAPE[:1]]),))
    assert a.n_edges == b.n_edges == 8
    np.testing.assert_array_equal(a.edge_a, b.edge_a)
    np.testing.assert_array_equal(a.edge_b, b.edge_b)
    arm = Arm(links=(12.0, 8.0, 6.0), base=(30.0, 15.0))
    q = np.random.default_rng(0).uniform(-math.pi, math.pi, size=(2000, 3))
    va, vb = ArmValidity(arm, a).is_valid(q), ArmValidity(arm, b).is_valid(q)
    assert va.any() and not va.all()
    np.testing.assert_array_equal(va, vb)


def test_edges_are_ring_by_ring_with_their_owner() -> None:
    w = World((0.0, 0.0, 100.0, 100.0), (SQUARE, C_SHAPE))
    assert w.n_edges == 12
    assert w.edge_owner.tolist() == [0] * 4 + [1] * 8
    np.testing.assert_array_equal(w.edge_a[:4], SQUARE)
    np.testing.assert_array_equal(w.edge_b[:4], np.roll(SQUARE, -1, axis=0))
    np.testing.assert_array_equal(w.edge_b[11], C_SHAPE[0])  # the last edge closes the ring


def test_world_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="at least 3"):
        World((0.0, 0.0, 10.0, 10.0), (np.array([[1.0, 1.0], [2.0, 2.0], [1.0, 1.0]]),))
    with pytest.raises(ValueError, match="xmin < xmax"):
        World((10.0, 0.0, 10.0, 5.0))


def test_size_and_in_bounds_inclusive() -> None:
    w = World((-5.0, 2.0, 15.0, 12.0))
    assert w.size == (20.0, 10.0)
    pts = np.array([[-5, 2], [15, 12], [0, 5], [-5.001, 5], [0, 12.001]], dtype=float)
    assert w.in_bounds(pts).tolist() == [True, True, True, False, False]


def test_in_obstacle_includes_the_boundary() -> None:
    w = World((0.0, 0.0, 100.0, 100.0), (C_SHAPE,))
    pts = np.array([[12, 15], [10, 15], [10, 10], [17, 15], [15, 15], [30, 30]], dtype=float)
    # inside, on an edge, on a vertex, in the notch, on the notch's edge, far away
    assert w.in_obstacle(pts).tolist() == [True, True, True, False, True, False]
    assert World((0.0, 0.0, 1.0, 1.0)).in_obstacle(pts).tolist() == [False] * 6


def test_segments_blocked_known() -> None:
    w = World((0.0, 0.0, 100.0, 100.0), (C_SHAPE,))
    p0 = np.array([[0, 15], [11, 11], [16, 15], [16, 15], [0, 0], [0, 25]], dtype=float)
    p1 = np.array([[30, 15], [12, 12], [30, 15], [30, 30], [10, 10], [30, 25]], dtype=float)
    # through; wholly inside; out of the notch; notch to the top edge; touching a vertex; clear
    assert w.segments_blocked(p0, p1).tolist() == [True, True, False, True, True, False]
    assert World((0.0, 0.0, 1.0, 1.0)).segments_blocked(p0, p1).tolist() == [False] * 6


@given(world=worlds(), data=st.data())
def test_segments_blocked_agrees_with_shapely(world: World, data: st.DataObject) -> None:
    xmin, ymin, xmax, ymax = world.bounds
    coord_x, coord_y = st.floats(xmin, xmax, **finite), st.floats(ymin, ymax, **finite)
    segs = data.draw(st.lists(st.tuples(coord_x, coord_y, coord_x, coord_y), min_size=1, max_size=10))
    p = np.array(segs, dtype=float).reshape(-1, 4)
    ea, eb = edges(world)
    polys = reference.polygons(world)
    got = world.segments_blocked(p[:, :2], p[:, 2:])
    for k, (x0, y0, x1, y1) in enumerate(segs):
        if near_touch(p[k : k + 1, :2], p[k : k + 1, 2:], ea, eb):
            continue  # ambiguous in floating point
        geom = LineString([(x0, y0), (x1, y1)]) if (x0, y0) != (x1, y1) else Point(x0, y0)
        assert got[k] == any(geom.intersects(poly) for poly in polys)


@given(world=worlds(), data=st.data())
def test_in_obstacle_agrees_with_shapely(world: World, data: st.DataObject) -> None:
    xmin, ymin, xmax, ymax = world.bounds
    pts = np.array(data.draw(st.lists(st.tuples(st.floats(xmin, xmax, **finite),
                                                st.floats(ymin, ymax, **finite)),
                                      min_size=1, max_size=20)))
    got = world.in_obstacle(pts)
    polys = reference.polygons(world)
    for k, p in enumerate(pts):
        if any(poly.exterior.distance(Point(p)) < NEAR for poly in polys):
            continue  # on or next to a boundary
        assert got[k] == any(poly.covers(Point(p)) for poly in polys)
