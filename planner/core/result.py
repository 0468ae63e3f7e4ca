"""What every planner returns: a :class:`PlanResult`, never ``None`` plus a print."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import numpy as np

from planner.core.metrics import Metric


class Status(str, Enum):
    """How a planning run ended."""

    #: The goal (or the target coverage) was reached.
    SOLVED = "solved"
    #: The time or iteration budget ran out first.
    TIMEOUT = "timeout"
    #: The planner gave up for another reason (see ``reason``).
    FAILED = "failed"
    #: The user stopped the run (a signal); the path is the best found until then.
    INTERRUPTED = "interrupted"


@dataclass(frozen=True, eq=False)
class Tree:
    """A search tree for pictures: vertex configurations ``(V, n)`` and parent indices ``(V,)``.

    The root has parent ``-1``.
    """

    configs: np.ndarray
    parents: np.ndarray

    def __len__(self) -> int:
        return len(self.configs)


@dataclass(frozen=True, eq=False)
class PlanResult:
    """Outcome of a planning run.

    Attributes
    ----------
    path
        Waypoints ``(N, n)`` (radians), start first; ``(0, n)`` when nothing was found. For
        inspection planners that stop short of the target coverage it is the best path found.
    status
        How the run ended.
    cost
        Length of ``path`` in :attr:`cost_metric` (the problem's); ``inf`` without a path.
    iterations
        Planner iterations used.
    time_s
        Wall-clock planning time (seconds).
    tree_size
        Vertices in the search tree(s) at the end.
    reason
        One line on why the run ended.
    coverage
        Fraction of inspection points seen along ``path``; ``None`` for motion problems.
    seen
        Indices of the inspection points seen along ``path``.
    planner
        Planner name, e.g. ``"rrt-connect"``.
    options
        The planner's options as a JSON-ready dictionary.
    trees
        Search trees for pictures (may be empty).
    extra
        Planner-specific JSON-ready figures (e.g. per-stage times, the anytime ``progress``).
    cost_metric
        The metric of :attr:`cost`.
    """

    path: np.ndarray
    status: Status
    cost: float
    iterations: int
    time_s: float
    tree_size: int
    reason: str
    coverage: float | None = None
    seen: tuple[int, ...] = ()
    planner: str = ""
    options: dict[str, Any] = field(default_factory=dict)
    trees: tuple[Tree, ...] = ()
    extra: dict[str, Any] = field(default_factory=dict)
    cost_metric: Metric = Metric.JOINTS

    @property
    def solved(self) -> bool:
        """Whether the run reached its goal."""
        return self.status is Status.SOLVED
