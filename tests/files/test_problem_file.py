"""Problem files: both formats load, round trips, and every bad input is one clear error."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from planner.app.cli import main
from planner.core.arm import Arm
from planner.core.problem import DEFAULT_GOAL_TOLERANCE, Problem
from planner.files.errors import InputError
from planner.files.problem_file import load_problem, problem_from_dict, problem_to_dict

BUNDLED = ["room_motion", "room_inspection", "cluttered_motion", "snake_inspection", "iris_like"]

#: A small valid native problem; each bad case below breaks one field of it.
GOOD: dict[str, Any] = {
    "name": "tiny",
    "world": {"bounds": [0, 0, 300, 300],
              "obstacles": [[[200, 150], [260, 150], [260, 200], [200, 200]]]},
    "robot": {"links": [80, 70, 40, 40], "base": [0, 0], "base_angle": 0, "fov": 1.0, "range": 60},
    "start": [0.78, -0.78, 0, 0],
    "goal": {"config": [0.3, 0.15, 1.0, 1.1], "tolerance": 2.0},
    "inspection": {"points": [[200, 120], [250, 250]], "coverage": 0.5},
}
COURSE: dict[str, Any] = {
    "WIDTH": 300, "HEIGHT": 300,
    "OBSTACLES": [[[200, 150], [260, 150], [260, 200], [200, 200]]],
    "START": [0.78, -0.78, 0.0, 0.0],
    "GOAL": [0.3, 0.15, 1.0, 1.1],
}


def edited(base: dict[str, Any], path: str, value: Any) -> dict[str, Any]:
    """A deep copy of ``base`` with the dotted ``path`` set to ``value`` (``DELETE`` removes it)."""
    out = copy.deepcopy(base)
    *head, last = path.split(".")
    node: Any = out
    for key in head:
        node = node[int(key)] if isinstance(node, list) else node[key]
    if value is DELETE:
        del node[int(last) if isinstance(node, list) else last]
    elif isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value
    return out


DELETE = object()
NAN, INF = float("nan"), float("inf")
BOWTIE = [[0, 0], [50, 50], [50, 0], [0, 50]]

#: (id, problem dict, field named in the error)
BAD_DICTS = [
    ("top-level list", [1, 2], ""),
    ("missing world", edited(GOOD, "world", DELETE), "world"),
    ("missing start", edited(GOOD, "start", DELETE), "start"),
    ("missing links", edited(GOOD, "robot.links", DELETE), "robot.links"),
    ("missing bounds", edited(GOOD, "world.bounds", DELETE), "world.bounds"),
    ("missing inspection points", edited(GOOD, "inspection.points", DELETE), "inspection.points"),
    ("goal without config or position", edited(GOOD, "goal.config", DELETE), "goal"),
    ("unknown field", edited(GOOD, "wrld", 1), "wrld"),
    ("unknown robot field", edited(GOOD, "robot.lnks", [1]), "robot.lnks"),
    ("start is a string", edited(GOOD, "start", "0 0 0 0"), "start"),
    ("start holds a boolean", edited(GOOD, "start.0", True), "start[0]"),
    ("links is a string", edited(GOOD, "robot.links", "long"), "robot.links"),
    ("obstacles is a number", edited(GOOD, "world.obstacles", 5), "world.obstacles"),
    ("obstacle vertex is a number", edited(GOOD, "world.obstacles.0.0", 7), "world.obstacles[0][0]"),
    ("tolerance is a string", edited(GOOD, "goal.tolerance", "2"), "goal.tolerance"),
    ("self_occlusion is a number", edited(GOOD, "robot.self_occlusion", 1), "robot.self_occlusion"),
    ("name is a number", edited(GOOD, "name", 3), "name"),
    ("world is a list", edited(GOOD, "world", []), "world"),
    ("start NaN", edited(GOOD, "start.1", NAN), "start[1]"),
    ("range infinite", edited(GOOD, "robot.range", INF), "robot.range"),
    ("bounds NaN", edited(GOOD, "world.bounds.2", NAN), "world.bounds[2]"),
    ("obstacle vertex NaN", edited(GOOD, "world.obstacles.0.1.0", NAN), "world.obstacles[0][1][0]"),
    ("goal position infinite", edited(edited(GOOD, "goal.config", DELETE), "goal.position", [INF, 1]),
     "goal.position[0]"),
    ("start has 3 angles", edited(GOOD, "start", [0.78, -0.78, 0.0]), "start"),
    ("start has 5 angles", edited(GOOD, "start", [0.78, -0.78, 0.0, 0.0, 0.0]), "start"),
    ("goal config has 5 angles", edited(GOOD, "goal.config", [0.3, 0.15, 1.0, 1.1, 0]), "goal.config"),
    ("vertex with 3 coordinates", edited(GOOD, "world.obstacles.0.0", [200, 150, 0]),
     "world.obstacles[0][0]"),
    ("obstacle with 2 vertices", edited(GOOD, "world.obstacles.0", [[200, 150], [260, 150]]),
     "world.obstacles[0]"),
    ("closed ring of 2 distinct vertices",
     edited(GOOD, "world.obstacles.0", [[200, 150], [260, 150], [200, 150]]), "world.obstacles[0]"),
    ("collinear obstacle", edited(GOOD, "world.obstacles.0", [[200, 150], [230, 150], [260, 150]]),
     "world.obstacles[0]"),
    ("self-intersecting obstacle",
     edited(GOOD, "world.obstacles", [[[200, 150], [260, 150], [260, 200], [200, 200]], BOWTIE]),
     "world.obstacles[1]"),
    ("obstacle out of bounds", edited(GOOD, "world.obstacles.0.1", [301, 150]), "world.obstacles[0]"),
    ("start out of bounds", edited(GOOD, "start", [-0.5, 0, 0, 0]), "start"),
    ("start in an obstacle", edited(GOOD, "world.obstacles.0", [[180, 50], [190, 50], [190, 60], [180, 60]]),
     "start"),
    ("start folded", edited(GOOD, "start", [0.78, -0.78, math.pi, 0]), "start"),
    ("goal config invalid", edited(GOOD, "goal.config", [-0.5, 0, 0, 0]), "goal.config"),
    ("goal position out of bounds",
     edited(edited(GOOD, "goal.config", DELETE), "goal.position", [400, 10]), "goal.position"),
    ("zero link", edited(GOOD, "robot.links.1", 0), "robot.links[1]"),
    ("negative link", edited(GOOD, "robot.links.2", -40), "robot.links[2]"),
    ("no links", edited(GOOD, "robot.links", []), "robot.links"),
    ("coverage 0", edited(GOOD, "inspection.coverage", 0), "inspection.coverage"),
    ("coverage above 1", edited(GOOD, "inspection.coverage", 1.5), "inspection.coverage"),
    ("coverage negative", edited(GOOD, "inspection.coverage", -0.1), "inspection.coverage"),
    ("no inspection points", edited(GOOD, "inspection.points", []), "inspection.points"),
    ("fov 0", edited(GOOD, "robot.fov", 0), "robot.fov"),
    ("fov above a full turn", edited(GOOD, "robot.fov", 7), "robot.fov"),
    ("range 0", edited(GOOD, "robot.range", 0), "robot.range"),
    ("tolerance 0", edited(GOOD, "goal.tolerance", 0), "goal.tolerance"),
    ("resolution 0", edited(GOOD, "motion", {"resolution": 0}), "motion.resolution"),
    ("joint limits of the wrong length", edited(GOOD, "robot.joint_limits", [None]),
     "robot.joint_limits"),
    ("joint limit lo > hi", edited(GOOD, "robot.joint_limits", [[1, 0], None, None, None]),
     "robot.joint_limits[0]"),
    ("empty bounds", edited(GOOD, "world.bounds", [0, 0, 0, 300]), "world.bounds"),
    ("negative width", {**edited(GOOD, "world", {"width": -3, "height": 300})}, "world.width"),
    # the course format
    ("course: missing OBSTACLES", edited(COURSE, "OBSTACLES", DELETE), "OBSTACLES"),
    ("course: missing START", edited(COURSE, "START", DELETE), "START"),
    ("course: WIDTH is a string", edited(COURSE, "WIDTH", "300"), "WIDTH"),
    # bounds are [0, WIDTH - 1] x [0, HEIGHT - 1]: WIDTH or HEIGHT <= 1 leaves no world
    ("course: WIDTH 1", edited(COURSE, "WIDTH", 1), "WIDTH"),
    ("course: HEIGHT 1", edited(COURSE, "HEIGHT", 1), "HEIGHT"),
    ("course: WIDTH 0.5", edited(COURSE, "WIDTH", 0.5), "WIDTH"),
    ("course: START arity", edited(COURSE, "START", [0.78, -0.78]), "START"),
    ("course: GOAL NaN", edited(COURSE, "GOAL.2", NAN), "GOAL[2]"),
    ("course: GOAL invalid", edited(COURSE, "GOAL", [-0.5, 0, 0, 0]), "GOAL"),
    ("course: no GOAL nor points", edited(COURSE, "GOAL", DELETE), "GOAL"),
    ("course: unknown key", edited(COURSE, "GOAL_CONFIG", [0, 0, 0, 0]), "GOAL_CONFIG"),
    ("course: obstacle out of bounds", edited(COURSE, "OBSTACLES.0.1", [299.5, 150]), "OBSTACLES[0]"),
]


def write(tmp_path: Path, name: str, data: Any) -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(data))  # json writes NaN/Infinity literals, as some tools do
    return path


def assert_one_line_error(capsys: pytest.CaptureFixture[str], argv: list[str], path: Path,
                          field: str) -> str:
    """Run the CLI; expect exit 2 and exactly one stderr line naming ``path`` and ``field``."""
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.splitlines()
    assert len(lines) == 1, captured.err
    assert "Traceback" not in captured.err
    assert lines[0].startswith("planner: error: ")
    assert str(path) in lines[0]
    if field:
        assert f": {field}: " in lines[0]
    return lines[0]


# ---------------------------------------------------------------------- good files
def test_good_dict_loads() -> None:
    p = problem_from_dict(GOOD, source="good.json")
    assert p.name == "tiny" and p.format == "native" and p.source == "good.json"
    assert p.arm == Arm(fov=1.0)
    assert p.world.bounds == (0.0, 0.0, 300.0, 300.0) and len(p.world.obstacles) == 1
    np.testing.assert_allclose(p.goal.position, p.arm.end_effector(p.goal.config))
    assert p.goal.tolerance == 2.0
    assert p.n_points == 2 and p.inspection.coverage == 0.5


def test_defaults() -> None:
    minimal = {"world": {"width": 300, "height": 200}, "start": [0.78, -0.78, 0, 0]}
    p = problem_from_dict(minimal, default_name="minimal")
    assert p.name == "minimal"
    assert p.arm == Arm()  # the course arm
    assert p.world.bounds == (0.0, 0.0, 300.0, 200.0) and p.world.obstacles == ()
    assert p.goal is None and p.inspection is None and p.n_points == 0
    with_goal = edited(minimal, "goal", {"position": [100, 100]})
    assert problem_from_dict(with_goal).goal.tolerance == DEFAULT_GOAL_TOLERANCE == 2.0
    unlimited = edited(minimal, "robot", {"links": [80, 70, 40, 40], "range": None})
    assert problem_from_dict(unlimited).arm.range is None


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_problems_load(problems_dir: Path, name: str) -> None:
    p = load_problem(problems_dir / f"{name}.json")
    assert p.name == name and p.format == "native"
    assert p.validity.is_valid(p.start)
    assert p.goal is not None or p.inspection is not None


def test_room_problems_match_the_seed_scenario(room_motion: Problem, room_inspection: Problem) -> None:
    for p in (room_motion, room_inspection):
        assert p.world.bounds == (0.0, 0.0, 299.0, 299.0)
        assert p.arm == Arm()
        np.testing.assert_array_equal(p.start, [0.78, -0.78, 0.0, 0.0])
        (wall,) = p.world.obstacles
        assert wall[:, 0].min() == 80 and wall[:, 0].max() == 220
    np.testing.assert_array_equal(room_motion.goal.config, [0.3, 0.15, 1.0, 1.1])
    np.testing.assert_allclose(room_motion.goal.position, [111.1, 116.1], atol=0.05)
    pts = room_inspection.inspection.points
    assert len(pts) == 28
    left, right, top = pts[pts[:, 0] == 105], pts[pts[:, 0] == 195], pts[pts[:, 1] == 195]
    assert sorted(left[:, 1]) == sorted(right[:, 1]) == list(range(105, 196, 10))
    assert sorted(top[:, 0]) == list(range(105, 196, 10))


def test_course_maps_load(course_maps: Path) -> None:
    mp = load_problem(course_maps / "map_mp.json")
    assert mp.format == "course" and mp.name == "map_mp"
    assert mp.world.bounds == (0.0, 0.0, 299.0, 299.0)
    assert mp.arm == Arm()
    assert len(mp.world.obstacles) == 1 and len(mp.world.obstacles[0]) == 12
    np.testing.assert_array_equal(mp.start, [0.78, -0.78, 0.0, 0.0])
    np.testing.assert_array_equal(mp.goal.config, [0.3, 0.15, 1.0, 1.1])
    np.testing.assert_allclose(mp.goal.position, [111.1, 116.1], atol=0.05)
    assert mp.inspection is None

    ip = load_problem(course_maps / "map_ip.json")
    assert ip.format == "course" and ip.goal is None
    assert ip.n_points == 28 and ip.inspection.coverage == 1.0
    np.testing.assert_array_equal(ip.inspection.points[0], [105, 105])


def test_course_inspector_start_key() -> None:
    data = edited(edited(COURSE, "START", DELETE), "INSPECTOR_START", [0.78, -0.78, 0.0, 0.0])
    data = edited(edited(data, "GOAL", DELETE), "INSPECTION_POINTS", [[105, 105]])
    p = problem_from_dict(data)
    assert p.format == "course" and p.n_points == 1


def test_closed_and_open_obstacle_rings_load_as_the_same_polygon(tmp_path: Path) -> None:
    ring = GOOD["world"]["obstacles"][0]
    closed = edited(GOOD, "world.obstacles", [[*ring, ring[0]]])
    a = load_problem(write(tmp_path, "open.json", GOOD))
    b = load_problem(write(tmp_path, "closed.json", closed))
    assert len(b.world.obstacles[0]) == 4
    np.testing.assert_array_equal(a.world.obstacles[0], b.world.obstacles[0])
    # the course loader drops closed rings; ours keeps them
    course = problem_from_dict(edited(COURSE, "OBSTACLES", [[*ring, ring[0]]]))
    assert len(course.world.obstacles) == 1 and len(course.world.obstacles[0]) == 4
    q = np.random.default_rng(0).uniform(-math.pi, math.pi, size=(500, 4))
    np.testing.assert_array_equal(a.validity.is_valid(q), b.validity.is_valid(q))
    np.testing.assert_array_equal(a.validity.is_valid(q), course.validity.is_valid(q))


def assert_same_problem(a: Problem, b: Problem) -> None:
    assert a.name == b.name
    assert a.arm == b.arm
    assert a.world.bounds == b.world.bounds
    assert len(a.world.obstacles) == len(b.world.obstacles)
    for ra, rb in zip(a.world.obstacles, b.world.obstacles):
        np.testing.assert_array_equal(ra, rb)
    np.testing.assert_array_equal(a.start, b.start)
    assert (a.goal is None) == (b.goal is None)
    if a.goal is not None:
        np.testing.assert_array_equal(a.goal.position, b.goal.position)
        assert a.goal.tolerance == b.goal.tolerance
        assert (a.goal.config is None) == (b.goal.config is None)
        if a.goal.config is not None:
            np.testing.assert_array_equal(a.goal.config, b.goal.config)
    assert (a.inspection is None) == (b.inspection is None)
    if a.inspection is not None:
        np.testing.assert_array_equal(a.inspection.points, b.inspection.points)
        assert a.inspection.coverage == b.inspection.coverage
    assert a.motion_options == b.motion_options


@pytest.mark.parametrize("name", BUNDLED)
def test_round_trip_through_a_dict_and_json(problems_dir: Path, name: str) -> None:
    p = load_problem(problems_dir / f"{name}.json")
    data = json.loads(json.dumps(problem_to_dict(p), allow_nan=False))  # plain JSON types only
    assert_same_problem(p, problem_from_dict(data, source="again.json"))


def test_round_trip_of_course_maps_and_odd_arms(course_maps: Path) -> None:
    for f in ("map_mp.json", "map_ip.json"):
        p = load_problem(course_maps / f)
        assert_same_problem(p, problem_from_dict(json.loads(json.dumps(problem_to_dict(p)))))
    odd = edited(GOOD, "robot", {"links": [80, 70, 40, 40], "base": [1, 2], "base_angle": 0.1,
                                 "fov": 2.0, "range": None, "self_occlusion": True,
                                 "joint_limits": [[-1, 1.2], None, None, [-3, 3]]})
    odd = edited(edited(odd, "motion", {"resolution": 2.5}), "goal", {"position": [150, 100],
                                                                     "tolerance": 4})
    p = problem_from_dict(odd)
    assert_same_problem(p, problem_from_dict(json.loads(json.dumps(problem_to_dict(p)))))


def test_goal_reached(room_motion: Problem) -> None:
    g = room_motion.goal
    assert room_motion.goal_reached(g.config)
    assert not room_motion.goal_reached(room_motion.start)
    # within the tolerance of the position, not of the config
    q = g.config + np.array([0.0, 0.0, 0.0, 0.01])  # moves the end effector by 0.4
    assert room_motion.goal_reached(q)
    assert room_motion.goal_reached(np.stack([g.config, room_motion.start])).tolist() == [True, False]
    no_goal = problem_from_dict({"world": {"width": 300, "height": 300}, "start": [0.78, -0.78, 0, 0]})
    with pytest.raises(ValueError):
        no_goal.goal_reached(no_goal.start)


def test_cached_checkers_are_built_once(room_inspection: Problem) -> None:
    assert room_inspection.validity is room_inspection.validity
    assert room_inspection.motion.validity is room_inspection.validity
    assert room_inspection.visibility.n_points == 28


# ---------------------------------------------------------------------- bad files
@pytest.mark.parametrize(("data", "field"), [c[1:] for c in BAD_DICTS], ids=[c[0] for c in BAD_DICTS])
def test_bad_problem_is_one_error_naming_file_and_field(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], data: Any, field: str
) -> None:
    with pytest.raises(InputError) as info:
        problem_from_dict(data, source="bad.json")
    assert info.value.source == "bad.json" and info.value.field == field
    assert str(info.value).startswith(f"bad.json: {field}: " if field else "bad.json: ")
    path = write(tmp_path, "bad.json", data)
    with pytest.raises(InputError) as info:
        load_problem(path)
    assert info.value.field == field
    assert_one_line_error(capsys, ["info", str(path)], path, field)
    assert_one_line_error(capsys, ["check", str(path), str(path)], path, field)


@pytest.mark.parametrize(
    ("content", "why"),
    [
        (None, "cannot read file"),  # missing
        (b"{not json", "not valid JSON"),
        (b"", "not valid JSON"),
        (b"\xff\xfe\x00\x01binary", "not UTF-8 text"),
    ],
    ids=["missing", "invalid JSON", "empty", "not text"],
)
def test_unreadable_problem_files(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                  content: bytes | None, why: str) -> None:
    path = tmp_path / "problem.json"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(InputError, match=why):
        load_problem(path)
    line = assert_one_line_error(capsys, ["info", str(path)], path, "")
    assert why in line


def test_a_folder_is_not_a_problem_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert_one_line_error(capsys, ["info", str(tmp_path)], tmp_path, "")


@pytest.mark.parametrize("metric", ["joints", "cspace", "ee"])
def test_cost_field_sets_the_metric_and_round_trips(metric: str) -> None:
    p = problem_from_dict({**GOOD, "cost": metric})
    assert p.cost_metric.value == metric
    again = problem_from_dict(problem_to_dict(p))
    assert again.cost_metric is p.cost_metric
    assert ("cost" in problem_to_dict(p)) == (metric != "joints")  # the default is not written


def test_cost_defaults_to_joints() -> None:
    assert problem_from_dict(GOOD).cost_metric.value == "joints"


@pytest.mark.parametrize("bad", ["length", 3, ["cspace"], None])
def test_bad_cost_names_the_field(bad: object) -> None:
    with pytest.raises(InputError, match=r"cost: expected one of ee, joints, cspace"):
        problem_from_dict({**GOOD, "cost": bad}, source="p.json")
