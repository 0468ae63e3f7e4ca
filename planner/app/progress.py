"""A tiny progress bar for the command line (library code never prints; the CLI owns this)."""

from __future__ import annotations

import sys
import time
from typing import TextIO

#: Shortest interval between two redraws of the bar (seconds).
REDRAW_INTERVAL_S = 0.1
#: Width of the bar itself (characters).
BAR_WIDTH = 30


class ProgressBar:
    """``label [#######.......]  12/40  30%  0:07 elapsed, ~0:16 left`` redrawn in place.

    On a terminal the line is redrawn at most every :data:`REDRAW_INTERVAL_S`; into a file or
    a pipe only the final line is written, so logs stay clean.

    Parameters
    ----------
    total
        Number of steps.
    label
        Text in front of the bar.
    stream
        Where to draw (default ``sys.stderr``).
    """

    def __init__(self, total: int, label: str = "", stream: TextIO | None = None) -> None:
        self.total = max(int(total), 0)
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.live = bool(getattr(self.stream, "isatty", lambda: False)())
        self.done = 0
        self._t0 = time.monotonic()
        self._last_draw = -float("inf")

    def __call__(self, done: int, total: int | None = None) -> None:
        """Report ``done`` steps finished (the signature experiments' ``progress`` expects)."""
        if total is not None:
            self.total = total
        self.done = done
        now = time.monotonic()
        if self.live and (now - self._last_draw >= REDRAW_INTERVAL_S or done >= self.total):
            self._last_draw = now
            self.stream.write("\r" + self.line(now - self._t0))
            self.stream.flush()

    def line(self, elapsed_s: float) -> str:
        """The bar as text after ``elapsed_s`` seconds."""
        frac = self.done / self.total if self.total else 1.0
        filled = round(BAR_WIDTH * frac)
        bar = "#" * filled + "." * (BAR_WIDTH - filled)
        text = f"{self.label} [{bar}] {self.done}/{self.total} {100 * frac:3.0f}%  {_clock(elapsed_s)} elapsed"
        if 0 < self.done < self.total:
            text += f", ~{_clock(elapsed_s * (self.total - self.done) / self.done)} left"
        return text.lstrip()

    def close(self) -> None:
        """Finish the line (and write it once when not on a terminal)."""
        if self.live:
            self.stream.write("\r" + self.line(time.monotonic() - self._t0) + "\n")
        else:
            self.stream.write(self.line(time.monotonic() - self._t0) + "\n")
        self.stream.flush()

    def __enter__(self) -> ProgressBar:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _clock(seconds: float) -> str:
    m, s = divmod(round(seconds), 60)
    h, m = divmod(m, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"
