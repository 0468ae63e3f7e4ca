"""Configuration metrics: known values, metric properties, wrap-around, one-vs-many, paths."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.core.arm import Arm
from planner.core.metrics import (
    Metric,
    distance,
    interpolate,
    joint_delta,
    joints_distance_from_positions,
    normalise,
    path_cost,
)

ARM = Arm()
METRICS = list(Metric)
SQRT2 = math.sqrt(2.0)


def samples(count: int, seed: int, n: int = 4) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-math.pi, math.pi, size=(count, n))


def test_metric_enum_values() -> None:
    assert [m.value for m in Metric] == ["ee", "joints", "cspace"]
    assert Metric("joints") is Metric.JOINTS
    with pytest.raises(ValueError):
        Metric("euclid")


def test_known_values() -> None:
    # straight along x vs straight up: joints at radius 80, 150, 190, 230 turn by 90 degrees
    a, b = np.zeros(4), np.array([math.pi / 2, 0, 0, 0])
    assert distance(ARM, a, b, Metric.EE) == pytest.approx(230 * SQRT2)
    assert distance(ARM, a, b, Metric.JOINTS) == pytest.approx((80 + 150 + 190 + 230) * SQRT2)
    assert distance(ARM, a, b, Metric.CSPACE) == pytest.approx(math.pi / 2)
    # only the last joint turns by pi/2: the end effector moves 40 * sqrt(2)
    c = np.array([0, 0, 0, math.pi / 2])
    assert distance(ARM, a, c, Metric.EE) == pytest.approx(40 * SQRT2)
    assert distance(ARM, a, c, Metric.JOINTS) == pytest.approx(40 * SQRT2)
    assert distance(ARM, a, c, Metric.CSPACE) == pytest.approx(math.pi / 2)
    # two joints of 0.3 rad each: cspace is the Euclidean norm
    assert distance(ARM, a, np.array([0.3, 0, 0, -0.4]), Metric.CSPACE) == pytest.approx(0.5)


def test_default_metric_is_joints() -> None:
    a, b = samples(2, 0)
    assert distance(ARM, a, b) == distance(ARM, a, b, Metric.JOINTS)
    assert distance(ARM, a, b, "ee") == distance(ARM, a, b, Metric.EE)


@pytest.mark.parametrize("metric", METRICS)
def test_identity_and_non_negativity(metric: Metric) -> None:
    q = samples(200, 1)
    np.testing.assert_allclose(distance(ARM, q, q, metric), 0.0, atol=1e-12)
    assert (distance(ARM, q, samples(200, 2), metric) > 0.0).all()


@pytest.mark.parametrize("metric", METRICS)
def test_symmetry(metric: Metric) -> None:
    a, b = samples(500, 3), samples(500, 4)
    np.testing.assert_allclose(distance(ARM, a, b, metric), distance(ARM, b, a, metric), atol=1e-9)


@pytest.mark.parametrize("metric", METRICS)
def test_triangle_inequality(metric: Metric) -> None:
    a, b, c = samples(2000, 5), samples(2000, 6), samples(2000, 7)
    ab, bc, ac = (distance(ARM, x, y, metric) for x, y in ((a, b), (b, c), (a, c)))
    assert (ac <= ab + bc + 1e-9).all()


@pytest.mark.parametrize("metric", METRICS)
def test_wrap_around(metric: Metric) -> None:
    q = samples(100, 8)
    turned = q + 2 * math.pi * np.random.default_rng(9).integers(-3, 4, size=q.shape)
    np.testing.assert_allclose(distance(ARM, q, turned, metric), 0.0, atol=1e-9)


def test_cspace_takes_the_shortest_arc() -> None:
    a = np.array([math.pi - 0.1, 0.0, 0.0, 0.0])
    b = np.array([-math.pi + 0.1, 0.0, 0.0, 0.0])
    assert distance(ARM, a, b, Metric.CSPACE) == pytest.approx(0.2)
    assert joint_delta(ARM, a, b)[0] == pytest.approx(0.2)
    assert joint_delta(ARM, b, a)[0] == pytest.approx(-0.2)


@pytest.mark.parametrize("metric", METRICS)
def test_one_vs_many_equals_pairwise(metric: Metric) -> None:
    one, many = samples(1, 10)[0], samples(300, 11)
    batch = distance(ARM, one, many, metric)
    assert batch.shape == (300,)
    pairwise = [distance(ARM, one, m, metric) for m in many]
    np.testing.assert_allclose(batch, pairwise, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(distance(ARM, many, one, metric), batch, rtol=1e-12, atol=1e-12)
    assert np.ndim(distance(ARM, one, many[0], metric)) == 0


def test_joints_distance_from_positions_matches_distance() -> None:
    a, b = samples(100, 12), samples(100, 13)
    got = joints_distance_from_positions(ARM.joint_positions(a), ARM.joint_positions(b))
    np.testing.assert_allclose(got, distance(ARM, a, b, Metric.JOINTS))


def test_limited_joints_move_linearly() -> None:
    arm = Arm(links=(1.0, 1.0), joint_limits=((-3.0, 3.0), None))
    a, b = np.array([2.9, 2.9]), np.array([-2.9, -2.9])
    # joint 0 has limits: it goes the long way, through 0; joint 1 is free: the short way
    np.testing.assert_allclose(joint_delta(arm, a, b), [-5.8, 2 * math.pi - 5.8])
    mid = interpolate(arm, a, b, 0.5)
    assert mid[0] == pytest.approx(0.0)
    assert abs(mid[1]) == pytest.approx(math.pi)
    assert normalise(arm, np.array([2.9, 4.0])).tolist() == pytest.approx([2.9, 4.0 - 2 * math.pi])


def test_interpolate_endpoints_and_shortest_arc() -> None:
    a, b = samples(50, 14), samples(50, 15)
    np.testing.assert_allclose(np.cos(interpolate(ARM, a, b, 0.0)), np.cos(a), atol=1e-12)
    np.testing.assert_allclose(np.sin(interpolate(ARM, a, b, 1.0)), np.sin(b), atol=1e-12)
    # the midpoint of a move from 3 to -3 is +-pi, not 0
    mid = interpolate(ARM, np.full(4, 3.0), np.full(4, -3.0), 0.5)
    np.testing.assert_allclose(np.abs(mid), math.pi)
    # per-row fractions broadcast
    t = np.linspace(0.0, 1.0, 50)
    rows = interpolate(ARM, a, b, t)
    assert rows.shape == (50, 4)
    np.testing.assert_allclose(rows[7], interpolate(ARM, a[7], b[7], t[7]))
    # results are wrapped
    assert (rows >= -math.pi).all() and (rows < math.pi).all()


def test_interpolated_distances_add_up() -> None:
    """Moving along a motion covers the cspace distance in proportion to t."""
    a, b = samples(100, 16), samples(100, 17)
    mid = interpolate(ARM, a, b, 0.25)
    np.testing.assert_allclose(distance(ARM, a, mid, Metric.CSPACE),
                               0.25 * distance(ARM, a, b, Metric.CSPACE), atol=1e-9)


def test_path_cost() -> None:
    path = samples(6, 18)
    for metric in METRICS:
        expected = sum(float(distance(ARM, path[i], path[i + 1], metric)) for i in range(5))
        assert path_cost(ARM, path, metric) == pytest.approx(expected)
    assert path_cost(ARM, path[:1]) == 0.0
    assert path_cost(ARM, path) == path_cost(ARM, path, Metric.JOINTS)
