"""Nearest neighbours of configurations: the exact cspace torus tree and the metric index on it."""

from __future__ import annotations

import numpy as np
import pytest

from planner.core.arm import Arm
from planner.core.metrics import Metric, distance
from planner.motion.neighbours import CspaceIndex, MetricKeys, NeighbourIndex
from planner.motion.space import JointSpace

#: Nearest neighbours compared against brute force.
K = 7


@pytest.mark.parametrize("limits", [None, ((0.0, np.pi), None, None, (-1.0, 2.0))])
def test_cspace_index_matches_brute_force(limits):
    """The KD-tree's k nearest (distances and indices) are the brute-force ones in the cspace
    metric, across the wrap of the free joints and without wrapping the limited ones."""
    arm = Arm(links=(1.0, 1.0, 1.0, 1.0), base=(0.0, 0.0), joint_limits=limits)
    sampler = JointSpace(arm).sampler(np.random.default_rng(0))
    data, queries = sampler.uniform(800), sampler.uniform(60)
    queries[:10, 1] = np.pi - 1e-3  # right at the wrap of a free joint
    d, idx = CspaceIndex(arm, data).query(queries, K)
    full = distance(arm, queries[:, None, :], data[None, :, :], Metric.CSPACE)
    np.testing.assert_allclose(d, np.sort(full, axis=1)[:, :K], atol=1e-12)
    np.testing.assert_allclose(np.take_along_axis(full, idx, axis=1), d, atol=1e-12)


def test_cspace_index_takes_angles_a_rounding_step_outside_the_box():
    """A free joint one float below -pi, or a limited one one float below its lower limit, maps
    into the periodic box (the tree refuses points on its upper edge) at distance ~0 of itself."""
    arm = Arm(links=(1.0, 1.0, 1.0), base=(0.0, 0.0), joint_limits=((0.0, np.pi), None, None))
    edge = np.array([[np.nextafter(0.0, -1.0), np.nextafter(-np.pi, -4.0), 0.5]])
    data = np.vstack((edge, [[1.0, 1.0, 1.0]]))
    d, idx = CspaceIndex(arm, data).query(edge, 1)
    assert idx[0, 0] == 0 and d[0, 0] < 1e-12


@pytest.mark.parametrize("limits", [None, ((0.0, np.pi), None, None, (-1.0, 2.0))])
def test_cspace_neighbour_index_is_exact_and_skips_the_point_itself(limits):
    """In ``cspace`` the metric index answers from the torus tree: the brute-force k nearest
    (distances in the metric), each indexed point's own row left out."""
    arm = Arm(links=(1.0, 1.0, 1.0, 1.0), base=(0.0, 0.0), joint_limits=limits)
    data = JointSpace(arm).sampler(np.random.default_rng(1)).uniform(500)
    rows = np.arange(0, 500, 7)
    idx, d = NeighbourIndex(MetricKeys(arm, Metric.CSPACE), data).nearest(data[rows], K, self_rows=rows)
    full = distance(arm, data[rows][:, None, :], data[None, :, :], Metric.CSPACE)
    full[np.arange(len(rows)), rows] = np.inf
    np.testing.assert_allclose(d, np.sort(full, axis=1)[:, :K], atol=1e-12)
    assert not (idx == rows[:, None]).any()
    np.testing.assert_allclose(np.take_along_axis(full, idx, axis=1), d, atol=1e-12)


@pytest.mark.parametrize("limits", [None, ((0.0, np.pi), None, None, (-1.0, 2.0))])
def test_cspace_index_is_exact_for_queries_far_from_every_point(limits):
    """Data in a small cluster, queries across the torus from it (nearest neighbours reached
    across the wrap of two free joints at once): the brute-force answer still."""
    arm = Arm(links=(1.0, 1.0, 1.0, 1.0), base=(0.0, 0.0), joint_limits=limits)
    rng = np.random.default_rng(3)
    data = np.array([0.5, 0.2, -0.3, 0.1]) + rng.normal(0.0, 0.4, (300, 4))
    data[:, 1:3] = (data[:, 1:3] + np.pi) % (2 * np.pi) - np.pi
    queries = np.array([0.5, 0.2 + np.pi, -0.3 + np.pi, 0.1]) + rng.normal(0.0, 0.3, (40, 4))
    queries[:, 1:3] = (queries[:, 1:3] + np.pi) % (2 * np.pi) - np.pi
    if limits is not None:
        data, queries = (np.clip(x, arm.lower, arm.upper) for x in (data, queries))
    d, idx = CspaceIndex(arm, data).query(queries, K)
    full = distance(arm, queries[:, None, :], data[None, :, :], Metric.CSPACE)
    np.testing.assert_allclose(d, np.sort(full, axis=1)[:, :K], atol=1e-12)
    np.testing.assert_allclose(np.take_along_axis(full, idx, axis=1), d, atol=1e-12)


def test_cspace_index_pads_short_answers():
    """Fewer points than ``k``: every point, then ``inf`` and ``N``."""
    arm = Arm(links=(1.0, 1.0, 1.0, 1.0), base=(0.0, 0.0))
    few = JointSpace(arm).sampler(np.random.default_rng(4)).uniform(3)
    d, idx = CspaceIndex(arm, few).query(few[:1], 5)
    assert idx[0, 0] == 0 and d[0, 0] < 1e-12
    assert set(idx[0, :3]) == {0, 1, 2} and np.all(np.isfinite(d[0, :3]))
    assert np.all(idx[0, 3:] == 3) and np.all(np.isinf(d[0, 3:]))
