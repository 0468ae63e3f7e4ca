"""The command line's progress bar."""

from __future__ import annotations

import io

from planner.app.progress import BAR_WIDTH, ProgressBar


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_bar_text() -> None:
    bar = ProgressBar(40, "bench", stream=io.StringIO())
    bar(10)
    line = bar.line(elapsed_s=30.0)
    assert line.startswith("bench [" + "#" * round(BAR_WIDTH / 4) + ".")
    assert "10/40  25%" in line and "0:30 elapsed" in line and "~1:30 left" in line
    bar(40)
    assert "left" not in bar.line(elapsed_s=3725.0) and "1:02:05 elapsed" in bar.line(3725.0)


def test_pipe_gets_only_the_final_line() -> None:
    stream = io.StringIO()
    with ProgressBar(3, "x", stream=stream) as bar:
        for i in range(1, 4):
            bar(i, 3)
    assert stream.getvalue().count("\n") == 1 and "3/3 100%" in stream.getvalue()


def test_terminal_redraws_in_place() -> None:
    stream = _Tty()
    with ProgressBar(2, "x", stream=stream) as bar:
        bar(1)
        bar(2)
    text = stream.getvalue()
    assert text.startswith("\r") and text.endswith("\n") and text.count("\n") == 1
    assert "2/2 100%" in text.splitlines()[-1]
