"""``planner show``: pictures of a problem and path files made by other code."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from planner.app.cli import main
from planner.core.problem import Problem


def _course_text(path: Path, configs: np.ndarray) -> None:
    """A path file as the course code writes it: one configuration per line, spaces between."""
    path.write_text("".join(" ".join(f"{v:.6f}" for v in q) + "\n" for q in configs))


def test_show_draws_a_course_text_path(tmp_path: Path, room_motion: Problem,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    configs = np.array([room_motion.start, room_motion.start + 0.05])
    txt = tmp_path / "path.txt"
    _course_text(txt, configs)
    png = tmp_path / "pic" / "show.png"
    assert main(["show", str(room_motion.source), str(txt), "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert "path.txt: valid, cost" in out and "goal NOT reached" in out
    with Image.open(png) as im:
        assert im.format == "PNG" and im.size[0] > 400


def test_show_two_paths_and_an_animation(tmp_path: Path, room_motion: Problem) -> None:
    a, b = tmp_path / "a.npy", tmp_path / "b.json"
    np.save(a, np.array([room_motion.start, room_motion.start + 0.05]))
    b.write_text(json.dumps([room_motion.start.tolist(), (room_motion.start - 0.05).tolist()]))
    gif = tmp_path / "a.gif"
    assert main(["show", str(room_motion.source), str(a), str(b), "--plot", str(tmp_path / "s.png"),
                 "--gif", str(gif)]) == 0
    with Image.open(gif) as im:
        assert im.format == "GIF" and im.n_frames >= 2


@pytest.mark.parametrize(("extra", "message"), [
    ([], "give --plot PNG"),
    (["--gif", "x.gif"], "an animation needs a PATH"),
    (["--plot", "{problem}"], "refusing to overwrite the input"),
    (["--plot", "{tmp}"], "is a folder"),
])
def test_show_bad_outputs(tmp_path: Path, room_motion: Problem, capsys: pytest.CaptureFixture[str],
                          extra: list[str], message: str) -> None:
    extra = [e.format(problem=room_motion.source, tmp=tmp_path) for e in extra]
    assert main(["show", str(room_motion.source), *extra]) == 2
    assert message in capsys.readouterr().err
