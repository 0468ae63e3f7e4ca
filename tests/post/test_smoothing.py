"""Post-processing (issue 7): every output is re-checked with the independent checker."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from planner.app.cli import main
from planner.app.registry import run_planner
from planner.core.arm import Arm
from planner.core.metrics import Metric, distance, interpolate, path_cost
from planner.core.pathcheck import check_path
from planner.core.problem import Goal, Inspection, Problem
from planner.core.world import World
from planner.files.problem_file import load_problem
from planner.inspection.viewpoint import solve_viewpoint
from planner.motion.connect import ConnectOptions, plan_connect
from planner.motion.goals import GoalMode
from planner.post.path_nlp import NlpOptions, resample, unwrap
from planner.post.shortcut import ShortcutOptions, shortcut_path
from planner.post.smoothing import SmoothMethod, SmoothOptions, smooth

#: Budget of the seed-style RRT paths used here (iterations, so runs are reproducible).
RRT = {"extend": "e2", "goal_bias": 0.05, "max_iterations": 20_000, "max_time_s": 60.0}
#: Seeds whose RRT paths are long (cost 700-900) but found quickly.
RRT_SEEDS = (2, 8)
#: Time budgets far above need, so results depend on the seed only (tests use round budgets).
NO_CLOCK = 600.0


def opts(method: SmoothMethod | str = SmoothMethod.ALL, **nlp: float) -> SmoothOptions:
    """Options whose every stage is bounded by rounds/iterations, not by the clock."""
    d = SmoothOptions()
    return SmoothOptions(method=method, max_time_s=NO_CLOCK,
                         shortcut=dataclasses.replace(d.shortcut, max_time_s=NO_CLOCK),
                         pre_nlp=dataclasses.replace(d.pre_nlp, max_time_s=NO_CLOCK),
                         polish=dataclasses.replace(d.polish, max_time_s=NO_CLOCK),
                         nlp=dataclasses.replace(d.nlp, max_time_s=NO_CLOCK, **nlp))


def assert_keeps(problem: Problem, before: np.ndarray, after: np.ndarray) -> None:
    """The output is valid, no longer, reaches the goal and sees whatever the input saw."""
    rb, ra = check_path(problem, before), check_path(problem, after)
    assert ra.valid, ra.problems
    assert ra.cost <= rb.cost + 1e-9
    if problem.goal is not None:
        assert ra.goal_reached
    assert set(rb.seen) <= set(ra.seen)


# ---------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def rrt_paths(room_motion: Problem) -> list[np.ndarray]:
    """Two seed-style RRT paths on the room problem."""
    out = []
    for seed in RRT_SEEDS:
        result = run_planner(room_motion, "rrt", RRT, seed)
        assert result.solved
        out.append(result.path)
    return out


@pytest.fixture(scope="module")
def open_world() -> Problem:
    """No obstacles: the arm in the middle of a large box, with a configuration goal."""
    arm = Arm(links=(80.0, 70.0, 40.0, 40.0), base=(300.0, 300.0))
    goal_q = np.array([1.2, 0.6, -0.4, 0.3])
    return Problem(name="open", arm=arm, world=World(bounds=(0.0, 0.0, 600.0, 600.0)),
                   start=np.array([0.0, 0.3, 0.2, -0.2]),
                   goal=Goal(position=arm.end_effector(goal_q), config=goal_q))


def zigzag(problem: Problem, a: np.ndarray, b: np.ndarray, teeth: int, amplitude: float) -> np.ndarray:
    """``a -> b`` with every interior waypoint pushed off the straight line, alternately."""
    t = np.linspace(0.0, 1.0, teeth + 2)
    path = interpolate(problem.arm, a, b, t)
    sign = np.where(np.arange(teeth + 2) % 2 == 0, 1.0, -1.0)
    path[1:-1] += amplitude * sign[1:-1, None]
    return path


@pytest.fixture(scope="module")
def full_coverage(room_inspection: Problem) -> tuple[Problem, np.ndarray]:
    """A path seeing all 28 points of room_inspection: viewpoints in a fixed random order,
    joined by RRT-Connect motions."""
    rng = np.random.default_rng(7)
    problem = room_inspection
    q = problem.start
    legs = [q[None]]
    for p in rng.permutation(problem.n_points):
        vp = solve_viewpoint(problem, problem.inspection.points[p], q_ref=q, rng=rng)
        assert vp.success
        goal = Goal(position=problem.arm.end_effector(vp.config), config=np.asarray(vp.config))
        leg = dataclasses.replace(problem, start=q, goal=goal, inspection=None)
        result = plan_connect(leg, ConnectOptions(goal_mode=GoalMode.CONFIG, max_iterations=20_000), rng)
        assert result.solved
        legs.append(result.path[1:])
        q = result.path[-1]
    path = np.concatenate(legs)
    assert check_path(problem, path).coverage == 1.0
    return problem, path


@pytest.fixture(scope="module")
def smoothed(room_motion, rrt_paths):
    """``smoothed(method, k)``: the (cached) result of smoothing RRT path ``k`` with ``method``."""
    cache: dict[tuple[SmoothMethod, int], tuple[np.ndarray, object]] = {}

    def get(method: SmoothMethod, k: int):
        key = (SmoothMethod(method), k)
        if key not in cache:
            cache[key] = smooth(room_motion, rrt_paths[k], opts(method), np.random.default_rng(k))
        return cache[key]
    return get


# ---------------------------------------------------------------------- motion paths
@pytest.mark.parametrize(("method", "k"), [(SmoothMethod.SHORTCUT, 0), (SmoothMethod.SHORTCUT, 1),
                                           (SmoothMethod.ALL, 0), (SmoothMethod.ALL, 1)])
@pytest.mark.slow
def test_rrt_paths_get_shorter_and_stay_valid(room_motion, rrt_paths, smoothed, method, k):
    path = rrt_paths[k]
    out, report = smoothed(method, k)
    assert_keeps(room_motion, path, out)
    assert report.cost_before == pytest.approx(check_path(room_motion, path).cost)
    assert report.cost_after == pytest.approx(check_path(room_motion, out).cost)
    # issue 7: a plain coverage-keeping shortcut gives ~47 % on such paths
    assert report.reduction > 0.45


def test_nlp_adds_to_the_shortcut(room_motion, smoothed):
    """The ``all`` pipeline ends clearly below what the thorough shortcut alone reaches."""
    for k in (0, 1):
        short, _ = smoothed(SmoothMethod.SHORTCUT, k)
        best, report = smoothed(SmoothMethod.ALL, k)
        assert [s.name for s in report.stages] == ["shortcut", "nlp", "polish"]
        assert report.stages[1].kept
        assert path_cost(room_motion.arm, best) < 0.9 * path_cost(room_motion.arm, short)


def test_nlp_lengths_default_to_fractions_of_the_reach(room_motion, problems_dir):
    iris = load_problem(problems_dir / "iris_like.json")
    course = NlpOptions().for_arm(room_motion.arm)  # the course arms' 230-unit reach: the old units
    assert (course.margin, course.self_margin, course.goal_margin, course.standoff) == (1.5, 0.5, 0.25, 3.0)
    small = NlpOptions().for_arm(iris.arm)
    assert small.margin == pytest.approx(1.5 * iris.arm.reach / 230) and small.standoff < 0.02
    assert NlpOptions(margin=0.01).for_arm(iris.arm).margin == 0.01  # given lengths are kept


def test_nlp_smooths_a_motion_of_a_small_arm(problems_dir):
    """iris_like's arm reaches 0.9 units: with the course maps' absolute margins (goal margin
    0.25 > the goal tolerance 0.02) the NLP was infeasible and the shortcut's path was kept."""
    iris = load_problem(problems_dir / "iris_like.json")
    goal_q = np.array([2.02, 0.01, 0.17, 0.25, -0.89])  # a viewpoint of an iris_like tour
    problem = dataclasses.replace(iris, inspection=None,
                                  goal=Goal(position=iris.arm.end_effector(goal_q[None])[0], tolerance=0.02))
    path = run_planner(problem, "prm", {}, 0).path
    short, _ = smooth(problem, path, opts(SmoothMethod.SHORTCUT), np.random.default_rng(0))
    best, report = smooth(problem, path, opts(SmoothMethod.ALL), np.random.default_rng(0))
    assert report.stages[1].name == "nlp" and report.stages[1].kept, report.stages[1].detail
    assert_keeps(problem, path, best)
    assert problem.path_cost(best) < 0.9 * problem.path_cost(short)


@pytest.mark.slow
def test_nlp_method_shortens_a_shortcut_path(room_motion, smoothed):
    short, _ = smoothed(SmoothMethod.SHORTCUT, 0)
    out, report = smooth(room_motion, short, opts(SmoothMethod.NLP), np.random.default_rng(0))
    assert [s.name for s in report.stages] == ["nlp", "polish"]
    assert_keeps(room_motion, short, out)
    assert path_cost(room_motion.arm, out) < 0.9 * path_cost(room_motion.arm, short)


def test_stage_report_adds_up(smoothed):
    _, report = smoothed(SmoothMethod.ALL, 0)
    assert report.stages[0].cost_before == report.cost_before
    assert report.stages[-1].cost_after == report.cost_after
    for a, b in zip(report.stages, report.stages[1:]):
        assert b.cost_before == a.cost_after
        assert b.cost_after <= b.cost_before
    assert sum(report.gain_shares().values()) == pytest.approx(1.0)
    json.dumps(report.to_dict())


def test_planted_zigzag_becomes_nearly_straight(open_world):
    p = open_world
    path = zigzag(p, p.start, p.goal.config, teeth=12, amplitude=0.4)
    direct = float(distance(p.arm, p.start, p.goal.config, Metric.JOINTS))
    assert check_path(p, path).valid and path_cost(p.arm, path) > 3.0 * direct
    for method in (SmoothMethod.SHORTCUT, SmoothMethod.ALL):
        out, _ = smooth(p, path, opts(method), np.random.default_rng(0))
        assert_keeps(p, path, out)
        assert path_cost(p.arm, out) <= 1.01 * direct


def test_partial_shortcuts_straighten_one_joint(open_world):
    """Only joint 1 detours; shortcuts that move joint subsets alone (no full shortcut, no
    greedy pass) take the detour out."""
    p = open_world
    straight = interpolate(p.arm, p.start, p.goal.config, np.linspace(0.0, 1.0, 9))
    path = straight.copy()
    path[1:-1, 1] += np.array([0.3, 0.8, 1.2, 1.4, 1.2, 0.8, 0.3])
    options = ShortcutOptions(partial_share=1.0, greedy=False, max_rounds=60, max_time_s=NO_CLOCK)
    out, stats = shortcut_path(p, path, options, np.random.default_rng(0))
    assert_keeps(p, path, out)
    assert stats.accepted > 0
    # the detour costs a third more than the straight path; it is gone (or better)
    assert path_cost(p.arm, path) > 1.3 * path_cost(p.arm, straight)
    assert path_cost(p.arm, out) < path_cost(p.arm, straight)


@pytest.mark.slow
def test_same_seed_same_result(room_motion, rrt_paths, smoothed):
    again, _ = smooth(room_motion, rrt_paths[1], opts(SmoothMethod.ALL), np.random.default_rng(1))
    np.testing.assert_array_equal(again, smoothed(SmoothMethod.ALL, 1)[0])


def test_ompl_method_is_valid_and_not_longer(room_motion, rrt_paths):
    out, report = smooth(room_motion, rrt_paths[0], opts("ompl"), np.random.default_rng(0))
    assert_keeps(room_motion, rrt_paths[0], out)
    assert [s.name for s in report.stages] == ["ompl"]


def test_invalid_input_is_refused(room_motion, rrt_paths):
    bad = rrt_paths[0].copy()
    bad[len(bad) // 2] = [0.3, 0.15, 1.0, 1.1 + math.pi]  # folds links 2 and 3 onto each other
    with pytest.raises(ValueError, match="invalid"):
        smooth(room_motion, bad)
    moved = rrt_paths[0][1:]
    with pytest.raises(ValueError, match="start"):
        smooth(room_motion, moved)


def test_bad_options_raise():
    with pytest.raises(ValueError):
        SmoothOptions(method="fastest")
    with pytest.raises(ValueError):
        SmoothOptions(max_time_s=0.0)
    with pytest.raises(ValueError):
        ShortcutOptions(partial_share=1.5)
    with pytest.raises(ValueError):
        NlpOptions(min_waypoints=40, max_waypoints=20)


# ---------------------------------------------------------------------- coverage
def test_the_only_waypoint_seeing_a_point_is_kept(open_world):
    """A detour waypoint that alone sees a point survives every method."""
    p0 = open_world
    arm = p0.arm
    q_view = np.array([0.9, 1.0, 0.2, 0.1])
    ee, heading = arm.end_effector(q_view), float(arm.heading(q_view))
    point = ee + 30.0 * np.array([math.cos(heading), math.sin(heading)])
    p = dataclasses.replace(p0, goal=dataclasses.replace(p0.goal), inspection=Inspection(points=point[None]))
    path = np.concatenate((zigzag(p, p.start, q_view, 4, 0.2), zigzag(p, q_view, p.goal.config, 4, 0.2)[1:]))
    seen = p.visibility.seen(path)[:, 0]
    direct = interpolate(arm, p.start, p.goal.config, np.linspace(0.0, 1.0, 50))
    assert seen.sum() >= 1 and not p.visibility.seen(direct).any()
    for method in (SmoothMethod.SHORTCUT, SmoothMethod.ALL):
        out, report = smooth(p, path, opts(method), np.random.default_rng(1))
        assert_keeps(p, path, out)
        assert report.coverage_after == 1.0
        assert report.reduction > 0.2


@pytest.mark.slow
def test_full_coverage_path_keeps_all_points_shortcut(full_coverage):
    problem, path = full_coverage
    out, report = smooth(problem, path, opts("shortcut"), np.random.default_rng(0))
    assert_keeps(problem, path, out)
    assert check_path(problem, out).coverage == 1.0
    assert report.reduction >= 0.6       # issue 7 target on full-coverage paths


@pytest.mark.slow
def test_full_coverage_subset_keeps_points_through_the_nlp(full_coverage):
    """The NLP keeps the views of its kept waypoints (six of the points, to keep the test fast)."""
    problem, path = full_coverage
    sub = dataclasses.replace(problem, inspection=Inspection(points=problem.inspection.points[::5]))
    out, report = smooth(sub, path, opts("all"), np.random.default_rng(0))
    assert_keeps(sub, path, out)
    assert check_path(sub, out).coverage == 1.0
    assert report.stages[1].name == "nlp" and report.stages[1].kept


def test_limited_joints_unlimited_range_and_self_occlusion(open_world):
    """Issue 8's robot options: joint 0 limited to [-0.5, 1.5], range None, self-occlusion on."""
    arm = dataclasses.replace(open_world.arm, joint_limits=((-0.5, 1.5), None, None, None), range=None,
                              self_occlusion=True)
    p = dataclasses.replace(open_world, arm=arm, goal=Goal(position=arm.end_effector(open_world.goal.config),
                                                           config=open_world.goal.config),
                            inspection=Inspection(points=np.array([[500.0, 500.0]])))
    path = zigzag(p, p.start, p.goal.config, teeth=12, amplitude=0.15)
    path[:, 0] = np.linspace(p.start[0], p.goal.config[0], len(path))
    assert check_path(p, path).valid and check_path(p, path).coverage == 1.0
    out, report = smooth(p, path, opts(SmoothMethod.ALL), np.random.default_rng(0))
    assert_keeps(p, path, out)
    assert report.stages[1].kept and report.reduction > 0.5
    states = interpolate(arm, out[:-1, None], out[1:, None], np.linspace(0.0, 1.0, 20)[None, :])
    assert states[..., 0].min() >= -0.5 and states[..., 0].max() <= 1.5


# ---------------------------------------------------------------------- building blocks
def test_resample_keeps_knots_and_follows_the_motions(open_world):
    arm = open_world.arm
    path = np.array([[0.0, 0.3, 0.2, -0.2], [3.0, -0.5, 0.1, 0.4], [-2.9, 0.2, -0.3, 0.0]])  # wraps
    out, slots = resample(arm, path, 20, knots=np.array([1]))
    assert out.shape == (20, 4)
    np.testing.assert_allclose(out[slots], path, atol=1e-12)
    # same curve: the cspace length is unchanged (the knot is the only corner)
    assert path_cost(arm, out, Metric.CSPACE) == pytest.approx(path_cost(arm, path, Metric.CSPACE))
    steps = np.abs(np.diff(unwrap(arm, out), axis=0)).max(axis=1)
    assert steps.max() < 2.5 * steps.mean()


# ---------------------------------------------------------------------- command line
def test_cli_smooth_writes_a_checked_file(tmp_path, problems_dir, room_motion, rrt_paths, capsys):
    src = tmp_path / "raw.npy"
    np.save(src, rrt_paths[0])
    out = tmp_path / "smooth.json"
    assert main(["smooth", str(problems_dir / "room_motion.json"), str(src), "-o", str(out),
                 "--method", "shortcut", "--seed", "3"]) == 0
    assert "->" in capsys.readouterr().out
    data = json.loads(out.read_text())
    assert data["raw_cost"] == pytest.approx(path_cost(room_motion.arm, rrt_paths[0]))
    assert data["cost"] == pytest.approx(path_cost(room_motion.arm, np.array(data["configs"])))
    assert data["cost"] < data["raw_cost"]
    assert main(["check", str(problems_dir / "room_motion.json"), str(out)]) == 0


def test_cli_reads_course_text(tmp_path, problems_dir, rrt_paths):
    src = tmp_path / "raw.txt"
    src.write_text("\n".join(" ".join(f"{v:.17g}" for v in q) for q in rrt_paths[1]) + "\n")
    out = tmp_path / "s.json"
    assert main(["smooth", str(problems_dir / "room_motion.json"), str(src), "-o", str(out),
                 "--method", "shortcut"]) == 0
    assert json.loads(out.read_text())["smoothing"]["method"] == "shortcut"


def test_cli_refuses_to_overwrite_the_input(tmp_path, problems_dir, rrt_paths, capsys):
    src = tmp_path / "raw.json"
    src.write_text(json.dumps({"configs": rrt_paths[0].tolist()}))
    before = src.read_bytes()
    assert main(["smooth", str(problems_dir / "room_motion.json"), str(src), "-o", str(src)]) == 2
    err = capsys.readouterr().err
    assert "refusing to overwrite" in err and err.count("\n") == 1
    assert src.read_bytes() == before


def test_cli_rejects_an_invalid_path(tmp_path, problems_dir, capsys):
    src = tmp_path / "bad.json"
    src.write_text(json.dumps([[0.78, -0.78, 0.0, 0.0], [0.3, 0.15, 1.0, 1.1 + math.pi]]))
    assert main(["smooth", str(problems_dir / "room_motion.json"), str(src), "-o",
                 str(tmp_path / "o.json")]) == 2
    assert "invalid" in capsys.readouterr().err
    assert not (tmp_path / "o.json").exists()


@pytest.mark.slow
def test_cli_plan_smooths_by_default(tmp_path, problems_dir, room_motion):
    room = str(problems_dir / "room_motion.json")
    raw, smoothed = tmp_path / "raw.json", tmp_path / "smooth.json"
    assert main(["plan", room, "--seed", "4", "--no-smooth", "-o", str(raw)]) == 0
    assert main(["plan", room, "--seed", "4", "-o", str(smoothed)]) == 0
    a, b = json.loads(raw.read_text()), json.loads(smoothed.read_text())
    assert "raw_cost" not in a and "smoothing" not in a
    assert b["raw_cost"] == pytest.approx(a["cost"])
    assert b["cost"] < b["raw_cost"]
    assert b["smoothing"]["cost_after"] == pytest.approx(b["cost"])
    assert main(["check", room, str(smoothed)]) == 0


def test_resample_keeps_crowded_knots_in_range():
    """Knots bunched at the end of the arc must still get distinct slots inside the output."""
    from planner.core.arm import Arm
    from planner.post.path_nlp import resample

    arm = Arm()
    path = np.zeros((10, 4))
    path[1:, 0] = 1.0          # all the motion happens in the first segment
    path[5:, 1] = 1e-9         # later waypoints are (almost) where the first segment ends
    out, slots = resample(arm, path, 6, knots=np.array([5, 6, 7, 8]))
    assert out.shape == (6, 4)
    assert list(slots) == sorted(set(slots.tolist())) and slots[0] == 0 and slots[-1] == 5
    for knot, slot in zip([0, 5, 6, 7, 8, 9], slots):
        np.testing.assert_allclose(out[slot], path[knot], atol=1e-12)
