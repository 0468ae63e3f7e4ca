"""The planner registry, path files of planning results and ``planner plan``."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from planner.app.cli import main
from planner.app.registry import PlannerKind, make_options, option_names, planner_kind, run_planner
from planner.core.pathcheck import check_path
from planner.core.problem import Problem
from planner.core.result import Status
from planner.files.path_file import TIMING_FIELDS, path_file_data, read_path
from planner.files.problem_file import load_problem
from planner.motion.connect import ConnectOptions
from planner.motion.rrt import Extension, RrtOptions

REPO = Path(__file__).resolve().parents[2]
ROOM = REPO / "problems" / "room_motion.json"


# ---------------------------------------------------------------------- registry
def test_kinds_and_names() -> None:
    assert planner_kind("rrt") is PlannerKind.RRT
    assert PlannerKind.OMPL_RRT_CONNECT.is_ompl and PlannerKind.OMPL_RRT_CONNECT.ompl_name == "RRTConnect"
    assert not PlannerKind.RRT_CONNECT.is_ompl
    with pytest.raises(ValueError, match="rrt-connect"):
        planner_kind("rrt-sideways")
    with pytest.raises(ValueError):
        _ = PlannerKind.RRT.ompl_name


def test_ompl_kinds_match_the_backend() -> None:
    backend = pytest.importorskip("planner.motion.ompl_backend")
    ours = {k.ompl_name for k in PlannerKind if k.is_ompl}
    assert ours == {p.value for p in backend.OmplPlanner}
    opts = make_options("ompl:RRT", {"range": 2, "goal_bias": 0.2})
    assert opts.planner is backend.OmplPlanner.RRT and opts.range == 2.0
    assert "planner" not in option_names("ompl:RRT")


def test_make_options_builds_the_dataclass_and_converts_strings() -> None:
    opts = make_options("rrt", {"extend": "e1", "step": 1, "goal_bias": 0.2})
    assert isinstance(opts, RrtOptions)
    assert opts.extend is Extension.E1 and opts.step == 1.0 and isinstance(opts.step, float)
    assert make_options(PlannerKind.RRT_CONNECT, None) == ConnectOptions()
    assert "goal_bias" not in option_names("rrt-connect")


@pytest.mark.parametrize("kind,mapping,match", [
    ("rrt", {"stepp": 0.3}, "unknown option 'stepp'"),
    ("rrt-connect", {"goal_bias": 0.1}, "unknown option 'goal_bias'"),
    ("rrt", {"extend": "e9"}, "e1, e2"),
    ("rrt", {"step": -0.1}, "step"),
    ("rrt", {"goal_bias": "high"}, "goal_bias"),
    ("rrt", {"max_iterations": 2.5}, "integer"),
])
def test_make_options_rejects_bad_input(kind: str, mapping: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        make_options(kind, mapping)


def test_run_planner_same_seed_same_result(room_motion: Problem) -> None:
    opts = {"max_iterations": 3000, "max_time_s": math.inf}
    a = run_planner(room_motion, "rrt-connect", opts, seed=11)
    b = run_planner(room_motion, "rrt-connect", opts, seed=11)
    assert a.solved and np.array_equal(a.path, b.path)
    assert check_path(room_motion, a.path).valid


def test_run_planner_dispatches_to_ompl(room_motion: Problem) -> None:
    pytest.importorskip("ompl")
    result = run_planner(room_motion, "ompl:RRTConnect", {"max_time_s": 10.0}, seed=1)
    assert result.planner == PlannerKind.OMPL_RRT_CONNECT.value
    assert result.status is Status.SOLVED
    report = check_path(room_motion, result.path)
    assert report.valid and report.goal_reached


# ---------------------------------------------------------------------- path files
def test_path_file_data_is_json_and_identical_for_the_same_seed(room_motion: Problem) -> None:
    opts = {"max_iterations": 3000, "max_time_s": math.inf}
    a = path_file_data(run_planner(room_motion, "rrt", opts, seed=4), seed=4)
    b = path_file_data(run_planner(room_motion, "rrt", opts, seed=4), seed=4)
    json.dumps(a, allow_nan=False)
    for key in TIMING_FIELDS:
        a.pop(key, None)
        b.pop(key, None)
    assert a == b
    assert a["status"] == "solved" and a["seed"] == 4
    assert a["planner"]["name"] == "rrt" and a["planner"]["extend"] == "e2"
    assert a["planner"]["max_time_s"] is None  # infinity is not JSON
    assert {"configs", "cost", "coverage", "seen", "iterations", "tree_size", "reason"} <= set(a)


def test_path_file_data_without_a_path(room_motion: Problem) -> None:
    data = path_file_data(run_planner(room_motion, "rrt", {"max_iterations": 3}, seed=0), seed=0)
    assert data["configs"] == [] and data["cost"] is None and data["status"] == "timeout"
    json.dumps(data, allow_nan=False)


# ---------------------------------------------------------------------- planner plan
def _plan(tmp_path: Path, *args: str) -> tuple[int, dict]:
    out = tmp_path / "path.json"
    code = main(["plan", *args, "-o", str(out)])
    return code, json.loads(out.read_text()) if out.exists() else {}


@pytest.mark.slow
def test_cli_plan_writes_a_checkable_path_file(tmp_path: Path, capsys) -> None:
    code, data = _plan(tmp_path, str(ROOM), "--seed", "3", "--max-iterations", "3000")
    assert code == 0
    line = capsys.readouterr().out.strip()
    assert line.startswith("rrt-connect: solved") and "cost" in line and "\n" not in line
    problem = load_problem(ROOM)
    configs = read_path(tmp_path / "path.json", problem.arm.n_joints)
    report = check_path(problem, configs)
    assert report.valid and report.goal_reached
    assert data["cost"] == pytest.approx(report.cost)
    assert main(["check", str(ROOM), str(tmp_path / "path.json")]) == 0


@pytest.mark.slow
def test_cli_plan_same_seed_same_file(tmp_path: Path) -> None:
    args = (str(ROOM), "--planner", "rrt", "--extend", "e2", "--step", "0.8", "--goal-bias", "0.2",
            "--seed", "5", "--max-iterations", "3000")
    _, a = _plan(tmp_path, *args)
    _, b = _plan(tmp_path, *args)
    for key in TIMING_FIELDS:
        a.pop(key, None)
        b.pop(key, None)
    assert a == b
    assert a["planner"]["step"] == 0.8 and a["planner"]["goal_bias"] == 0.2


@pytest.mark.slow
def test_cli_plan_course_map(tmp_path: Path, course_maps: Path) -> None:
    code, data = _plan(tmp_path, str(course_maps / "map_mp.json"), "--seed", "1", "--max-iterations", "3000")
    assert code == 0 and data["status"] == "solved"


def test_cli_plan_unsolved_exits_1(tmp_path: Path, capsys) -> None:
    code, data = _plan(tmp_path, str(ROOM), "--planner", "rrt", "--max-iterations", "2")
    assert code == 1
    assert data["status"] == "timeout" and data["iterations"] == 2
    assert "iteration budget" in capsys.readouterr().out


@pytest.mark.parametrize("args,field", [
    (["--goal-bias", "0.1"], "--goal-bias"),          # rrt-connect has no goal bias
    (["--planner", "rrt", "--step", "-1"], "step"),
    (["--planner", "rrt", "--extend", "e3"], "--extend"),
    (["--seed", "-4"], "--seed"),
])
def test_cli_plan_bad_options_exit_2(tmp_path: Path, capsys, args: list[str], field: str) -> None:
    try:
        code = main(["plan", str(ROOM), *args, "-o", str(tmp_path / "p.json")])
    except SystemExit as exc:  # argparse rejects bad choices itself
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    assert field in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "p.json").exists()


def test_cli_plan_refuses_to_overwrite_the_problem(tmp_path: Path, capsys) -> None:
    problem = tmp_path / "room.json"
    problem.write_text(ROOM.read_text())
    before = problem.read_text()
    assert main(["plan", str(problem), "-o", str(tmp_path / "." / "room.json")]) == 2
    assert "refusing to overwrite" in capsys.readouterr().err
    assert problem.read_text() == before


def test_cli_plan_motion_planner_without_goal_exits_2(capsys) -> None:
    assert main(["plan", str(REPO / "problems" / "room_inspection.json"), "--planner", "rrt-connect"]) == 2
    assert "goal" in capsys.readouterr().err


@pytest.mark.slow
def test_cli_plan_writes_a_png(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    png = tmp_path / "plan.png"
    assert main(["plan", str(ROOM), "--seed", "2", "--max-iterations", "3000", "--plot", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_plans_on_a_saved_roadmap_and_refuses_misuse(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cluttered = str(REPO / "problems" / "cluttered_motion.json")
    roadmap, out = tmp_path / "rm.npz", tmp_path / "p.json"
    assert main(["roadmap", "build", cluttered, "-o", str(roadmap), "--seed", "1"]) == 0
    assert main(["plan", cluttered, "--planner", "prm", "--roadmap", str(roadmap), "--no-smooth",
                 "--max-iterations", "8", "-o", str(out)]) == 0
    problem = load_problem(cluttered)
    report = check_path(problem, read_path(out, problem.arm.n_joints))
    assert report.valid and report.goal_reached
    capsys.readouterr()
    assert main(["plan", str(ROOM), "--planner", "prm", "--roadmap", str(roadmap)]) == 2  # another world
    assert "another world" in capsys.readouterr().err
    assert main(["plan", cluttered, "--roadmap", str(roadmap)]) == 2  # rrt-connect has no roadmap
    assert "only prm and viewpoint-tour plan on a roadmap" in capsys.readouterr().err


def test_cli_tour_joins_its_legs_on_a_saved_roadmap(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from planner.inspection import tour

    made = []
    real = tour.PrmLegs

    def spy(problem, options=None, rng=None, roadmap=None):
        made.append(roadmap)
        return real(problem, options, rng, roadmap=roadmap)

    monkeypatch.setattr(tour, "PrmLegs", spy)
    snake = str(REPO / "problems" / "snake_inspection.json")
    roadmap, out = tmp_path / "rm.npz", tmp_path / "p.json"
    assert main(["roadmap", "build", snake, "-o", str(roadmap), "--seed", "1"]) == 0
    assert main(["plan", snake, "--roadmap", str(roadmap), "--no-smooth", "--max-iterations", "2",
                 "-o", str(out)]) in (0, 1)
    data = json.loads(out.read_text())
    assert data["extra"]["legs"] is None  # legs from outside the tour: the roadmap's
    assert len(made) == 1 and made[0] is not None and len(made[0]) > 0
    problem = load_problem(snake)
    report = check_path(problem, read_path(out, problem.arm.n_joints))
    assert report.valid and report.coverage > check_path(problem, problem.start[None]).coverage
