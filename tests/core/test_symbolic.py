"""The CasADi building blocks agree with the exact numpy/shapely geometry."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from shapely.geometry import LineString, Point, Polygon
from shapely.ops import unary_union

from planner.core.arm import Arm, wrap_angle
from planner.core.symbolic import (
    NLPBuilder,
    bearing_offset,
    bounds_constraints,
    convex_pieces,
    forward_kinematics,
    joint_closeness,
    scaled_geometry,
    separating_line,
    smooth_wrap,
    visibility_cost,
)
from planner.core.world import World
from planner.inspection.viewpoint import viewing_cost


def _fk_function(arm: Arm) -> ca.Function:
    q = ca.SX.sym("q", arm.n_joints)
    pts, heading = forward_kinematics(arm, q)
    return ca.Function("fk", [q], [ca.vertcat(*[ca.vertcat(x, y) for x, y in pts]), heading])


@pytest.mark.parametrize("arm", [Arm(), Arm(links=(3.0, 2.0, 1.0), base=(5.0, -2.0), base_angle=0.7)])
def test_forward_kinematics_matches_the_arm(arm: Arm) -> None:
    fk = _fk_function(arm)
    rng = np.random.default_rng(0)
    for q in rng.uniform(-4, 4, size=(20, arm.n_joints)):
        pts, heading = fk(q)
        np.testing.assert_allclose(np.asarray(pts).reshape(-1, 2), arm.joint_positions(q), atol=1e-9)
        assert math.isclose(wrap_angle(float(heading)), float(arm.heading(q)), abs_tol=1e-9)


def test_smooth_wrap_and_bearing_offset_match_wrapped_differences() -> None:
    a = ca.SX.sym("a")
    h = ca.SX.sym("h")
    p = ca.SX.sym("p", 4)
    wrap = ca.Function("w", [a], [smooth_wrap(a), ca.jacobian(smooth_wrap(a), a)])
    off = ca.Function("o", [h, p], [bearing_offset(h, (p[0], p[1]), (p[2], p[3]))])
    rng = np.random.default_rng(1)
    for v in rng.uniform(-20, 20, size=50):
        w, dw = wrap(v)
        assert math.isclose(float(w), float(wrap_angle(v)), abs_tol=1e-9)
        assert math.isclose(float(dw), 1.0, abs_tol=1e-9)  # smooth: unit slope, no jumps
    for hv, pv in zip(rng.uniform(-7, 7, 50), rng.uniform(-10, 10, (50, 4))):
        expected = wrap_angle(math.atan2(pv[3] - pv[1], pv[2] - pv[0]) - hv)
        assert math.isclose(float(off(hv, pv)), float(expected), abs_tol=1e-9)


@pytest.mark.parametrize("rng_limit", [60.0, None])
def test_visibility_cost_matches_numpy_and_implies_range_and_fov(rng_limit: float | None) -> None:
    arm = Arm(range=rng_limit)
    q = ca.SX.sym("q", arm.n_joints)
    t = ca.SX.sym("t", 2)
    pts, heading = forward_kinematics(arm, q)
    J = ca.Function("J", [q, t], [visibility_cost(arm, pts, heading, (t[0], t[1]))])
    rng = np.random.default_rng(2)
    qs = rng.uniform(-math.pi, math.pi, size=(200, 4))
    ee = arm.end_effector(qs)
    targets = ee + rng.uniform(-70, 70, size=(200, 2))
    numeric = viewing_cost(arm, qs, targets)
    for qv, tv, jn in zip(qs, targets, numeric):
        assert math.isclose(float(J(qv, tv)), float(jn), rel_tol=1e-9, abs_tol=1e-12)
    d = targets - ee
    off = np.abs(wrap_angle(np.arctan2(d[:, 1], d[:, 0]) - arm.heading(qs)))
    inside = numeric <= 1.0
    assert inside.any() and (~inside).any()
    assert (off[inside] <= arm.fov / 2 + 1e-12).all()
    if rng_limit is not None:
        assert (np.hypot(d[inside, 0], d[inside, 1]) <= rng_limit + 1e-9).all()


def test_joint_closeness_is_zero_at_the_reference_periodic_and_plain_for_limited_joints() -> None:
    arm = Arm(links=(1.0, 1.0), joint_limits=((-1.0, 1.0), None))
    q, r = ca.SX.sym("q", 2), ca.SX.sym("r", 2)
    f = ca.Function("c", [q, r], [joint_closeness(arm, q, r)])
    assert float(f([0.3, 2.0], [0.3, 2.0])) == pytest.approx(0.0, abs=1e-15)
    # the free joint wraps: a full turn costs nothing; the limited joint does not wrap
    assert float(f([0.3, 2.0 + 2 * math.pi], [0.3, 2.0])) == pytest.approx(0.0, abs=1e-12)
    assert float(f([0.8, 0.0], [0.3, 0.0])) == pytest.approx(0.25)
    assert float(f([0.0, 0.1], [0.0, 0.0])) == pytest.approx(0.01, rel=1e-3)


def _union(pieces) -> Polygon:
    return unary_union([Polygon(p.vertices) for p in pieces])


def test_convex_pieces_of_the_room_wall_cover_it_exactly(room_inspection) -> None:
    world = room_inspection.world
    pieces = convex_pieces(world)
    wall = Polygon(world.obstacles[0])
    assert 1 < len(pieces) <= 6  # the U needs 5; greedy merging is close
    for p in pieces:
        poly = Polygon(p.vertices)
        assert poly.is_valid and poly.exterior.is_ccw
        assert poly.convex_hull.area == pytest.approx(poly.area)
        assert p.owner == 0
        # outward normals point away from the piece
        mid = 0.5 * (p.vertices + np.roll(p.vertices, -1, axis=0))
        for m, n in zip(mid, p.outward_normals):
            assert not poly.intersects(Point(m + 0.01 * n)) and poly.contains(Point(m - 0.01 * n))
    assert _union(pieces).symmetric_difference(wall).area == pytest.approx(0.0, abs=1e-6)
    assert sum(Polygon(p.vertices).area for p in pieces) == pytest.approx(wall.area)


def test_convex_obstacles_stay_whole_and_distance_matches_shapely() -> None:
    tri = np.array([[0.0, 0.0], [4.0, 0.0], [0.0, 3.0]])
    world = World((-10, -10, 10, 10), (tri, tri[::-1] + 5.0))
    pieces = convex_pieces(world)
    assert len(pieces) == 2 and [p.owner for p in pieces] == [0, 1]
    rng = np.random.default_rng(3)
    pts = rng.uniform(-6, 10, size=(100, 2))
    for p in pieces:
        poly = Polygon(p.vertices)
        np.testing.assert_allclose(p.distance(pts), [poly.distance(Point(q)) for q in pts], atol=1e-9)


def _separation_functions(k: int):
    """Numeric (g, phi0, offset0) of a segment against a constant k-gon given at call time."""
    seg = ca.SX.sym("seg", 4)
    aux = ca.SX.sym("aux", 2)
    poly = ca.SX.sym("poly", k, 2)
    b_points = [(poly[i, 0], poly[i, 1]) for i in range(k)]
    g, phi0, off0 = separating_line([(seg[0], seg[1]), (seg[2], seg[3])], b_points, aux[0], aux[1],
                                    0.5, 0.25)
    return ca.Function("sep", [seg, aux, poly], [g, phi0, off0])


def test_separating_line_initial_guess_separates_disjoint_sets_and_certifies_distance() -> None:
    square = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
    fn = _separation_functions(4)
    shape = Polygon(square)
    rng = np.random.default_rng(4)
    separated = certified = 0
    for _ in range(300):
        a = rng.uniform(-3, 5, 2)
        b = a + rng.uniform(-3, 3, 2)
        seg = np.concatenate((a, b))
        _, phi0, off0 = fn(seg, [0.0, 0.0], square)
        g = np.asarray(fn(seg, [float(phi0), float(off0)], square)[0]).ravel()
        dist = LineString([a, b]).distance(shape)
        if dist > 0.75 + 1e-6:
            # separating-axis theorem: the best candidate axis has a positive gap
            separated += 1
            if (g >= -1e-9).all():
                certified += 1
        if (g >= -1e-9).all():
            # a line with margins 0.5 (segment) and 0.25 (square) proves distance >= 0.75
            assert dist >= 0.75 - 1e-9
    assert separated > 50
    assert certified >= 0.95 * separated  # SAT axes need not give the full Euclidean gap


def _widest_axis_by_hand(a: np.ndarray, poly: np.ndarray, axes: np.ndarray, margin_a: float,
                         margin_b: float) -> tuple[float, float]:
    """The initial guess worked out directly: every candidate axis (centroid direction, the
    segment's two normals, the polygon's axes) scored by its gap, the first widest kept."""
    d = a.mean(axis=0) - poly.mean(axis=0)
    e = a[1] - a[0]
    normal = np.array([e[1], -e[0]]) / math.sqrt(e @ e + 1e-12)  # as the symbolic axes
    candidates = [d / math.sqrt(d @ d + 1e-12), normal, -normal, *axes]
    scored = []
    for c in candidates:
        lo, hi = (poly @ c).max() + margin_b, (a @ c - margin_a).min()
        scored.append((hi - lo, math.atan2(c[1], c[0]), 0.5 * (lo + hi)))
    best = max(range(len(scored)), key=lambda k: (scored[k][0], -k))  # the first of the widest
    return scored[best][1], scored[best][2]


def test_separating_line_initial_guess_is_the_first_widest_axis() -> None:
    """Against a constant polygon with its edge normals as axes (the NLPs' case), the guess is
    the candidate axis with the widest gap, its offset centred in the gap."""
    square = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
    normals = np.array([[0.0, -1.0], [1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]])
    seg, aux = ca.SX.sym("seg", 4), ca.SX.sym("aux", 2)
    _, phi0, off0 = separating_line([(seg[0], seg[1]), (seg[2], seg[3])], square, aux[0], aux[1], 0.5, 0.25,
                                    b_axes=normals)
    fn = ca.Function("guess", [seg], [phi0, off0])
    rng = np.random.default_rng(7)
    for _ in range(200):
        a = rng.uniform(-3.0, 5.0, (2, 2))
        if np.linalg.norm(a[1] - a[0]) < 1e-3:
            continue
        phi, off = (float(v) for v in fn(a.ravel()))
        want_phi, want_off = _widest_axis_by_hand(a, square, normals, 0.5, 0.25)
        assert phi == pytest.approx(want_phi, abs=1e-9) and off == pytest.approx(want_off, abs=1e-9)


def test_nlp_builder_stacks_bounds_and_initial_guesses() -> None:
    b = NLPBuilder()
    q = b.primary("q", 2, [-1.0, -2.0], [1.0, 2.0])
    aux = b.auxiliary("aux", 1)
    p = b.parameter("p", 1)
    rows = b.constrain([q[0] + aux[0] - p[0], q[1]], 0.0, 5.0, label="demo")
    assert rows == slice(0, 2) and b.labels == ["demo", "demo"]
    with pytest.raises(ValueError, match="no initial guess"):
        b.init_function()
    b.initialise(aux, [2.0 * q[0] + p[0]])
    init = b.init_function()
    np.testing.assert_allclose(np.asarray(init([0.5, 0.25], [3.0])).ravel(), [0.5, 0.25, 4.0])
    np.testing.assert_allclose(b.lbx, [-1.0, -2.0, -math.inf])
    np.testing.assert_allclose(b.ubg, [5.0, 5.0])
    assert b.constrain([], label="empty") == slice(2, 2)


def test_bounds_constraints_skip_rows_that_cannot_be_active() -> None:
    world = World((0.0, 0.0, 10.0, 10.0))
    arm = Arm(links=(1.0, 1.0), base=(5.0, 5.0))
    q = ca.SX.sym("q", 2)
    pts, _ = forward_kinematics(arm, q)
    far = NLPBuilder()
    bounds_constraints(far, world, pts, 0.1, arm.base, [0.0, 1.0, 2.0])
    assert far.g.shape[0] == 0  # a 2-unit arm at the centre never gets near the border
    corner = Arm(links=(1.0, 1.0), base=(0.5, 5.0))
    pts, _ = forward_kinematics(corner, q)
    near = NLPBuilder()
    bounds_constraints(near, world, pts, 0.1, corner.base, [0.0, 1.0, 2.0])
    assert near.g.shape[0] == 2  # only x >= xmin, for both joints


def test_scaled_geometry_scales_lengths_only() -> None:
    arm = Arm(links=(80.0, 70.0), base=(10.0, 20.0), base_angle=0.3, range=60.0,
              joint_limits=((0.0, 1.0), None))
    world = World((0.0, 0.0, 300.0, 300.0), (np.array([[100.0, 100.0], [120.0, 100.0], [110.0, 130.0]]),))
    arm_s, world_s = scaled_geometry(arm, world, 150.0)
    q = np.array([0.4, -1.2])
    np.testing.assert_allclose(arm_s.joint_positions(q) * 150.0, arm.joint_positions(q))
    assert arm_s.range == pytest.approx(0.4) and arm_s.fov == arm.fov
    assert arm_s.joint_limits == arm.joint_limits
    np.testing.assert_allclose(world_s.obstacles[0] * 150.0, world.obstacles[0])
    assert world_s.bounds == (0.0, 0.0, 2.0, 2.0)
