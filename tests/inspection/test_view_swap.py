"""View swaps (:mod:`planner.inspection.view_swap`): every pass's output re-checked independently
(valid motions, never longer, never seeing less, the start kept), on constructed detours and on
real tour paths of iris_like (cspace metric, self-occlusion)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from planner.core.metrics import distance
from planner.core.pathcheck import check_path
from planner.core.problem import Inspection
from planner.files.problem_file import load_problem
from planner.inspection.tour import TourOptions, plan_viewpoint_tour
from planner.inspection.view_swap import SwapOptions, SwapStats, leg_costs, swap_pass
from planner.motion.space import JointSpace

ROOT = Path(__file__).resolve().parents[2]
#: Caps generous enough that only the counts bind (reproducible runs).
SLOW_OK = {"max_time_s": 600.0, "connect_time_s": 60.0, "smooth_time_s": 60.0}
#: Two tour rounds without swaps: a covering path with detours left in it.
TOUR = TourOptions(max_iterations=2, swap_share=0.0, **SLOW_OK)
#: Only the given candidates replace a window (no local samples).
POOL_ONLY = SwapOptions(local_samples=0)


@pytest.fixture(scope="module")
def iris():
    return load_problem(ROOT / "problems" / "iris_like.json")


@pytest.fixture(scope="module")
def near_start(iris):
    """Valid samples about the start whose direct motions from and back to the start are both valid,
    what each sees beyond what the start sees ``(R, P)``, and their cost from the start."""
    s = iris.start
    q = JointSpace(iris.arm).sampler(np.random.default_rng(0)).gaussian(s, 0.5, 3000)
    q = q[iris.validity.is_valid(q)]
    ok = iris.motion.motions_valid(np.broadcast_to(s, q.shape), q)
    ok[ok] = iris.motion.motions_valid(q[ok], np.broadcast_to(s, (int(ok.sum()), len(s))))
    reach = q[ok]
    assert len(reach) >= 40
    views = iris.visibility.seen(reach) & ~iris.visibility.seen(s)
    return reach, views, distance(iris.arm, s, reach, iris.cost_metric)


@pytest.fixture(scope="module")
def candidates(iris):
    """Valid uniform samples (about 2000) and what each sees: a tour-like pool."""
    q = JointSpace(iris.arm).sampler(np.random.default_rng(42)).uniform(6000)
    q = q[iris.validity.is_valid(q)]
    return q, iris.visibility.seen(q)


@pytest.fixture(scope="module")
def tours(iris):
    """Tour paths (seed -> waypoints) of two rounds without swaps."""
    return {seed: plan_viewpoint_tour(iris, TOUR, np.random.default_rng(seed)).path for seed in (0, 1, 2)}


def only_points(problem, idx):
    """``problem`` with just the inspection points ``idx`` (visibility per point is unchanged)."""
    return dataclasses.replace(problem, inspection=Inspection(points=problem.inspection.points[list(idx)]))


def detour(iris, near_start):
    """A point ``X`` the start does not see, a near view ``N`` and a far view ``F`` of it (both
    reachable from the start directly, both ways): the sub-problem with ``X`` alone, ``N``, ``F``."""
    reach, views, d = near_start
    x = int(views.sum(axis=0).argmax())
    seeing = np.nonzero(views[:, x])[0]
    n, f = seeing[d[seeing].argmin()], seeing[d[seeing].argmax()]
    assert d[f] > 2.0 * d[n]  # the far view is a real detour
    return only_points(iris, [x]), reach[n], reach[f]


def assert_pass_ok(problem, before, after, stats):
    """The guarantees of one pass, by the independent checker: valid, start kept, never longer,
    every point still seen, the gain reported is the cost taken off."""
    rep0, rep = check_path(problem, before), check_path(problem, after)
    assert rep.valid, rep.problems
    np.testing.assert_array_equal(after[0], before[0])
    assert rep.cost <= rep0.cost + 1e-9
    assert set(rep.seen) >= set(rep0.seen)
    assert stats.gain == pytest.approx(rep0.cost - rep.cost, abs=1e-9)
    assert stats.swaps <= stats.proposals
    return rep0, rep


# --------------------------------------------------------------------------- constructed detours
def test_a_far_tail_view_is_swapped_for_a_near_one(iris, near_start):
    """``[start, F]`` seeing ``X`` only at ``F``: the one window ``[F]`` is replaced by the near
    candidate ``N`` (direct leg, no via), the gain is the cost drop."""
    sub, near, far = detour(iris, near_start)
    path = np.array([iris.start, far])
    new, stats = swap_pass(sub, path, near[None], sub.visibility.seen(near[None]), POOL_ONLY,
                           np.random.default_rng(0))
    np.testing.assert_array_equal(new, np.array([iris.start, near]))
    rep0, rep = assert_pass_ok(sub, path, new, stats)
    assert rep.seen == [0]
    assert rep.cost == pytest.approx(float(distance(iris.arm, iris.start, near, iris.cost_metric)))
    assert (stats.windows, stats.proposals, stats.swaps) == (1, 1, 1)
    assert stats.gain > 0.5 * rep0.cost


def test_a_useless_return_goes_with_the_tail_window(iris, near_start):
    """``[start, F, start]``: the two-waypoint tail window ``[F, start]`` gains most (the return
    buys nothing), so the result is ``[start, N]``; with windows of one waypoint it is
    ``[start, N, start]``."""
    sub, near, far = detour(iris, near_start)
    s = iris.start
    path = np.array([s, far, s])
    seen = sub.visibility.seen(near[None])
    new, stats = swap_pass(sub, path, near[None], seen, POOL_ONLY, np.random.default_rng(0))
    np.testing.assert_array_equal(new, np.array([s, near]))
    assert_pass_ok(sub, path, new, stats)
    assert stats.swaps == 1
    one = SwapOptions(max_window=1, local_samples=0)
    new, stats = swap_pass(sub, path, near[None], seen, one, np.random.default_rng(0))
    np.testing.assert_array_equal(new, np.array([s, near, s]))
    assert_pass_ok(sub, path, new, stats)


def test_no_swap_without_a_cheaper_view_of_the_unique_points(iris, near_start):
    """Candidates that miss ``X`` (however cheap) and a candidate that sees ``X`` but costs more
    replace nothing: the path comes back as it was."""
    sub, near, far = detour(iris, near_start)
    reach, views, _ = near_start
    x = int(views.sum(axis=0).argmax())
    blind = reach[~views[:, x]]
    assert len(blind) > 10
    path = np.array([iris.start, far])
    new, stats = swap_pass(sub, path, blind, sub.visibility.seen(blind), POOL_ONLY, np.random.default_rng(0))
    np.testing.assert_array_equal(new, path)
    assert (stats.windows, stats.proposals, stats.swaps, stats.gain) == (1, 0, 0, 0.0)
    path = np.array([iris.start, near])
    new, stats = swap_pass(sub, path, far[None], sub.visibility.seen(far[None]), POOL_ONLY, np.random.default_rng(0))
    np.testing.assert_array_equal(new, path)
    assert stats.swaps == 0


def test_short_paths_and_empty_pools_change_nothing(iris, tours):
    """A path of one waypoint is returned as it is; with no candidates and no local samples no
    window gets a replacement."""
    n, p = iris.arm.n_joints, iris.n_points
    one = iris.start[None]
    new, stats = swap_pass(iris, one, np.zeros((0, n)), np.zeros((0, p), dtype=bool), SwapOptions(),
                           np.random.default_rng(0))
    np.testing.assert_array_equal(new, one)
    assert stats == SwapStats()
    path = tours[0]
    new, stats = swap_pass(iris, path, np.zeros((0, n)), np.zeros((0, p), dtype=bool), POOL_ONLY,
                           np.random.default_rng(0))
    np.testing.assert_array_equal(new, path)
    assert stats.windows > 0 and stats.proposals == stats.swaps == 0


def two_views(views, d):
    """Sample indices ``W1, W2, CA, CB`` and point indices ``X, A, B`` as in
    :func:`test_coverage_survives_two_swaps_that_are_each_fine_alone` (replacements at least
    0.1 cheaper from the start), far views first; ``None`` when the samples hold none."""
    far = np.argsort(-d)
    for w1 in far:
        for w2 in far:
            own1, own2 = np.nonzero(views[w1] & ~views[w2])[0], np.nonzero(views[w2] & ~views[w1])[0]
            for x in np.nonzero(views[w1] & views[w2])[0]:
                for a in own1:
                    for b in own2:
                        ca = np.nonzero(views[:, a] & ~views[:, x] & ~views[:, b] & (d < d[w1] - 0.1))[0]
                        cb = np.nonzero(views[:, b] & ~views[:, x] & ~views[:, a] & (d < d[w2] - 0.1))[0]
                        if len(ca) and len(cb):
                            return w1, w2, ca[0], cb[0], x, a, b
    return None


def test_coverage_survives_two_swaps_that_are_each_fine_alone(iris, near_start):
    """``[start, W1, start, start, W2]``: ``X`` is seen by ``W1`` and ``W2`` only, ``A`` only by
    ``W1``, ``B`` only by ``W2``; candidate ``CA`` sees ``A`` (not ``X``, not ``B``), ``CB`` sees
    ``B`` (not ``X``, not ``A``), both cheaper. Either swap alone keeps ``X``; the two windows do
    not overlap, but together they would lose ``X``: only the better swap is applied."""
    reach, views, d = near_start
    found = two_views(views, d)
    assert found is not None, "no such views among the samples"
    w1, w2, ca, cb, x, a, b = found
    sub = only_points(iris, [x, a, b])  # X, A, B are points 0, 1, 2
    s = iris.start
    path = np.array([s, reach[w1], s, s, reach[w2]])
    one = SwapOptions(max_window=1, local_samples=0)  # the windows are [W1] and [W2] alone
    gains = {}
    for name, c in (("A", ca), ("B", cb)):
        cand = reach[[c]]
        new, stats = swap_pass(sub, path, cand, sub.visibility.seen(cand), one, np.random.default_rng(0))
        _, rep = assert_pass_ok(sub, path, new, stats)
        assert stats.swaps == 1 and rep.seen == [0, 1, 2]
        gains[name] = stats.gain
    both = reach[[ca, cb]]
    new, stats = swap_pass(sub, path, both, sub.visibility.seen(both), one, np.random.default_rng(0))
    _, rep = assert_pass_ok(sub, path, new, stats)
    assert rep.seen == [0, 1, 2]  # X kept
    assert stats.proposals == 2 and stats.swaps == 1
    assert stats.gain == pytest.approx(max(gains.values()))  # the better one, by gain
    better = path.copy()  # the input with only the better swap made (no vias: the legs are direct)
    if gains["A"] >= gains["B"]:
        better[1] = reach[ca]
    else:
        better[4] = reach[cb]
    np.testing.assert_array_equal(new, better)


def test_two_swaps_may_join_the_same_waypoint(iris, near_start):
    """``[start, W1, start, W2]`` on the points ``A`` (seen only by ``W1``) and ``B`` (only by
    ``W2``): the swaps of ``[W1]`` and of the tail ``[W2]`` both join the middle ``start`` and
    remove nothing the other needs, so one pass makes both (before, a shared end counted as an
    overlap and only one was made)."""
    reach, views, d = near_start
    found = two_views(views, d)
    assert found is not None, "no such views among the samples"
    w1, w2, ca, cb, _, a, b = found
    sub = only_points(iris, [a, b])  # A, B are points 0, 1
    s = iris.start
    path = np.array([s, reach[w1], s, reach[w2]])
    both = reach[[ca, cb]]
    new, stats = swap_pass(sub, path, both, sub.visibility.seen(both), SwapOptions(max_window=1, local_samples=0),
                           np.random.default_rng(0))
    _, rep = assert_pass_ok(sub, path, new, stats)
    assert stats.swaps == 2 and rep.seen == [0, 1]
    np.testing.assert_array_equal(new, np.array([s, reach[ca], s, reach[cb]]))  # direct legs: no vias


# --------------------------------------------------------------------------- tour paths
@pytest.mark.parametrize(("seed", "pool", "least"), [(0, True, 0.07), (1, True, 0.25), (2, True, 0.25),
                                                     (0, False, 0.06)])
def test_passes_on_tour_paths(iris, tours, candidates, seed, pool, least):
    """Three passes on a two-round tour path, with the pool of uniform candidates (and local
    samples) or with local samples alone: each pass keeps every guarantee, and together they take
    at least ``least`` of the cost off (about half the drop measured, cspace rad: with the pool
    19.33 -> 16.36 (-15.3 %), 12.69 -> 5.63 (-55.6 %), 12.29 -> 5.76 (-53.2 %); local samples
    alone 19.33 -> 16.90 (-12.6 %) on seed 0)."""
    n = iris.arm.n_joints
    q, seen = candidates if pool else (np.zeros((0, n)), np.zeros((0, iris.n_points), dtype=bool))
    path = first = tours[seed]
    rng = np.random.default_rng(100 + seed)
    swaps = 0
    for _ in range(3):
        new, stats = swap_pass(iris, path, q, seen, SwapOptions(), rng)
        assert_pass_ok(iris, path, new, stats)
        assert len(new) <= len(path) + 2 * stats.swaps  # one configuration and up to two vias per swap
        swaps += stats.swaps
        path = new
    assert swaps >= 1
    cost0, cost = check_path(iris, first).cost, check_path(iris, path).cost
    assert cost <= (1.0 - least) * cost0, (cost0, cost)


def test_tour_pass_output_passes_the_reference_check(iris, tours, candidates):
    """The swapped path also passes the shapely reference check (no shared code with the
    planner's checkers) and sees at least what the tour path saw by that check."""
    path = tours[1]
    new, stats = swap_pass(iris, path, *candidates, SwapOptions(), np.random.default_rng(5))
    assert stats.swaps >= 1
    ref0, ref = check_path(iris, path, reference=True), check_path(iris, new, reference=True)
    assert ref.valid, ref.problems
    assert set(ref.seen) >= set(ref0.seen)


def test_a_pass_is_reproducible(iris, tours, candidates):
    """Same path, pool and seed: the same new path."""
    a, sa = swap_pass(iris, tours[0], *candidates, SwapOptions(), np.random.default_rng(9))
    b, sb = swap_pass(iris, tours[0], *candidates, SwapOptions(), np.random.default_rng(9))
    np.testing.assert_array_equal(a, b)
    assert sa == sb


# --------------------------------------------------------------------------- legs
@pytest.fixture(scope="module")
def legs(iris):
    """Pairs of valid configurations about 0.6 rad apart per joint and whether each direct motion
    is valid."""
    rng = np.random.default_rng(0)
    space = JointSpace(iris.arm)
    a = space.sampler(rng).uniform(1500)
    a = a[iris.validity.is_valid(a)]
    b = space.enforce_bounds(a + rng.normal(0.0, 0.6, a.shape))
    ok = iris.validity.is_valid(b)
    a, b = a[ok], b[ok]
    direct = iris.motion.motions_valid(a, b)
    assert direct.sum() > 20 and (~direct).sum() > 20
    return a, b, direct


def test_leg_costs_direct_and_through_a_via(iris, legs):
    """Direct legs cost their distance and have no via; some blocked legs (measured: 29 of 176
    at 32 vias) find a via, and each such ``[a, via, b]`` passes the checker at the cost given,
    no shorter than the direct distance; blocked legs without a way cost ``inf``."""
    a, b, direct = legs
    cost, via = leg_costs(iris, a, b, SwapOptions(vias=32), np.random.default_rng(1))
    assert cost.shape == (len(a),) and via.shape == a.shape
    d = distance(iris.arm, a, b, iris.cost_metric)
    np.testing.assert_allclose(cost[direct], d[direct], rtol=1e-12)
    assert np.isnan(via[direct]).all()
    blocked = ~direct
    found = blocked & np.isfinite(cost)
    assert found.sum() >= 5
    assert np.isfinite(via[found]).all()
    lost = blocked & ~np.isfinite(cost)
    assert np.isposinf(cost[lost]).all() and np.isnan(via[lost]).all()
    assert (cost[found] >= d[found] - 1e-12).all()  # triangle inequality
    for k in np.nonzero(found)[0][:25]:
        leg = np.array([a[k], via[k], b[k]])
        rep = check_path(iris.with_endpoints(a[k], None), leg)
        assert rep.valid, rep.problems
        two = distance(iris.arm, leg[:-1], leg[1:], iris.cost_metric).sum()
        assert cost[k] == pytest.approx(two, rel=1e-12)
        assert rep.cost == pytest.approx(cost[k], rel=1e-9)


def test_leg_costs_without_vias_and_without_legs(iris, legs):
    """With no vias a blocked leg has no way (``inf``, ``nan`` via), a direct one is unchanged; no
    legs give empty answers."""
    a, b, direct = legs
    cost, via = leg_costs(iris, a, b, SwapOptions(vias=0), np.random.default_rng(1))
    assert np.isposinf(cost[~direct]).all() and np.isnan(via).all()
    np.testing.assert_allclose(cost[direct], distance(iris.arm, a[direct], b[direct], iris.cost_metric), rtol=1e-12)
    n = iris.arm.n_joints
    cost, via = leg_costs(iris, np.zeros((0, n)), np.zeros((0, n)), SwapOptions(), np.random.default_rng(1))
    assert cost.shape == (0,) and via.shape == (0, n)


# --------------------------------------------------------------------------- options
@pytest.mark.parametrize("kwargs", [{"max_window": 0}, {"per_window": 0}, {"local_samples": -1}, {"vias": -1},
                                    {"max_window": 2.0}, {"vias": True}, {"local_sigmas": ()},
                                    {"via_sigmas": ()}, {"local_sigmas": (0.1, -0.1)}, {"via_sigmas": (-1.0,)},
                                    {"local_sigmas": (math.nan,)}, {"via_sigmas": (0.2, math.inf)}])
def test_bad_swap_options(kwargs):
    with pytest.raises(ValueError):
        SwapOptions(**kwargs)


def test_swap_option_defaults_and_edges():
    """The documented defaults; zero local samples, zero vias and zero sigmas are allowed; sigmas
    become tuples of floats; the options are frozen."""
    o = SwapOptions()
    assert (o.max_window, o.local_samples, o.local_sigmas, o.per_window, o.vias, o.via_sigmas) == (
        4, 128, (0.1, 0.25, 0.5), 16, 8, (0.15, 0.4, 0.8))
    e = SwapOptions(max_window=1, per_window=1, local_samples=0, vias=0, local_sigmas=[0, 1], via_sigmas=(0.0,))
    assert e.local_sigmas == (0.0, 1.0) and all(isinstance(s, float) for s in e.local_sigmas)
    with pytest.raises(dataclasses.FrozenInstanceError):
        o.vias = 3
