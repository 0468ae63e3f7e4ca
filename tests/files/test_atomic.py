"""The one atomic writer: outputs appear whole or not at all, with the usual mode."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from planner.files.atomic import atomic_output, write_json_atomic, write_text_atomic


def test_atomic_output_keeps_the_old_file_on_failure(tmp_path: Path) -> None:
    out = tmp_path / "x.png"
    out.write_bytes(b"old")
    with pytest.raises(RuntimeError), atomic_output(out) as tmp:
        tmp.write_bytes(b"half")
        raise RuntimeError("boom")
    assert out.read_bytes() == b"old" and list(tmp_path.iterdir()) == [out]


def test_text_and_json_replace_whole_files_with_the_usual_mode(tmp_path: Path) -> None:
    out = tmp_path / "sub" / "a.json"
    write_text_atomic(out, "first\n")
    write_json_atomic(out, {"b": [1, 2]})
    assert out.read_text() == '{\n "b": [\n  1,\n  2\n ]\n}\n'
    mask = os.umask(0)
    os.umask(mask)
    assert out.stat().st_mode & 0o777 == 0o666 & ~mask
    assert sorted(p.name for p in out.parent.iterdir()) == ["a.json"]


def test_json_refuses_non_finite_numbers_and_leaves_nothing(tmp_path: Path) -> None:
    out = tmp_path / "a.json"
    with pytest.raises(ValueError):
        write_json_atomic(out, {"x": float("nan")})
    assert list(tmp_path.iterdir()) == []
