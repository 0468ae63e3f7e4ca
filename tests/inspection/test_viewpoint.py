"""Viewpoint IK: answers are re-checked with the exact checker and the shapely reference."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from planner.app.cli import main
from planner.core import reference
from planner.core.arm import Arm
from planner.core.budget import Deadline
from planner.core.metrics import Metric, distance
from planner.core.problem import Problem
from planner.core.visibility import Visibility
from planner.core.world import World
from planner.files.problem_file import load_problem
from planner.inspection.viewpoint import (
    TIME_REASON,
    NlpMethod,
    Symbolics,
    ViewpointMode,
    ViewpointOptions,
    ViewpointSolver,
    get_solver,
    solve_viewpoint,
    viewing_cost,
)

#: Room points: both bottom corners, the two top corners, the middle of each wall.
ROOM_POINTS = (0, 5, 9, 13, 18, 23, 27)
#: iris_like points no solve of ``scripts/bench_viewpoint.py`` (any solver, 20 starts) saw: the
#: base itself and the wall behind the thin obstacle at x = 0.01..0.04, y = 0.85..1.02.
IRIS_UNSEEN = frozenset({50, *range(349, 358)})


def assert_verified(problem: Problem, q: np.ndarray, point: int) -> None:
    """The problem's own exact checkers say ``q`` is valid and sees inspection point ``point``."""
    assert problem.validity.is_valid(q)
    assert problem.visibility.seen(q)[point]


def assert_sees(problem: Problem, q: np.ndarray, target: np.ndarray) -> None:
    """The fast checker and the independent shapely reference agree that ``q`` works."""
    arm, world = problem.arm, problem.world
    assert problem.validity.is_valid(q)
    assert Visibility(arm, world, target[None]).seen(q)[0]
    assert reference.is_valid(arm, world, q.tolist())
    assert reference.sees(arm, world, q.tolist(), target.tolist(), self_occlusion=arm.self_occlusion)


def start_configs(problem: Problem, count: int, seed: int) -> np.ndarray:
    """``count`` random valid configurations (the benchmark's kind of start)."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        q = rng.uniform(-math.pi, math.pi, size=(256, problem.arm.n_joints))
        out += list(q[problem.validity.is_valid(q)])
    return np.array(out[:count])


def test_room_points_are_seen_from_random_starts(room_inspection: Problem) -> None:
    solver = get_solver(room_inspection.arm, room_inspection.world)
    rng = np.random.default_rng(0)
    results = []
    for i in ROOM_POINTS:
        target = room_inspection.inspection.points[i]
        for q_ref in start_configs(room_inspection, 3, seed=i):
            r = solver.solve(target, q_ref=q_ref, rng=rng)
            results.append(r)
            if r.success:
                assert_sees(room_inspection, r.config, target)
                cost = r.J
                assert cost == pytest.approx(float(viewing_cost(room_inspection.arm, r.config, target)))
                assert cost <= 1.0 and r.starts_used >= 1 and r.iterations >= 1
    # the benchmark measures 100 % over 560 cases; allow one miss in 21 here
    assert sum(r.success for r in results) >= len(results) - 1
    assert np.median([r.starts_used for r in results]) == 1


def test_course_map_points_are_seen(course_maps) -> None:
    problem = load_problem(course_maps / "map_ip.json")
    rng = np.random.default_rng(1)
    points = problem.inspection.points[[2, 11, 20]]
    starts = start_configs(problem, 2, seed=5)
    for target in points:
        for q_ref in starts:
            r = solve_viewpoint(problem, target, q_ref=q_ref, rng=rng)
            assert r.success, r.reason
            assert_sees(problem, r.config, target)


def test_answer_stays_at_a_reference_that_already_sees_the_target(room_inspection: Problem) -> None:
    target = room_inspection.inspection.points[13]
    solver = get_solver(room_inspection.arm, room_inspection.world)
    first = solver.solve(target, q_ref=start_configs(room_inspection, 1, seed=3)[0])
    assert first.success
    # with a looser margin the reference itself is feasible, so it is the optimum (up to
    # IPOPT's tolerances: the benchmark of this case measures 0.004 rad median, 0.015 max)
    again = solver.solve(target, q_ref=first.config, margin=0.05)
    assert again.success
    assert distance(room_inspection.arm, first.config, again.config, Metric.CSPACE) < 0.05


def test_the_answer_is_near_the_reference(room_inspection: Problem) -> None:
    """Constraint mode minimises the distance to q_ref: it beats the best pool start."""
    solver = get_solver(room_inspection.arm, room_inspection.world)
    target = room_inspection.inspection.points[5]
    gaps = []
    for q_ref in start_configs(room_inspection, 4, seed=11):
        r = solver.solve(target, q_ref=q_ref)
        assert r.success
        pool_best = solver.ranked_starts(target, 1, q_ref)[0]
        gaps.append(distance(room_inspection.arm, q_ref, pool_best, Metric.CSPACE)
                    - distance(room_inspection.arm, q_ref, r.config, Metric.CSPACE))
    assert sum(g > -1e-6 for g in gaps) >= 3 and max(gaps) > 0.1


def test_unseeable_points_fail_quickly_and_clearly(room_inspection: Problem) -> None:
    solver = get_solver(room_inspection.arm, room_inspection.world)
    inside = solver.solve(np.array([90.0, 150.0]))  # in the left wall
    assert not inside.success and inside.config is None and math.isinf(inside.J)
    assert inside.starts_used == 0 and inside.iterations == 0
    assert "inside an obstacle" in inside.reason
    far = solver.solve(np.array([299.0, 299.0]))  # 423 from the base > 230 + 60
    assert not far.success and far.starts_used == 0 and "beyond reach + range" in far.reason


def test_a_walled_in_point_uses_its_budget_and_fails_without_exception() -> None:
    walls = tuple(np.array(w, dtype=float) for w in (
        [[100, 100], [140, 100], [140, 105], [100, 105]], [[100, 135], [140, 135], [140, 140], [100, 140]],
        [[100, 105], [105, 105], [105, 135], [100, 135]], [[135, 105], [140, 105], [140, 135], [135, 135]]))
    world = World((0.0, 0.0, 299.0, 299.0), walls)
    options = ViewpointOptions(max_starts=3, pool_size=256)
    r = solve_viewpoint(world, np.array([120.0, 120.0]), options=options, rng=np.random.default_rng(0))
    assert not r.success and r.config is None
    assert r.starts_used == 3 and "3 start(s)" in r.reason


def test_every_room_point_is_seen_within_a_fixed_budget(room_inspection: Problem) -> None:
    """All 28 points from 2 random starts each, default budget: the benchmark's >= 99 %, here
    all 56 (one miss would be 98.2 %); every answer passes the problem's exact checkers."""
    solver = ViewpointSolver(room_inspection.arm, room_inspection.world)
    starts = start_configs(room_inspection, 2, seed=7)
    rng = np.random.default_rng(7)
    for i, target in enumerate(room_inspection.inspection.points):
        for q_ref in starts:
            r = solver.solve(target, q_ref=q_ref, rng=rng)
            assert r.success, (i, r.reason)
            assert_verified(room_inspection, r.config, i)
            assert r.starts_used <= solver.options.max_starts


def test_iris_like_points_are_seen_within_a_fixed_budget(problems_dir) -> None:
    """Every 8th iris_like point (5 links, unlimited range, self-occlusion, joint 0 limited):
    every point some solver can see is seen, verified by the problem's exact checkers."""
    problem = load_problem(problems_dir / "iris_like.json")
    solver = ViewpointSolver(problem.arm, problem.world)
    (q_ref,) = start_configs(problem, 1, seed=4)
    rng = np.random.default_rng(4)
    points = range(0, problem.n_points, 8)
    failed = []
    for i in points:
        r = solver.solve(problem.inspection.points[i], q_ref=q_ref, rng=rng)
        if r.success:
            assert_verified(problem, r.config, i)
            assert 0.0 <= r.config[0] <= math.pi
        else:
            failed.append(i)
    assert set(failed) <= IRIS_UNSEEN
    assert len(failed) < len(points) // 10  # the unseeable points are few (here 352 only)


def test_a_reference_that_already_sees_the_target_is_the_answer(room_inspection: Problem) -> None:
    solver = ViewpointSolver(room_inspection.arm, room_inspection.world)
    target = room_inspection.inspection.points[9]
    first = solver.solve(target, q_ref=start_configs(room_inspection, 1, seed=8)[0])
    assert first.success and first.origin == "nlp" and first.iterations >= 1
    again = solver.solve(target, q_ref=first.config, margin=0.05)
    assert again.success and again.origin == "reference" and again.iterations == 0
    assert np.array_equal(again.config, first.config) and again.starts_used == 1


def test_fallback_answers_a_verified_start_when_every_solve_fails(room_inspection: Problem) -> None:
    """One SQP iteration, no rescue, one start: most solves fail the check, and the best
    verified constructive candidate is the answer instead; without the fallback they fail."""
    options = ViewpointOptions(max_iter=1, rescues=0, max_starts=1, pool_size=512)
    solver = ViewpointSolver(room_inspection.arm, room_inspection.world, options)
    strict = ViewpointSolver(room_inspection.arm, room_inspection.world, replace(options, fallback=False))
    (q_ref,) = start_configs(room_inspection, 1, seed=9)
    origins = []
    for i in ROOM_POINTS:
        target = room_inspection.inspection.points[i]
        r = solver.solve(target, q_ref=q_ref)
        origins.append(r.origin if r.success else None)
        if r.success:
            assert_verified(room_inspection, r.config, i)
        if r.origin == "start":
            assert not strict.solve(target, q_ref=q_ref).success
    assert origins.count("start") >= 2


def test_deadline_stops_further_starts() -> None:
    walls = tuple(np.array(w, dtype=float) for w in (
        [[100, 100], [140, 100], [140, 105], [100, 105]], [[100, 135], [140, 135], [140, 140], [100, 140]],
        [[100, 105], [105, 105], [105, 135], [100, 135]], [[135, 105], [140, 105], [140, 135], [135, 135]]))
    world = World((0.0, 0.0, 299.0, 299.0), walls)
    solver = get_solver(Arm(), world, ViewpointOptions(max_starts=3, pool_size=256))
    target = np.array([120.0, 120.0])
    expired = Deadline.after(0.0)
    r = solver.solve(target, rng=np.random.default_rng(0), deadline=expired)
    assert not r.success and r.starts_used == 0 and r.reason.startswith(TIME_REASON)
    cancelled = Deadline.after(math.inf)
    cancelled.cancel()
    assert solver.solve(target, rng=np.random.default_rng(0), deadline=cancelled).starts_used == 0
    assert solver.solve(target, rng=np.random.default_rng(0), deadline=Deadline.after(math.inf)).starts_used == 3
    many = solver.solve_many(np.array([target, [150.0, 150.0]]), deadline=expired)
    assert [m.starts_used for m in many] == [0, 0] and all(TIME_REASON in m.reason for m in many)


def test_same_seed_same_answers_whatever_was_solved_before(room_inspection: Problem) -> None:
    """The per-target cache and the call history change nothing; solve_many equals the loop."""
    arm, world = room_inspection.arm, room_inspection.world
    targets = room_inspection.inspection.points[[3, 12, 21]]
    refs = start_configs(room_inspection, 3, seed=10)
    a = ViewpointSolver(arm, world)
    looped = [a.solve(t, q_ref=q, rng=np.random.default_rng(1)) for t, q in zip(targets, refs)]
    again = a.solve(targets[2], q_ref=refs[2], rng=np.random.default_rng(1))
    fresh = ViewpointSolver(arm, world).solve(targets[2], q_ref=refs[2], rng=np.random.default_rng(1))
    assert np.array_equal(again.config, looped[2].config) and np.array_equal(fresh.config, looped[2].config)
    batch = ViewpointSolver(arm, world).solve_many(targets, refs, rng=np.random.default_rng(1))
    rng = np.random.default_rng(1)
    loop = [a.solve(t, q_ref=q, rng=rng) for t, q in zip(targets, refs)]
    assert all(np.array_equal(b.config, c.config) for b, c in zip(batch, loop))
    assert all(r.success for r in batch)


def test_objective_mode_and_mx_expand_also_find_verified_viewpoints(room_inspection: Problem) -> None:
    for options in (ViewpointOptions(mode="objective"), ViewpointOptions(symbolics="mx-expand"),
                    ViewpointOptions(method="ipopt", max_iter=100)):
        assert isinstance(options.mode, ViewpointMode) and isinstance(options.symbolics, Symbolics)
        assert isinstance(options.method, NlpMethod)
        solver = get_solver(room_inspection.arm, room_inspection.world, options)
        for i in (4, 16, 24):
            target = room_inspection.inspection.points[i]
            r = solver.solve(target, q_ref=room_inspection.start)
            assert r.success, (options.mode, i, r.reason)
            assert_sees(room_inspection, r.config, target)


def test_gradient_baseline_answers_are_verified_too(room_inspection: Problem) -> None:
    solver = get_solver(room_inspection.arm, room_inspection.world, ViewpointOptions(mode="gradient",
                                                                                       max_starts=1))
    assert solver.n_variables == 0
    target = room_inspection.inspection.points[13]
    good = get_solver(room_inspection.arm, room_inspection.world).solve(target).config
    # from a configuration that already sees the target, descent stops at once
    r = solver.solve(target, q_ref=good)
    assert r.success and r.iterations == 0 and np.allclose(r.config, good)
    outcomes = [solver.solve(target, q_ref=q) for q in start_configs(room_inspection, 6, seed=2)]
    for res in outcomes:
        assert res.starts_used == 1
        if res.success:
            assert_sees(room_inspection, res.config, target)


def test_limited_joints_unlimited_range_and_self_occlusion() -> None:
    arm = Arm(links=(1.0, 1.0, 1.0), fov=math.pi / 2, range=None,
              joint_limits=((0.0, math.pi), None, None), self_occlusion=True)
    box = np.array([[1.5, 1.5], [2.0, 1.5], [2.0, 2.0], [1.5, 2.0]])
    world = World((-3.5, -0.5, 3.5, 3.5), (box,))
    problem = Problem("limits", arm, world, start=np.array([1.0, 0.5, 0.5]))
    solver = ViewpointSolver(arm, world, ViewpointOptions(pool_size=512))
    assert solver.standoff == pytest.approx(0.45)  # 15 % of the reach without a range
    rng = np.random.default_rng(0)
    for target in ([0.0, 3.4], [-3.2, 2.0], [3.3, 0.2], [3.4, 3.4], [1.75, 1.2]):
        target = np.array(target)
        r = solver.solve(target, q_ref=problem.start, rng=rng)
        assert r.success, (target, r.reason)
        assert 0.0 <= r.config[0] <= math.pi
        assert_sees(problem, r.config, target)


def test_six_link_snake(snake_inspection: Problem) -> None:
    solver = get_solver(snake_inspection.arm, snake_inspection.world)
    for i in (0, 9, 17):
        target = snake_inspection.inspection.points[i]
        r = solver.solve(target, q_ref=snake_inspection.start)
        assert r.success, r.reason
        assert_sees(snake_inspection, r.config, target)


def test_solvers_are_cached_per_arm_world_and_options(room_inspection: Problem) -> None:
    a = get_solver(room_inspection.arm, room_inspection.world)
    assert get_solver(Arm(), room_inspection.world) is a  # arms compare by value
    assert get_solver(room_inspection.arm, room_inspection.world, ViewpointOptions(margin=0.2)) is not a
    with pytest.raises(ValueError, match="Problem has its own"):
        solve_viewpoint(room_inspection, np.zeros(2), arm=Arm())


@pytest.mark.parametrize("bad", [{"margin": 1.0}, {"max_starts": 0}, {"mode": "newton"},
                                 {"mu_strategy": "fast"}, {"clearance": -1.0}, {"max_time_s": 0.0},
                                 {"method": "newton"}, {"rescues": -1}, {"dual_tol": 0.0}, {"rescue_iter": 0}])
def test_options_are_checked(bad: dict) -> None:
    with pytest.raises(ValueError):
        ViewpointOptions(**bad)


def test_cli_all_writes_one_verified_config_per_point(problems_dir, tmp_path, capsys) -> None:
    out = tmp_path / "views.json"
    problem_file = problems_dir / "room_inspection.json"
    assert main(["viewpoint", str(problem_file), "--all", "--seed", "3", "-o", str(out)]) == 0
    table = capsys.readouterr().out
    assert "28/28 points seen" in table
    data = json.loads(out.read_text())
    problem = load_problem(problem_file)
    assert len(data["configs"]) == problem.n_points == 28
    for q, target in zip(data["configs"], problem.inspection.points):
        assert_sees(problem, np.array(q), target)


def test_cli_single_target_near_and_failures(problems_dir, tmp_path, capsys) -> None:
    problem_file = str(problems_dir / "room_inspection.json")
    out = tmp_path / "one.json"
    assert main(["viewpoint", problem_file, "--target", "105", "195", "--near", "0.78", "-0.78", "0", "0",
                 "-o", str(out)]) == 0
    assert "seen from" in capsys.readouterr().out
    data = json.loads(out.read_text())
    assert_sees(load_problem(problem_file), np.array(data["configs"][0]), np.array([105.0, 195.0]))
    assert main(["viewpoint", problem_file, "--target", "90", "150", "-o", str(out)]) == 1
    assert "inside an obstacle" in capsys.readouterr().out
    assert json.loads(out.read_text())["configs"] == [None]
    assert main(["viewpoint", problem_file, "--target", "105", "195", "--near", "0.1"]) == 2
    assert "--near" in capsys.readouterr().err
    assert main(["viewpoint", problem_file, "--target", "105", "195", "-o", problem_file]) == 2
    assert "refusing to overwrite" in capsys.readouterr().err
