"""Arm model: forward kinematics known answers, heading, lever arms, argument checks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.core.arm import COURSE_FOV, COURSE_LINKS, COURSE_RANGE, Arm, wrap_angle, wrap_float

HALF_PI = math.pi / 2


def test_course_defaults() -> None:
    arm = Arm()
    assert arm.links == COURSE_LINKS == (80.0, 70.0, 40.0, 40.0)
    assert arm.base == (0.0, 0.0) and arm.base_angle == 0.0
    assert arm.fov == COURSE_FOV == pytest.approx(math.pi / 3)
    assert arm.range == COURSE_RANGE == 60.0
    assert arm.n_joints == 4 and arm.reach == 230.0


@pytest.mark.parametrize(
    ("q", "expected"),
    [
        # straight along x
        ([0, 0, 0, 0], [(0, 0), (80, 0), (150, 0), (190, 0), (230, 0)]),
        # straight up
        ([HALF_PI, 0, 0, 0], [(0, 0), (0, 80), (0, 150), (0, 190), (0, 230)]),
        # a staircase: up, right, up, right (angles are relative to the previous link)
        ([HALF_PI, -HALF_PI, HALF_PI, -HALF_PI], [(0, 0), (0, 80), (70, 80), (70, 120), (110, 120)]),
        # a square-ish curl: right, up, left, down
        ([0, HALF_PI, HALF_PI, HALF_PI], [(0, 0), (80, 0), (80, 70), (40, 70), (40, 30)]),
        # 45 degrees then folded back by 90 degrees
        ([math.pi / 4, -HALF_PI, 0, 0],
         [(0, 0), (40 * math.sqrt(2), 40 * math.sqrt(2)),
          (75 * math.sqrt(2), 5 * math.sqrt(2)), (95 * math.sqrt(2), -15 * math.sqrt(2)),
          (115 * math.sqrt(2), -35 * math.sqrt(2))]),
    ],
)
def test_forward_kinematics_known_answers(q, expected) -> None:
    arm = Arm()
    got = arm.joint_positions(np.array(q, dtype=float))
    assert got.shape == (5, 2)
    np.testing.assert_allclose(got, np.array(expected, dtype=float), atol=1e-9)
    np.testing.assert_allclose(arm.end_effector(np.array(q, float)), expected[-1], atol=1e-9)
    np.testing.assert_allclose(arm.joint_positions_one(q), expected, atol=1e-9)


def test_base_position_and_heading_offset_the_chain() -> None:
    arm = Arm(links=(10.0, 5.0), base=(100.0, 50.0), base_angle=HALF_PI)
    got = arm.joint_positions(np.array([0.0, -HALF_PI]))
    np.testing.assert_allclose(got, [[100, 50], [100, 60], [105, 60]], atol=1e-12)
    assert arm.heading(np.array([0.0, -HALF_PI])) == pytest.approx(0.0)


def test_batched_kinematics_match_one_at_a_time() -> None:
    arm = Arm(links=(3.0, 1.0, 4.0, 1.0, 5.0), base=(2.0, -7.0), base_angle=0.3)
    q = np.random.default_rng(0).uniform(-4, 4, size=(50, 5))
    batch = arm.joint_positions(q)
    assert batch.shape == (50, 6, 2)
    for row, pts in zip(q, batch):
        np.testing.assert_allclose(arm.joint_positions_one(row.tolist()), pts, atol=1e-12)
    # any leading shape
    assert arm.joint_positions(q.reshape(5, 10, 5)).shape == (5, 10, 6, 2)
    # link lengths are preserved
    np.testing.assert_allclose(np.linalg.norm(np.diff(batch, axis=1), axis=-1),
                               np.broadcast_to(arm.links, (50, 5)))


def test_heading_is_wrapped() -> None:
    arm = Arm()
    # total angle 3*pi/2 + 0.5 wraps to -pi/2 + 0.5
    assert arm.heading(np.array([HALF_PI, HALF_PI, HALF_PI, 0.5])) == pytest.approx(-HALF_PI + 0.5)
    # exactly pi wraps to -pi: the interval is [-pi, pi)
    assert arm.heading(np.array([math.pi, 0.0, 0.0, 0.0])) == pytest.approx(-math.pi)
    h = arm.heading(np.random.default_rng(1).uniform(-10, 10, size=(1000, 4)))
    assert h.shape == (1000,)
    assert (h >= -math.pi).all() and (h < math.pi).all()


def test_wrap_angle() -> None:
    a = np.array([0.0, math.pi, -math.pi, 3 * math.pi, -3 * math.pi + 0.1, 7.0, -7.0])
    w = wrap_angle(a)
    assert (w >= -math.pi).all() and (w < math.pi).all()
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)
    np.testing.assert_allclose(np.sin(w), np.sin(a), atol=1e-12)
    assert w[1] == pytest.approx(-math.pi)
    for v in a:
        assert wrap_float(float(v)) == pytest.approx(float(wrap_angle(v)))


def test_lever_arms_are_the_chain_beyond_each_joint() -> None:
    np.testing.assert_allclose(Arm().lever_arms, [230.0, 150.0, 80.0, 40.0])
    np.testing.assert_allclose(Arm(links=(2.0,)).lever_arms, [2.0])


def test_lever_arms_bound_the_motion_of_every_point() -> None:
    """Turning joint i by d moves no point of the arm by more than |d| * R_i."""
    arm = Arm()
    rng = np.random.default_rng(2)
    q = rng.uniform(-math.pi, math.pi, size=(200, 4))
    for i in range(4):
        d = 0.3
        moved = q.copy()
        moved[:, i] += d
        shift = np.linalg.norm(arm.joint_positions(moved) - arm.joint_positions(q), axis=-1)
        assert (shift <= d * arm.lever_arms[i] + 1e-9).all()
        assert shift[:, -1].max() > 0.5 * d * arm.lever_arms[i]  # and the bound is not loose


def test_sensor_range() -> None:
    assert Arm().sensor_range == 60.0
    assert Arm(range=None).sensor_range == math.inf


def test_joint_limits_are_normalised() -> None:
    arm = Arm(links=(1.0, 1.0, 1.0), joint_limits=((0, 1), None, (-4.0, 4.0)))
    assert arm.joint_limits == ((0.0, 1.0), None, None)  # a full-turn pair means a free joint
    assert arm.limited.tolist() == [True, False, False]
    assert arm.lower.tolist() == [0.0, -math.inf, -math.inf]
    assert arm.upper.tolist() == [1.0, math.inf, math.inf]
    assert Arm(links=(1.0,), joint_limits=(None,)).joint_limits is None


@pytest.mark.parametrize(
    "kwargs",
    [
        {"links": ()},
        {"links": (1.0, 0.0)},
        {"links": (1.0, -2.0)},
        {"links": (math.nan,)},
        {"links": (math.inf,)},
        {"fov": 0.0},
        {"fov": 7.0},
        {"range": 0.0},
        {"range": -1.0},
        {"links": (1.0, 1.0), "joint_limits": ((0.0, 1.0),)},
        {"links": (1.0,), "joint_limits": ((1.0, 0.0),)},
    ],
)
def test_bad_arguments_raise(kwargs) -> None:
    with pytest.raises(ValueError):
        Arm(**kwargs)


def test_check_config_shape() -> None:
    arm = Arm()
    assert arm.check_config_shape(np.zeros(4)).shape == (1, 4)
    assert arm.check_config_shape(np.zeros((3, 4))).shape == (3, 4)
    with pytest.raises(ValueError, match="4 joints"):
        arm.check_config_shape(np.zeros(3))
    with pytest.raises(ValueError):
        arm.check_config_shape(np.zeros((2, 2, 4)))


def test_arm_is_frozen() -> None:
    with pytest.raises(AttributeError):
        Arm().links = (1.0,)  # type: ignore[misc]


def test_pose_jacobian_matches_finite_differences() -> None:
    arm = Arm(links=(0.2, 0.1, 0.2, 0.3, 0.1), base=(1.0, 0.0), base_angle=0.3)
    q = np.random.default_rng(5).uniform(-math.pi, math.pi, size=(7, 5))
    jac = arm.pose_jacobian(arm.joint_positions(q))
    assert jac.shape == (7, 3, 5)

    def pose(qs: np.ndarray) -> np.ndarray:  # heading unwrapped, so differences are smooth
        return np.concatenate((arm.end_effector(qs), (arm.base_angle + qs.sum(axis=-1))[:, None]), axis=1)

    h = 1e-6
    for i in range(5):
        dq = np.zeros(5)
        dq[i] = h
        np.testing.assert_allclose((pose(q + dq) - pose(q - dq)) / (2 * h), jac[:, :, i], atol=1e-8)
