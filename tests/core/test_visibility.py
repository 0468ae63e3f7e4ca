"""Visibility: range, field of view (wrapped at +-pi), occlusion, self-occlusion, coverage."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from random_worlds import arms, configs, finite, sight_ambiguous, worlds

from planner.core import reference
from planner.core.arm import Arm, wrap_angle
from planner.core.visibility import Visibility
from planner.core.world import World

EMPTY = World((0.0, 0.0, 300.0, 300.0))
#: One 10-unit link at (150, 150): at q = 0 the camera sits at (160, 150) looking along +x.
PROBE = Arm(links=(10.0,), base=(150.0, 150.0), fov=math.pi / 3, range=60.0)
EE = np.array([160.0, 150.0])


def at(bearing: float, dist: float, origin: np.ndarray = EE) -> list[float]:
    return [origin[0] + dist * math.cos(bearing), origin[1] + dist * math.sin(bearing)]


def box(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)


def sees(points, q=(0.0,), arm: Arm = PROBE, world: World = EMPTY) -> list[bool]:
    return Visibility(arm, world, np.array(points, dtype=float)).seen(np.array(q)).tolist()


def course_style_in_fov(bearing: float, heading: float, fov: float) -> bool:
    """The course code's test: unwrapped angles in [-pi, pi], compared without wrapping."""
    return abs(bearing - heading) <= fov / 2


def test_range_is_inclusive() -> None:
    assert sees([[220.0, 150.0], [220.001, 150.0], [200.0, 150.0]]) == [True, False, True]
    unlimited = Arm(links=(10.0,), base=(150.0, 150.0), range=None)
    assert sees([[299.0, 150.0]], arm=unlimited) == [True]


def test_field_of_view() -> None:
    half = math.pi / 6
    pts = [at(half - 0.01, 30), at(-half + 0.01, 30), at(half + 0.01, 30), at(-half - 0.01, 30),
           at(math.pi, 5)]
    assert sees(pts) == [True, True, False, False, False]


def test_point_whose_bearing_straddles_pi_is_seen() -> None:
    # pointing along -x: the heading wraps to -pi; points just above and below the -x axis
    q = [math.pi]
    ee = np.array([140.0, 150.0])
    heading = float(PROBE.heading(np.array(q)))
    assert heading == pytest.approx(-math.pi)
    above, below = at(math.pi - 0.2, 30, ee), at(-math.pi + 0.2, 30, ee)
    assert sees([above, below], q=q) == [True, True]
    # the course code compares the unwrapped bearing pi - 0.2 with the heading -pi: it misses it
    bearing = math.atan2(above[1] - ee[1], above[0] - ee[0])
    assert not course_style_in_fov(bearing, heading, PROBE.fov)
    # the same with the heading just below +pi and the point's bearing just above -pi
    q2 = [math.pi - 0.1]
    ee2 = np.array(PROBE.end_effector(np.array(q2)))
    pt = at(-math.pi + 0.2, 30, ee2)  # 0.3 rad from the heading across the cut
    assert sees([pt], q=q2) == [True]
    assert not course_style_in_fov(math.atan2(pt[1] - ee2[1], pt[0] - ee2[0]),
                                   float(PROBE.heading(np.array(q2))), PROBE.fov)


def test_occlusion_by_an_obstacle() -> None:
    target = [[200.0, 150.0]]
    wall = World(EMPTY.bounds, (box(180.0, 140.0, 185.0, 160.0),))
    assert sees(target, world=wall) == [False]
    aside = World(EMPTY.bounds, (box(180.0, 155.0, 185.0, 160.0),))
    assert sees(target, world=aside) == [True]
    # grazing an obstacle corner counts as blocked (obstacles are closed sets)
    corner = World(EMPTY.bounds, (box(180.0, 150.0, 190.0, 160.0),))
    assert sees(target, world=corner) == [False]


def test_points_inside_obstacles_are_never_seen() -> None:
    inside = World(EMPTY.bounds, (box(190.0, 140.0, 210.0, 160.0),))
    assert sees([[200.0, 150.0]], world=inside) == [False]


def test_point_at_the_end_effector_is_seen() -> None:
    assert sees([EE.tolist()]) == [True]


def test_self_occlusion_flag() -> None:
    # link 2 turns back so that the camera looks down across link 0 (y = 150, x 150..200)
    q = [0.0, math.pi / 2, math.pi - 0.5]
    arm = Arm(links=(50.0, 20.0, 20.0), base=(150.0, 150.0), fov=math.pi / 3, range=60.0)
    ee = arm.end_effector(np.array(q))
    target = [at(float(arm.heading(np.array(q))), 20.0, ee)]  # straight ahead, below link 0
    assert target[0][1] < 150.0 < ee[1]
    assert sees(target, q=q, arm=arm) == [True]
    occluding = Arm(links=arm.links, base=arm.base, fov=arm.fov, range=arm.range, self_occlusion=True)
    assert sees(target, q=q, arm=occluding) == [False]
    # the constructor argument overrides the arm's flag
    vis = Visibility(arm, EMPTY, np.array(target), self_occlusion=True)
    assert vis.seen(np.array(q)).tolist() == [False]
    assert reference.sees(arm, EMPTY, q, target[0], self_occlusion=True) is False
    assert reference.sees(arm, EMPTY, q, target[0], self_occlusion=False) is True


def test_shapes_and_seen_from() -> None:
    vis = Visibility(PROBE, EMPTY, np.array([[200.0, 150.0], [100.0, 150.0]]))
    q = np.array([[0.0], [math.pi]])
    both = vis.seen(q)
    assert both.shape == (2, 2)
    assert both.tolist() == [[True, False], [False, True]]
    assert vis.seen(q[0]).shape == (2,)
    np.testing.assert_array_equal(vis.seen_from(PROBE.joint_positions(q), PROBE.heading(q)), both)
    assert vis.n_points == 2


def test_coverage_of_a_path() -> None:
    pts = np.array([[200.0, 150.0], [100.0, 150.0], [150.0, 200.0], [10.0, 10.0]])
    vis = Visibility(PROBE, EMPTY, pts)
    frac, idx = vis.coverage(np.array([[0.0], [math.pi]]))
    assert frac == pytest.approx(0.5) and idx.tolist() == [0, 1]
    frac, idx = vis.coverage(np.array([0.0]))  # one waypoint
    assert frac == pytest.approx(0.25) and idx.tolist() == [0]
    nothing = Visibility(PROBE, EMPTY, np.zeros((0, 2)))
    frac, idx = nothing.coverage(np.array([[0.0]]))
    assert math.isnan(frac) and idx.tolist() == []


def test_room_inspection_agrees_with_reference(room_inspection) -> None:
    problem = room_inspection
    q = np.random.default_rng(4).uniform(-math.pi, math.pi, size=(2000, 4))
    seen = problem.visibility.seen(q)
    pts = problem.inspection.points
    ee = problem.arm.end_effector(q)
    far = np.linalg.norm(pts[None] - ee[:, None], axis=-1) > problem.arm.range + 1.0
    assert not seen[far].any()  # out of range by a margin: no need to ask the reference
    compared = 0
    for b, p in zip(*np.nonzero(~far)):
        row = q[b].tolist()
        if sight_ambiguous(problem.arm, problem.world, row, pts[p]):
            continue
        compared += 1
        assert seen[b, p] == reference.sees(problem.arm, problem.world, row, pts[p])
    assert compared > 0.99 * (~far).sum()
    assert 0 < seen.sum() < compared


@given(data=st.data())
def test_fast_visibility_agrees_with_shapely_reference(data: st.DataObject) -> None:
    world = data.draw(worlds())
    arm = data.draw(arms(world))
    xmin, ymin, xmax, ymax = world.bounds
    q = data.draw(configs(arm.n_joints, count=4))
    # points: some anywhere in the world, some near the end effector so that many are in range
    ees = [arm.joint_positions_one(row)[-1] for row in q]
    far = data.draw(st.lists(st.tuples(st.floats(xmin, xmax, **finite),
                                       st.floats(ymin, ymax, **finite)), max_size=6))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    reach = arm.sensor_range if arm.range is not None else 100.0
    near = [np.asarray(e) + rng.uniform(-reach, reach, size=2) for e in ees for _ in range(4)]
    points = np.array(list(far) + [p.tolist() for p in near], dtype=float).reshape(-1, 2)
    seen = Visibility(arm, world, points).seen(np.array(q))
    for b, row in enumerate(q):
        for p, point in enumerate(points):
            if sight_ambiguous(arm, world, row, point):
                continue
            truth = reference.sees(arm, world, row, point, self_occlusion=arm.self_occlusion)
            assert seen[b, p] == truth, (row, point.tolist())


def test_heading_offsets_wrap_symmetrically() -> None:
    """Bearing minus heading is wrapped: points mirrored across the heading agree."""
    rng = np.random.default_rng(5)
    q = rng.uniform(-math.pi, math.pi, size=(200, 1))
    heading = PROBE.heading(q)
    ee = PROBE.end_effector(q)
    off = rng.uniform(0.0, math.pi, size=200)
    left = ee + 30.0 * np.stack([np.cos(heading + off), np.sin(heading + off)], axis=1)
    right = ee + 30.0 * np.stack([np.cos(heading - off), np.sin(heading - off)], axis=1)
    vis_l = [Visibility(PROBE, EMPTY, left[i : i + 1]).seen(q[i])[0] for i in range(200)]
    vis_r = [Visibility(PROBE, EMPTY, right[i : i + 1]).seen(q[i])[0] for i in range(200)]
    margin = np.abs(np.abs(wrap_angle(off)) - PROBE.fov / 2) > 1e-9
    assert np.array_equal(np.array(vis_l)[margin], np.array(vis_r)[margin])
    assert np.array_equal(np.array(vis_l)[margin], (off <= PROBE.fov / 2)[margin])


def test_first_seen_and_new_seen_match_a_plain_scan(problems_dir):
    from planner.files.problem_file import load_problem

    problem = load_problem(problems_dir / "room_inspection.json")
    vis = problem.visibility
    rng = np.random.default_rng(0)
    qs = rng.uniform(-np.pi, np.pi, size=(4000, 4))
    path = qs[vis.seen(qs).any(axis=1)][:12]
    assert len(path) == 12
    rows = vis.seen(path)
    expect = [-1] * vis.n_points
    for k, row in enumerate(rows):
        for i in np.nonzero(row)[0]:
            if expect[i] < 0:
                expect[i] = k
    assert vis.first_seen(path).tolist() == expect
    assert vis.new_seen(path) == [[i for i, k in enumerate(expect) if k == w] for w in range(len(path))]


# --------------------------------------------------------------------------- Visibility.sees
#: Scenes for the pairwise test: self-occlusion with 5 links, a room, and clutter.
SEES_SCENES = ("iris_like", "room_inspection", "cluttered_inspection")


def _valid_configs(problem, count: int, seed: int) -> np.ndarray:
    """``count`` valid uniform samples of ``problem`` (fixed seed)."""
    from planner.motion.space import JointSpace

    sampler = JointSpace(problem.arm).sampler(np.random.default_rng(seed))
    out = np.zeros((0, problem.arm.n_joints))
    while len(out) < count:
        q = sampler.uniform(4000)
        out = np.vstack((out, q[problem.validity.is_valid(q)]))
    return out[:count]


@pytest.fixture(scope="module", params=SEES_SCENES)
def sees_scene(request, problems_dir):
    """A scene, 200 valid configurations of it and ``seen`` on them (the reference for ``sees``)."""
    from planner.files.problem_file import load_problem

    problem = load_problem(problems_dir / f"{request.param}.json")
    q = _valid_configs(problem, 200, seed=11)
    return problem, q, problem.visibility.seen(q)


@pytest.mark.parametrize("k", [0, 1, 5, 60, 20000])
def test_sees_equals_seen_on_random_pairs(sees_scene, k) -> None:
    """Unsorted, repeated rows and random points, few pairs (exact occlusion test) and many (the
    screen): every answer is ``seen(q)[rows, points]``, in the order asked."""
    problem, q, seen = sees_scene
    rng = np.random.default_rng(k)
    rows = rng.integers(0, len(q), k)
    points = rng.integers(0, problem.n_points, k)
    if k > 1:
        assert (np.diff(rows) < 0).any()  # the rows really come unsorted
    if k > len(q):
        assert len(np.unique(rows)) < k  # and repeated
    got = problem.visibility.sees(q, rows, points)
    assert got.shape == (k,) and got.dtype == bool
    np.testing.assert_array_equal(got, seen[rows, points])


def test_sees_where_many_pairs_are_seen(sees_scene) -> None:
    """Every seen pair, every pair in the camera's view cone (so occluded ones too) and as many
    random pairs, shuffled together: ``sees`` agrees with ``seen`` on all of them (seen pairs on
    200 configurations: iris_like 7657, room 25, cluttered 69; occluded in-cone pairs 9941, 50, 58)."""
    problem, q, seen = sees_scene
    arm, pts = problem.arm, problem.inspection.points
    ee, heading = arm.end_effector(q), arm.heading(q)
    diff = pts[None] - ee[:, None]
    off = np.abs(wrap_angle(np.arctan2(diff[..., 1], diff[..., 0]) - heading[:, None]))
    cone = (off <= 0.5 * arm.fov) & (np.hypot(diff[..., 0], diff[..., 1]) <= arm.sensor_range)
    rng = np.random.default_rng(3)
    n_seen = int(seen.sum())
    rows = np.concatenate((np.nonzero(seen)[0], np.nonzero(cone)[0], rng.integers(0, len(q), n_seen)))
    points = np.concatenate((np.nonzero(seen)[1], np.nonzero(cone)[1], rng.integers(0, problem.n_points, n_seen)))
    order = rng.permutation(len(rows))
    rows, points = rows[order], points[order]
    truth = seen[rows, points]
    assert truth.mean() > 0.3  # many True answers
    assert (cone[rows, points] & ~truth).sum() > 20  # in view but occluded: the occlusion test decides
    np.testing.assert_array_equal(problem.visibility.sees(q, rows, points), truth)


def test_sees_applies_self_occlusion(problems_dir) -> None:
    """On iris_like (5 links) some pairs are hidden only by the arm's own links; ``sees`` hides them
    as ``seen`` does, and a Visibility without self-occlusion shows them."""
    from planner.files.problem_file import load_problem

    problem = load_problem(problems_dir / "iris_like.json")
    q = _valid_configs(problem, 200, seed=12)
    own = problem.visibility
    bare = Visibility(problem.arm, problem.world, problem.inspection.points, self_occlusion=False)
    rows, points = np.nonzero(bare.seen(q) & ~own.seen(q))
    assert len(rows) > 20
    assert not own.sees(q, rows, points).any()
    assert bare.sees(q, rows, points).all()


def test_sees_one_configuration_and_a_scene_without_occluders() -> None:
    """A single ``(n,)`` configuration with list indices, and a world without obstacles or links to
    occlude (no screen): the answers of ``seen``."""
    pts = np.array([[200.0, 150.0], [100.0, 150.0], [160.0, 190.0], [221.0, 150.0]])
    vis = Visibility(PROBE, EMPTY, pts)
    q = np.array([0.0])
    assert vis.sees(q, [0, 0, 0, 0, 0], [3, 0, 1, 2, 0]).tolist() == vis.seen(q)[[3, 0, 1, 2, 0]].tolist()
    assert vis.sees(q, [0, 0], [0, 3]).tolist() == [True, False]
    many = np.random.default_rng(0).uniform(-math.pi, math.pi, (50, 1))
    rows, points = np.repeat(np.arange(50), 4)[::-1], np.tile(np.arange(4), 50)
    np.testing.assert_array_equal(vis.sees(many, rows, points), vis.seen(many)[rows, points])
