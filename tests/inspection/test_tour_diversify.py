"""Diversified rounds (``TourOptions.diversify_noise``) and rare-point samples (``rare_*``): the
jittered construction, the viewers they add, and whole runs re-checked with the independent checker."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest
from progress_checks import assert_ranked_progress

from planner.core.budget import Deadline
from planner.core.pathcheck import check_path
from planner.files.problem_file import load_problem
from planner.inspection.cover import jitter
from planner.inspection.routing import CoverSearch, route_cover_search
from planner.inspection.tour import RARE_FROM_ROUND, TourOptions, _TourRun, plan_viewpoint_tour

ROOT = Path(__file__).resolve().parents[2]
#: Caps far above what the counts take: only the counts bind.
SLOW_OK = {"max_time_s": 600.0, "connect_time_s": 60.0, "smooth_time_s": 60.0}
#: iris_like to a 95 % target (final after two or three rounds), then diversified rounds: the
#: window is the whole run (``swap_share = 1``), so the clock plays no part; short phases.
IRIS = {"max_iterations": 5, "coverage": 0.95, "swap_share": 1.0, "swap_passes": 3, "swap_shortcut_rounds": 10,
        **SLOW_OK}
IRIS_SEED = 2


@pytest.fixture(scope="module")
def iris():
    return load_problem(ROOT / "problems" / "iris_like.json")


@pytest.fixture(scope="module")
def iris_run(iris):
    return plan_viewpoint_tour(iris, TourOptions(**IRIS), np.random.default_rng(IRIS_SEED))


# --------------------------------------------------------------------------- the jitter
def test_jitter_without_noise_is_the_score():
    score = np.array([3.0, 1.0, 0.5])
    assert jitter(score, np.random.default_rng(0), 0.0) is score
    assert jitter(score, None, 0.5) is score


def test_jitter_factors_lie_in_the_band_and_follow_the_seed():
    score = np.full(10_000, 2.0)
    out = jitter(score, np.random.default_rng(7), 0.5)
    assert out.min() >= 1.0 and out.max() <= 3.0  # 2 x [0.5, 1.5]
    assert out.std() > 0.4  # uniform over the band: std 2 * 1 / sqrt(12) = 0.58
    np.testing.assert_array_equal(out, jitter(score, np.random.default_rng(7), 0.5))


# --------------------------------------------------------------------------- jittered routes
def _instance(seed: int = 0, n: int = 60, p: int = 40):
    """Candidates in the unit square seeing random point sets; Euclidean leg costs."""
    rng = np.random.default_rng(seed)
    xy = rng.random((n, 2))
    seen = rng.random((n, p)) < 0.08
    seen[0] = False  # the start sees nothing

    def costs(rows, cols):
        return np.linalg.norm(xy[np.asarray(rows)][:, None] - xy[np.asarray(cols)][None], axis=-1)

    return seen, costs, np.arange(n)


def test_jittered_builds_cover_the_target_and_differ():
    """The jittered construction still reaches the target; over seeds it builds other tours than
    the plain construction (which is deterministic)."""
    seen, costs, cands = _instance()
    needed = int(seen.any(axis=0).sum())
    cs = CoverSearch(seen, costs, cands, needed, 0.1, 10)
    plain = cs.build()
    assert cs.build() == plain
    tours = [cs.build(rng=np.random.default_rng(s), noise=0.5) for s in range(8)]
    for tour in tours:
        assert tour[0] == 0
        assert int(cs.covered(tour).sum()) >= cs.target
    assert any(t != plain for t in tours)


def test_route_cover_search_jittered_is_reproducible_and_covers():
    seen, costs, cands = _instance(seed=3)
    needed = int(seen.any(axis=0).sum())
    a = route_cover_search(seen, costs, cands, needed, 0.1, 10, 20, rng=np.random.default_rng(5), noise=0.5)
    b = route_cover_search(seen, costs, cands, needed, 0.1, 10, 20, rng=np.random.default_rng(5), noise=0.5)
    assert a == b and a[0] == 0
    assert int(seen[a].any(axis=0).sum()) >= needed


# --------------------------------------------------------------------------- rare-point samples
def test_rare_samples_add_viewers_of_the_rare_points(iris):
    """After 300 uniform candidates, one call (from round :data:`RARE_FROM_ROUND` on) adds viewers
    of the points fewer than 30 candidates see: most such points gain viewers, and no more than
    ``rare_samples`` candidates join."""
    options = TourOptions(rare_samples=600, rare_viewers=30, **SLOW_OK)
    run = _TourRun(iris, options, np.random.default_rng(0), time.perf_counter(), Deadline.until(math.inf), None)
    run._add_uniform(300)
    before = run.pool.seen.sum(axis=0)
    rare = (before > 0) & (before < 30)
    assert rare.sum() >= 10
    size = len(run.pool)
    run._add_rare()  # the first rounds race for coverage: none yet
    assert len(run.pool) == size
    run.rounds = RARE_FROM_ROUND
    run._add_rare()
    after = run.pool.seen.sum(axis=0)
    assert 0 < len(run.pool) - size <= 600
    gained = after[rare] > before[rare]
    assert gained.mean() >= 0.8, (int(gained.sum()), int(rare.sum()))
    # every added candidate is valid and sees something (the pool's rule)
    added = run.pool.configs[size:]
    assert iris.validity.is_valid(added).all()
    assert run.pool.seen[size:].any(axis=1).all()


def test_no_rare_samples_without_budget(iris):
    run = _TourRun(iris, TourOptions(rare_samples=0, **SLOW_OK), np.random.default_rng(0), time.perf_counter(),
                   Deadline.until(math.inf), None)
    run._add_uniform(300)
    run.rounds = RARE_FROM_ROUND
    size = len(run.pool)
    run._add_rare()
    assert len(run.pool) == size


# --------------------------------------------------------------------------- whole runs
def test_diversified_rounds_run_once_the_coverage_is_final(iris, iris_run):
    """With the window the whole run, the rounds after the coverage is final are diversified;
    the path is valid (independent checker), reaches the target, starts at the start; the
    progress log is monotone in the ranking (coverage counted up to the target, then cost) and
    ends at the returned path."""
    assert iris_run.extra["diversified_rounds"] >= 1
    rep = check_path(iris, iris_run.path)
    assert rep.valid, rep.problems
    assert rep.coverage >= 0.95
    np.testing.assert_array_equal(iris_run.path[0], iris.start)
    prog = iris_run.extra["progress"]
    assert iris_run.extra["target_coverage"] == IRIS["coverage"]
    assert_ranked_progress(prog, IRIS["coverage"])  # past the target a cheaper path wins
    assert prog[-1][1] == pytest.approx(rep.coverage)
    assert prog[-1][2] == pytest.approx(rep.cost)
    assert "budget_hit" not in iris_run.extra  # the counts bound the run, not the clock


def test_diversified_runs_are_reproducible(iris, iris_run):
    again = plan_viewpoint_tour(iris, TourOptions(**IRIS), np.random.default_rng(IRIS_SEED))
    np.testing.assert_array_equal(again.path, iris_run.path)
    assert again.extra["diversified_rounds"] == iris_run.extra["diversified_rounds"]


def test_no_diversified_rounds_without_noise_or_outside_the_window(iris):
    """``diversify_noise = 0`` turns them off; so does a window the counts never reach (the
    default share of a 600 s cap): a count-bounded run keeps warm-starting its rounds."""
    for kwargs in ({**IRIS, "diversify_noise": 0.0}, {**IRIS, "swap_share": 0.4}):
        res = plan_viewpoint_tour(iris, TourOptions(**{**kwargs, "max_iterations": 4}),
                                  np.random.default_rng(IRIS_SEED))
        assert res.extra["diversified_rounds"] == 0
        assert check_path(iris, res.path).valid


def test_diversify_defaults():
    o = TourOptions()
    assert (o.diversify_noise, o.challenger_ratio, o.rare_viewers, o.rare_samples, o.rare_sigma) == (
        0.5, 1.3, 30, 600, 0.25)
    for kwargs in ({"diversify_noise": 0.0}, {"challenger_ratio": 1.0}, {"rare_samples": 0}, {"rare_viewers": 1},
                   {"rare_sigma": 0.0}):
        TourOptions(**kwargs)


@pytest.mark.parametrize("kwargs", [{"diversify_noise": -0.1}, {"diversify_noise": 1.0}, {"diversify_noise": math.nan},
                                    {"challenger_ratio": 0.9}, {"challenger_ratio": math.nan},
                                    {"rare_samples": -1}, {"rare_viewers": 0}, {"rare_sigma": -0.1},
                                    {"rare_samples": 1.5}])
def test_bad_diversify_options(kwargs):
    with pytest.raises(ValueError):
        TourOptions(**kwargs)
