"""``planner info``'s estimate of the viewable inspection points (planner/viewable.py).

Every witness the estimate reports is re-checked with the validity and visibility predicates;
the CLI line is compared with the library's answer for the same fixed seed.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.app.cli import main
from planner.core.problem import Problem
from planner.files.atomic import write_json_atomic
from planner.files.problem_file import load_problem, problem_to_dict
from planner.inspection.viewable import INFO_SEED, ViewableEstimate, ViewableOptions, estimate_viewable


def info(capsys: pytest.CaptureFixture[str], path) -> str:
    assert main(["info", str(path)]) == 0
    out, err = capsys.readouterr()
    assert err == ""
    return out


def assert_witnesses(problem: Problem, est: ViewableEstimate) -> None:
    """Every viewable point has a valid configuration that sees it; the others have none."""
    w = est.witnesses[est.viewable]
    assert np.isfinite(w).all() and np.isnan(est.witnesses[~est.viewable]).all()
    assert problem.validity.is_valid(w).all()
    seen = problem.visibility.seen(w)
    assert seen[np.arange(len(w)), np.nonzero(est.viewable)[0]].all()
    assert est.count == est.by_sampling + est.by_ik == len(w)


@pytest.fixture(scope="module")
def iris_like(problems_dir) -> Problem:
    return load_problem(problems_dir / "iris_like.json")


@pytest.fixture(scope="module")
def iris_estimate(iris_like: Problem) -> ViewableEstimate:
    return estimate_viewable(iris_like, rng=np.random.default_rng(INFO_SEED))


@pytest.mark.slow
def test_room_all_points_viewable_with_the_help_of_ik(capsys, problems_dir, room_inspection) -> None:
    out = info(capsys, problems_dir / "room_inspection.json")
    assert "viewable  ≈ 28 of 28 (sampling + IK); unseeable: []" in out.splitlines()
    est = estimate_viewable(room_inspection, rng=np.random.default_rng(INFO_SEED))
    assert_witnesses(room_inspection, est)
    assert est.by_ik > 0  # with a 60-unit range, sampling alone misses some of the room's points


@pytest.mark.slow
def test_iris_like_has_unseeable_points(capsys, problems_dir, iris_like, iris_estimate) -> None:
    est = iris_estimate
    assert_witnesses(iris_like, est)
    # a long sampling and IK run (200 000 samples, 30 starts) found 393 viewable points
    assert 380 <= est.count < 400
    line = next(s for s in info(capsys, problems_dir / "iris_like.json").splitlines() if s.startswith("viewable"))
    assert line.startswith(f"viewable  ≈ {est.count} of 400 (sampling + IK); unseeable: [{est.unseeable[0]}, ")


def test_same_seed_same_estimate(room_inspection) -> None:
    a, b = (estimate_viewable(room_inspection, ViewableOptions(), np.random.default_rng(5)) for _ in range(2))
    np.testing.assert_array_equal(a.viewable, b.viewable)
    np.testing.assert_array_equal(a.witnesses, b.witnesses)


def test_sampling_only_finds_no_more_than_with_ik(iris_like, iris_estimate) -> None:
    plain = estimate_viewable(iris_like, ViewableOptions(ik_starts=0), np.random.default_rng(INFO_SEED))
    assert plain.by_ik == 0 and plain.count == iris_estimate.by_sampling <= iris_estimate.count
    assert_witnesses(iris_like, plain)


def test_certainly_unseeable_points_are_named(capsys, tmp_path, room_inspection) -> None:
    pts = np.vstack((room_inspection.inspection.points[:3],
                     [[90.0, 150.0],      # inside the wall
                      [290.0, 290.0]]))   # 410 from the base: beyond reach 230 + range 60
    data = problem_to_dict(room_inspection)
    data["inspection"]["points"] = pts.tolist()
    path = tmp_path / "problem.json"
    write_json_atomic(path, data)
    est = estimate_viewable(load_problem(path), rng=np.random.default_rng(INFO_SEED))
    assert est.unseeable == [3, 4] and sorted(est.reasons) == [3, 4]
    assert "inside an obstacle" in est.reasons[3] and "beyond reach + range" in est.reasons[4]
    assert "viewable  ≈ 3 of 5 (sampling + IK); unseeable: [3, 4] (2 for certain)" in info(capsys, path)


def test_motion_problems_print_no_estimate(capsys, problems_dir) -> None:
    out = info(capsys, problems_dir / "room_motion.json")
    assert "inspect   none" in out and "viewable" not in out


def test_options_are_checked(room_motion) -> None:
    with pytest.raises(ValueError, match="samples"):
        ViewableOptions(samples=-1)
    with pytest.raises(ValueError, match="ik_time_s"):
        ViewableOptions(ik_time_s=math.inf)
    with pytest.raises(ValueError, match="no inspection points"):
        estimate_viewable(room_motion)
