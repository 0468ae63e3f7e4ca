"""Options of the OMPL adapter (:mod:`planner.motion.ompl_backend`), importable without OMPL."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from enum import Enum
from typing import Any


class OmplPlanner(str, Enum):
    """OMPL geometric planners offered through the adapter (values are OMPL class names)."""

    RRT = "RRT"
    RRT_CONNECT = "RRTConnect"
    RRT_STAR = "RRTstar"
    KPIECE1 = "KPIECE1"
    BKPIECE1 = "BKPIECE1"
    LBKPIECE1 = "LBKPIECE1"
    FMT = "FMT"


#: Planners that accept a goal bias.
GOAL_BIASED = frozenset({OmplPlanner.RRT, OmplPlanner.RRT_STAR, OmplPlanner.KPIECE1})


#: Planners that take a maximum extension length.
RANGED = frozenset({OmplPlanner.RRT, OmplPlanner.RRT_CONNECT, OmplPlanner.RRT_STAR,
                     OmplPlanner.KPIECE1, OmplPlanner.BKPIECE1, OmplPlanner.LBKPIECE1})


#: Planners that keep improving an asymptotically optimal solution until the budget ends.
OPTIMIZING = frozenset({OmplPlanner.RRT_STAR})


#: Batch planners that take a number of samples.
BATCH_PLANNERS = frozenset({OmplPlanner.FMT})


class SimplifyMethod(str, Enum):
    """OMPL ``PathSimplifier`` operations offered by :func:`simplify_ompl`."""

    #: ``reduceVertices``: random shortcuts between waypoints, repeated until no change.
    REDUCE_VERTICES = "reduce_vertices"
    #: ``partialShortcutPath``: shortcuts between points inside segments, moving one joint
    #: subset at a time (OMPL's ``shortcutPath`` is not bound), repeated until no change.
    SHORTCUT = "shortcut"
    #: ``smoothBSpline``: B-spline smoothing of the waypoints.
    SMOOTH_BSPLINE = "smooth_bspline"
    #: ``simplify``: OMPL's default time-bounded mix of all of them.
    SIMPLIFY = "simplify"
    #: ``simplifyMax``: every operation until none improves the path (no time bound).
    SIMPLIFY_MAX = "simplify_max"


@dataclass(frozen=True)
class OmplOptions:
    """Options of :func:`plan_ompl`.

    Attributes
    ----------
    planner
        Which OMPL planner runs.
    range
        Longest extension of one planner step (radians, sum of absolute joint differences);
        ``None`` keeps OMPL's default (a fifth of the space's extent). RRT-style and KPIECE
        planners only.
    goal_bias
        Probability of extending toward a goal state (RRT, RRTstar, KPIECE1 only).
    max_time_s
        Wall-clock planning budget (seconds).
    max_iterations
        Budget in planner iterations, counted as polls of OMPL's termination condition
        (one per planner iteration).
    batch_samples
        Samples drawn by the batch planner FMT (OMPL's default of 1000 is slow
        with the Python cost callbacks here: several seconds per run).
    goal_samples
        Most goal states offered for a position-only goal (inverse-kinematics solutions).
    cost_threshold
        RRTstar: stop once the solution's joints-metric cost (workspace units) is below
        this; ``None`` optimises until the budget ends, ``inf`` (or ``"inf"``, as
        :meth:`to_dict` writes it: JSON has no infinity) stops at the first solution.
    simplify
        Run OMPL's time-bounded path simplifier on the solution (``extra["raw_cost"]``
        keeps the cost before). It usually converges well inside its budget; one cut short
        by the budget may differ between runs with the same seed.
    simplify_time_s
        Budget of that simplification (seconds), on top of ``max_time_s``.
    record_tree
        Return the search tree(s) in :attr:`PlanResult.trees` (for pictures).
    """

    planner: OmplPlanner = OmplPlanner.RRT_CONNECT
    range: float | None = None
    goal_bias: float = 0.05
    max_time_s: float = 10.0
    max_iterations: int = 200_000
    batch_samples: int = 200
    goal_samples: int = 8
    cost_threshold: float | None = None
    simplify: bool = False
    simplify_time_s: float = 1.0
    record_tree: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "planner", OmplPlanner(self.planner))
        if self.range is not None and not (self.range > 0.0 and math.isfinite(self.range)):
            raise ValueError(f"range must be a positive number of radians or None, got {self.range}")
        if not 0.0 <= self.goal_bias <= 1.0:
            raise ValueError(f"goal_bias must be in [0, 1], got {self.goal_bias}")
        for name in ("max_time_s", "simplify_time_s"):
            value = getattr(self, name)
            if not value > 0.0:
                raise ValueError(f"{name} must be a positive number of seconds, got {value}")
        for name in ("max_iterations", "batch_samples", "goal_samples"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.cost_threshold is not None:
            object.__setattr__(self, "cost_threshold", float(self.cost_threshold))
            if not self.cost_threshold > 0.0:
                raise ValueError(f"cost_threshold must be positive or None, got {self.cost_threshold}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (enums as their values, an infinite threshold as ``"inf"``)."""
        out = asdict(self)
        out["planner"] = self.planner.value
        if self.cost_threshold is not None and math.isinf(self.cost_threshold):
            out["cost_threshold"] = "inf"
        return out
