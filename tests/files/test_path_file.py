"""Path files: every accepted format, every bad one, and atomic writes."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from planner.files.atomic import write_json_atomic, write_text_atomic
from planner.files.errors import InputError
from planner.files.path_file import read_path

PATH = [[0.78, -0.78, 0.0, 0.0], [0.5, -0.2, 0.1, 0.0], [0.3, 0.15, 1.0, 1.1]]


@pytest.mark.parametrize(
    ("name", "content"),
    [
        ("ours.json", json.dumps({"configs": PATH, "cost": 1.0, "status": "solved"})),
        ("bare.json", json.dumps(PATH)),
        ("course.txt", "\n".join(", ".join(str(v) for v in row) for row in PATH) + "\n"),
        ("spaces.txt", "# a comment\n\n" + "\n".join(" ".join(str(v) for v in row) for row in PATH)),
        ("mixed", "  0.78,-0.78 0.0 0\n0.5 -0.2, 0.1,0.0\n\n0.3 0.15 1.0 1.1"),
        ("indented.json", "\n   " + json.dumps(PATH)),
    ],
)
def test_accepted_formats(tmp_path: Path, name: str, content: str) -> None:
    path = tmp_path / name
    path.write_text(content)
    got = read_path(path, 4)
    assert got.dtype == float and got.shape == (3, 4)
    np.testing.assert_array_equal(got, PATH)


def test_npy(tmp_path: Path) -> None:
    path = tmp_path / "path.npy"
    np.save(path, np.array(PATH))
    np.testing.assert_array_equal(read_path(path, 4), PATH)
    np.save(path, np.array(PATH, dtype=np.float32))
    np.testing.assert_allclose(read_path(path, 4), PATH, rtol=1e-6)
    np.save(path, np.zeros((2, 4), dtype=int))
    assert read_path(path, 4).dtype == float


def test_integers_in_json_are_angles(tmp_path: Path) -> None:
    path = tmp_path / "ints.json"
    path.write_text("[[1, 0, 0, 0]]")
    np.testing.assert_array_equal(read_path(path, 4), [[1.0, 0.0, 0.0, 0.0]])


BAD_TEXT = [
    ("missing configs", "p.json", json.dumps({"path": PATH}), "configs"),
    ("configs not a list", "p.json", json.dumps({"configs": 3}), "configs"),
    ("configs empty", "p.json", json.dumps({"configs": []}), "configs"),
    ("bare list empty", "p.json", "[]", ""),
    ("row is a number", "p.json", json.dumps([0.78, -0.78, 0.0, 0.0]), "[0]"),
    ("row holds a string", "p.json", json.dumps({"configs": [PATH[0], [0, "1", 0, 0]]}), "configs[1]"),
    ("row holds a boolean", "p.json", json.dumps([[True, 0, 0, 0]]), "[0]"),
    ("wrong arity", "p.json", json.dumps({"configs": [PATH[0], [0, 0, 0]]}), "configs[1]"),
    ("NaN", "p.json", '{"configs": [[0.78, -0.78, 0, 0], [NaN, 0, 0, 0]]}', "configs[1]"),
    ("Infinity", "p.json", "[[Infinity, 0, 0, 0]]", "[0]"),
    ("invalid JSON", "p.json", '{"configs": [[0, 0, 0, 0]', ""),
    ("text arity", "p.txt", "0.78 -0.78 0 0\n0.1 0.2 0.3\n", "line 2"),
    ("text word", "p.txt", "0.78 -0.78 0 0\n\n0.1 zero 0.3 0\n", "line 3"),
    ("text NaN", "p.txt", "nan 0 0 0\n", ""),
    ("text empty", "p.txt", "# only a comment\n\n", ""),
]


@pytest.mark.parametrize(("name", "content", "field"), [c[1:] for c in BAD_TEXT],
                         ids=[c[0] for c in BAD_TEXT])
def test_bad_path_files(tmp_path: Path, capsys: pytest.CaptureFixture[str], problems_dir: Path,
                        name: str, content: str, field: str) -> None:
    path = tmp_path / name
    path.write_text(content)
    with pytest.raises(InputError) as info:
        read_path(path, 4)
    assert info.value.source == str(path) and info.value.field == field
    assert_check_fails_with_one_line(capsys, problems_dir, path, field)


@pytest.mark.parametrize(
    ("array", "why"),
    [
        (np.zeros(4), "shape"),
        (np.zeros((3, 5)), "shape"),
        (np.zeros((0, 4)), "empty"),
        (np.array([[np.nan, 0, 0, 0]]), "finite"),
        (np.array([["a", "b", "c", "d"]]), "numbers"),
    ],
    ids=["1-D", "5 columns", "empty", "NaN", "strings"],
)
def test_bad_npy(tmp_path: Path, capsys: pytest.CaptureFixture[str], problems_dir: Path,
                 array: np.ndarray, why: str) -> None:
    path = tmp_path / "bad.npy"
    np.save(path, array)
    with pytest.raises(InputError, match=why):
        read_path(path, 4)
    assert_check_fails_with_one_line(capsys, problems_dir, path, "")


def test_unreadable_path_files(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                               problems_dir: Path) -> None:
    missing = tmp_path / "missing.json"
    with pytest.raises(InputError, match="cannot read"):
        read_path(missing, 4)
    assert_check_fails_with_one_line(capsys, problems_dir, missing, "")
    pickled = tmp_path / "object.npy"
    np.save(pickled, np.array([{"a": 1}], dtype=object), allow_pickle=True)
    with pytest.raises(InputError, match=r"\.npy"):
        read_path(pickled, 4)  # never unpickles
    binary = tmp_path / "binary.txt"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(InputError, match="not UTF-8 text"):
        read_path(binary, 4)
    assert_check_fails_with_one_line(capsys, problems_dir, binary, "")


def assert_check_fails_with_one_line(capsys: pytest.CaptureFixture[str], problems_dir: Path,
                                     path: Path, field: str) -> None:
    from planner.app.cli import main

    assert main(["check", str(problems_dir / "room_motion.json"), str(path)]) == 2
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert len(lines) == 1 and "Traceback" not in captured.err
    assert str(path) in lines[0]
    if field:
        assert f": {field}: " in lines[0]


# ---------------------------------------------------------------------- writing
def test_write_json_atomic(tmp_path: Path) -> None:
    out = tmp_path / "sub" / "out.json"
    write_json_atomic(out, {"configs": PATH, "cost": 2.5})
    assert json.loads(out.read_text()) == {"configs": PATH, "cost": 2.5}
    np.testing.assert_array_equal(read_path(out, 4), PATH)  # what we write, we read
    write_json_atomic(out, {"configs": PATH[:1]})  # replaces
    assert json.loads(out.read_text()) == {"configs": PATH[:1]}
    assert sorted(p.name for p in out.parent.iterdir()) == ["out.json"]  # no temporary left


def test_failed_write_leaves_the_old_file_alone(tmp_path: Path) -> None:
    out = tmp_path / "out.json"
    write_json_atomic(out, {"ok": True})
    with pytest.raises(ValueError):
        write_json_atomic(out, {"cost": math.nan})  # NaN is not JSON
    with pytest.raises(TypeError):
        write_json_atomic(out, {"bad": object()})
    assert json.loads(out.read_text()) == {"ok": True}
    assert [p.name for p in tmp_path.iterdir()] == ["out.json"]


def test_write_text_atomic(tmp_path: Path) -> None:
    out = tmp_path / "a.txt"
    write_text_atomic(out, "one\n")
    write_text_atomic(out, "two\n")
    assert out.read_text() == "two\n"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]
