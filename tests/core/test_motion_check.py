"""Certified motion validity: thin obstacles between samples, folds, shortest arcs, batches, the
coarse-first check order."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from random_worlds import arms, worlds

from planner.core.arm import Arm
from planner.core.metrics import interpolate, joint_delta
from planner.core.motion_check import COARSE_STRIDE, DEFAULT_RESOLUTION, MotionChecker, MotionOptions
from planner.core.validity import ArmValidity
from planner.core.world import World

BOUNDS = (0.0, 0.0, 300.0, 300.0)
#: One 100-unit link at the middle of the world.
LINK = Arm(links=(100.0,), base=(150.0, 150.0))
#: Step of the dense ground-truth sampling (workspace units of arm-point motion).
DENSE_STEP = 0.05


def sliver(angle: float, tip_radius: float, width: float, length: float = 40.0) -> np.ndarray:
    """A thin triangle pointing at the base of :data:`LINK` with its sharp corner at
    ``tip_radius`` along ``angle``; ``width`` is its far side."""
    cx, cy = LINK.base
    u = np.array([math.cos(angle), math.sin(angle)])
    n = np.array([-u[1], u[0]])
    tip = np.array([cx, cy]) + tip_radius * u
    far = tip + length * u
    return np.array([tip, far + 0.5 * width * n, far - 0.5 * width * n])


def checker(arm: Arm, *obstacles: np.ndarray, resolution: float = DEFAULT_RESOLUTION,
            max_subdivisions: int = 8) -> MotionChecker:
    return MotionChecker(ArmValidity(arm, World(BOUNDS, obstacles)),
                         MotionOptions(resolution=resolution, max_subdivisions=max_subdivisions))


def dense_states(mc: MotionChecker, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """States along ``a -> b`` with no arm point moving more than DENSE_STEP between them."""
    steps = max(1, math.ceil(float(mc.displacement_bound(a, b)) / DENSE_STEP))
    return interpolate(mc.arm, a, b, np.linspace(0.0, 1.0, steps + 1))


def dense_valid(mc: MotionChecker, a: np.ndarray, b: np.ndarray) -> bool:
    return bool(mc.validity.is_valid(dense_states(mc, a, b)).all())


def naive_sampled_valid(mc: MotionChecker, a: np.ndarray, b: np.ndarray) -> bool:
    """The course checker's idea: test the states at the resolution, nothing in between."""
    steps = max(1, math.ceil(float(mc.displacement_bound(a, b)) / mc.options.resolution))
    return bool(mc.validity.is_valid(interpolate(mc.arm, a, b, np.linspace(0, 1, steps + 1))).all())


# ---------------------------------------------------------------------- the guarantee
@pytest.mark.parametrize("resolution", [10.0, 50.0, 200.0])
def test_link_sweeping_across_a_thin_corner_is_rejected(resolution: float) -> None:
    # the link turns from 0 to 0.5 rad; a 0.2-unit sliver's corner sits at angle 0.05, radius 90:
    # far thinner than the resolution, and between the sampled states
    mc = checker(LINK, sliver(0.05, 90.0, 0.2), resolution=resolution)
    a, b = np.array([0.0]), np.array([0.5])
    assert mc.validity.is_valid(np.stack([a, b])).all()
    assert naive_sampled_valid(mc, a, b)  # a sampling-only check would accept this motion
    assert not dense_valid(mc, a, b)  # but the link does hit the corner
    assert not mc.motion_valid(a, b)
    assert not mc.motion_valid(b, a)


def test_course_arm_sweeping_through_the_room_wall_is_rejected(room_motion) -> None:
    mc = room_motion.motion
    a, b = room_motion.start, room_motion.goal.config
    assert room_motion.validity.is_valid(np.stack([a, b])).all()
    assert not dense_valid(mc, a, b)
    assert not mc.motion_valid(a, b)


def test_motions_known_valid_are_accepted(room_motion) -> None:
    mc = room_motion.motion
    start = room_motion.start
    targets = np.array([[0.78, -0.78, 0.0, 0.3], [0.6, -0.6, 0.0, 0.0], [0.2, 0.0, 0.0, -0.2],
                        [0.78, -0.78, 0.5, -0.5]])
    for b in targets:
        # known valid: every dense state is valid with clearance to spare (> 1 unit)
        states = dense_states(mc, start, b)
        valid, clear = mc.validity.check(states)
        assert valid.all() and clear.min() > 1.0
    assert mc.motions_valid(np.broadcast_to(start, targets.shape), targets).all()
    # a half turn of a single link in an empty world
    assert checker(LINK).motion_valid(np.array([-1.5]), np.array([1.5]))


def test_motion_passing_close_to_an_obstacle_is_accepted() -> None:
    # the sliver's corner is 0.05 units beyond the tip's circle: the motion is free. At a
    # resolution of 50 the whole motion is one step whose end clearances (24.75 each) do not
    # cover the 50 units of tip motion, so certification has to bisect it.
    corner = sliver(0.25, 100.05, 0.2)
    mc = checker(LINK, corner, resolution=50.0)
    a, b = np.array([0.0]), np.array([0.5])
    assert dense_valid(mc, a, b)
    assert mc.motion_valid(a, b)
    # without refinement the same motion cannot be certified, and is rejected (conservative)
    assert not checker(LINK, corner, resolution=50.0, max_subdivisions=0).motion_valid(a, b)


def test_zero_length_motions() -> None:
    mc = checker(LINK, sliver(0.0, 90.0, 0.2))
    free, blocked = np.array([1.0]), np.array([0.0])
    out = mc.motions_valid(np.stack([free, blocked, free]), np.stack([free, blocked, free + 2 * math.pi]))
    assert out.tolist() == [True, False, True]
    assert mc.displacement_bound(free, free + 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


def test_empty_batch() -> None:
    assert checker(LINK).motions_valid(np.zeros((0, 1)), np.zeros((0, 1))).shape == (0,)


def test_adjacent_links_passing_through_a_fold_are_rejected() -> None:
    arm = Arm(links=(50.0, 50.0), base=(150.0, 150.0))
    mc = checker(arm)
    # joint 1 from 3.0 to -3.0 takes the short arc through pi: the links fold onto each other
    assert not mc.motion_valid(np.array([0.0, 3.0]), np.array([0.0, -3.0]))
    assert mc.motion_valid(np.array([0.0, 3.0]), np.array([0.0, 2.0]))
    assert not mc.motion_valid(np.array([0.0, math.pi]), np.array([0.0, 2.0]))  # starts folded
    assert not mc.motion_valid(np.array([0.0, 2.0]), np.array([0.0, math.pi]))  # ends folded
    # joint 0 crossing pi is no fold
    assert mc.motion_valid(np.array([3.0, 0.5]), np.array([-3.0, 0.5]))


def test_motions_follow_the_shortest_arc() -> None:
    # from 3.0 to -3.0 the link turns through pi (pointing left), not through 0 (pointing right)
    a, b = np.array([3.0]), np.array([-3.0])
    right = np.array([[230.0, 140.0], [260.0, 140.0], [260.0, 160.0], [230.0, 160.0]])
    left = right - [160.0, 0.0]
    assert checker(LINK, right).motion_valid(a, b)
    assert not checker(LINK, left).motion_valid(a, b)
    assert checker(LINK).displacement_bound(a, b) == pytest.approx((2 * math.pi - 6.0) * 100.0)


def test_displacement_bound() -> None:
    arm = Arm()
    mc = checker(arm)
    rng = np.random.default_rng(0)
    a, b = rng.uniform(-math.pi, math.pi, size=(2, 50, 4))
    bound = mc.displacement_bound(a, b)
    np.testing.assert_allclose(bound, np.abs(joint_delta(arm, a, b)) @ arm.lever_arms)
    for k in range(50):
        pts = arm.joint_positions(interpolate(arm, a[k], b[k], np.linspace(0, 1, 201)))
        travelled = np.linalg.norm(np.diff(pts, axis=0), axis=-1).sum(axis=0)
        assert (travelled <= bound[k] + 1e-6).all()


def test_batch_agrees_with_one_at_a_time(cluttered_motion) -> None:
    mc = cluttered_motion.motion
    rng = np.random.default_rng(1)
    a = rng.uniform(-math.pi, math.pi, size=(200, 4))
    b = a + rng.uniform(-0.5, 0.5, size=a.shape)
    batch = mc.motions_valid(a, b)
    assert batch.any() and not batch.all()
    assert batch.tolist() == [mc.motion_valid(x, y) for x, y in zip(a, b)]


def test_accepted_motions_are_free_and_free_motions_are_mostly_accepted(cluttered_motion) -> None:
    """Soundness on a bundled problem, and the certificate's price (fixed seed, stated bound)."""
    mc = cluttered_motion.motion
    rng = np.random.default_rng(2)
    # the base is in a corner: aim joint 0 into the world and keep the arm fairly open
    q = rng.uniform(-0.6 * math.pi, 0.6 * math.pi, size=(8000, 4))
    q[:, 0] = rng.uniform(0.0, 0.5 * math.pi, size=len(q))
    q = q[cluttered_motion.validity.is_valid(q)][:400]
    assert len(q) == 400
    b = q + rng.uniform(-0.25, 0.25, size=q.shape)
    b_ok = cluttered_motion.validity.is_valid(b)
    a, b = q[b_ok], b[b_ok]
    accepted = mc.motions_valid(a, b)
    free = np.array([dense_valid(mc, x, y) for x, y in zip(a, b)])
    assert not (accepted & ~free).any()  # never accepts a motion that collides
    assert (~free).sum() >= 3  # some motions do collide, so the check has teeth
    # and it rarely rejects a free one (it may: a motion grazing an obstacle within the
    # refined step cannot be certified)
    assert free.sum() >= 100 and accepted[free].mean() >= 0.9


def certified_by_definition(mc: MotionChecker, a: np.ndarray, b: np.ndarray) -> bool:
    """The guarantee for ONE motion that cannot fold, in plain recursion: every state at the
    resolution is valid, and every step is certified by the clearances of its ends within
    ``max_subdivisions`` bisections."""
    bound = float(mc.displacement_bound(a, b))
    steps = max(1, math.ceil(bound / mc.options.resolution))

    def states(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return mc.validity.check(interpolate(mc.arm, np.repeat(a[None], len(t), 0), np.repeat(b[None], len(t), 0), t))

    def step_free(t0: float, t1: float, c0: float, c1: float, d: float, depth: int) -> bool:
        if c0 + c1 > d or d <= 0.0:
            return True
        if depth == mc.options.max_subdivisions:
            return False
        tm = 0.5 * (t0 + t1)
        valid, clear = states(np.array([tm]))
        return bool(valid[0]) and step_free(t0, tm, c0, clear[0], 0.5 * d, depth + 1) and step_free(
            tm, t1, clear[0], c1, 0.5 * d, depth + 1)

    t = np.arange(steps + 1) / steps
    valid, clear = states(t)
    return bool(valid.all()) and all(step_free(t[k], t[k + 1], clear[k], clear[k + 1], bound / steps, 0)
                                     for k in range(steps))


@pytest.mark.parametrize(("max_subdivisions", "least_accepted"), [(8, 40), (0, 12)])
def test_batch_decisions_are_the_definitions(cluttered_motion, max_subdivisions: int, least_accepted: int) -> None:
    """Checking the coarse states first (and skipping the rest of a rejected motion) decides every
    motion as the definition does, on a mix of free, blocked and refined motions, short and long;
    without bisection every step rests on the clearances of both passes' states."""
    mc = MotionChecker(cluttered_motion.validity, MotionOptions(cluttered_motion.motion.options.resolution,
                                                                max_subdivisions))
    rng = np.random.default_rng(3)
    q = np.column_stack((rng.uniform(0.0, 0.5 * math.pi, 8000), rng.uniform(-1.8, 1.8, (8000, 3))))
    a = q[cluttered_motion.validity.is_valid(q)][:300]
    assert len(a) == 300
    # relative joints stay inside (-2.1, 2.1): no fold; a third of the motions are 3x longer
    b = a + rng.uniform(-0.3, 0.3, size=a.shape) * np.where(np.arange(300) % 3 == 0, 3.0, 1.0)[:, None]
    batch = mc.motions_valid(a, b)
    # both kinds, so the comparison has teeth (45 / 17 of 300 accepted with / without bisection)
    assert least_accepted <= batch.sum() <= 250
    assert batch.tolist() == [certified_by_definition(mc, x, y) for x, y in zip(a, b)]
    # folding motions in the same batch are rejected and change no other decision
    fold_a, fold_b = a[:5].copy(), a[:5].copy()
    fold_a[:, 1], fold_b[:, 1] = 3.0, -3.0
    mixed = mc.motions_valid(np.vstack((fold_a, a)), np.vstack((fold_b, b)))
    assert not mixed[:5].any() and mixed[5:].tolist() == batch.tolist()


def test_a_motion_rejected_by_a_coarse_state_is_not_checked_further() -> None:
    # the link sweeps 3 rad (300 units of tip motion: 31 states at resolution 10) and meets a
    # sliver at 0.8 rad, state 8, one of the coarse states
    mc = checker(LINK, sliver(0.8, 50.0, 20.0))
    assert not mc.motion_valid(np.array([0.0]), np.array([3.0]))
    coarse = len(set(range(0, 31, COARSE_STRIDE)) | {30})
    assert COARSE_STRIDE > 1 and mc.states_checked == coarse < 31
    # a motion that folds is rejected without checking a state
    folding = checker(Arm(links=(50.0, 50.0), base=(150.0, 150.0)))
    assert not folding.motion_valid(np.array([0.0, 3.0]), np.array([0.0, -3.0]))
    assert folding.states_checked == 0
    # an accepted motion has every state checked: the second pass runs
    free = checker(LINK)
    assert free.motion_valid(np.array([0.0]), np.array([3.0])) and free.states_checked == 31


def test_path_valid(room_motion) -> None:
    mc = room_motion.motion
    start = room_motion.start
    assert mc.path_valid(start[None])
    assert mc.path_valid(np.stack([start, [0.6, -0.6, 0, 0], [0.2, 0.0, 0.0, -0.2]]))
    assert not mc.path_valid(np.stack([start, room_motion.goal.config]))
    assert not mc.path_valid(np.array([[-0.5, 0.0, 0.0, 0.0]]))  # out of bounds


def test_states_checked_counts_the_work() -> None:
    mc = checker(LINK)
    mc.motions_valid(np.zeros((3, 1)), np.full((3, 1), 0.5))
    # 50 units of tip motion at resolution 10: 6 states per motion, no refinement needed
    assert mc.states_checked == 18


@pytest.mark.parametrize("kwargs", [{"resolution": 0.0}, {"resolution": -1.0},
                                    {"resolution": math.nan}, {"resolution": math.inf},
                                    {"max_subdivisions": -1}])
def test_motion_options_are_checked(kwargs) -> None:
    with pytest.raises(ValueError):
        MotionOptions(**kwargs)


@given(data=st.data())
def test_accepted_motions_are_free_in_random_worlds(data: st.DataObject) -> None:
    world = data.draw(worlds())
    arm = data.draw(arms(world, max_links=4))
    mc = MotionChecker(ArmValidity(arm, world), MotionOptions(resolution=data.draw(
        st.floats(0.5, 50.0, allow_nan=False))))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    a = rng.uniform(-math.pi, math.pi, size=(8, arm.n_joints))
    b = a + rng.uniform(-0.3, 0.3, size=a.shape)
    if arm.joint_limits is not None:
        lo, hi = np.maximum(arm.lower, -10), np.minimum(arm.upper, 10)
        a, b = np.clip(a, lo, hi), np.clip(b, lo, hi)
    for x, y, ok in zip(a, b, mc.motions_valid(a, b)):
        if ok:
            assert dense_valid(mc, x, y), (x.tolist(), y.tolist())
