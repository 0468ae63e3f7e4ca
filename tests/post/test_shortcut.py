"""Shortcutting: honours its deadline in every pass (counted on a fake deadline, not wall time),
keeps every seen point through joint-subset shortcuts, and minimises the problem's metric."""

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


class TickDeadline:
    """Stands in for a :class:`planner.core.budget.Deadline`: every ``expired()`` read advances a
    clock by ``tick`` seconds; it expires ``budget`` seconds in."""

    def __init__(self, tick: float, budget: float) -> None:
        self.tick, self.budget, self.now = tick, budget, 0.0

    def expired(self) -> bool:
        self.now += self.tick
        return self.now >= self.budget

    def within(self, seconds: float) -> TickDeadline:
        return self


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

    monkeypatch.setattr(shortcut, "_evaluate", counting)
    options = ShortcutOptions(max_rounds=max_rounds)
    out, stats = shortcut_path(problem, path, options, np.random.default_rng(0),
                               deadline=TickDeadline(TICK_S, BUDGET_TICKS * TICK_S))
    # one pass alone needs about SWEEP_WAYPOINTS steps; without the deadline the last pass would
    # add as many again
    assert SWEEP_WAYPOINTS - 2 < evaluations <= BUDGET_TICKS
    assert stats.rounds == max_rounds
    assert stats.budget_hit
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

    monkeypatch.setattr(shortcut, "_evaluate", counting)
    out, stats = shortcut_path(problem, path, ShortcutOptions(max_rounds=0),
                               deadline=TickDeadline(TICK_S, 10 * BUDGET_TICKS * TICK_S))
    assert evaluations == 2 * (SWEEP_WAYPOINTS - 2)
    assert not stats.budget_hit
    np.testing.assert_array_equal(out, path)


# ---------------------------------------------------------------------- joint-subset shortcuts
@pytest.fixture(scope="module")
def detour() -> tuple[Problem, np.ndarray]:
    """Joint 0 turns steadily while the last joint detours out and back; only the waypoint at the
    top of the detour sees the one inspection point, so straightening the last joint (a
    joint-subset shortcut, the big gain here) would lose it."""
    arm = Arm(links=(80.0, 70.0, 40.0, 40.0), base=(300.0, 300.0))
    path = np.zeros((7, 4))
    path[:, 0] = np.linspace(0.0, 0.6, 7)
    path[:, 1] = 0.3
    path[:, 3] = [0.0, 0.5, 1.0, 1.4, 1.0, 0.5, 0.0]
    heading = float(arm.heading(path[3]))
    point = arm.end_effector(path[3]) + POINT_DISTANCE * np.array([math.cos(heading), math.sin(heading)])
    problem = Problem(name="detour", arm=arm, world=World(bounds=(0.0, 0.0, 600.0, 600.0)), start=path[0],
                      inspection=Inspection(points=point[None]))
    assert problem.visibility.seen(path)[:, 0].tolist() == [False, False, False, True, False, False, False]
    return problem, path


PARTIAL_ONLY = ShortcutOptions(max_rounds=40, patience=40, partial_share=1.0, greedy=False)


def test_joint_subset_shortcuts_keep_the_only_view(detour):
    """Partial shortcuts alone (no greedy, no full shortcuts) shorten the path but never lose the
    point only the detour's top waypoint sees. (Mutation check: with the coverage tests in
    ``_evaluate`` and ``_select`` disabled this fails: the last joint is straightened.)"""
    problem, path = detour
    out, stats = shortcut_path(problem, path, PARTIAL_ONLY, np.random.default_rng(3))
    report = check_path(problem, out)
    assert report.valid and report.coverage == 1.0
    assert stats.accepted > 0
    assert report.cost < check_path(problem, path).cost


def test_select_refuses_a_set_of_edits_that_together_lose_a_point(detour):
    """Two disjoint edits, each keeping the point on its own (the other seer remains), that
    together drop both waypoints seeing it: ``_select`` takes only the better one. (Mutation
    check: without the coverage test in ``_select`` it takes both.)"""
    problem, path = detour
    path = path.copy()
    path[5] = path[3]                           # waypoints 3 and 5 see the point
    w = shortcut._WorkPath(problem, path)
    assert np.nonzero(w.seen[:, 0])[0].tolist() == [3, 5]
    a = np.array([2, 4])                        # drop waypoint 3; drop waypoint 5
    cand = shortcut._full_candidates(w, a, np.zeros(2), a + 1, np.ones(2))
    cand.seen = shortcut._seen(problem, cand.new)
    chosen = shortcut._select(w, cand, np.array([2.0, 1.0]), np.array([True, True]))
    assert chosen == [0]

