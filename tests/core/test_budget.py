"""Deadlines: shares never outlast their parent, and one cancel stops them all."""

from __future__ import annotations

import math
import time

import pytest

from planner.core.budget import Deadline, resolve


def test_no_limit_never_expires_and_shares_keep_no_limit() -> None:
    d = Deadline()
    assert not d.expired() and math.isinf(d.remaining())
    assert math.isinf(d.fraction(0.5).at) and d.within(5.0).remaining() <= 5.0


def test_shares_are_capped_by_the_parent() -> None:
    d = Deadline.after(10.0)
    assert d.within(100.0).at == d.at
    assert d.within(1.0).at < d.at
    half = d.fraction(0.5)
    assert 4.0 < half.remaining() <= 5.0


def test_an_expired_deadline_reports_zero_left() -> None:
    d = Deadline.until(time.perf_counter() - 1.0)
    assert d.expired() and d.remaining() == 0.0 and d.within(10.0).expired()


def test_cancel_expires_the_deadline_and_every_share() -> None:
    d = Deadline()
    share, subshare = d.within(60.0), d.fraction(0.5).within(3.0)
    d.cancel("interrupted (SIGINT)")
    assert d.expired() and share.expired() and subshare.expired()
    assert share.cancelled == "interrupted (SIGINT)" and share.remaining() == 0.0
    d.cancel("again")  # the first reason stays
    assert d.cancelled == "interrupted (SIGINT)"


def test_cancelling_a_share_cancels_its_parent_too() -> None:
    d = Deadline.after(60.0)
    d.within(1.0).cancel()
    assert d.expired()


def test_resolve_caps_at_the_planner_budget() -> None:
    assert resolve(None, 2.0).remaining() <= 2.0
    parent = Deadline.after(1.0)
    assert resolve(parent, 100.0).at == parent.at


@pytest.mark.parametrize("bad", [-1.0, math.nan])
def test_bad_budgets_are_refused(bad: float) -> None:
    with pytest.raises(ValueError):
        Deadline.after(bad)
    with pytest.raises(ValueError):
        Deadline().fraction(bad)


def test_progress_log_keeps_only_improvements() -> None:
    from planner.motion.run import ProgressLog

    log = ProgressLog(started=0.0)
    assert log.record(0.2, 10.0, now=0.1)
    assert not log.record(0.2, 12.0, now=0.2)   # same coverage, dearer
    assert not log.record(0.1, 1.0, now=0.3)    # less coverage, however cheap
    assert log.record(0.2, 9.0, now=0.4)        # same coverage, cheaper
    assert log.record(0.5, 30.0, now=0.5)       # more coverage, dearer
    assert log.to_list() == [[0.1, 0.2, 10.0], [0.4, 0.2, 9.0], [0.5, 0.5, 30.0]]
    motion = ProgressLog(started=0.0)
    assert motion.record(None, 5.0, now=1.0) and not motion.record(None, 6.0, now=2.0)


def test_progress_log_counts_coverage_up_to_its_target() -> None:
    from planner.motion.run import ProgressLog

    log = ProgressLog(started=0.0, target=0.9)
    assert log.record(0.5, 3.0, now=0.1)
    assert log.record(0.95, 20.0, now=0.2)      # past the target: counted as 0.9
    assert not log.record(0.99, 25.0, now=0.3)  # more points, but the target was reached: dearer loses
    assert log.record(0.9, 15.0, now=0.4)       # fewer points, still the target: cheaper wins
    assert not log.record(0.89, 1.0, now=0.5)   # below the target, however cheap
    assert log.to_list() == [[0.1, 0.5, 3.0], [0.2, 0.95, 20.0], [0.4, 0.9, 15.0]]
    assert [log.ranked(c) for c in (0.5, 0.95, None)] == [0.5, 0.9, None]
    assert ProgressLog(started=0.0).ranked(0.95) == 0.95    # no target: every point counts
