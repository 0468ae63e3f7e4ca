"""Viewpoint-first inspection planner: cover, tour and the whole pipeline re-checked independently."""

from __future__ import annotations

import dataclasses
import itertools
import time
from pathlib import Path

import numpy as np
import pytest

from planner.core.pathcheck import check_path
from planner.core.problem import Goal, Inspection
from planner.core.result import Status
from planner.files.problem_file import load_problem
from planner.inspection.tour import (
    MAX_VALID_BATCHES,
    TourOptions,
    _cover,
    _tour,
    _TourRun,
    _ViewpointPool,
    plan_viewpoint_tour,
)

ROOT = Path(__file__).resolve().parents[2]

#: Budgets generous enough that only the round/iteration counts bind (reproducible runs).
SLOW_OK = {"max_time_s": 600.0, "connect_time_s": 60.0, "smooth_time_s": 60.0}


@pytest.fixture(scope="module")
def room():
    return load_problem(ROOT / "problems" / "room_inspection.json")


def _open_tour_length(dist: np.ndarray, order: list[int]) -> float:
    return float(sum(dist[order[i], order[i + 1]] for i in range(len(order) - 1)))


def test_tour_is_optimal_on_small_instances():
    rng = np.random.default_rng(0)
    for _ in range(20):
        pts = rng.uniform(0, 100, size=(7, 2))
        dist = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
        order = _tour(dist)
        assert order[0] == 0 and sorted(order) == list(range(7))
        brute = min(_open_tour_length(dist, [0, *p]) for p in itertools.permutations(range(1, 7)))
        # 2-opt + or-opt is a heuristic; on 7 nodes it should be within 5 % of optimal
        assert _open_tour_length(dist, order) <= 1.05 * brute + 1e-9


def test_cover_reaches_the_needed_count(room):
    rng = np.random.default_rng(1)
    cand = _ViewpointPool(room)
    qs = rng.uniform(-np.pi, np.pi, size=(20000, 4))
    cand.add(qs[room.validity.is_valid(qs)])
    assert len(cand) > 0
    seeable = cand.seen.any(axis=0)
    start_seen = room.visibility.seen(room.start)
    chosen = _cover(cand, room.arm.joint_positions(room.start), int(seeable.sum()), start_seen, rng, noise=0.0)
    covered = cand.seen[chosen].any(axis=0) | start_seen
    assert covered.sum() == seeable.sum()
    # greedy never takes a candidate that adds nothing
    running = start_seen.copy()
    for c in chosen:
        assert (cand.seen[c] & ~running).any()
        running |= cand.seen[c]


@pytest.mark.slow
def test_full_coverage_room_checked_independently(room):
    res = plan_viewpoint_tour(room, TourOptions(improve_rounds=0, **SLOW_OK), np.random.default_rng(0))
    assert res.solved, res.reason
    rep = check_path(room, res.path)
    assert rep.valid, rep.problems
    assert rep.coverage == 1.0 == res.coverage
    assert list(res.seen) == rep.seen
    assert res.cost <= res.extra["raw_cost"] + 1e-9  # post-processing never lengthens


@pytest.mark.slow
def test_partial_coverage_and_reproducibility(room):
    opts = TourOptions(coverage=0.5, improve_rounds=0, **SLOW_OK)
    a = plan_viewpoint_tour(room, opts, np.random.default_rng(2))
    b = plan_viewpoint_tour(room, opts, np.random.default_rng(2))
    assert a.solved
    rep = check_path(room, a.path)
    assert rep.valid and rep.coverage >= 0.5
    np.testing.assert_array_equal(a.path, b.path)


def test_unseeable_points_are_reported(room):
    # a point inside the wall and one far beyond reach + range cannot be seen by any config
    pts = np.vstack((room.inspection.points[:3], [[90.0, 150.0], [298.0, 298.0]]))
    problem = dataclasses.replace(room, inspection=Inspection(points=pts))
    res = plan_viewpoint_tour(problem, TourOptions(improve_rounds=0, **SLOW_OK), np.random.default_rng(0))
    assert not res.solved
    assert 3 in res.extra["unseeable_points"]
    rep = check_path(problem, res.path)
    assert rep.valid and set(rep.seen) >= {0, 1, 2}
    assert "no viewpoint" in res.reason


@pytest.mark.parametrize("kwargs", [{"coverage": 0.0}, {"ik_per_point": 0}, {"connect_time_s": 0.0},
                                    {"max_iterations": 0}, {"random_samples": -1}])
def test_bad_options(kwargs):
    with pytest.raises(ValueError):
        TourOptions(**kwargs)


def test_no_inspection_points_is_a_failed_result():
    problem = load_problem(ROOT / "problems" / "room_motion.json")
    res = plan_viewpoint_tour(problem, TourOptions(), np.random.default_rng(0))
    assert res.status is Status.FAILED and "no inspection points" in res.reason
    assert len(res.path) == 0 and res.planner == "viewpoint-tour"


def _reject_all(problem, monkeypatch) -> list[int]:
    """Make ``problem``'s state validity reject every configuration; returns the call log
    (configurations per call)."""
    calls: list[int] = []

    def is_valid(q):
        q = np.atleast_2d(q)
        calls.append(len(q))
        return np.zeros(len(q), dtype=bool)

    monkeypatch.setattr(problem.validity, "is_valid", is_valid)
    return calls


def test_random_valid_gives_up_after_its_batch_cap(room, monkeypatch):
    problem = dataclasses.replace(room)  # its own checkers: the patch stays local
    run = _TourRun(problem, TourOptions(), np.random.default_rng(0), time.perf_counter())
    calls = _reject_all(problem, monkeypatch)
    qs = run._random_valid(10)
    assert qs.shape == (0, problem.arm.n_joints)
    assert len(calls) == MAX_VALID_BATCHES


def test_a_run_without_valid_samples_returns(room, monkeypatch):
    """No valid random state: fewer IK references, every round still ends, a result comes back."""
    problem = dataclasses.replace(room)
    calls = _reject_all(problem, monkeypatch)
    opts = TourOptions(ik_per_point=2, ik_per_round=3, random_samples=100, max_iterations=2, improve_rounds=0,
                       connect_iterations=20, smooth=False, **SLOW_OK)
    res = plan_viewpoint_tour(problem, opts, np.random.default_rng(0))
    assert res.status in (Status.SOLVED, Status.TIMEOUT)
    assert len(res.path) >= 1 and len(calls) >= MAX_VALID_BATCHES


def test_connection_sub_problems_share_the_built_checkers(room):
    b = room.start + 0.1
    sub = room.with_endpoints(room.start, Goal(position=room.arm.end_effector(b), config=b))
    assert sub.validity is room.validity and sub.motion is room.motion
    assert sub.inspection is None and sub.n_points == 0 and sub.goal.config is b
    assert sub.arm is room.arm and sub.world is room.world
