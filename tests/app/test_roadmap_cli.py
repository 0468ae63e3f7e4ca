"""``planner roadmap build`` and ``planner plan --planner prm``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import PROBLEMS

from planner.app.cli import main
from planner.core.pathcheck import check_path
from planner.files.errors import InputError
from planner.files.problem_file import load_problem
from planner.motion.roadmap import load_roadmap

CLUTTERED = str(PROBLEMS / "cluttered_motion.json")
ROOM = str(PROBLEMS / "room_motion.json")


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_build_writes_a_loadable_roadmap(capsys, tmp_path: Path) -> None:
    out = tmp_path / "sub" / "rm.npz"
    code, text, err = run(capsys, "roadmap", "build", CLUTTERED, "-o", str(out), "--seed", "3", "--samples", "200")
    assert code == 0 and err == ""
    assert text.startswith(f"wrote {out}: ") and "metric joints" in text
    problem = load_problem(CLUTTERED)
    rm = load_roadmap(out, problem)
    assert len(rm) == int(text.split(": ")[1].split()[0])
    # the same seed gives the same roadmap
    again = tmp_path / "again.npz"
    assert run(capsys, "roadmap", "build", CLUTTERED, "-o", str(again), "--seed", "3", "--samples", "200")[0] == 0
    assert np.array_equal(load_roadmap(again, problem).nodes, rm.nodes)


def test_built_roadmap_of_another_world_is_refused(capsys, tmp_path: Path) -> None:
    out = tmp_path / "room.npz"
    assert run(capsys, "roadmap", "build", ROOM, "-o", str(out), "--samples", "100")[0] == 0
    with pytest.raises(InputError, match="another world"):
        load_roadmap(out, load_problem(CLUTTERED))


def test_certified_build(capsys, tmp_path: Path) -> None:
    out = tmp_path / "c.npz"
    code, text, _ = run(capsys, "roadmap", "build", ROOM, "-o", str(out), "--samples", "60", "--certify")
    assert code == 0
    rm = load_roadmap(out, load_problem(ROOM))
    assert f"({rm.certified_edges} certified)" in text and rm.certified_edges > 0


@pytest.mark.parametrize("argv, needle", [
    (["roadmap", "build", "missing.json", "-o", "x.npz"], "missing.json"),
    (["roadmap", "build", ROOM, "-o", "x.npz", "--batches", "0"], "--batches"),
    (["roadmap", "build", ROOM, "-o", "x.npz", "--samples", "-3"], "--samples"),
])
def test_bad_input_is_one_line_and_exit_2(capsys, tmp_path: Path, monkeypatch, argv: list[str], needle: str) -> None:
    monkeypatch.chdir(tmp_path)
    code, _, err = run(capsys, *argv)
    assert code == 2 and needle in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.npz").exists()


def test_output_is_required(capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["roadmap", "build", ROOM])
    assert exc.value.code == 2
    assert "-o" in capsys.readouterr().err


def test_plan_with_prm(capsys, tmp_path: Path) -> None:
    out = tmp_path / "path.json"
    code, _, err = run(capsys, "plan", CLUTTERED, "--planner", "prm", "--seed", "2", "--no-smooth", "-o", str(out))
    assert code == 0, err
    data = json.loads(out.read_text())
    assert data["planner"]["name"] == "prm"
    problem = load_problem(CLUTTERED)
    report = check_path(problem, np.array(data["configs"]))
    assert report.valid and report.goal_reached
