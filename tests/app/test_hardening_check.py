"""``planner check`` names what is wrong: the joint and motion of a fold, the obstacle hit, and
``--json`` carries the structured fields."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from planner.app.cli import main

#: A two-link arm in an empty world: a relative joint turning through +-pi is its only way to fail.
TWO_LINKS = {
    "name": "two links",
    "world": {"bounds": [0, 0, 100, 100], "obstacles": [[[80, 80], [90, 80], [90, 90]]]},
    "robot": {"links": [10, 10], "base": [50, 50], "range": None},
    "start": [0.0, 2.9],
}


def _files(tmp_path: Path, configs: list[list[float]]) -> tuple[str, str]:
    problem, path = tmp_path / "two.json", tmp_path / "path.json"
    problem.write_text(json.dumps(TWO_LINKS))
    path.write_text(json.dumps({"configs": configs}))
    return str(problem), str(path)


@pytest.mark.parametrize("extra", [[], ["--reference"]])
def test_check_names_the_folding_joint_and_motion(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                  extra: list[str]) -> None:
    problem, path = _files(tmp_path, [[0.0, 2.9], [0.0, 1.0], [0.3, 1.0], [0.3, -2.9]])
    assert main(["check", problem, path, *extra]) == 1
    out = capsys.readouterr().out
    assert out.startswith("INVALID: motion 2 -> 3 is not valid: joint 1 folds through +-pi (links 0 and 1 fold")
    assert main(["check", problem, path, "--json", *extra]) == 1
    report = json.loads(capsys.readouterr().out)
    assert report["valid"] is False
    (issue,) = report["issues"]
    assert issue["kind"] == "fold" and issue["motion"] == [2, 3] and issue["joint"] == 1
    assert issue["links"] == [0, 1] and issue["text"] == report["problems"][0]
    assert "waypoint" not in issue and "obstacle" not in issue


def test_check_json_names_the_obstacle_and_waypoint(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # stretched along x the arm reaches (70, 50), on the triangle's edge y = x - 20
    data = dict(TWO_LINKS, world={"bounds": [0, 0, 100, 100], "obstacles": [[[65, 45], [75, 45], [75, 55]]]})
    problem, path = tmp_path / "tri.json", tmp_path / "p.json"
    problem.write_text(json.dumps(data))
    path.write_text(json.dumps([[0.0, 2.9], [0.0, 1.0], [0.0, 0.0]]))
    assert main(["check", str(problem), str(path), "--json"]) == 1
    report = json.loads(capsys.readouterr().out)
    issues = report["issues"]
    assert [i["kind"] for i in issues] == ["obstacle"]
    assert issues[0]["waypoint"] == 2 and issues[0]["obstacle"] == 0 and issues[0]["joint"] == 1
    assert issues[0]["text"] == "waypoint 2: link 1 touches obstacle 0"
