"""The tour's swap phase (``TourOptions.swap_*``): a run that ends on its counts gets one phase of
view swaps at its end; its path is re-checked independently against the same run without swaps."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from progress_checks import assert_ranked_progress

from planner.core.pathcheck import check_path
from planner.files.problem_file import load_problem
from planner.inspection.tour import TourOptions, plan_viewpoint_tour
from planner.inspection.view_swap import SwapOptions

ROOT = Path(__file__).resolve().parents[2]
#: Caps generous enough that only the counts bind: the swap phase is the one at the run's end
#: (between rounds it would start only in the last ``swap_share`` of the 600 s).
#: No diversified rounds (their challengers get phases of their own): the phase measured is the
#: one on the best path.
SLOW_OK = {"max_time_s": 600.0, "connect_time_s": 60.0, "smooth_time_s": 60.0, "diversify_noise": 0.0}
#: iris_like (cspace): three rounds to a 95 % target (reached, so the coverage is final and the
#: phase runs), a short phase of at most 4 passes with 10 shortcut rounds after each.
IRIS = {"max_iterations": 3, "coverage": 0.95, "swap_passes": 4, "swap_shortcut_rounds": 10, **SLOW_OK}
IRIS_SEED = 1
#: room_inspection (joints): three rounds to full coverage, the default phase.
ROOM = {"max_iterations": 3, "first_samples": 1000, "random_samples": 500, "ik_per_round": 16, **SLOW_OK}
ROOM_SEEDS = (0, 1, 2, 3)


@pytest.fixture(scope="module")
def iris():
    return load_problem(ROOT / "problems" / "iris_like.json")


@pytest.fixture(scope="module")
def room():
    return load_problem(ROOT / "problems" / "room_inspection.json")


@pytest.fixture(scope="module")
def iris_runs(iris):
    """The iris run without swaps and with the default swap share, same seed."""
    return {name: plan_viewpoint_tour(iris, TourOptions(swap_share=share, **IRIS), np.random.default_rng(IRIS_SEED))
            for name, share in (("base", 0.0), ("swapped", 0.4))}


@pytest.fixture(scope="module")
def room_runs(room):
    """Per seed, the room run without swaps and with the defaults."""
    return {seed: {name: plan_viewpoint_tour(room, TourOptions(swap_share=share, **ROOM), np.random.default_rng(seed))
                   for name, share in (("base", 0.0), ("swapped", 0.4))}
            for seed in ROOM_SEEDS}


def assert_progress_ends_at(problem, res):
    """The progress log is monotone (coverage up, or cost down at equal coverage) and its last
    entry is the returned path, by the independent checker."""
    prog = res.extra["progress"]
    assert_ranked_progress(prog)
    rep = check_path(problem, res.path)
    assert prog[-1][1] == pytest.approx(rep.coverage)
    assert prog[-1][2] == pytest.approx(rep.cost)


def test_iris_swap_phase_shortens_the_tour(iris, iris_runs):
    """Same seed with and without swaps: both valid; the swapped path sees at least as much and
    costs at least 0.5 rad less (measured 13.76 -> 12.76 rad, -1.0 rad, -7.3 %). One phase of
    2-4 passes (it ends on ``swap_patience`` = 2 idle passes or the 4 passes) with swaps."""
    base, swapped = iris_runs["base"], iris_runs["swapped"]
    rb, rs = check_path(iris, base.path), check_path(iris, swapped.path)
    assert rb.valid, rb.problems
    assert rs.valid, rs.problems
    assert rs.coverage >= rb.coverage >= 0.95
    assert set(rs.seen) >= set(rb.seen)
    assert rs.cost <= rb.cost - 0.5, (rb.cost, rs.cost)
    assert base.extra["swaps"] == {"phases": 0, "passes": 0, "swaps": 0}
    stats = swapped.extra["swaps"]
    assert stats["phases"] == 1 and 2 <= stats["passes"] <= 4 and stats["swaps"] >= 1
    np.testing.assert_array_equal(swapped.path[0], iris.start)


def test_room_swap_phase_is_never_worse(room, room_runs):
    """On the room (joints metric), per seed: both valid, the swapped path sees as much and costs
    no more, one phase ran; over the four seeds it costs at least 4 % less (measured 1801.96 ->
    1647.08, -8.6 %; per seed -24.3, -56.2, -54.1, -20.3)."""
    total = {"base": 0.0, "swapped": 0.0}
    for runs in room_runs.values():
        base, swapped = runs["base"], runs["swapped"]
        rb, rs = check_path(room, base.path), check_path(room, swapped.path)
        assert rb.valid, rb.problems
        assert rs.valid, rs.problems
        assert rs.coverage >= rb.coverage == 1.0
        assert rs.cost <= rb.cost + 1e-9
        assert base.extra["swaps"]["phases"] == 0
        stats = swapped.extra["swaps"]
        assert stats["phases"] == 1 and 2 <= stats["passes"] <= 50  # ends on 2 idle passes at the soonest
        # the raw cost stays the round path's (before its shortcut and the swaps), not lost
        assert swapped.extra["raw_cost"] is not None and swapped.extra["raw_cost"] >= rs.cost - 1e-9
        total["base"] += rb.cost
        total["swapped"] += rs.cost
    assert total["swapped"] <= 0.96 * total["base"], total


def test_progress_log_with_swaps_is_monotone(iris, room, iris_runs, room_runs):
    """The swap phase's paths enter the progress log like the rounds' (monotone, ending at the
    returned path)."""
    assert_progress_ends_at(iris, iris_runs["swapped"])
    for runs in room_runs.values():
        assert_progress_ends_at(room, runs["swapped"])


def test_swapped_runs_are_reproducible(iris, iris_runs):
    """Same seed, same counts: the same path and the same swap counts."""
    again = plan_viewpoint_tour(iris, TourOptions(**IRIS), np.random.default_rng(IRIS_SEED))
    np.testing.assert_array_equal(again.path, iris_runs["swapped"].path)
    assert again.extra["swaps"] == iris_runs["swapped"].extra["swaps"]


def test_a_phase_without_passes_is_no_phase(room, room_runs):
    """``swap_passes=0`` disables the phase: the run is the one without swaps, to the bit."""
    res = plan_viewpoint_tour(room, TourOptions(swap_passes=0, **ROOM), np.random.default_rng(ROOM_SEEDS[0]))
    assert res.extra["swaps"] == {"phases": 0, "passes": 0, "swaps": 0}
    np.testing.assert_array_equal(res.path, room_runs[ROOM_SEEDS[0]]["base"].path)


def test_one_pass_without_shortcuts(room, room_runs):
    """``swap_passes=1`` runs exactly one pass; with no shortcut rounds after it the pass's own
    legs (vias included) are the path, and they are valid and no longer than without swaps."""
    seed = ROOM_SEEDS[1]
    res = plan_viewpoint_tour(room, TourOptions(swap_passes=1, swap_shortcut_rounds=0, **ROOM),
                              np.random.default_rng(seed))
    assert res.extra["swaps"]["phases"] == 1 and res.extra["swaps"]["passes"] == 1
    rep, rb = check_path(room, res.path), check_path(room, room_runs[seed]["base"].path)
    assert rep.valid, rep.problems
    assert rep.coverage == 1.0 and rep.cost <= rb.cost + 1e-9
    assert_progress_ends_at(room, res)


@pytest.mark.parametrize("kwargs", [{"swap_share": 1.5}, {"swap_share": -0.1}, {"swap_share": math.nan},
                                    {"swap_patience": 0}, {"swap_passes": -1}, {"swap_shortcut_rounds": -1},
                                    {"swap_passes": 2.0}])
def test_bad_swap_options(kwargs):
    with pytest.raises(ValueError):
        TourOptions(**kwargs)


def test_swap_option_defaults_and_edges():
    """The documented defaults; the edges of every range are accepted."""
    o = TourOptions()
    assert (o.swap_share, o.swap_passes, o.swap_patience, o.swap_shortcut_rounds) == (0.4, 50, 1, 10)
    assert o.swap == SwapOptions()
    for kwargs in ({"swap_share": 0.0}, {"swap_share": 1.0}, {"swap_passes": 0}, {"swap_patience": 1},
                   {"swap_shortcut_rounds": 0}, {"swap": SwapOptions(max_window=1)}):
        TourOptions(**kwargs)


# --------------------------------------------------------------------------- phases between rounds
def test_phases_between_rounds_when_the_window_is_the_whole_run(iris, iris_runs):
    """``swap_share = 1``: every round that changed the best path, once the coverage is final, is
    followed by a phase (the clock plays no part, so the run stays reproducible and is not marked
    as cut by time); the path is valid and at least as good as the end-only run's."""
    opts = TourOptions(swap_share=1.0, **{**IRIS, "max_iterations": 4})  # seed 2: final after round 2, 2 phases
    a = plan_viewpoint_tour(iris, opts, np.random.default_rng(2))
    b = plan_viewpoint_tour(iris, opts, np.random.default_rng(2))
    np.testing.assert_array_equal(a.path, b.path)
    assert a.extra["swaps"]["phases"] >= 2, a.extra["swaps"]  # between rounds, then (maybe) at the end
    assert "budget_hit" not in a.extra
    rep = check_path(iris, a.path)
    assert rep.valid, rep.problems
    assert rep.coverage >= check_path(iris, iris_runs["base"].path).coverage
    assert_progress_ends_at(iris, a)


class _LateClock:
    """``time`` for the tour module whose ``perf_counter`` reads an hour late: every round lies in
    the swap window (the deadline keeps its own clock)."""

    def __init__(self, real):
        self._real = real

    def perf_counter(self):
        return self._real.perf_counter() + 3600.0


def test_a_phase_the_clock_chose_marks_the_run(iris, monkeypatch):
    """With ``swap_share < 1`` a phase between rounds starts by the clock: the result says the
    time decided (``budget_hit``), as a run cut by its time limit does."""
    import planner.inspection.tour as tour_module

    monkeypatch.setattr(tour_module, "time", _LateClock(tour_module.time))
    res = plan_viewpoint_tour(iris, TourOptions(swap_share=0.4, **IRIS), np.random.default_rng(IRIS_SEED))
    assert res.extra["swaps"]["phases"] >= 1
    assert res.extra.get("budget_hit") == "time"
    assert check_path(iris, res.path).valid


def test_a_cancel_during_a_phase_stops_it(iris, monkeypatch):
    """A cancel (a signal) during a phase's first pass ends the phase after that pass; the run
    returns its best valid path at once."""
    import planner.inspection.tour as tour_module
    from planner.core.budget import Deadline

    deadline = Deadline()
    real, calls = tour_module.swap_pass, []

    def cancelling(*args, **kwargs):
        calls.append(1)
        deadline.cancel("interrupted (test)")
        return real(*args, **kwargs)

    monkeypatch.setattr(tour_module, "swap_pass", cancelling)
    res = plan_viewpoint_tour(iris, TourOptions(swap_share=0.4, **IRIS), np.random.default_rng(IRIS_SEED), deadline)
    assert len(calls) == 1 and res.extra["swaps"]["passes"] == 1
    rep = check_path(iris, res.path)
    assert rep.valid, rep.problems
    assert_progress_ends_at(iris, res)


@pytest.mark.parametrize("swap", [{"max_window": 2}, 3, None])
def test_swap_options_must_be_swap_options(swap):
    """A mapping (or anything else) in place of :class:`SwapOptions` is refused when the options
    are made, not when a phase first reads it after every round."""
    with pytest.raises(ValueError, match="swap must be SwapOptions"):
        TourOptions(swap=swap)
