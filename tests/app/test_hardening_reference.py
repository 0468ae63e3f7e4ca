"""Every planner of the registry, on a small problem with a small budget, re-checked in reference
mode: the plain shapely predicates, motions sampled 4x finer than the motion checker and
certified step by step, and the analytic fold test — code shared with neither the planner nor
the fast checker. A planner that says "solved" must hand over a path the reference accepts,
that reaches the goal (motion) or the target coverage (inspection).
"""

from __future__ import annotations

import pytest

from planner.app.registry import REGISTRY, option_names, run_planner
from planner.core.pathcheck import check_path
from planner.core.problem import Problem
from planner.core.result import Status

#: Iteration budgets (the seed decides the result); the time limit is only a cap.
BUDGET = {"rrt-connect": 5_000, "rrt": 20_000, "rrt-inspect": 2_000, "viewpoint-tour": 1}
OMPL_BUDGET = 10_000
TIME_CAP_S = 20.0
#: Planners that must solve the small problems on every seed tested.
RELIABLE = {"rrt-connect", "rrt"}
#: Planners loading OMPL or IPOPT: in the slow suite.
SLOW = {k for k in REGISTRY if k.startswith("ompl:")} | {"rrt-inspect", "viewpoint-tour"}


def _options(kind: str) -> dict[str, object]:
    names = option_names(kind)
    out: dict[str, object] = {"max_iterations": BUDGET.get(kind, OMPL_BUDGET)} if "max_iterations" in names else {}
    if "max_time_s" in names:
        out["max_time_s"] = TIME_CAP_S
    return out


def _cases() -> list[object]:
    return [pytest.param(kind, marks=pytest.mark.slow) if kind in SLOW else kind for kind in REGISTRY]


@pytest.mark.parametrize("kind", _cases())
@pytest.mark.parametrize("seed", [0, 1])
def test_planner_paths_pass_the_reference_check(kind: str, seed: int, room_motion: Problem,
                                                room_inspection: Problem) -> None:
    problem = room_inspection if REGISTRY[kind].inspection else room_motion
    result = run_planner(problem, kind, _options(kind), seed=seed)
    if kind in RELIABLE:
        assert result.status is Status.SOLVED, result.reason
    if not len(result.path):
        assert result.status is not Status.SOLVED
        return
    ref = check_path(problem, result.path, reference=True)
    fast = check_path(problem, result.path)
    assert ref.valid, ref.problems
    assert fast.valid == ref.valid and fast.seen == ref.seen and fast.goal_reached == ref.goal_reached
    assert ref.min_clearance is not None and ref.min_clearance > 0.0
    if result.status is Status.SOLVED:
        if problem.goal is not None:
            assert ref.goal_reached
        else:
            assert ref.coverage >= problem.inspection.coverage - 1e-12
