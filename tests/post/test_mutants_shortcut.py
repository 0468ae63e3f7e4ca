"""Shortcutting never loses a seen point when a round applies several edits at once.

Each candidate edit is checked alone for coverage, but a round applies every non-overlapping
candidate it picks: two edits that each drop one of the only two waypoints seeing a point would
lose it together. ``_select`` must keep a joint count of the points still seen. These tests call
:func:`shortcut_path` directly and judge the output with the independent :func:`check_path`.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.core.arm import Arm
from planner.core.pathcheck import check_path
from planner.core.problem import Inspection, Problem
from planner.core.world import World
from planner.post.shortcut import ShortcutOptions, shortcut_path

#: The point only the two detours see.
HIDDEN = np.array([0.0, -140.0])
#: Indices (on the main sweep) after which the arm detours to look at :data:`HIDDEN`.
DETOURS = (3, 9)
#: Camera field of view (radians): narrow, so the main sweep never sees :data:`HIDDEN`.
FOV = 0.3


def _look_at(arm: Arm, q0: float, target: np.ndarray) -> float:
    """Joint 1 angle (radians) that points the camera of the two-link ``arm`` at ``target``."""
    q1 = np.linspace(-3.0, 3.0, 60_001)
    pos = arm.joint_positions(np.stack([np.full_like(q1, q0), q1], axis=1))[:, -1]
    bearing = np.arctan2(target[1] - pos[:, 1], target[0] - pos[:, 0])
    off = np.abs(np.remainder(bearing - (q0 + q1) + math.pi, 2 * math.pi) - math.pi)
    return float(q1[np.argmin(off)])


def _two_detours() -> tuple[Problem, np.ndarray]:
    """A two-link arm sweeping joint 0 in an empty world, with two detours that alone see
    :data:`HIDDEN` (a second point is seen from the sweep itself)."""
    arm = Arm(links=(50.0, 50.0), base=(0.0, 0.0), fov=FOV, range=None)
    path = []
    for k, q0 in enumerate(np.linspace(-0.6, 0.6, 13)):
        path.append([q0, 0.0])
        if k in DETOURS:
            path.append([q0 + 0.05, _look_at(arm, q0 + 0.05, HIDDEN)])
    path = np.array(path)
    problem = Problem(name="two detours", arm=arm, world=World(bounds=(-150.0, -150.0, 150.0, 150.0)),
                      start=path[0], inspection=Inspection(points=np.array([HIDDEN, [140.0, 0.0]])))
    return problem, path


def test_the_hidden_point_is_seen_only_from_the_two_detours() -> None:
    problem, path = _two_detours()
    report = check_path(problem, path)
    assert report.valid and report.seen == [0, 1]
    only = [i for i in range(len(path)) if 0 in check_path(problem, path[i:i + 1]).seen]
    assert only == [DETOURS[0] + 1, DETOURS[1] + 2]


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("greedy", [False, True])
def test_rounds_keep_a_point_two_edits_would_drop_together(seed: int, greedy: bool) -> None:
    problem, path = _two_detours()
    before = check_path(problem, path)
    out, stats = shortcut_path(problem, path, ShortcutOptions(greedy=greedy), rng=np.random.default_rng(seed))
    after = check_path(problem, out)
    assert after.valid, after.problems
    assert set(before.seen) <= set(after.seen)
    assert stats.accepted > 0 and after.cost < before.cost  # it did shorten the path
    np.testing.assert_array_equal(out[0], path[0])
    np.testing.assert_array_equal(out[-1], path[-1])


def _random_walk(problem: Problem, rng: np.random.Generator, n: int, sigma: float) -> np.ndarray:
    """A valid path of ``n`` waypoints from the start: Gaussian steps (``sigma`` radians)."""
    path = [problem.start.copy()]
    while len(path) < n:
        q = path[-1] + rng.normal(0.0, sigma, problem.arm.n_joints)
        if problem.validity.is_valid(q) and problem.motion.motion_valid(path[-1], q):
            path.append(q)
    return np.array(path)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["room_inspection", "snake_inspection"])
def test_random_walks_keep_every_seen_point(name: str, request: pytest.FixtureRequest) -> None:
    """40 seeds of random-walk paths, random rounds only: without the joint count in ``_select``,
    2 of the 40 lose a point on each problem."""
    problem: Problem = request.getfixturevalue(name)
    for seed in range(40):
        path = _random_walk(problem, np.random.default_rng(seed), 40, 0.3)
        out, _ = shortcut_path(problem, path, ShortcutOptions(greedy=False, max_rounds=30),
                               rng=np.random.default_rng(seed))
        assert set(check_path(problem, path).seen) <= set(check_path(problem, out).seen), seed
