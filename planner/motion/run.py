"""run (split from motion.rrt)."""

from __future__ import annotations

import math
import time
from dataclasses import asdict
from enum import Enum
from typing import Any

import numpy as np

from planner.core.result import PlanResult, Status


def check_budgets(max_time_s: float, max_iterations: int) -> None:
    """``ValueError`` unless ``max_time_s > 0`` (seconds) and ``max_iterations`` is an int >= 1."""
    if not max_time_s > 0.0:
        raise ValueError(f"max_time_s must be positive seconds, got {max_time_s}")
    if isinstance(max_iterations, bool) or not isinstance(max_iterations, int) or max_iterations < 1:
        raise ValueError(f"max_iterations must be an integer >= 1, got {max_iterations!r}")


def check_step(step: float) -> None:
    """``ValueError`` unless ``step`` is a positive finite number of radians."""
    if not (step > 0.0 and math.isfinite(step)):
        raise ValueError(f"step must be a positive finite number of radians, got {step}")


def options_dict(options: Any) -> dict[str, Any]:
    """JSON-ready dictionary of an options dataclass (Enums as their values)."""
    return {k: (v.value if isinstance(v, Enum) else v) for k, v in asdict(options).items()}


def failed_result(planner: str, options: Any, n_joints: int, reason: str, t0: float) -> PlanResult:
    """A ``FAILED`` result without a path (the planner could not start, e.g. no goal states)."""
    return PlanResult(path=np.zeros((0, n_joints)), status=Status.FAILED, cost=math.inf, iterations=0,
                      time_s=time.perf_counter() - t0, tree_size=0, reason=reason,
                      planner=planner, options=options_dict(options))
