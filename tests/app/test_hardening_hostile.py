"""Hostile input files: every one is refused with exit status 2, one line, nothing written.

Deep nesting, a file over the size limit, non-UTF-8 text, NaN/Infinity literals, duplicate keys
and numbers that overflow, as a problem file (``info``, ``check``, ``plan``) and as a path file
(``check``, ``smooth``).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import pytest

from planner.app.cli import main
from planner.files.json_input import MAX_INPUT_BYTES

PROBLEMS = Path(__file__).resolve().parents[2] / "problems"
ROOM = PROBLEMS / "room_motion.json"
#: Nesting that overflowed Python's recursion limit in the JSON decoder.
DEEP = 100_000


def _room_text() -> str:
    return ROOM.read_text()


def _with_tolerance(literal: str) -> bytes:
    text = _room_text()
    assert '"tolerance": 2.0' in text
    return text.replace('"tolerance": 2.0', f'"tolerance": {literal}').encode()


def _huge(path: Path) -> None:
    with path.open("wb") as fh:  # sparse: costs no disk
        fh.seek(MAX_INPUT_BYTES + 1)
        fh.write(b" ")


#: (id, writer of the hostile file, words the one error line must contain)
HOSTILE_PROBLEMS: list[tuple[str, Callable[[Path], None], str]] = [
    ("deep nesting", lambda p: p.write_text("[" * DEEP + "]" * DEEP), "nested too deeply"),
    ("deep inside a field", lambda p: p.write_text('{"world": ' + "[" * 40 + "]" * 40 + "}"), "nested too deeply"),
    ("over the size limit", _huge, "file too large"),
    ("latin-1 text", lambda p: p.write_bytes(_room_text().replace("room_motion", "r\u00e9m").encode("latin-1")),
     "not UTF-8"),
    ("NaN literal", lambda p: p.write_bytes(_with_tolerance("NaN")), "goal.tolerance: must be finite"),
    ("Infinity literal", lambda p: p.write_bytes(_with_tolerance("-Infinity")), "goal.tolerance: must be finite"),
    ("float overflow", lambda p: p.write_bytes(_with_tolerance("1e999")), "goal.tolerance: must be finite"),
    ("integer overflow", lambda p: p.write_bytes(_with_tolerance("1" + "0" * 400)), "overflows"),
    ("integer too large for a double", lambda p: p.write_bytes(_with_tolerance("1" + "0" * 310)),
     "goal.tolerance: number too large"),
    ("duplicate key", lambda p: p.write_bytes(_with_tolerance("2.0, \"tolerance\": 3.0")), "duplicate key"),
    # finite angles whose sum overflows forward kinematics to infinity (found by the fuzz test)
    ("huge start angles", lambda p: p.write_text(json.dumps({**json.loads(_room_text()),
                                                             "start": [0, 1e308, 1e308, 1e308]})),
     "start[1]: angle 1e+308 rad is out of range"),
]


def _assert_refused(capsys: pytest.CaptureFixture[str], argv: list[str], words: str, out_dir: Path) -> None:
    before = sorted(out_dir.iterdir())
    assert main(argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert len(lines) == 1 and "Traceback" not in captured.err, captured.err
    assert lines[0].startswith("planner: error: ") and words in lines[0]
    assert captured.out == ""
    assert sorted(out_dir.iterdir()) == before  # nothing written


@pytest.mark.parametrize(("write", "words"), [c[1:] for c in HOSTILE_PROBLEMS], ids=[c[0] for c in HOSTILE_PROBLEMS])
def test_hostile_problem_files_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                           write: Callable[[Path], None], words: str) -> None:
    bad = tmp_path / "bad.json"
    write(bad)
    out = tmp_path / "out"
    out.mkdir()
    good_path = out.parent / "path.json"
    good_path.write_text(json.dumps([json.loads(_room_text())["start"]]))
    for argv in (["info", str(bad)], ["check", str(bad), str(good_path)],
                 ["plan", str(bad), "-o", str(out / "plan.json"), "--seed", "1"]):
        _assert_refused(capsys, argv, words, out)


HOSTILE_PATHS: list[tuple[str, Callable[[Path], None], str]] = [
    ("deep nesting", lambda p: p.write_text("[" * DEEP + "]" * DEEP), "nested too deeply"),
    ("over the size limit", _huge, "file too large"),
    ("binary", lambda p: p.write_bytes(b"\xff\xfe\x00\x01"), "not UTF-8"),
    ("NaN literal", lambda p: p.write_text("[[NaN, 0, 0, 0]]"), "[0]: values must be finite"),
    ("Infinity in text", lambda p: p.write_text("inf 0 0 0\n"), "values must be finite"),
    ("float overflow", lambda p: p.write_text("[[1e999, 0, 0, 0]]"), "[0]: values must be finite"),
    ("integer overflow", lambda p: p.write_text("[[1" + "0" * 400 + ", 0, 0, 0]]"), "overflows"),
    ("duplicate key", lambda p: p.write_text('{"configs": [[0, 0, 0, 0]], "configs": []}'), "duplicate key"),
    ("huge angles", lambda p: p.write_text("[[0.78, 1e308, 1e308, 0]]"), "[0]: angle out of range"),
]


@pytest.mark.parametrize(("write", "words"), [c[1:] for c in HOSTILE_PATHS], ids=[c[0] for c in HOSTILE_PATHS])
def test_hostile_path_files_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                        write: Callable[[Path], None], words: str) -> None:
    bad = tmp_path / "bad.json"
    write(bad)
    out = tmp_path / "out"
    out.mkdir()
    for argv in (["check", str(ROOM), str(bad)],
                 ["smooth", str(ROOM), str(bad), "-o", str(out / "smooth.json")]):
        _assert_refused(capsys, argv, words, out)
