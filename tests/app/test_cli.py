"""The command line: ``planner info`` and ``planner check`` (bad input: see test_problem/test_pathio)."""

from __future__ import annotations

import gc
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from planner.app.cli import console, main
from planner.core.pathcheck import check_path
from planner.files.atomic import write_json_atomic
from planner.files.problem_file import load_problem

START = [0.78, -0.78, 0.0, 0.0]
GOAL = [0.3, 0.15, 1.0, 1.1]


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def path_file(tmp_path: Path, configs: list[list[float]], name: str = "path.json") -> Path:
    path = tmp_path / name
    write_json_atomic(path, {"configs": configs})
    return path


# ---------------------------------------------------------------------- check
def test_check_course_map_motion_through_the_wall(capsys, tmp_path: Path, course_maps: Path) -> None:
    problem = str(course_maps / "map_mp.json")
    code, out, err = run(capsys, "check", problem, str(path_file(tmp_path, [START, GOAL])))
    assert code == 1 and err == ""
    assert out.startswith("INVALID: motion 0 -> 1 is not collision-free")
    assert "goal reached" in out


def test_check_course_map_staying_put(capsys, tmp_path: Path, course_maps: Path) -> None:
    problem = str(course_maps / "map_mp.json")
    code, out, err = run(capsys, "check", problem, str(path_file(tmp_path, [START, START])))
    assert code == 0 and err == ""
    assert out.startswith("valid, 2 waypoints, cost 0.0 (joints), 0.000 rad (cspace), 0.0 (ee), goal NOT reached")


def test_check_json_output(capsys, tmp_path: Path, course_maps: Path) -> None:
    problem = str(course_maps / "map_mp.json")
    code, out, _ = run(capsys, "check", problem, str(path_file(tmp_path, [START, GOAL])), "--json")
    assert code == 1
    report = json.loads(out)  # exactly one JSON object
    assert {"valid", "cost", "cost_cspace", "goal_reached", "coverage", "seen", "problems"} <= set(report)
    assert report["valid"] is False
    assert report["problems"] == ["motion 0 -> 1 is not collision-free: link 3 touches obstacle 0"]
    assert report["issues"][0]["motion"] == [0, 1] and report["issues"][0]["obstacle"] == 0
    assert report["goal_reached"] is True
    assert report["coverage"] is None and report["seen"] == []
    expected = check_path(load_problem(problem), np.array([START, GOAL]))
    assert report["cost"] == pytest.approx(expected.cost) and report["cost"] > 0
    assert report["cost_cspace"] == pytest.approx(math.sqrt(0.48**2 + 0.93**2 + 1.0 + 1.21))


def test_check_json_with_inspection_points(capsys, tmp_path: Path, problems_dir: Path) -> None:
    problem = problems_dir / "room_inspection.json"
    loaded = load_problem(problem)
    q = np.random.default_rng(0).uniform(-math.pi, math.pi, size=(200, 4))
    waypoints = np.vstack([loaded.start, q])
    code, out, _ = run(capsys, "check", str(problem), str(path_file(tmp_path, waypoints.tolist())),
                       "--json")
    report = json.loads(out)
    seen = loaded.visibility.seen(waypoints).any(axis=0)
    assert report["seen"] == np.nonzero(seen)[0].tolist() and seen.any()
    assert report["coverage"] == pytest.approx(seen.mean())
    assert report["goal_reached"] is None
    assert code == (0 if report["valid"] else 1)


def test_check_text_output_lists_every_problem(capsys, tmp_path: Path, problems_dir: Path) -> None:
    problem = str(problems_dir / "room_motion.json")
    bad = [START, [-0.5, 0.0, 0.0, 0.0], [0.78, -0.78, math.pi, 0.0]]
    code, out, _ = run(capsys, "check", problem, str(path_file(tmp_path, bad)))
    lines = out.splitlines()
    assert code == 1
    assert lines[0].startswith("INVALID: waypoint 1: joint 1 at (")
    assert lines[1] == "  also: waypoint 2: links 1 and 2 fold onto each other"


def test_check_reads_course_text_and_npy(capsys, tmp_path: Path, course_maps: Path) -> None:
    problem = str(course_maps / "map_mp.json")
    text = tmp_path / "path.txt"
    text.write_text("0.78, -0.78, 0.0, 0.0\n0.78, -0.78, 0.0, 0.0\n")
    assert run(capsys, "check", problem, str(text))[0] == 0
    npy = tmp_path / "path.npy"
    np.save(npy, np.array([START, GOAL]))
    assert run(capsys, "check", problem, str(npy))[0] == 1


def test_check_does_not_touch_its_inputs(capsys, tmp_path: Path, problems_dir: Path) -> None:
    path = path_file(tmp_path, [START, START])
    before = path.read_bytes()
    run(capsys, "check", str(problems_dir / "room_motion.json"), str(path))
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["path.json"]


# ---------------------------------------------------------------------- info
def test_info_motion_problem(capsys, problems_dir: Path) -> None:
    code, out, err = run(capsys, "info", str(problems_dir / "room_motion.json"))
    assert code == 0 and err == ""
    assert "room_motion (native format" in out
    assert "bounds [0, 299] x [0, 299], 1 obstacle(s), 12 edges" in out
    assert "4 links [80.0, 70.0, 40.0, 40.0]" in out and "reach 230" in out
    assert "fov 60.0 deg, range 60" in out
    assert f"start     {START} valid, end effector (206.9, 56.3)" in out
    assert f"goal      config {GOAL} valid, end effector (111.1, 116.1), tolerance 2" in out
    assert "inspect   none" in out


def test_info_position_goal(capsys, problems_dir: Path) -> None:
    code, out, _ = run(capsys, "info", str(problems_dir / "cluttered_motion.json"))
    assert code == 0
    assert "9 obstacle(s)" in out
    assert "goal      position (165.0, 140.0) (within reach), tolerance 2" in out


@pytest.mark.slow
@pytest.mark.parametrize("name", ["room_inspection", "snake_inspection", "iris_like"])
def test_info_inspection_problem(capsys, problems_dir: Path, name: str) -> None:
    problem = load_problem(problems_dir / f"{name}.json")
    code, out, _ = run(capsys, "info", str(problems_dir / f"{name}.json"))
    assert code == 0
    n_seen = int(problem.visibility.seen(problem.start).sum())
    target = {"iris_like": "0.975 (390 points)"}.get(name, f"1 ({problem.n_points} points)")
    assert f"inspect   {problem.n_points} points, target coverage {target}; the start sees {n_seen}" in out
    assert "goal      none" in out
    assert f"{problem.arm.n_joints} links" in out


def test_info_course_map(capsys, course_maps: Path) -> None:
    code, out, _ = run(capsys, "info", str(course_maps / "map_ip.json"))
    assert code == 0
    assert "map_ip (course format" in out
    assert "inspect   28 points" in out


# ---------------------------------------------------------------------- usage
@pytest.mark.parametrize("argv", [[], ["frobnicate"], ["info"], ["check", "a.json"],
                                  ["check", "a.json", "b.json", "--no-such-flag"]])
def test_usage_errors_exit_2_with_one_line(capsys, argv: list[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and err.startswith("planner") and ": error: " in err


def test_console_entry_point_reports_bad_input_without_traceback(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text('{"world": {"width": 300, "height": 300}, "start": [0, 0, 0]}')
    proc = subprocess.run([sys.executable, "-m", "planner", "info", str(bad)],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "Traceback" not in proc.stderr
    assert f"{bad}: start: expected 4 joint angles" in proc.stderr


def test_console_exits_with_the_commands_status_and_freezes_what_is_alive(capsys, monkeypatch,
                                                                        problems_dir: Path) -> None:
    """The console script's wrapper: ``main``'s status becomes the exit status, and the objects
    alive at the end are out of the collector's reach (the shutdown frees none of them one by one)."""
    monkeypatch.setattr(sys, "argv", ["planner", "info", str(problems_dir / "room_inspection.json")])
    gc.unfreeze()
    try:
        with pytest.raises(SystemExit) as info:
            console()
        assert info.value.code == 0
        assert gc.get_freeze_count() > 0
    finally:
        gc.unfreeze()
    assert "28 points" in capsys.readouterr().out
