"""Inspection RRT as an anytime, deadline-bound, cancellable planner priced in the scene's metric.

Every returned path is re-checked with the independent checker; budgets are iteration counts
(the deadlines here are cancelled after a number of checks, never by the clock).
"""

from __future__ import annotations

import itertools
import threading
from pathlib import Path

import numpy as np
import pytest

from planner.core.budget import Deadline
from planner.core.metrics import Metric, path_cost
from planner.core.pathcheck import check_path
from planner.core.result import Status
from planner.files.problem_file import load_problem
from planner.inspection import rrt_inspect
from planner.inspection.rrt_inspect import InspectionOptions, plan_inspection
from planner.inspection.viewpoint import ViewpointResult, ViewpointSolver

ROOT = Path(__file__).resolve().parents[2]
ROOM = ROOT / "problems" / "room_inspection.json"
#: Far away: the runs here end on their iteration budgets or on a cancel.
NO_TIME_LIMIT_S = 300.0


@pytest.fixture(scope="module")
def room():
    return load_problem(ROOM)


def _cancel_at_iteration(mp: pytest.MonkeyPatch, deadline: Deadline, iteration: int, on_cancel=None) -> None:
    """Make the run cancel ``deadline`` when it starts iteration ``iteration`` (a known point of
    the run, not a wall-clock time); ``on_cancel()`` is called instead of cancelling when given."""
    real_iterate = rrt_inspect._InspectionRun._iterate

    def iterate(run):
        if run.iterations == iteration:
            (on_cancel or (lambda: deadline.cancel("test cancel")))()
        return real_iterate(run)

    mp.setattr(rrt_inspect._InspectionRun, "_iterate", iterate)


def _recheck(problem, result):
    """The checker's report of ``result.path``; it must be valid and agree with the result and
    with the last progress entry."""
    rep = check_path(problem, result.path, reference=True)  # shapely predicates, not the planner's code
    assert rep.valid, rep.problems
    assert rep.coverage == pytest.approx(result.coverage)
    assert rep.cost == pytest.approx(result.cost)
    _, coverage, cost = result.extra["progress"][-1]
    assert coverage == pytest.approx(rep.coverage)
    assert cost == pytest.approx(rep.cost, rel=1e-9)
    return rep


def _assert_monotone(progress):
    """Times non-decreasing; each entry more coverage, or as much at a lower cost."""
    for (t0, c0, k0), (t1, c1, k1) in itertools.pairwise(progress):
        assert t1 >= t0
        assert c1 > c0 or (c1 == pytest.approx(c0) and k1 < k0)


def test_cancel_mid_run_returns_best_path_at_once(room, monkeypatch):
    cancel_at = 150
    deadline = Deadline()
    _cancel_at_iteration(monkeypatch, deadline, cancel_at)
    res = plan_inspection(room, InspectionOptions(max_iterations=100_000, max_time_s=NO_TIME_LIMIT_S),
                          np.random.default_rng(3), deadline=deadline)
    assert res.status is Status.TIMEOUT
    assert res.reason == "stopped: test cancel"
    assert res.iterations == cancel_at  # the iteration under way finishes; no new one starts
    assert res.extra["budget_hit"] == "time"
    rep = _recheck(room, res)
    assert 0.0 < rep.coverage < 1.0 and len(res.path) > 1


def test_viewpoint_solves_take_the_runs_deadline(room, monkeypatch):
    """Every viewpoint solve gets (a share of) the run's deadline, so a cancel reaches a solve under way."""
    deadline = Deadline()
    seen = []
    real_solve = ViewpointSolver.solve

    def solve(self, target, *args, **kwargs):
        seen.append(kwargs.get("deadline"))
        return real_solve(self, target, *args, **kwargs)

    monkeypatch.setattr(ViewpointSolver, "solve", solve)
    plan_inspection(room, InspectionOptions(max_iterations=400, max_time_s=NO_TIME_LIMIT_S),
                    np.random.default_rng(3), deadline=deadline)
    assert seen and all(d is not None for d in seen)
    deadline.cancel("test cancel")
    assert all(d.expired() for d in seen)  # every solve's deadline is (a share of) the run's


def test_cancel_from_another_thread(room):
    deadline = Deadline()
    started = threading.Event()
    out = {}

    def work():
        out["res"] = plan_inspection(room, InspectionOptions(max_iterations=1_000_000, max_time_s=NO_TIME_LIMIT_S),
                                     np.random.default_rng(3), deadline=deadline)

    with pytest.MonkeyPatch.context() as mp:
        _cancel_at_iteration(mp, deadline, 20, on_cancel=started.set)
        worker = threading.Thread(target=work, daemon=True)
        worker.start()
        assert started.wait(NO_TIME_LIMIT_S)
        deadline.cancel("signal")
        worker.join(NO_TIME_LIMIT_S)
    res = out["res"]
    assert res.reason == "stopped: signal" and res.status is Status.TIMEOUT
    assert 20 <= res.iterations < 1_000_000
    _recheck(room, res)


def test_no_budget_hit_on_an_iteration_budget(room):
    res = plan_inspection(room, InspectionOptions(max_iterations=50, max_time_s=NO_TIME_LIMIT_S),
                          np.random.default_rng(0))
    assert res.reason == "iteration budget (50) used up"
    assert "budget_hit" not in res.extra


def test_progress_is_monotone_and_ends_at_the_returned_path(room):
    res = plan_inspection(room, InspectionOptions(max_iterations=3000, max_time_s=NO_TIME_LIMIT_S),
                          np.random.default_rng(2))
    assert res.solved
    progress = res.extra["progress"]
    assert len(progress) >= 3
    assert progress[0][1:] == [pytest.approx(check_path(room, room.start[None]).coverage), 0.0]
    _assert_monotone(progress)
    assert _recheck(room, res).coverage == 1.0


def test_stall_reset_without_rounds_keeps_the_best_path_so_far(room):
    """A reset throws the whole tree away (no rounds): the run still returns its best path."""
    opts = InspectionOptions(round_iterations=None, stall_reset_iterations=10, max_iterations=200,
                             max_time_s=NO_TIME_LIMIT_S)
    res = plan_inspection(room, opts, np.random.default_rng(1))
    assert res.extra["resets"] >= 2
    progress = res.extra["progress"]
    _assert_monotone(progress)
    rep = _recheck(room, res)
    assert rep.coverage == pytest.approx(max(c for _, c, _ in progress))
    assert rep.coverage > 0.0  # (the last tree, restarted at the start, has seen nothing here)


@pytest.mark.parametrize("nearest", [Metric.JOINTS, Metric.CSPACE])
def test_cost_is_the_problems_metric(room, nearest):
    """With a cspace-priced problem, the reported cost, the progress and the best path are in
    radians, whatever metric the nearest-vertex queries use."""
    problem = room.with_cost("cspace")
    opts = InspectionOptions(metric=nearest, max_iterations=400, max_time_s=NO_TIME_LIMIT_S)
    res = plan_inspection(problem, opts, np.random.default_rng(3))
    rep = _recheck(problem, res)
    assert rep.coverage > 0.0 and len(res.path) > 1
    assert res.cost_metric is Metric.CSPACE
    assert res.cost == pytest.approx(rep.cost_cspace)
    assert res.extra["progress"][-1][2] == pytest.approx(path_cost(problem.arm, res.path, Metric.CSPACE))
    assert rep.cost_cspace != pytest.approx(rep.costs["joints"])  # the two metrics really differ here


def test_same_seed_same_run_in_cspace(room):
    problem = room.with_cost("cspace")
    opts = InspectionOptions(max_iterations=200, max_time_s=NO_TIME_LIMIT_S)
    a = plan_inspection(problem, opts, np.random.default_rng(6))
    b = plan_inspection(problem, opts, np.random.default_rng(6))
    np.testing.assert_array_equal(a.path, b.path)
    assert [e[1:] for e in a.extra["progress"]] == [e[1:] for e in b.extra["progress"]]
    assert (a.iterations, a.extra["viewpoint_solves"]) == (b.iterations, b.extra["viewpoint_solves"])


def test_a_viewpoint_time_cap_that_binds_is_reported(room, monkeypatch):
    capped = ViewpointResult(None, False, np.inf, 5.0, 0, 1, "", "time budget of 5 s used up after 1 start(s)")
    monkeypatch.setattr(ViewpointSolver, "solve", lambda self, *a, **k: capped)
    res = plan_inspection(room, InspectionOptions(goal_bias=1.0, dynamic_goal_bias=False, max_iterations=5,
                                                  max_time_s=NO_TIME_LIMIT_S), np.random.default_rng(0))
    assert res.extra["viewpoint_failures"] == 5
    assert res.extra["budget_hit"] == "time"
    assert rrt_inspect.solve_hit_time(
        ViewpointResult(None, False, np.inf, 1.0, 100, 1, rrt_inspect.IPOPT_WALL_TIME_STATUS, "no viewpoint"))
    assert not rrt_inspect.solve_hit_time(
        ViewpointResult(None, False, np.inf, 1.0, 300, 3, "Maximum_Iterations_Exceeded", "no verified viewpoint"))
