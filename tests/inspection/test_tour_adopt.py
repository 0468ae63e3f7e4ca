"""The tour's rounds: with a roadmap the best (shortcut) path's waypoints join the pool and its
motions the roadmap, and the next route starts from that path; coverage comes first."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from planner.core.budget import Deadline
from planner.core.pathcheck import check_path
from planner.files.problem_file import load_problem
from planner.inspection.candidate_roadmap import RoadmapLegs
from planner.inspection.tour import COVERAGE_FIRST_GAP, LegMode, TourOptions, _TourRun, plan_viewpoint_tour
from planner.inspection.viewpoint import ViewpointResult

ROOT = Path(__file__).resolve().parents[2]
#: Caps generous enough that only the counts bind.
SLOW_OK = {"max_time_s": 600.0, "connect_time_s": 60.0, "smooth_time_s": 60.0}
#: A few small rounds on iris_like.
SMALL = {"max_iterations": 3, "first_samples": 300, "random_samples": 200, "frontier_batches": 1,
         "ik_per_round": 4, **SLOW_OK}


@pytest.fixture(scope="module")
def iris():
    return load_problem(ROOT / "problems" / "iris_like.json")


def test_adopted_route_is_the_path_at_its_true_cost(iris):
    """``_adopt`` returns the path's seeing waypoints as pool indices (start first, in path order),
    and the roadmap then prices that route at no more than the path's cost."""
    run = _TourRun(iris, TourOptions(**SMALL), np.random.default_rng(0), 0.0, Deadline.until(1e18), None)
    run._pick_legs(1.0)
    assert isinstance(run.legs, RoadmapLegs)
    run._add_uniform(400)
    step = np.array([-0.03, 0.02, 0.02, 0.02, 0.02])
    path = run.start + np.arange(8)[:, None] * step[None, :]  # a short sweep away from the start
    assert iris.motion.motions_valid(path[:-1], path[1:]).all()
    views = iris.visibility.seen(path)
    route = run._adopt(path, views)
    assert route[0] == 0
    seeing = [k for k in range(1, len(path)) if views[k].any()]
    assert len(seeing) >= 5 and len(run.pool) > 1 + len(seeing)
    np.testing.assert_array_equal(run.pool.configs[route[1:]], path[seeing])
    order = np.asarray(route)
    legs = run._pool_costs(order[:-1], order[1:])[np.arange(len(order) - 1), np.arange(len(order) - 1)]
    assert legs.sum() <= iris.path_cost(path) + 1e-9


def test_roadmap_runs_are_reproducible_and_valid(iris):
    """Same seed, same path (counts decide); the path is valid and every round's improvement is
    in the progress log."""
    opts = TourOptions(leg_mode=LegMode.ROADMAP, **SMALL)
    a = plan_viewpoint_tour(iris, opts, np.random.default_rng(4))
    b = plan_viewpoint_tour(iris, opts, np.random.default_rng(4))
    np.testing.assert_array_equal(a.path, b.path)
    rep = check_path(iris, a.path)
    assert rep.valid, rep.problems
    assert a.extra["progress"][-1][2] == pytest.approx(rep.cost)
    assert "budget_hit" not in a.extra


def _ahead_run(iris) -> _TourRun:
    """A run whose best path is the start alone, with 400 uniform candidates (direct legs: all
    reachable) seeing far more."""
    run = _TourRun(iris, TourOptions(leg_mode=LegMode.DIRECT, **SMALL), np.random.default_rng(0), 0.0,
                   Deadline.until(1e18), None)
    run._pick_legs(1.0)
    run._offer(run.start[None], run.pool.seen[0])
    run._add_uniform(400)
    covered = run.pool.seen_by_any(allowed_only=True)
    assert (covered & ~run.best.seen).sum() > COVERAGE_FIRST_GAP * iris.n_points
    return run


def test_no_viewpoint_ik_while_the_candidates_see_what_the_best_path_misses(iris):
    """Coverage first: with reachable candidates seeing many points the best path misses, a
    round's IK step solves nothing; once the best path sees what they see, it solves."""
    run = _ahead_run(iris)
    run._add_ik()
    assert run.ik_solves == 0
    run._offer(run.start[None], run.pool.seen_by_any())  # a stand-in best path seeing all they see
    run._add_ik()
    assert run.ik_solves == SMALL["ik_per_round"]


def test_coverage_first_ends_when_a_round_gains_nothing(iris):
    """The deferral is bounded: after a round that did not raise the coverage, IK runs although
    the candidates are still ahead (e.g. their legs keep failing)."""
    run = _ahead_run(iris)
    run.last_gain = False
    run._add_ik()
    assert run.ik_solves == SMALL["ik_per_round"]


def test_the_candidate_roadmap_takes_more_neighbours_once_the_coverage_is_final(iris):
    """New candidates join the candidate roadmap by ``roadmap_neighbours`` while the coverage is
    still being collected, and by ``roadmap_final_neighbours`` from the first round it is final."""
    run = _TourRun(iris, TourOptions(roadmap_final_neighbours=17, **SMALL), np.random.default_rng(0), 0.0,
                   Deadline.until(1e18), None)
    run._pick_legs(1.0)
    legs = run.roadmap_legs
    assert isinstance(legs, RoadmapLegs) and legs.neighbours == TourOptions().roadmap_neighbours
    run._offer(run.start[None], run.pool.seen[0])
    run._add_uniform(400)
    run._reachable(run.pool.allowed())  # every candidate so far is a node
    first = legs.edges_checked, len(legs)
    run._more_candidates()  # the candidates see much more than the best path: not final
    assert legs.neighbours == TourOptions().roadmap_neighbours
    rate_before = (legs.edges_checked - first[0]) / (len(legs) - first[1])
    run._offer(run.start[None], run.pool.seen_by_any())  # a stand-in best path seeing all they see
    run.ik_tries[:] = run.options.ik_per_point  # and nothing left for IK to try: final
    assert run.coverage_final(run.best.seen)
    before = legs.edges_checked, len(legs)
    run._more_candidates()
    assert legs.neighbours == 17
    rate_after = (legs.edges_checked - before[0]) / (len(legs) - before[1])
    assert rate_after > 2 * rate_before  # edges checked per new node (each pair once)


class _RejectingSolver:
    """A viewpoint solver that rejects every point unsolved, as one whose sampling found no valid
    configuration does; with ``reason=None`` it fails every solve for another cause (a deadline)."""

    def __init__(self, reason: str | None) -> None:
        self.reason = reason

    def solve(self, target, q_ref=None, rng=None, deadline=None):
        return ViewpointResult(None, False, float("inf"), 0.0, 0, 0, "", reason=self.reason or "deadline")

    def unreachable_reason(self, target):
        return self.reason


@pytest.mark.parametrize("reason", ["no valid pool", None])
def test_points_the_solver_rejects_unsolved_count_as_unseeable(iris, reason):
    """A reason only the solver knows makes the point unseeable: it is reported, and IK does not
    try it again; a solve that merely failed leaves the point seeable."""
    run = _ahead_run(iris)
    run._offer(run.start[None], run.pool.seen_by_any())  # IK runs now (nothing ahead)
    run.__dict__["solver"] = _RejectingSolver(reason)
    todo = np.flatnonzero(~run.pool.seen_by_any(allowed_only=True) & (run.ik_tries < run.options.ik_per_point))
    unseeable_before = set(run.finish().extra["unseeable_points"])
    run._add_ik()
    assert run.ik_solves == SMALL["ik_per_round"]
    marked = [int(i) for i in todo if run.unseeable_reasons[int(i)] == "no valid pool"]
    assert len(marked) == (SMALL["ik_per_round"] if reason else 0)
    assert set(run.finish().extra["unseeable_points"]) == unseeable_before | set(marked)
