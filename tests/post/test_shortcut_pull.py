"""Pull edits of the shortcutter: a waypoint moves toward the straight motion between its
neighbours, straight or in the null space of the camera pose, keeping validity and coverage."""

from __future__ import annotations

import math

import numpy as np
import pytest

import planner.post.shortcut as shortcut
from planner.core.arm import Arm
from planner.core.metrics import Metric, distance
from planner.core.pathcheck import check_path
from planner.core.problem import Inspection, Problem
from planner.core.world import World
from planner.post.shortcut import ShortcutOptions, shortcut_path

#: How far (workspace units) in front of the camera the inspection point lies.
POINT_DISTANCE = 15.0
#: Pull edits only: no greedy pass, no full or partial shortcuts.
PULL_ONLY = ShortcutOptions(max_rounds=60, patience=60, pull_share=1.0, greedy=False)


def _arm() -> Arm:
    return Arm(links=(80.0, 70.0, 40.0, 40.0), base=(300.0, 300.0))


def _world() -> World:
    return World(bounds=(0.0, 0.0, 600.0, 600.0))


@pytest.fixture(scope="module")
def zigzag() -> tuple[Problem, np.ndarray]:
    """Joint 0 turns steadily while joints 1-3 zigzag; no obstacles, no inspection points."""
    path = np.zeros((9, 4))
    path[:, 0] = np.linspace(0.0, 1.2, 9)
    path[:, 1:] = 0.2 + 0.4 * (np.arange(9) % 2)[:, None]
    problem = Problem(name="zigzag", arm=_arm(), world=_world(), start=path[0])
    assert check_path(problem, path).valid
    return problem, path


def test_pull_edits_straighten_a_zigzag(zigzag):
    """Pull edits alone take most of the detour out (the path keeps its waypoints: no edit
    removes one), and the ends stay."""
    problem, path = zigzag
    straight = float(distance(problem.arm, path[0], path[-1], problem.cost_metric))
    before = problem.path_cost(path)
    out, stats = shortcut_path(problem, path, PULL_ONLY, np.random.default_rng(0))
    report = check_path(problem, out)
    assert report.valid and stats.accepted > 0
    assert len(out) == len(path)
    np.testing.assert_array_equal(out[[0, -1]], path[[0, -1]])
    assert report.cost - straight < 0.25 * (before - straight)


def test_no_pull_edits_by_default(zigzag, monkeypatch):
    """``pull_share`` defaults to 0: no pull edit is ever proposed (other users keep their results)."""
    problem, path = zigzag

    def refuse(*args, **kwargs):
        raise AssertionError("pull edits proposed")

    monkeypatch.setattr(shortcut, "_pull_candidates", refuse)
    out, stats = shortcut_path(problem, path, ShortcutOptions(max_rounds=5, greedy=False), np.random.default_rng(0))
    assert stats.rounds > 0 and check_path(problem, out).valid
    with pytest.raises(AssertionError, match="pull edits proposed"):
        shortcut_path(problem, path, PULL_ONLY, np.random.default_rng(0))


@pytest.fixture(scope="module")
def bend() -> tuple[Problem, np.ndarray]:
    """Three waypoints (priced in cspace); only the middle one (bent away from the straight motion) sees the one
    inspection point, so a pull edit must keep that view."""
    arm = _arm()
    path = np.array([[0.0, 0.3, 0.3, 0.3], [0.4, 1.0, -0.4, 0.9], [0.8, 0.3, 0.3, 0.3]])
    heading = float(arm.heading(path[1]))
    point = arm.end_effector(path[1]) + POINT_DISTANCE * np.array([math.cos(heading), math.sin(heading)])
    problem = Problem(name="bend", arm=arm, world=_world(), start=path[0], inspection=Inspection(points=point[None]),
                      cost_metric=Metric.CSPACE)
    assert problem.visibility.seen(path)[:, 0].tolist() == [False, True, False]
    return problem, path


def test_pull_edits_keep_the_only_view(bend):
    """The middle waypoint moves (cheaper path) but still sees the point; null-space moves are
    what make that possible with a narrow field of view."""
    problem, path = bend
    out, stats = shortcut_path(problem, path, PULL_ONLY, np.random.default_rng(1))
    report = check_path(problem, out)
    assert report.valid and report.coverage == 1.0
    assert stats.accepted > 0
    assert report.cost < 0.9 * check_path(problem, path).cost


def test_null_space_steps_keep_the_camera_pose():
    """A null-space step does not move the camera to first order; with the Newton correction the
    pose stays within a small fraction of what the plain step moves it."""
    arm, rng = _arm(), np.random.default_rng(2)
    q = rng.uniform(-math.pi, math.pi, size=(50, 4))
    direction = rng.normal(size=(50, 4))
    step = shortcut._null_steps(arm, q, direction)
    jac = arm.pose_jacobian(arm.joint_positions(q))
    assert np.abs(np.einsum("mij,mj->mi", jac, step)).max() < 1e-9
    assert np.linalg.norm(step, axis=1).min() > 0.0
    small = 0.05 * step / np.linalg.norm(step, axis=1, keepdims=True)
    moved = shortcut._pose(arm, q + small)
    drift_null = np.abs(moved - shortcut._pose(arm, q)).max()
    drift_plain = np.abs(shortcut._pose(arm, q + 0.05 * direction / np.linalg.norm(direction, axis=1,
                                                                                    keepdims=True))
                         - shortcut._pose(arm, q)).max()
    assert drift_null < 0.1 * drift_plain


@pytest.mark.parametrize("metric", list(Metric))
def test_pull_edits_never_pick_a_waypoint_without_detour(zigzag, metric):
    """A waypoint's detour (its two motions less the direct one) is priced in the problem's
    metric: a repeated waypoint has none in any metric, so no pull edit picks it; only the bent
    waypoint is drawn."""
    problem, zz = zigzag
    problem = problem.with_cost(metric)
    a, b, c = zz[0], zz[1], zz[4]
    path = np.array([a, b, b, c, a])  # waypoints 1 and 2 (the repeated b) lie on their neighbours' motions
    w = shortcut._WorkPath(problem, path)
    cand = shortcut._pull_candidates(w, np.random.default_rng(0), 200)
    assert cand is not None
    assert set(cand.a.tolist()) == {2}  # interior waypoint 3 (c), between segments 2 and 3
