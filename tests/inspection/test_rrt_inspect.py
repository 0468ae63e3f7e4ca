"""Inspection RRT: results re-checked with the independent checker; each option exercised."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from planner.core.pathcheck import check_path
from planner.core.result import Status
from planner.files.problem_file import load_problem
from planner.inspection.inspection_tree import InspectionTree, Rewire, bits_of, indices_of
from planner.inspection.rrt_inspect import (
    GoalBias,
    InspectionOptions,
    TargetHeuristic,
    _pick_target,
    plan_inspection,
)
from planner.motion.space_information import SpaceInformation

ROOT = Path(__file__).resolve().parents[2]
ROOM = ROOT / "problems" / "room_inspection.json"


@pytest.fixture(scope="module")
def room():
    return load_problem(ROOM)


def _recheck(problem, result):
    """Independent check (the shapely reference, not the planner's Visibility): valid path; claimed
    coverage and seen set equal the recomputed ones."""
    rep = check_path(problem, result.path, reference=True)
    assert rep.valid, rep.problems
    assert rep.coverage == pytest.approx(result.coverage)
    assert list(result.seen) == rep.seen
    new_seen = [i for step in result.extra["new_seen"] for i in step]
    assert sorted(new_seen) == rep.seen and len(new_seen) == len(set(new_seen))
    return rep


def test_bitset_round_trip():
    row = np.zeros(300, dtype=bool)
    row[[0, 7, 8, 63, 64, 299]] = True
    b = bits_of(row)
    assert indices_of(b) == [0, 7, 8, 63, 64, 299]
    assert b.bit_count() == 6


@pytest.mark.slow
def test_full_coverage_room(room):
    res = plan_inspection(room, InspectionOptions(max_iterations=4000, max_time_s=300), np.random.default_rng(3))
    assert res.solved, res.reason
    assert _recheck(room, res).coverage == 1.0


@pytest.mark.slow
def test_same_seed_same_path(room):
    opts = InspectionOptions(max_iterations=150, max_time_s=300)
    a = plan_inspection(room, opts, np.random.default_rng(3))
    b = plan_inspection(room, opts, np.random.default_rng(3))
    np.testing.assert_array_equal(a.path, b.path)
    assert (a.iterations, a.tree_size, a.extra["viewpoint_solves"]) == (b.iterations, b.tree_size,
                                                                      b.extra["viewpoint_solves"])


def test_partial_target_coverage_stops_early(room):
    res = plan_inspection(room, InspectionOptions(coverage=0.5, max_iterations=3000, max_time_s=300),
                          np.random.default_rng(1))
    assert res.solved
    rep = _recheck(room, res)
    assert rep.coverage >= 0.5
    assert res.extra["target_coverage"] == 0.5


def test_iteration_budget_is_respected_and_best_path_returned(room):
    res = plan_inspection(room, InspectionOptions(max_iterations=30, max_time_s=300), np.random.default_rng(0))
    assert res.iterations <= 30
    assert res.status.value == "timeout"
    _recheck(room, res)


@pytest.mark.slow
def test_rounds_restart_and_concatenate(room):
    with_rounds = plan_inspection(room, InspectionOptions(round_iterations=30, max_iterations=600, max_time_s=300),
                                  np.random.default_rng(2))
    assert with_rounds.extra["rounds"] > 1
    _recheck(room, with_rounds)
    no_rounds = plan_inspection(room, InspectionOptions(round_iterations=None, max_iterations=200, max_time_s=300),
                                np.random.default_rng(2))
    assert no_rounds.extra["rounds"] == 1


@pytest.mark.slow
def test_stall_reset_restarts_the_tree(room):
    res = plan_inspection(room, InspectionOptions(stall_reset_iterations=5, round_iterations=None,
                                                  max_iterations=200, max_time_s=300), np.random.default_rng(0))
    assert res.extra["resets"] >= 1
    _recheck(room, res)


@pytest.mark.slow
@pytest.mark.parametrize("cost", ["joints", "cspace"])
@pytest.mark.parametrize("variant", [Rewire.V1, Rewire.V2])
def test_rewiring_keeps_tree_bookkeeping_exact(room, variant, cost):
    """After rewiring, every vertex's seen set and cost (in the problem's metric, neighbours by
    the joints metric) equal those recomputed along its tree path."""
    room = room.with_cost(cost)
    rng = np.random.default_rng(5)
    si = SpaceInformation(room, rng)
    vis = room.visibility
    root_bits = bits_of(vis.seen(room.start))
    tree = InspectionTree(si, InspectionOptions().metric, room.start, root_bits, room.cost_metric)
    seen_of = {0: root_bits}
    moved = 0
    while len(tree) < 80:
        q = si.sampler.uniform(1)[0]
        i_near, _ = tree.tree.nearest(q)
        q_new = si.space.steer(tree.tree.configs[i_near], q, 0.5)
        if not si.motions_valid(tree.tree.configs[i_near][None], q_new[None])[0]:
            continue
        bits = bits_of(vis.seen(q_new))
        (v,) = tree.add_chain(q_new[None], i_near, [bits])
        seen_of[v] = bits
        moved += tree.rewire(v, variant, seen_of)
    assert moved > 0
    for v in range(len(tree)):
        path = tree.path_to(v)
        assert room.motion.path_valid(path)
        expect_bits = bits_of(vis.seen(path).any(axis=0))
        assert tree.bits[v] == expect_bits
        assert tree.cost[v] == pytest.approx(room.path_cost(path))
    best = max(range(len(tree)), key=lambda i: (tree.count[i], -tree.cost[i]))
    assert (tree.count[tree.best], tree.cost[tree.best]) == (tree.count[best], pytest.approx(tree.cost[best]))


@pytest.mark.slow
def test_rewired_plan_is_valid(room):
    res = plan_inspection(room, InspectionOptions(rewire=Rewire.V2, max_iterations=400, max_time_s=300),
                          np.random.default_rng(4))
    _recheck(room, res)


def test_dynamic_goal_bias_follows_success_rate():
    opts = InspectionOptions(goal_bias=0.3, bias_window=4, bias_weight=1.0, min_goal_bias=0.1, max_goal_bias=0.9)
    bias = GoalBias(opts)
    assert bias.value == 0.3
    assert bias.update(True) == 0.9  # 1/1, capped
    bias.update(False)
    assert bias.value == pytest.approx(0.5)  # 1/2
    for _ in range(4):
        bias.update(False)
    assert bias.value == 0.1  # 0/4, floored: random sampling never stops
    bias.update(True)
    assert bias.value == pytest.approx(0.25)  # window of 4: 1/4
    fixed = GoalBias(InspectionOptions(goal_bias=0.3, dynamic_goal_bias=False))
    assert fixed.update(False) == 0.3


def test_target_heuristics():
    rng = np.random.default_rng(0)
    pts = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0], [30.0, 0.0]])
    fails = np.zeros(4, dtype=int)
    seen_bits = 0b0011  # points 0 and 1 seen
    ee = np.array([0.0, 0.0])
    assert _pick_target(TargetHeuristic.NEAREST_UNSEEN, rng, pts, seen_bits, fails, ee) == 2
    picks = {_pick_target(TargetHeuristic.RANDOM_UNSEEN, rng, pts, seen_bits, fails, ee) for _ in range(50)}
    assert picks == {2, 3}
    picks = {_pick_target(TargetHeuristic.RANDOM, rng, pts, seen_bits, fails, ee) for _ in range(80)}
    assert picks == {0, 1, 2, 3}
    fails[2] = 99  # point 2 failed repeatedly: the next nearest unseen is chosen
    assert _pick_target(TargetHeuristic.NEAREST_UNSEEN, rng, pts, seen_bits, fails, ee) == 3
    assert _pick_target(TargetHeuristic.NEAREST_UNSEEN, rng, pts, 0b1111, fails, ee) is None


@pytest.mark.parametrize("kwargs", [
    {"coverage": 0.0}, {"coverage": 1.5}, {"goal_bias": -0.1}, {"min_goal_bias": 0.6, "max_goal_bias": 0.5},
    {"bias_window": 0}, {"round_iterations": 0}, {"stall_reset_iterations": 0}, {"max_iterations": 0},
    {"step": 0.0}, {"target": "closest"},
])
def test_bad_options_raise(kwargs):
    with pytest.raises(ValueError):
        InspectionOptions(**kwargs)


def test_course_map_full_coverage(course_maps):
    problem = load_problem(course_maps / "map_ip.json")
    res = plan_inspection(problem, InspectionOptions(max_iterations=4000, max_time_s=300), np.random.default_rng(7))
    assert res.solved, res.reason
    assert _recheck(problem, res).coverage == 1.0


def test_no_inspection_points_is_a_failed_result():
    problem = load_problem(ROOT / "problems" / "room_motion.json")
    res = plan_inspection(problem, InspectionOptions(), np.random.default_rng(0))
    assert res.status is Status.FAILED and "no inspection points" in res.reason
    assert len(res.path) == 0 and res.planner == "rrt-inspect"
