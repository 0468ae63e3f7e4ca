"""The OMPL backend: every offered planner solves the room problem through the adapter.

Budgets are iteration counts (the time limits are generous and never reached), so every
result here is a function of the seed alone. Every path is re-checked with ``check_path``.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from planner.app.cli import main
from planner.core.metrics import Metric, joint_delta, path_cost
from planner.core.pathcheck import check_path
from planner.core.problem import Problem
from planner.core.result import Status
from planner.files.problem_file import load_problem, problem_from_dict, problem_to_dict
from planner.motion.ompl_backend import (
    OmplOptions,
    OmplPlanner,
    SimplifyMethod,
    _CertifiedMotionValidator,
    _OmplSetup,
    plan_ompl,
    simplify_ompl,
)

#: Every test here drives OMPL through its Python bindings.
pytestmark = pytest.mark.slow

#: Generous wall-clock limit: the iteration budgets below decide every run.
NEVER_S = 600.0
#: Iteration budget of the solving tests (seed 0 needs at most ~2,100 with these options).
ITERATIONS = 20_000

#: Per-planner options that keep the tests fast: a short RRT step (OMPL's default range of a
#: fifth of the space needs ~5,000 iterations here), RRTstar stopping at its first solution,
#: small sample batches for FMT.
FAST = {
    OmplPlanner.RRT: {"range": 0.5},
    OmplPlanner.RRT_STAR: {"range": 0.5, "cost_threshold": math.inf},
    OmplPlanner.FMT: {"batch_samples": 100},
}


def options(planner: OmplPlanner, **kw: object) -> OmplOptions:
    """Test options: iteration budget, generous time limit, the per-planner speed-ups."""
    merged = {"max_time_s": NEVER_S, "max_iterations": ITERATIONS, **FAST.get(planner, {}), **kw}
    return OmplOptions(planner=planner, **merged)


def assert_solves(problem: Problem, result) -> None:
    assert result.status is Status.SOLVED, result.reason
    report = check_path(problem, result.path)
    assert report.valid, report.problems
    assert report.goal_reached
    assert np.array_equal(result.path[0], problem.start)
    assert result.cost == pytest.approx(report.cost, rel=1e-12)
    assert result.iterations <= ITERATIONS


@pytest.mark.parametrize("planner", list(OmplPlanner), ids=lambda p: p.value)
def test_every_planner_solves_the_room(room_motion: Problem, planner: OmplPlanner) -> None:
    result = plan_ompl(room_motion, options(planner), np.random.default_rng(0))
    assert_solves(room_motion, result)
    assert result.planner == f"ompl:{planner.value}"
    assert result.options["planner"] == planner.value


@pytest.mark.parametrize("planner", [OmplPlanner.RRT_CONNECT, OmplPlanner.RRT], ids=lambda p: p.value)
def test_course_map_solves(course_maps, planner: OmplPlanner) -> None:
    problem = load_problem(course_maps / "map_mp.json")
    for seed in (1, 2):
        assert_solves(problem, plan_ompl(problem, options(planner), np.random.default_rng(seed)))


@pytest.mark.parametrize("planner", [OmplPlanner.RRT_CONNECT, OmplPlanner.KPIECE1, OmplPlanner.RRT],
                         ids=lambda p: p.value)
def test_same_seed_same_path(room_motion: Problem, planner: OmplPlanner) -> None:
    a = plan_ompl(room_motion, options(planner), np.random.default_rng(0))
    b = plan_ompl(room_motion, options(planner), np.random.default_rng(0))
    c = plan_ompl(room_motion, options(planner), np.random.default_rng(1))
    assert a.solved and b.solved and c.solved
    assert np.array_equal(a.path, b.path)
    assert a.iterations == b.iterations
    assert a.extra["ompl_seed"] == b.extra["ompl_seed"] != c.extra["ompl_seed"]
    assert not np.array_equal(a.path, c.path)


def test_position_goal_uses_inverse_kinematics_goal_states(room_motion: Problem) -> None:
    data = problem_to_dict(room_motion)
    data["goal"] = {"position": room_motion.goal.position.tolist(), "tolerance": 2.0}
    problem = problem_from_dict(data)
    assert problem.goal.config is None
    result = plan_ompl(problem, options(OmplPlanner.RRT_CONNECT), np.random.default_rng(0))
    assert_solves(problem, result)
    # the goal reached is some IK solution, not (necessarily) the original goal configuration
    assert np.linalg.norm(problem.arm.end_effector(result.path[-1]) - problem.goal.position) <= 2.0


def limited_room(room_motion: Problem) -> Problem:
    data = problem_to_dict(room_motion)
    data["robot"]["joint_limits"] = [None, [-2.0, 2.0], [-1.5, 1.5], [-1.5, 1.5]]
    return problem_from_dict(data)


@pytest.mark.parametrize("planner", [OmplPlanner.RRT_CONNECT, OmplPlanner.RRT], ids=lambda p: p.value)
def test_limited_joints_stay_inside_their_limits(room_motion: Problem, planner: OmplPlanner) -> None:
    problem = limited_room(room_motion)
    limits = np.array(problem.arm.joint_limits[1:])
    result = plan_ompl(problem, options(planner), np.random.default_rng(0))
    assert_solves(problem, result)
    inner = result.path[:, 1:]
    assert (inner >= limits[:, 0]).all() and (inner <= limits[:, 1]).all()
    for tree in result.trees:
        assert (tree.configs[:, 1:] >= limits[:, 0]).all() and (tree.configs[:, 1:] <= limits[:, 1]).all()


def test_limited_joint_moves_linearly_not_through_the_wrap(room_motion: Problem) -> None:
    # a limited joint is a line in the OMPL space: its motion from -1.9 to 1.9 sweeps through 0
    problem = limited_room(room_motion)
    setup = _OmplSetup(problem)
    a, b = setup.state([0.0, -1.9, 0.0, 0.0]), setup.state([0.0, 1.9, 0.0, 0.0])
    mid = setup.si.allocState()
    setup.space.interpolate(a, b, 0.5, mid)
    assert setup.read(mid)[1] == pytest.approx(0.0)
    free = _OmplSetup(room_motion)
    a, b = free.state([0.0, -3.0, 0.0, 0.0]), free.state([0.0, 3.0, 0.0, 0.0])
    mid = free.si.allocState()
    free.space.interpolate(a, b, 0.5, mid)
    assert abs(free.read(mid)[1]) == pytest.approx(math.pi)  # a free joint takes the short arc


def test_motion_validator_agrees_with_the_certified_check(room_motion: Problem) -> None:
    setup = _OmplSetup(room_motion)
    setup.si.setup()
    validator: _CertifiedMotionValidator = setup.motion_validator
    rng = np.random.default_rng(3)
    starts = rng.uniform(-math.pi, math.pi, size=(400, 4))
    starts = starts[room_motion.validity.is_valid(starts)][:80]
    ends = starts + rng.normal(0.0, 0.4, size=starts.shape)
    expected = room_motion.motion.motions_valid(starts, ends)
    got = [validator.checkMotion(setup.state(a), setup.state(b)) for a, b in zip(starts, ends)]
    assert got == expected.tolist()
    assert 0 < expected.sum() < len(expected)  # both answers occur
    assert validator.prechecked_out > 0


def test_trees_are_well_formed(room_motion: Problem) -> None:
    result = plan_ompl(room_motion, options(OmplPlanner.RRT_CONNECT), np.random.default_rng(0))
    assert len(result.trees) == 2  # the start tree and the goal tree
    assert result.tree_size == sum(len(t) for t in result.trees)  # no isolated vertices here
    roots = []
    for tree in result.trees:
        assert tree.parents[0] == -1 and (tree.parents[1:] >= 0).all()
        assert (tree.parents[1:] < np.arange(1, len(tree))).all()  # parents come first
        assert room_motion.validity.is_valid(tree.configs).all()
        roots.append(tree.configs[0])
    at_start = [np.abs(joint_delta(room_motion.arm, room_motion.start, r)).max() < 1e-9 for r in roots]
    assert sum(at_start) == 1  # the start tree
    without = plan_ompl(room_motion, options(OmplPlanner.RRT_CONNECT, record_tree=False),
                        np.random.default_rng(0))
    assert without.trees == () and np.array_equal(without.path, result.path)
    assert without.tree_size == result.tree_size


def test_iteration_budget_is_respected(room_motion: Problem) -> None:
    result = plan_ompl(room_motion, options(OmplPlanner.RRT, max_iterations=5), np.random.default_rng(0))
    assert result.status is Status.TIMEOUT
    assert result.iterations == 5
    assert len(result.path) == 0 and result.cost == math.inf


def test_rrtstar_keeps_optimising_without_a_threshold(room_motion: Problem) -> None:
    first = plan_ompl(room_motion, options(OmplPlanner.RRT_STAR), np.random.default_rng(0))
    longer = plan_ompl(room_motion, options(OmplPlanner.RRT_STAR, cost_threshold=None, max_iterations=600),
                       np.random.default_rng(0))
    assert first.solved and longer.solved
    assert longer.iterations == 600 > first.iterations
    assert longer.cost <= first.cost


def test_problem_without_goal_fails_cleanly(room_inspection: Problem) -> None:
    result = plan_ompl(room_inspection, options(OmplPlanner.RRT_CONNECT), np.random.default_rng(0))
    assert result.status is Status.FAILED and "no goal" in result.reason


@pytest.mark.parametrize("bad", [{"range": 0.0}, {"goal_bias": 1.5}, {"max_time_s": 0.0},
                                 {"max_iterations": 0}, {"cost_threshold": -1.0}, {"planner": "PRM"}])
def test_options_are_checked(bad: dict) -> None:
    with pytest.raises(ValueError):
        OmplOptions(**bad)


def test_options_take_planner_names_and_round_trip_through_json() -> None:
    opts = OmplOptions(planner="RRTstar", cost_threshold=math.inf)
    assert opts.planner is OmplPlanner.RRT_STAR
    data = json.loads(json.dumps(opts.to_dict(), allow_nan=False))
    assert data["planner"] == "RRTstar" and data["cost_threshold"] == "inf"
    assert OmplOptions(**data) == opts


def test_cli_plans_through_the_adapter(tmp_path, problems_dir) -> None:
    out = tmp_path / "path.json"
    problem_file = problems_dir / "room_motion.json"
    argv = ["plan", str(problem_file), "--planner", "ompl:RRTConnect", "--seed", "3", "--step", "1.0",
            "--max-iterations", str(ITERATIONS), "--time-limit", str(NEVER_S), "-o", str(out)]
    assert main(argv) == 0
    data = json.loads(out.read_text())
    problem = load_problem(problem_file)
    report = check_path(problem, np.array(data["configs"]))
    assert report.valid and report.goal_reached
    assert data["planner"]["name"] == "ompl:RRTConnect" and data["planner"]["range"] == 1.0
    again = tmp_path / "again.json"
    assert main([*argv[:-1], str(again)]) == 0
    assert json.loads(again.read_text())["configs"] == data["configs"]


@pytest.fixture(scope="module")
def jagged_path(room_motion: Problem) -> np.ndarray:
    """A valid, long KPIECE1 path (cost ~829 against ~300 for a good one)."""
    result = plan_ompl(room_motion, options(OmplPlanner.KPIECE1), np.random.default_rng(1))
    assert result.solved
    return result.path


@pytest.mark.parametrize("method", list(SimplifyMethod), ids=lambda m: m.value)
def test_simplifier_output_is_valid_and_not_longer(room_motion: Problem, jagged_path: np.ndarray,
                                                   method: SimplifyMethod) -> None:
    out = simplify_ompl(room_motion, jagged_path, method, max_time_s=0.5, rng=np.random.default_rng(0))
    report = check_path(room_motion, out)
    assert report.valid, report.problems
    assert report.goal_reached
    assert np.array_equal(out[0], jagged_path[0]) and np.array_equal(out[-1], jagged_path[-1])
    before = path_cost(room_motion.arm, jagged_path, Metric.JOINTS)
    assert report.cost <= before
    if method in (SimplifyMethod.REDUCE_VERTICES, SimplifyMethod.SIMPLIFY_MAX):
        assert report.cost < 0.8 * before  # these shortcut this path a lot


def test_simplify_max_is_reproducible(room_motion: Problem, jagged_path: np.ndarray) -> None:
    a = simplify_ompl(room_motion, jagged_path, SimplifyMethod.SIMPLIFY_MAX, rng=np.random.default_rng(4))
    b = simplify_ompl(room_motion, jagged_path, SimplifyMethod.SIMPLIFY_MAX, rng=np.random.default_rng(4))
    assert np.array_equal(a, b)


def test_simplifier_refuses_an_invalid_path(room_motion: Problem) -> None:
    through_wall = np.array([room_motion.start, room_motion.goal.config])
    assert not room_motion.motion.path_valid(through_wall)
    with pytest.raises(ValueError, match="not valid"):
        simplify_ompl(room_motion, through_wall, rng=np.random.default_rng(0))


def test_planning_prints_nothing_at_exit(problems_dir) -> None:
    script = (
        "import numpy as np\n"
        "from planner.files.problem_file import load_problem\n"
        "from planner.motion.ompl_backend import OmplOptions, plan_ompl, simplify_ompl\n"
        f"p = load_problem({str(problems_dir / 'room_motion.json')!r})\n"
        "r = plan_ompl(p, OmplOptions(planner='KPIECE1', max_iterations=20000, max_time_s=600),"
        " np.random.default_rng(1))\n"
        "assert r.solved, r.reason\n"
        "simplify_ompl(p, r.path, 'reduce_vertices', 0.2, np.random.default_rng(0))\n"
        "print('ok')\n"
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == "ok\n"
    assert proc.stderr == ""  # no OMPL log lines, no nanobind "leaked" report
