"""Shortcutting honours its time budget in every pass (counted on a fake clock, not wall time)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import planner.post.shortcut as shortcut
from planner.core.arm import Arm
from planner.core.pathcheck import check_path
from planner.core.problem import Inspection, Problem
from planner.core.world import World
from planner.post.shortcut import ShortcutOptions, shortcut_path

#: Waypoints of the sweep path.
SWEEP_WAYPOINTS = 120
#: Seconds the fake clock advances on every read.
TICK_S = 1e-3
#: Clock reads the budget allows: more than one greedy pass over the sweep takes, far fewer
#: than two.
BUDGET_TICKS = 150
#: How far (workspace units) in front of each waypoint's camera its inspection point lies.
POINT_DISTANCE = 15.0


class TickClock:
    """Stands in for the ``time`` module: every ``perf_counter()`` read advances by ``tick`` seconds."""

    def __init__(self, tick: float) -> None:
        self.tick = tick
        self.now = 0.0

    def perf_counter(self) -> float:
        self.now += self.tick
        return self.now


@pytest.fixture(scope="module")
def sweep() -> tuple[Problem, np.ndarray]:
    """A long path (joint 0 sweeps almost a full turn) in an empty world, each waypoint the only
    one to see its own inspection point: no waypoint can go, so every greedy pass steps through
    the whole path."""
    arm = Arm(links=(80.0, 70.0, 40.0, 40.0), base=(300.0, 300.0))
    path = np.tile([0.0, 0.3, 0.2, -0.2], (SWEEP_WAYPOINTS, 1))
    path[:, 0] = np.linspace(0.0, 0.98 * 2.0 * math.pi, SWEEP_WAYPOINTS)
    heading = arm.heading(path)
    points = arm.end_effector(path) + POINT_DISTANCE * np.stack((np.cos(heading), np.sin(heading)), axis=1)
    problem = Problem(name="sweep", arm=arm, world=World(bounds=(0.0, 0.0, 600.0, 600.0)), start=path[0],
                      inspection=Inspection(points=points))
    assert (problem.visibility.seen(path).sum(axis=0) == 1).all()
    assert check_path(problem, path).valid
    return problem, path


@pytest.mark.parametrize("max_rounds", [0, 5])
def test_every_pass_stops_at_the_deadline(monkeypatch, sweep, max_rounds):
    """The greedy pass after the random rounds stops at the deadline too: every greedy step and
    every round reads the clock first, so no more steps run than the budget has ticks."""
    problem, path = sweep
    evaluations = 0
    evaluate = shortcut._evaluate

    def counting(*args):
        nonlocal evaluations
        evaluations += 1
        return evaluate(*args)

    monkeypatch.setattr(shortcut, "time", TickClock(TICK_S))
    monkeypatch.setattr(shortcut, "_evaluate", counting)
    options = ShortcutOptions(max_rounds=max_rounds, max_time_s=BUDGET_TICKS * TICK_S)
    out, stats = shortcut_path(problem, path, options, np.random.default_rng(0))
    # one pass alone needs about SWEEP_WAYPOINTS steps; without the deadline the last pass would
    # add as many again
    assert SWEEP_WAYPOINTS - 2 < evaluations <= BUDGET_TICKS
    assert stats.rounds == max_rounds
    report = check_path(problem, out)
    assert report.valid, report.problems
    assert report.coverage == 1.0
    np.testing.assert_array_equal(out[[0, -1]], path[[0, -1]])


def test_ample_time_runs_both_greedy_passes(monkeypatch, sweep):
    """With time to spare the last greedy pass still runs in full."""
    problem, path = sweep
    evaluations = 0
    evaluate = shortcut._evaluate

    def counting(*args):
        nonlocal evaluations
        evaluations += 1
        return evaluate(*args)

    monkeypatch.setattr(shortcut, "time", TickClock(TICK_S))
    monkeypatch.setattr(shortcut, "_evaluate", counting)
    out, _ = shortcut_path(problem, path, ShortcutOptions(max_rounds=0, max_time_s=10 * BUDGET_TICKS * TICK_S))
    assert evaluations == 2 * (SWEEP_WAYPOINTS - 2)
    np.testing.assert_array_equal(out, path)
