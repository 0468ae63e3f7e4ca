"""Robot and sensor options of research scenes (issue 8) across every planner and the smoother.

Joint limits: on every returned path a limited joint never leaves its interval, checked on
densely interpolated states (:func:`planner.core.metrics.interpolate`, the motions the checker
certifies), and :func:`planner.core.pathcheck.check_path` finds the path valid. The scenes:

* ``corner`` — the course arm based in the world's corner, joint 0 limited to ``[0, pi/2]``,
  a box that the straight motion from start to goal hits;
* ``sweep`` — the course arm based mid-world, joint 0 limited to ``[-2.6, 2.6]``, start and
  goal at joint 0 = -2.4 and 2.4: the shortest arc crosses the forbidden side, so a planner
  that wraps the limited joint leaves its interval; a box on the allowed side makes the sweep
  fold the arm;
* ``tiny_iris`` — the IRIS-style arm (joint 0 in ``[0, pi]``, unlimited range,
  self-occlusion) in a small world with 16 boundary points, for the inspection planners.

Also: viewpoint IK answers respect limits, ``planner check`` flags a waypoint outside its
limits, self-occlusion and unlimited range (fast code and the shapely reference), and the
``cspace`` metric as planning cost (planners offering ``metric``) and reporting cost (the
checker). Every run is budgeted in iterations with a fixed seed.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from planner.app.cli import main
from planner.app.registry import PlannerKind, option_names, run_planner
from planner.core import reference
from planner.core.arm import Arm
from planner.core.metrics import Metric, interpolate, joint_delta, path_cost
from planner.core.motion_check import MotionOptions
from planner.core.pathcheck import check_path
from planner.core.problem import Goal, Inspection, Problem
from planner.core.result import PlanResult, Status
from planner.core.visibility import Visibility
from planner.core.world import World
from planner.files.atomic import write_json_atomic
from planner.files.problem_file import problem_from_dict, problem_to_dict
from planner.inspection.viewpoint import ViewpointMode, ViewpointOptions, ViewpointSolver
from planner.motion.ik import IkOptions, solve_position
from planner.post.path_nlp import NlpOptions, path_nlp, resample
from planner.post.smoothing import SmoothMethod, SmoothOptions, smooth

#: Interpolated states per motion in the limit checks.
DENSE = 64
#: Seed of the motion-planner runs (all planners solve the scenes with it well inside the budgets).
SEED = 1
#: Seed of the inspection-planner runs (with seed 1 one tour connection needs many iterations).
INSPECTION_SEED = 2
#: Iteration budget of the motion planners; time budgets are far above need so that only
#: iterations bind and runs are reproducible.
ITERATIONS = 5000
NO_CLOCK = 600.0

MOTION_KINDS = [k for k in PlannerKind if not k.is_inspection]
INSPECTION_KINDS = [k for k in PlannerKind if k.is_inspection]


def box(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)


def corner() -> Problem:
    arm = Arm(joint_limits=((0.0, math.pi / 2), None, None, None))
    goal = np.array([1.3, 0.0, 0.0, 0.0])
    return Problem(name="corner", arm=arm, world=World((0.0, 0.0, 299.0, 299.0), (box(140, 120, 155, 135),)),
                   start=np.array([0.2, 0.3, 0.3, 0.3]), goal=Goal(position=arm.end_effector(goal), config=goal))


def sweep() -> Problem:
    arm = Arm(base=(250.0, 250.0), joint_limits=((-2.6, 2.6), None, None, None))
    goal = np.array([2.4, -0.3, -0.4, -0.5])
    return Problem(name="sweep", arm=arm, world=World((0.0, 0.0, 500.0, 500.0), (box(420, 240, 440, 260),)),
                   start=np.array([-2.4, 0.3, 0.4, 0.5]), goal=Goal(position=arm.end_effector(goal), config=goal))


IRIS_ARM = Arm(links=(0.2, 0.1, 0.2, 0.3, 0.1), base=(1.0, 0.0), fov=math.pi / 2, range=None,
               joint_limits=((0.0, math.pi), None, None, None, None), self_occlusion=True)


def tiny_iris() -> Problem:
    side = np.linspace(0.1, 1.9, 4)
    pts = np.array([[x, 0.0] for x in side] + [[2.0, y] for y in side]
                   + [[x, 2.0] for x in side] + [[0.0, y] for y in side])
    return Problem(name="tiny_iris", arm=IRIS_ARM,
                   world=World((0.0, 0.0, 2.0, 2.0), (box(0.3, 0.9, 0.5, 1.1), box(1.4, 0.5, 1.6, 0.8))),
                   start=np.array([math.pi / 2, 0.0, 0.0, 0.0, 0.0]), inspection=Inspection(points=pts),
                   motion_options=MotionOptions(resolution=0.05))


SCENES = {"corner": corner(), "sweep": sweep()}
TINY_IRIS = tiny_iris()


def dense(arm: Arm, path: np.ndarray) -> np.ndarray:
    """``DENSE`` interpolated states per motion of ``path`` (every waypoint included)."""
    path = np.asarray(path, dtype=float)
    if len(path) < 2:
        return path
    t = np.linspace(0.0, 1.0, DENSE)[None, :]
    return interpolate(arm, path[:-1, None, :], path[1:, None, :], t).reshape(-1, arm.n_joints)


def assert_within_limits(arm: Arm, path: np.ndarray) -> None:
    states = dense(arm, path)
    lim = arm.limited
    assert lim.any()
    low, high = states[:, lim].min(axis=0), states[:, lim].max(axis=0)
    assert (low >= arm.lower[lim]).all() and (high <= arm.upper[lim]).all(), (low, high)


def assert_solution(problem: Problem, result: PlanResult) -> None:
    """Solved, valid by the independent checker, goal reached, limited joints inside."""
    assert result.status is Status.SOLVED, result.reason
    report = check_path(problem, result.path)
    assert report.valid, report.problems
    assert report.goal_reached
    assert_within_limits(problem.arm, result.path)


def budget(kind: PlannerKind) -> dict[str, object]:
    """Iteration-bounded options of a motion planner."""
    opts: dict[str, object] = {"max_time_s": NO_CLOCK, "max_iterations": ITERATIONS}
    if kind is PlannerKind.OMPL_RRT_STAR:
        opts["cost_threshold"] = math.inf  # stop at the first solution
    if kind is PlannerKind.OMPL_FMT:
        opts["batch_samples"] = 50
    return opts


# ---------------------------------------------------------------------- the scenes themselves
def test_scenes_need_what_they_claim() -> None:
    for problem in SCENES.values():
        q0, q1 = problem.start, problem.goal.config
        assert problem.validity.is_valid(np.vstack((q0, q1))).all()
        assert not problem.motion.motion_valid(q0, q1)  # no straight way: the box is in it
    # sweep: the shortest arc of joint 0 (through +-pi) leaves the interval; the motion does not
    s = SCENES["sweep"]
    assert abs(float(joint_delta(Arm(), s.start, s.goal.config)[0])) < math.pi / 2
    assert float(joint_delta(s.arm, s.start, s.goal.config)[0]) == pytest.approx(4.8)
    assert TINY_IRIS.validity.is_valid(TINY_IRIS.start)


# ---------------------------------------------------------------------- motion planners
@pytest.mark.slow
@pytest.mark.parametrize("scene", sorted(SCENES))
@pytest.mark.parametrize("kind", MOTION_KINDS, ids=lambda k: k.value)
def test_motion_planners_keep_limited_joints_inside(kind: PlannerKind, scene: str) -> None:
    problem = SCENES[scene]
    result = run_planner(problem, kind, budget(kind), SEED)
    assert_solution(problem, result)
    if scene == "sweep":  # the limited joint went the long way round, through 0
        states = dense(problem.arm, result.path)
        assert states[:, 0].min() < 0.0 < states[:, 0].max()


def test_position_goal_ik_respects_limits() -> None:
    """Goal states of a position-only goal (inverse kinematics) and the path to one."""
    s = SCENES["sweep"]
    problem = dataclasses.replace(s, goal=Goal(position=s.goal.position, tolerance=2.0))
    sols = solve_position(problem, problem.goal.position, np.random.default_rng(0), IkOptions(max_solutions=8))
    assert len(sols) >= 2
    assert ((sols[:, 0] >= -2.6) & (sols[:, 0] <= 2.6)).all()
    assert problem.validity.is_valid(sols).all()
    for kind in (PlannerKind.RRT_CONNECT, PlannerKind.RRT, PlannerKind.OMPL_RRT_CONNECT):
        assert_solution(problem, run_planner(problem, kind, budget(kind), SEED))


def test_free_joints_still_wrap() -> None:
    """Joint 0 free, joint 1 limited: the free joint takes the short way through +-pi."""
    arm = Arm(base=(250.0, 250.0), joint_limits=(None, (-1.5, 1.5), None, None))
    start, goal = np.array([3.0, 0.5, 0.2, 0.1]), np.array([-3.0, -0.5, 0.2, 0.1])
    problem = Problem(name="wrap", arm=arm, world=World((0.0, 0.0, 500.0, 500.0)), start=start,
                      goal=Goal(position=arm.end_effector(goal), config=goal))
    direct = check_path(problem, np.vstack((start, goal)))
    assert direct.valid and direct.cost_cspace == pytest.approx(math.hypot(2 * math.pi - 6.0, 1.0))
    states = dense(arm, np.vstack((start, goal)))
    assert np.abs(np.diff(states[:, 0])).max() > math.pi  # wrapped through +-pi
    assert_within_limits(arm, np.vstack((start, goal)))
    result = run_planner(problem, PlannerKind.RRT_CONNECT, budget(PlannerKind.RRT_CONNECT), SEED)
    assert_solution(problem, result)
    travel = np.abs(joint_delta(arm, result.path[:-1], result.path[1:])[:, 0]).sum()
    assert travel < math.pi  # the short way (the long one is 6 rad)


# ---------------------------------------------------------------------- smoothing
def no_clock(method: SmoothMethod) -> SmoothOptions:
    d = SmoothOptions()
    return SmoothOptions(method=method, max_time_s=NO_CLOCK,
                         shortcut=dataclasses.replace(d.shortcut, max_time_s=NO_CLOCK),
                         pre_nlp=dataclasses.replace(d.pre_nlp, max_time_s=NO_CLOCK),
                         polish=dataclasses.replace(d.polish, max_time_s=NO_CLOCK),
                         nlp=dataclasses.replace(d.nlp, max_time_s=NO_CLOCK))


@pytest.fixture(scope="module")
def rrt_paths() -> dict[str, np.ndarray]:
    return {name: run_planner(p, PlannerKind.RRT, budget(PlannerKind.RRT), SEED).path
            for name, p in SCENES.items()}


@pytest.mark.parametrize(("scene", "method"), [("sweep", m) for m in SmoothMethod]
                         + [("corner", SmoothMethod.ALL)], ids=str)
@pytest.mark.slow
def test_smoother_keeps_limited_joints_inside(rrt_paths, scene: str, method: SmoothMethod) -> None:
    problem, path = SCENES[scene], rrt_paths[scene]
    out, report = smooth(problem, path, no_clock(method), np.random.default_rng(0))
    after = check_path(problem, out)
    assert after.valid, after.problems
    assert after.goal_reached
    assert after.cost <= check_path(problem, path).cost + 1e-9
    assert_within_limits(problem.arm, out)
    if scene == "corner":  # the NLP's own output is what is checked here
        assert [s.kept for s in report.stages if s.name == "nlp"] == [True]


def test_path_nlp_solution_respects_limits(rrt_paths) -> None:
    """The smoothing NLP's raw answer (before any exact re-check) keeps joint 0 inside."""
    problem = SCENES["sweep"]
    initial, _ = resample(problem.arm, rrt_paths["sweep"], 40)
    assert_within_limits(problem.arm, initial)
    nlp, _ = path_nlp(problem, 40, (), dataclasses.replace(NlpOptions(), max_time_s=NO_CLOCK))
    sol = nlp.solve(initial)
    assert np.isfinite(sol.path).all()
    assert_within_limits(problem.arm, sol.path)


# ---------------------------------------------------------------------- inspection planners
INSPECTION_BUDGETS = {
    PlannerKind.RRT_INSPECT: {"max_time_s": NO_CLOCK, "max_iterations": 600},
    PlannerKind.VIEWPOINT_TOUR: {"max_time_s": NO_CLOCK, "max_iterations": 3, "connect_time_s": NO_CLOCK,
                                 "smooth_time_s": NO_CLOCK},
}


@pytest.mark.slow
@pytest.mark.parametrize("kind", INSPECTION_KINDS, ids=lambda k: k.value)
def test_inspection_planners_keep_limited_joints_inside(kind: PlannerKind) -> None:
    result = run_planner(TINY_IRIS, kind, INSPECTION_BUDGETS[kind], INSPECTION_SEED)
    report = check_path(TINY_IRIS, result.path)
    assert report.valid, report.problems
    assert_within_limits(TINY_IRIS.arm, result.path)
    assert report.coverage >= 0.75  # both see every point of this scene with these budgets


# ---------------------------------------------------------------------- viewpoint IK
@pytest.mark.parametrize("mode", [ViewpointMode.CONSTRAINT, ViewpointMode.GRADIENT], ids=str)
def test_viewpoint_answers_respect_limits(mode: ViewpointMode) -> None:
    rng = np.random.default_rng(2)
    for problem in (SCENES["corner"], TINY_IRIS):
        solver = ViewpointSolver(problem.arm, problem.world, ViewpointOptions(mode=mode, max_starts=4))
        xmin, ymin, xmax, ymax = problem.world.bounds
        targets = rng.uniform((xmin, ymin), (xmax, ymax), size=(12, 2))
        found = []
        for target in targets:
            res = solver.solve(target, q_ref=problem.start, rng=rng)
            if res.success:
                found.append(res.config)
                assert Visibility(problem.arm, problem.world, target[None]).seen(res.config)[0]
        assert len(found) >= 4, f"{problem.name}: {len(found)} of 12 targets seen"
        found = np.array(found)
        lim = problem.arm.limited
        assert (found[:, lim] >= problem.arm.lower[lim]).all() and (found[:, lim] <= problem.arm.upper[lim]).all()
        assert problem.validity.is_valid(found).all()


# ---------------------------------------------------------------------- planner check
def test_check_flags_a_waypoint_outside_its_limits(tmp_path: Path, capsys) -> None:
    problem = SCENES["sweep"]
    prob_file = tmp_path / "sweep.json"
    write_json_atomic(prob_file, problem_to_dict(problem))
    inside = [problem.start.tolist(), [-2.5, 0.3, 0.4, 0.5]]
    outside = [problem.start.tolist(), [-2.8, 0.3, 0.4, 0.5]]  # valid for the same arm without limits
    free = dataclasses.replace(problem, arm=dataclasses.replace(problem.arm, joint_limits=None))
    assert check_path(free, np.array(outside)).valid
    for configs, code in ((inside, 0), (outside, 1)):
        path = tmp_path / "path.json"
        write_json_atomic(path, {"configs": configs})
        assert main(["check", str(prob_file), str(path)]) == code
        out = capsys.readouterr().out
        if code:
            assert out.startswith("INVALID: waypoint 1: joint 0 angle -2.8 is outside its limits [-2.6, 2.6]")
    report = check_path(problem, np.array(outside))
    assert not report.valid and "outside its limits" in report.problems[0]


# ---------------------------------------------------------------------- sensor options
def folded_iris() -> tuple[np.ndarray, np.ndarray]:
    """A configuration of the IRIS arm whose camera looks back across link 1, and a point
    beyond that link on the sight line."""
    q = np.array([math.pi / 2, 0.0, 0.0, -2.6, 2.6 - math.pi / 2 - math.pi])
    ee = IRIS_ARM.end_effector(q)
    assert math.cos(float(IRIS_ARM.heading(q))) == pytest.approx(-1.0)  # looking along -x
    return q, np.array([0.5, ee[1]])


def test_self_occlusion_blocks_a_point_behind_the_arm() -> None:
    q, point = folded_iris()
    joints = IRIS_ARM.joint_positions(q)
    assert joints[1, 1] < point[1] < joints[3, 1]  # link 1 or 2 crosses the sight line
    world = World((0.0, 0.0, 2.0, 2.0))
    for occl in (True, False):
        data = {"world": {"bounds": [0, 0, 2, 2]}, "start": q.tolist(),
                "robot": {"links": list(IRIS_ARM.links), "base": [1.0, 0.0], "fov": math.pi / 2, "range": None,
                          "joint_limits": [[0.0, math.pi], None, None, None, None], "self_occlusion": occl},
                "inspection": {"points": [point.tolist()]}}
        problem = problem_from_dict(json.loads(json.dumps(data)))
        assert problem.arm.self_occlusion is occl
        assert problem.validity.is_valid(q)
        fast = bool(problem.visibility.seen(q)[0])
        ref = reference.sees(problem.arm, world, q.tolist(), point, self_occlusion=occl)
        assert fast is ref is (not occl)


def test_unlimited_range_sees_far_points() -> None:
    course = Arm()
    far = Arm(range=None)
    q = np.array([0.0, 0.0, 0.0, 0.0])  # camera at (230, 0) looking along +x
    world = World((-10.0, -10.0, 600.0, 100.0))
    pts = np.array([[285.0, 0.0], [295.0, 0.0], [590.0, 0.0]])  # 55, 65 and 360 units ahead
    assert Visibility(course, world, pts).seen(q).tolist() == [True, False, False]
    assert Visibility(far, world, pts).seen(q).tolist() == [True, True, True]
    for p, course_sees in zip(pts, (True, False, False)):
        assert reference.sees(course, world, q.tolist(), p) is course_sees
        assert reference.sees(far, world, q.tolist(), p) is True
    # a problem file with "range": null has no range limit
    data = {"world": {"bounds": [-10, -10, 600, 100]}, "start": q.tolist(),
            "robot": {"links": [80, 70, 40, 40], "range": None}, "inspection": {"points": pts.tolist()}}
    problem = problem_from_dict(data)
    assert problem.arm.range is None
    assert problem.visibility.seen(q).all()


# ---------------------------------------------------------------------- the cspace metric
METRIC_KINDS = [k for k in PlannerKind if "metric" in option_names(k)]


def test_metric_is_offered_by_the_tree_planners() -> None:
    assert {PlannerKind.RRT, PlannerKind.RRT_CONNECT, PlannerKind.RRT_INSPECT} <= set(METRIC_KINDS)


@pytest.mark.slow
@pytest.mark.parametrize("kind", METRIC_KINDS, ids=lambda k: k.value)
def test_cspace_metric_as_planning_cost(kind: PlannerKind) -> None:
    if kind.is_inspection:  # a short run: the point is the metric, not full coverage
        problem, opts, seed = TINY_IRIS, {**INSPECTION_BUDGETS[kind], "max_iterations": 150}, INSPECTION_SEED
    else:
        problem, opts, seed = SCENES["corner"], budget(kind), SEED
    runs = {m: run_planner(problem, kind, {**opts, "metric": m.value}, seed) for m in (Metric.CSPACE, Metric.JOINTS)}
    result = runs[Metric.CSPACE]
    assert result.options["metric"] == "cspace"
    report = check_path(problem, result.path)
    assert report.valid, report.problems
    assert_within_limits(problem.arm, result.path)
    if problem.goal is not None:
        assert result.status is Status.SOLVED and report.goal_reached
    # the metric is honoured: the search differs from the joints-metric one with the same seed
    other = runs[Metric.JOINTS]
    assert len(result.trees[0].configs) != len(other.trees[0].configs) or not np.array_equal(
        result.trees[0].configs, other.trees[0].configs)


def test_cspace_metric_as_reporting_cost(tmp_path: Path, capsys) -> None:
    problem = SCENES["sweep"]
    path = run_planner(problem, PlannerKind.RRT_CONNECT, budget(PlannerKind.RRT_CONNECT), SEED).path
    report = check_path(problem, path)
    assert report.cost_cspace == pytest.approx(path_cost(problem.arm, path, Metric.CSPACE))
    # radians along the limited joint's long way round: at least its 4.8 rad sweep
    assert report.cost_cspace >= 4.8
    prob_file, path_file = tmp_path / "sweep.json", tmp_path / "path.json"
    write_json_atomic(prob_file, problem_to_dict(problem))
    write_json_atomic(path_file, {"configs": path.tolist()})
    assert main(["check", str(prob_file), str(path_file), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["cost_cspace"] == pytest.approx(report.cost_cspace)
    assert main(["check", str(prob_file), str(path_file)]) == 0
    assert f"{report.cost_cspace:.3f} rad (cspace)" in capsys.readouterr().out
