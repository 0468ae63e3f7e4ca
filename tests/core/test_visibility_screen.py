"""The screened occlusion test of ``Visibility`` gives exactly the answers of the plain test.

The plain test checks every candidate sight segment against every obstacle edge (and link)
with ``segments_intersect``; the screen may only skip pairs that cannot touch. Exact-arithmetic
scenes (integer coordinates, q = 0) put sight segments through obstacle corners, along edges
and along the arm's own links, where a careless screen would drop touching pairs.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from random_worlds import arms, configs, worlds

import planner.core.visibility as visibility
from planner.core.arm import Arm, wrap_angle
from planner.core.geometry import segments_intersect
from planner.core.visibility import Visibility
from planner.core.world import World
from planner.motion.space import JointSpace


def plain_seen(vis: Visibility, q: np.ndarray) -> np.ndarray:
    """Visibility without any screen: every candidate segment against every occluder."""
    arm, world, pts = vis.arm, vis.world, vis.points
    joints, heading = arm.joint_positions(q), arm.heading(q)
    ee = joints[:, -1, :]
    d = pts[None, :, :] - ee[:, None, :]
    dist2 = (d * d).sum(axis=-1)
    off = np.abs(wrap_angle(np.arctan2(d[..., 1], d[..., 0]) - heading[:, None]))
    cand = (dist2 <= arm.sensor_range ** 2) & ((off <= 0.5 * arm.fov) | (dist2 == 0.0))
    cand &= ~world.in_obstacle(pts)[None, :]
    bi, pi = np.nonzero(cand)
    blocked = world.segments_blocked(ee[bi], pts[pi])
    if vis.self_occlusion and arm.n_joints > 1:
        links = segments_intersect(ee[bi, None], pts[pi, None], joints[bi, :-2], joints[bi, 1:-1])
        blocked |= links.any(axis=1)
    cand[bi[blocked], pi[blocked]] = False
    return cand


@contextmanager
def screen_forced(on: bool) -> Iterator[None]:
    """Every call screened (``on``) or none (whatever the size of the job)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(visibility, "SCREEN_MIN_TESTS", 0 if on else 10**12)
        mp.setattr(visibility, "SCREEN_CELLS_PER_TEST", 10**12)
        yield


@pytest.fixture(params=["screened", "direct"])
def mode(request) -> Iterator[str]:
    """Run a test with the screen forced on for every call, and with it off."""
    with screen_forced(request.param == "screened"):
        yield request.param


def square(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)


#: Integer scene: two boxes, a triangle with a vertex on a grid line, all corners on the grid.
GRID_WORLD = World((0.0, 0.0, 20.0, 20.0), (square(4, 4, 8, 8), square(12, 10, 16, 12),
                                            np.array([[10.0, 14.0], [14.0, 18.0], [6.0, 18.0]])))
GRID_POINTS = np.array([[x, y] for x in range(0, 21, 2) for y in range(0, 21, 2)], dtype=float)


def test_grid_scene_exact_touching_cases(mode: str) -> None:
    """Cameras on grid nodes (one link along +x, q = 0, so every coordinate is exact) looking
    in every direction at grid points: sight lines through corners and along edges abound."""
    checked = 0
    for bx in range(0, 20, 2):
        for by in range(0, 21, 2):
            arm = Arm(links=(1.0,), base=(bx - 1.0, float(by)), fov=2 * math.pi, range=None)
            vis = Visibility(arm, GRID_WORLD, GRID_POINTS)
            q = np.zeros((1, 1))
            np.testing.assert_array_equal(vis.seen(q), plain_seen(vis, q))
            checked += 1
    assert checked == 110
    # the scene does exercise grazing: from (2, 6), (8, 10) is behind the corner (4, 8)
    arm = Arm(links=(1.0,), base=(1.0, 6.0), fov=2 * math.pi, range=None)
    assert Visibility(arm, GRID_WORLD, np.array([[8.0, 12.0], [8.0, 9.0]])).seen(np.zeros(1)).tolist() == [
        False, False]


def test_camera_on_an_obstacle_edge_and_corner(mode: str) -> None:
    """A camera exactly on an edge or a corner: every sight segment touches the obstacle."""
    for ee in ([6.0, 4.0], [4.0, 4.0], [8.0, 6.0]):
        arm = Arm(links=(1.0,), base=(ee[0] - 1.0, ee[1]), fov=2 * math.pi, range=None)
        vis = Visibility(arm, GRID_WORLD, GRID_POINTS)
        seen = vis.seen(np.zeros(1))
        np.testing.assert_array_equal(seen, plain_seen(vis, np.zeros((1, 1)))[0])
        assert not seen.any()


def test_sight_along_the_arms_own_links(mode: str) -> None:
    """A straight arm (q = 0) seeing back along itself: collinear overlap with its links blocks."""
    empty = World((0.0, 0.0, 20.0, 20.0))
    arm = Arm(links=(2.0, 2.0, 2.0), base=(4.0, 10.0), fov=2 * math.pi, range=None, self_occlusion=True)
    pts = np.array([[3.0, 10.0], [5.0, 10.0], [8.0, 10.0], [9.0, 10.0], [14.0, 10.0], [2.0, 11.0]])
    q = np.zeros((1, 3))
    seen = Visibility(arm, empty, pts).seen(q)
    np.testing.assert_array_equal(seen, plain_seen(Visibility(arm, empty, pts), q))
    # behind the camera (10, 10) along the arm: blocked from 8 down; ahead and off the line: seen
    assert seen[0].tolist() == [False, False, False, True, True, True]


@pytest.mark.slow
def test_iris_like_many_configurations(problems_dir, mode: str) -> None:
    """Valid and invalid configurations of the 400-point, self-occluding scene."""
    from planner.files.problem_file import load_problem

    problem = load_problem(problems_dir / "iris_like.json")
    vis = problem.visibility
    rng = np.random.default_rng(7)
    q = JointSpace(problem.arm).sampler(rng).uniform(300)
    seen = vis.seen(q)
    np.testing.assert_array_equal(seen, plain_seen(vis, q))
    assert 0.0 < seen.mean() < 0.5


@given(data=st.data())
def test_random_worlds_agree_with_the_plain_test(data: st.DataObject) -> None:
    world = data.draw(worlds())
    arm = data.draw(arms(world))
    q = np.array(data.draw(configs(arm.n_joints, count=6)))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    xmin, ymin, xmax, ymax = world.bounds
    pts = np.column_stack((rng.uniform(xmin, xmax, 40), rng.uniform(ymin, ymax, 40)))
    pts = np.vstack((pts, world.edge_a[:10]))  # obstacle corners: touching sight segments
    for on in (True, False):
        with screen_forced(on):
            for occl in (False, True):
                vis = Visibility(arm, world, pts, self_occlusion=occl)
                np.testing.assert_array_equal(vis.seen(q), plain_seen(vis, q))
