"""One deadline that flows down the stack: the command's time limit, and "stop now" on a signal.

A :class:`Deadline` is created once (by the command line from ``--time-limit``, by the pipeline,
or by a planner from its ``max_time_s`` when called alone) and handed down: every loop asks
:meth:`Deadline.expired` and every inner stage gets a share with :meth:`Deadline.within` or
:meth:`Deadline.fraction`. :meth:`Deadline.cancel` (from a signal handler) makes every share
expire at once, so one Ctrl-C stops the planner, its inner solvers and the post-processing.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field


@dataclass
class _Flag:
    """The shared "stop now" flag of a deadline and all its shares."""

    reason: str | None = None


@dataclass(frozen=True)
class Deadline:
    """A point in time (``time.perf_counter()`` seconds) plus a shared cancel flag.

    Attributes
    ----------
    at
        When the budget ends (``perf_counter`` seconds); ``inf`` for no time limit.
    """

    at: float = math.inf
    _flag: _Flag = field(default_factory=_Flag, repr=False, compare=False)

    @classmethod
    def after(cls, seconds: float) -> Deadline:
        """A deadline ``seconds`` from now (``inf`` for none)."""
        if not seconds >= 0.0:
            raise ValueError(f"a time budget must be >= 0 seconds, got {seconds}")
        return cls(time.perf_counter() + seconds)

    @classmethod
    def until(cls, at: float) -> Deadline:
        """A deadline at ``perf_counter`` time ``at``."""
        return cls(at)

    def remaining(self) -> float:
        """Seconds left (0 once expired or cancelled)."""
        if self._flag.reason is not None:
            return 0.0
        return max(0.0, self.at - time.perf_counter())

    def expired(self) -> bool:
        """Whether the time is up or the deadline was cancelled."""
        return self._flag.reason is not None or time.perf_counter() >= self.at

    def within(self, seconds: float) -> Deadline:
        """A share: at most ``seconds`` from now, never past this deadline; cancelled with it."""
        return Deadline(min(self.at, time.perf_counter() + seconds), self._flag)

    def fraction(self, share: float) -> Deadline:
        """A share of ``share`` (in (0, 1]) of the time left; no time limit stays none."""
        if not 0.0 < share <= 1.0:
            raise ValueError(f"share must be in (0, 1], got {share}")
        left = self.at - time.perf_counter()
        return Deadline(self.at if math.isinf(left) else time.perf_counter() + share * max(0.0, left), self._flag)

    def cancel(self, reason: str = "interrupted") -> None:
        """Expire this deadline and every share of it now (safe to call from a signal handler)."""
        if self._flag.reason is None:
            self._flag.reason = reason

    @property
    def cancelled(self) -> str | None:
        """The cancel reason, ``None`` while not cancelled."""
        return self._flag.reason


def resolve(deadline: Deadline | None, max_time_s: float) -> Deadline:
    """The deadline a planner runs to: the given one capped at ``max_time_s`` from now, or a new one."""
    return Deadline.after(max_time_s) if deadline is None else deadline.within(max_time_s)
