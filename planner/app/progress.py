"""The progress line of ``planner bench`` (tqdm; library code never prints, the CLI owns this).

``bench  45%|████▌     | 27/60 [00:12<00:15, 2.2run/s, ok 25, errors 0, 40 already recorded, 2 workers]``

tqdm gives the bar, the rate and the ETA; the postfix adds the successes (accepted by the
checker), the runs recorded as ``error``, the runs skipped because the output folder already
holds them, and the worker count of the runner (a Dask cluster's changes as workers join or
leave). On a terminal the line is redrawn in place; into a file or a pipe only the final line
is written, so logs stay clean.
"""

from __future__ import annotations

import sys
import time
from typing import TYPE_CHECKING, Any, TextIO

if TYPE_CHECKING:  # pragma: no cover - typing only
    from planner.app.experiments import GridProgress

#: Shortest interval between two redraws of the line (seconds).
REDRAW_INTERVAL_S = 0.1
#: Unit of the rate tqdm shows.
UNIT = "run"


def postfix(state: GridProgress) -> str:
    """``ok S, errors E[, K already recorded], W workers``."""
    parts = [f"ok {state.successes}", f"errors {state.errors}"]
    if state.skipped:
        parts.append(f"{state.skipped} already recorded")
    parts.append(f"{state.workers} worker{'s' if state.workers != 1 else ''}")
    return ", ".join(parts)


class ProgressBar:
    """A tqdm progress line fed with :class:`planner.app.experiments.GridProgress` states.

    Parameters
    ----------
    label
        Text in front of the bar.
    stream
        Where to draw (default ``sys.stderr``).
    """

    def __init__(self, label: str = "", stream: TextIO | None = None) -> None:
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.live = bool(getattr(self.stream, "isatty", lambda: False)())
        self.state: GridProgress | None = None
        self._bar: Any = None
        self._t0 = time.monotonic()

    def __call__(self, state: GridProgress) -> None:
        """Show ``state`` (the ``progress`` callback of :func:`planner.app.experiments.run_experiments`)."""
        self.state = state
        if not self.live:
            return
        from tqdm import tqdm

        if self._bar is None:
            self._bar = tqdm(total=state.total, desc=self.label, unit=UNIT, file=self.stream,
                             mininterval=REDRAW_INTERVAL_S, dynamic_ncols=True, leave=True)
        self._bar.total = state.total
        self._bar.set_postfix_str(postfix(state), refresh=False)
        self._bar.update(state.done - self._bar.n)

    def line(self, elapsed_s: float) -> str:
        """The line as text after ``elapsed_s`` seconds (what a pipe gets at the end)."""
        from tqdm import tqdm

        state = self.state
        if state is None:
            return f"{self.label}: nothing run"
        return tqdm.format_meter(state.done, state.total, elapsed_s, prefix=self.label, unit=UNIT,
                                 postfix=postfix(state), ncols=0)

    def close(self) -> None:
        """Finish the line (and write it once when not on a terminal)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        elif not self.live and self.state is not None:
            self.stream.write(self.line(time.monotonic() - self._t0) + "\n")
            self.stream.flush()

    def __enter__(self) -> ProgressBar:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
