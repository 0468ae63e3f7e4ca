"""Roadmap node sampling and the roadmap's cheap helpers (planner/motion/roadmap_sampling.py,
parts of planner/motion/roadmap.py): exact conditioning of joint 0, shared validity calls, and
speed-ups that must give the same numbers as the plain versions."""

from __future__ import annotations

import math

import numpy as np
import pytest

import planner.motion.roadmap_sampling as sampling
from planner.core.arm import Arm
from planner.core.metrics import interpolate, joint_delta
from planner.core.problem import Problem
from planner.motion.lazy_graph import INVALID, UNKNOWN, VALID, VALID_FORWARD
from planner.motion.roadmap import Roadmap, RoadmapOptions, eager_invalid, folds
from planner.motion.roadmap_sampling import NodeSampler, first_joint_arcs, spread
from planner.motion.space import JointSpace

BOX = (0.0, 0.0, 299.0, 299.0)


def _inside(arm: Arm, q0: np.ndarray) -> np.ndarray:
    phi = arm.base_angle + q0
    x, y = arm.base[0] + arm.links[0] * np.cos(phi), arm.base[1] + arm.links[0] * np.sin(phi)
    return (x >= BOX[0]) & (x <= BOX[2]) & (y >= BOX[1]) & (y <= BOX[3])


@pytest.mark.parametrize(("arm", "low", "high"), [
    (Arm(links=(80.0, 70.0), base=(0.0, 0.0)), -math.pi, math.pi),  # corner: a quarter turn
    (Arm(links=(80.0, 70.0), base=(150.0, 20.0), base_angle=0.3), -math.pi, math.pi),  # near a side
    (Arm(links=(80.0, 70.0), base=(150.0, 20.0), base_angle=0.3), 1.0, 7.0),  # limited, beyond pi
    (Arm(links=(80.0, 70.0), base=(5.0, 150.0), base_angle=2.0), -2.0, 2.0),
])
def test_first_joint_arcs_hold_every_angle_keeping_joint_1_inside(arm: Arm, low: float, high: float) -> None:
    arcs = first_joint_arcs(arm, BOX, low, high)
    q0 = np.linspace(low, high, 400_001)
    inside = _inside(arm, q0)
    covered = ((q0[:, None] >= arcs[:, 0]) & (q0[:, None] <= arcs[:, 1])).any(axis=1)
    assert inside.any() and not inside.all()  # the bounds cut the circle
    assert not (inside & ~covered).any()  # no feasible angle is ever left out
    assert (covered & ~inside).mean() < 1e-4  # and hardly any infeasible one is drawn
    assert (arcs[:, 0] >= low).all() and (arcs[:, 1] <= high).all()


def test_first_joint_arcs_of_a_base_in_the_middle_are_the_whole_turn() -> None:
    arcs = first_joint_arcs(Arm(links=(80.0, 70.0), base=(150.0, 150.0)), BOX, -math.pi, math.pi)
    assert arcs.tolist() == [[-math.pi, math.pi]]


def test_uniform_nodes_keep_the_distribution_of_plain_rejection(cluttered_motion: Problem) -> None:
    """Joint 0 over the arcs only conditions the draws exactly: the valid nodes have the
    distribution of nodes drawn over the whole turn (compared by their joint histograms)."""
    space = JointSpace(cluttered_motion.arm)
    sampler = NodeSampler(space, cluttered_motion.validity, np.random.default_rng(0))
    assert sampler.arcs[:, 1].max() - sampler.arcs[:, 0].min() < 0.51 * math.pi  # a corner base
    mine = sampler.uniform(4000, 400_000)
    q = np.random.default_rng(1).uniform(-math.pi, math.pi, (400_000, 4))
    plain = q[cluttered_motion.validity.is_valid(q)][:4000]
    assert len(mine) == len(plain) == 4000
    assert sampler.draws < 0.4 * 400_000 * len(mine) / len(plain)  # a fraction of the draws
    for j in range(4):
        h_mine, edges = np.histogram(mine[:, j], bins=8, range=(-math.pi, math.pi))
        h_plain, _ = np.histogram(plain[:, j], bins=edges)
        assert np.abs(h_mine - h_plain).max() < 0.2 * h_plain.max() + 60  # same shape, sampling noise


def test_collect_validates_every_request_of_a_round_in_one_call(cluttered_motion: Problem) -> None:
    space = JointSpace(cluttered_motion.arm)
    calls: list[int] = []

    class Counting:
        world = cluttered_motion.validity.world

        def is_valid(self, q: np.ndarray) -> np.ndarray:
            calls.append(len(q))
            return cluttered_motion.validity.is_valid(q)

    sampler = NodeSampler(space, Counting(), np.random.default_rng(2))
    centres = np.array([cluttered_motion.start])
    uniform, around, gauss = sampler.collect(sampler.uniform_wanted(200, 40_000),
                                             sampler.around_wanted(centres, 30, 0.3, 6_000),
                                             sampler.gaussian_wanted(20, 0.15, 4_000))
    assert (len(uniform), len(around), len(gauss)) == (200, 30, 20)
    assert cluttered_motion.validity.is_valid(np.vstack((uniform, around, gauss))).all()
    rounds = len(calls)
    alone = NodeSampler(space, Counting(), np.random.default_rng(2))
    calls.clear()
    alone.uniform(200, 40_000), alone.around(centres, 30, 0.3, 6_000), alone.gaussian(20, 0.15, 4_000)
    assert rounds < len(calls)  # one call per round for all three, not one per sampler and round


def test_spread_over_a_pair_matrix_keeps_the_same_rows(monkeypatch: pytest.MonkeyPatch) -> None:
    arm = Arm()
    q = np.random.default_rng(3).normal(0.0, 0.3, (200, 4))
    fast = spread(q, 12, 0.25, arm)
    monkeypatch.setattr(sampling, "SPREAD_MATRIX_ROWS", 0)
    slow = spread(q, 12, 0.25, arm)
    assert len(fast) == 12 and np.array_equal(fast, slow)
    d = joint_delta(arm, fast[:, None, :], fast[None, :, :])
    far = np.sqrt((d * d).sum(axis=2)) + np.eye(12)
    assert (far >= 0.25).all()


def test_eager_checks_and_screen_states_are_the_plain_interpolation(cluttered_motion: Problem) -> None:
    """The screen and the eager checks compute each motion's joint steps once; their verdicts are
    those of the states :func:`~planner.core.metrics.interpolate` gives."""
    rm = Roadmap(cluttered_motion, RoadmapOptions(), np.random.default_rng(0))
    rng = np.random.default_rng(5)
    arm, validity = cluttered_motion.arm, cluttered_motion.validity
    q = rng.uniform(-math.pi, math.pi, (60_000, 4))
    a = q[validity.is_valid(q)][:400]
    b = a + rng.normal(0.0, 0.6, a.shape)
    mid_ok = validity.is_valid(interpolate(arm, a, b, 0.5))
    assert np.array_equal(eager_invalid(cluttered_motion, rm.space, a, b, 1), folds(arm, a, b) | ~mid_ok)
    limit = np.full(len(a), 3)
    t = np.array([0.25, 0.5, 0.75])
    states = interpolate(arm, np.repeat(a, 3, axis=0), np.repeat(b, 3, axis=0), np.tile(t, len(a)))
    steps = np.ceil(cluttered_motion.motion.displacement_bound(a, b) / cluttered_motion.motion_options.resolution)
    long = steps - 1 >= 3  # at least three interior states at the resolution: all three are screened
    plain = ~folds(arm, a, b) & validity.is_valid(states).reshape(-1, 3).all(axis=1)
    mine = rm._screen_limited(a, b, limit)
    assert long.sum() > 200 and np.array_equal(mine[long], plain[long])
    assert 0 < mine.sum() < len(mine)


def test_certified_tree_of_few_edges_is_the_csgraph_tree(cluttered_motion: Problem) -> None:
    rm = Roadmap.build(cluttered_motion, RoadmapOptions(samples=150, gaussian=0, bridge=0), np.random.default_rng(4))
    live = np.flatnonzero(rm.status == UNKNOWN)[:40]
    rm.status[live[::2]] = VALID
    rm.status[live[1::2]] = VALID_FORWARD
    rm.status[live[:3]] = INVALID  # not part of the tree
    root = int(rm.pairs[live[5], 0])
    order, parents = rm.certified_tree(root)
    keep = np.flatnonzero(np.isin(rm.status, (VALID, VALID_FORWARD, 3)))
    ref_order, ref_parents = rm._certified_tree_scipy(root, keep)
    assert len(order) >= 2 and order[0] == root and parents[0] == -1
    assert np.array_equal(order, ref_order) and np.array_equal(parents, ref_parents)
