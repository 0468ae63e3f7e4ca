"""The command line's progress line (tqdm) fed with grid states."""

from __future__ import annotations

import io

from planner.app.experiments import GridProgress
from planner.app.progress import ProgressBar, postfix


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_postfix_names_successes_errors_skipped_and_workers() -> None:
    assert postfix(GridProgress(10, 40, 8, 1, 0, 2)) == "ok 8, errors 1, 2 workers"
    text = postfix(GridProgress(3, 20, 3, 0, 40, 1))
    assert text == "ok 3, errors 0, 40 already recorded, 1 worker"


def test_line_has_counts_eta_and_postfix() -> None:
    bar = ProgressBar("bench", stream=io.StringIO())
    bar(GridProgress(10, 40, 9, 0, 5, 2))
    line = bar.line(elapsed_s=30.0)
    assert line.startswith("bench") and "10/40" in line and "25%" in line
    assert "00:30<01:30" in line  # elapsed < remaining at the current rate
    assert "ok 9, errors 0, 5 already recorded, 2 workers" in line


def test_pipe_gets_only_the_final_line() -> None:
    stream = io.StringIO()
    with ProgressBar("x", stream=stream) as bar:
        for i in range(4):
            bar(GridProgress(i, 3, i, 0, 0, 2))
    assert stream.getvalue().count("\n") == 1 and "3/3" in stream.getvalue()


def test_terminal_redraws_in_place() -> None:
    stream = _Tty()
    with ProgressBar("x", stream=stream) as bar:
        bar(GridProgress(0, 2, 0, 0, 0, 1))
        bar(GridProgress(1, 2, 1, 0, 0, 1))
        bar(GridProgress(2, 2, 2, 0, 0, 1))
    text = stream.getvalue()
    assert "\r" in text and text.endswith("\n") and text.count("\n") == 1
    assert "2/2" in text.rsplit("\r", 1)[-1] and "ok 2" in text.rsplit("\r", 1)[-1]
