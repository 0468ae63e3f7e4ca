"""The scene's cost metric is honoured end to end: plan + post-process (``planner plan``'s pipeline).

For each planner, the same problem priced in ``joints`` and in ``cspace`` is planned with the same
seed and the default (count-bounded) post-processing. The path optimised for a metric must be the
shorter one *in that metric*, both ways, on every seed here; both are re-checked and priced by the
independent checker. (Measured margins, seeds 0-5: the tour 288-327 vs 463-484 joints and 2.6-2.8
vs 5.9-6.7 rad; RRT-Connect 193 vs 314-318 and 1.8 vs 3.1; the inspection RRT 345-415 vs 475-625
and 3.6-4.6 vs 6.6-6.9.)
"""

from __future__ import annotations

import pytest

from planner.app.pipeline import plan
from planner.app.registry import PlannerKind
from planner.core.metrics import Metric
from planner.core.pathcheck import check_path

pytestmark = pytest.mark.slow

CASES = [("room_motion", PlannerKind.RRT_CONNECT, (0, 1)),
         ("room_inspection", PlannerKind.VIEWPOINT_TOUR, (0, 1)),
         ("room_inspection", PlannerKind.RRT_INSPECT, (0,))]


@pytest.mark.parametrize(("name", "kind", "seeds"), CASES, ids=lambda c: getattr(c, "value", str(c)))
def test_each_metric_gives_the_shorter_path_in_itself(request, name, kind, seeds):
    problem = request.getfixturevalue(name)
    for seed in seeds:
        costs = {}
        for metric in (Metric.JOINTS, Metric.CSPACE):
            out = plan(problem.with_cost(metric), kind, {}, seed)
            assert out.result.cost_metric is metric
            rep = check_path(problem, out.result.path)
            assert rep.valid, rep.problems
            if problem.n_points:
                assert rep.coverage == 1.0
            else:
                assert rep.goal_reached
            costs[metric] = rep.costs
        assert costs[Metric.JOINTS]["joints"] < costs[Metric.CSPACE]["joints"], (seed, costs)
        assert costs[Metric.CSPACE]["cspace"] < costs[Metric.JOINTS]["cspace"], (seed, costs)
