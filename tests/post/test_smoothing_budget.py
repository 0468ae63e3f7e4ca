"""Smoothing minimises the scene's metric, stops at its deadline with the best accepted path,
and builds each NLP once (iteration and round budgets only; nothing here is timed)."""

from __future__ import annotations

import numpy as np
import pytest

import planner.post.smoothing as smoothing
from planner.app.registry import run_planner
from planner.core.budget import Deadline
from planner.core.metrics import Metric
from planner.core.pathcheck import check_path
from planner.core.problem import Problem
from planner.post.path_nlp import NlpOptions, path_nlp
from planner.post.smoothing import SmoothOptions, smooth

#: A seed-style RRT path on the room (iteration budget: reproducible).
RRT = {"extend": "e2", "goal_bias": 0.05, "max_iterations": 20_000, "max_time_s": 60.0}
RRT_SEED = 2
#: Time caps far above need: the counts decide.
NO_CLOCK = 600.0


@pytest.fixture(scope="module")
def raw_path(room_motion: Problem) -> np.ndarray:
    result = run_planner(room_motion, "rrt", RRT, RRT_SEED)
    assert result.solved
    return result.path


def test_each_metric_is_what_gets_minimised(room_motion, raw_path):
    """The same path smoothed for ``cspace`` is shorter in ``cspace`` than smoothed for
    ``joints``, and the other way round; the report prices in the problem's metric."""
    out = {}
    for m in (Metric.JOINTS, Metric.CSPACE):
        problem = room_motion.with_cost(m)
        path, report = smooth(problem, raw_path, SmoothOptions(max_time_s=NO_CLOCK), np.random.default_rng(0))
        assert report.cost_metric is m and report.to_dict()["cost_metric"] == m.value
        assert report.cost_after == pytest.approx(check_path(problem, path).cost)
        assert report.budget_hit is None
        out[m] = path
    joints, cspace = room_motion.with_cost(Metric.JOINTS), room_motion.with_cost(Metric.CSPACE)
    assert cspace.path_cost(out[Metric.CSPACE]) < cspace.path_cost(out[Metric.JOINTS])
    assert joints.path_cost(out[Metric.JOINTS]) < joints.path_cost(out[Metric.CSPACE])


def test_a_cancelled_deadline_returns_the_input(room_motion, raw_path):
    deadline = Deadline()
    deadline.cancel()
    path, report = smooth(room_motion, raw_path, SmoothOptions(), np.random.default_rng(0), deadline=deadline)
    np.testing.assert_array_equal(path, raw_path)
    assert report.budget_hit == "time" and report.to_dict(timings=False)["budget_hit"] == "time"
    assert report.stages == ()


def test_cancel_during_the_nlp_keeps_the_best_accepted_path(monkeypatch, room_motion, raw_path):
    """Cancelled as the NLP starts: IPOPT stops at its first iteration, the polish never runs,
    and the result is valid and no longer than what the shortcut pass had accepted."""
    deadline = Deadline()
    real = smoothing.run_nlp_stage

    def cancel_first(*args, **kwargs):
        deadline.cancel()
        return real(*args, **kwargs)

    monkeypatch.setattr(smoothing, "run_nlp_stage", cancel_first)
    path, report = smooth(room_motion, raw_path, SmoothOptions(), np.random.default_rng(0), deadline=deadline)
    names = [s.name for s in report.stages]
    assert names == ["shortcut", "nlp"]
    assert report.budget_hit == "time" and report.stages[1].budget_hit
    assert "1 it" in report.stages[1].detail or "0 it" in report.stages[1].detail
    check = check_path(room_motion, path)
    assert check.valid and check.goal_reached
    assert check.cost <= report.stages[0].cost_after + 1e-9
    assert report.cost_after < report.cost_before


def test_the_solver_is_built_once_per_structure(room_motion):
    options = NlpOptions()
    a, built_a = path_nlp(room_motion, 16, (), options)
    b, built_b = path_nlp(room_motion, 16, (), options)
    c, _ = path_nlp(room_motion, 24, (), options)
    assert b is a and not built_b
    assert c is not a and c.n_waypoints == 24
    # another problem of the same arm and world (another metric) gets its own objective
    d, _ = path_nlp(room_motion.with_cost(Metric.CSPACE), 16, (), options)
    assert d is not a and d.metric is Metric.CSPACE
    # ... but the same metric through another Problem object shares the build
    e, built_e = path_nlp(room_motion.with_cost(room_motion.cost_metric), 16, (), options)
    assert e is a and not built_e
    assert built_a or a.build_time_s > 0.0
