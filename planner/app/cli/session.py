"""One command's time and signals: its deadline from ``--time-limit``, and Ctrl-C meaning "stop now".

The deadline counts from the start of the *process* (interpreter start included), because that
is what the user waits for. The first SIGINT or SIGTERM cancels it: the planner and the
post-processing return their best path within a fraction of a second, the command writes it
(status ``interrupted``) and exits with 128 + the signal number (130, 143). A second signal
exits at once.
"""

from __future__ import annotations

import logging
import os
import signal
import sys
import threading
import time
from types import FrameType, TracebackType

from planner.core.budget import Deadline

log = logging.getLogger(__name__)

#: Signals that mean "stop now and keep the best".
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
#: Exit status of a command stopped by signal ``s`` is this plus ``s`` (the shell's convention).
SIGNAL_EXIT_BASE = 128
#: Seconds of a ``--time-limit`` kept for writing the path file.
PATH_FILE_RESERVE_S = 0.1
#: Linux: ``/proc/self/stat`` field (1-based) holding the process start time in clock ticks.
_STAT_STARTTIME_FIELD = 22


def process_age_s() -> float:
    """Seconds since this process started (0 where the system does not tell)."""
    try:
        with open("/proc/self/stat") as fh:
            stat = fh.read()
        with open("/proc/uptime") as fh:
            uptime = float(fh.read().split()[0])
    except (OSError, ValueError):
        return 0.0
    fields = stat[stat.rindex(")") + 2:].split()  # the command name may contain spaces
    start_ticks = float(fields[_STAT_STARTTIME_FIELD - 3])
    return max(0.0, uptime - start_ticks / os.sysconf("SC_CLK_TCK"))


def command_deadline(time_limit_s: float | None, reserve_s: float = 0.0) -> Deadline:
    """The deadline of a command with ``--time-limit`` (``None``: none), counted from process
    start, minus ``reserve_s`` kept for writing the outputs."""
    if time_limit_s is None:
        return Deadline()
    started = time.perf_counter() - process_age_s()
    return Deadline.until(started + max(0.0, time_limit_s - reserve_s))


class StopOnSignal:
    """Context manager: the first stop signal cancels ``deadline``, a second exits at once.

    Attributes
    ----------
    signum
        The signal that stopped the command, ``None`` while none arrived.
    """

    def __init__(self, deadline: Deadline) -> None:
        self.deadline = deadline
        self.signum: int | None = None
        self._saved: dict[int, object] = {}

    @property
    def exit_status(self) -> int | None:
        """128 + the signal number once stopped, else ``None``."""
        return None if self.signum is None else SIGNAL_EXIT_BASE + self.signum

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.signum is not None:  # the second signal: no more waiting
            os.write(2, b"planner: stopped\n")
            os._exit(SIGNAL_EXIT_BASE + signum)
        self.signum = signum
        self.deadline.cancel(f"interrupted ({signal.Signals(signum).name})")
        os.write(2, b"planner: stopping, keeping the best path so far (again to quit now)\n")

    def __enter__(self) -> StopOnSignal:
        if threading.current_thread() is threading.main_thread():
            for s in STOP_SIGNALS:
                self._saved[s] = signal.signal(s, self._handle)
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        for s, handler in self._saved.items():
            signal.signal(s, handler)
        self._saved.clear()
        sys.stderr.flush()
