"""The planner registry: one entry point for the command line, benchmarks and experiments.

:func:`run_planner` takes a planner kind, a plain mapping of options (as parsed from a command
line or an experiment grid) and a seed, builds the planner's frozen options dataclass — an
unknown key or a bad value raises ``ValueError`` before anything runs — and returns the
planner's :class:`~planner.core.result.PlanResult`. The OMPL kinds are served by
:mod:`planner.motion.ompl_backend`, imported only when one is asked for.
"""

from __future__ import annotations

import dataclasses
import enum
import typing
from collections.abc import Callable, Mapping
from enum import Enum
from typing import Any

import numpy as np

from planner.core.problem import Problem
from planner.core.result import PlanResult
from planner.inspection.rrt_inspect import InspectionOptions, plan_inspection
from planner.inspection.tour import TourOptions, plan_viewpoint_tour
from planner.motion.connect import ConnectOptions, plan_connect
from planner.motion.rrt import RrtOptions, plan_rrt

#: Prefix of the kinds served by the OMPL backend.
OMPL_PREFIX = "ompl:"


class PlannerKind(str, Enum):
    """Planners :func:`run_planner` can run (values are the command-line names)."""

    RRT_CONNECT = "rrt-connect"
    RRT = "rrt"
    OMPL_RRT_CONNECT = "ompl:RRTConnect"
    OMPL_RRT = "ompl:RRT"
    OMPL_RRT_STAR = "ompl:RRTstar"
    OMPL_KPIECE1 = "ompl:KPIECE1"
    OMPL_BKPIECE1 = "ompl:BKPIECE1"
    OMPL_LBKPIECE1 = "ompl:LBKPIECE1"
    OMPL_FMT = "ompl:FMT"
    OMPL_BFMT = "ompl:BFMT"
    RRT_INSPECT = "rrt-inspect"
    VIEWPOINT_TOUR = "viewpoint-tour"

    @property
    def is_ompl(self) -> bool:
        """Whether the OMPL backend serves this kind."""
        return self.value.startswith(OMPL_PREFIX)

    @property
    def ompl_name(self) -> str:
        """OMPL planner class name (``"RRTConnect"`` for ``ompl:RRTConnect``)."""
        if not self.is_ompl:
            raise ValueError(f"{self.value} is not an OMPL planner")
        return self.value[len(OMPL_PREFIX):]


    @property
    def is_inspection(self) -> bool:
        """Whether this kind plans inspection paths (needs inspection points)."""
        return self in (PlannerKind.RRT_INSPECT, PlannerKind.VIEWPOINT_TOUR)


#: The default planner for motion problems.
DEFAULT_MOTION_PLANNER = PlannerKind.RRT_CONNECT
#: The default planner for problems with inspection points.
DEFAULT_INSPECTION_PLANNER = PlannerKind.VIEWPOINT_TOUR


def planner_kind(kind: PlannerKind | str) -> PlannerKind:
    """``kind`` as a :class:`PlannerKind`; ``ValueError`` listing the choices if unknown."""
    try:
        return PlannerKind(kind)
    except ValueError:
        choices = ", ".join(k.value for k in PlannerKind)
        raise ValueError(f"unknown planner {kind!r} (choose from {choices})") from None


def _options_class(kind: PlannerKind) -> type:
    if kind is PlannerKind.RRT_CONNECT:
        return ConnectOptions
    if kind is PlannerKind.RRT:
        return RrtOptions
    if kind is PlannerKind.RRT_INSPECT:
        return InspectionOptions
    if kind is PlannerKind.VIEWPOINT_TOUR:
        return TourOptions
    from planner.motion.ompl_options import OmplOptions

    return OmplOptions


def option_names(kind: PlannerKind | str) -> tuple[str, ...]:
    """Option keys accepted by ``kind`` (the fields of its options dataclass)."""
    kind = planner_kind(kind)
    names = tuple(f.name for f in dataclasses.fields(_options_class(kind)))
    return tuple(n for n in names if not (kind.is_ompl and n == "planner"))


def _convert(value: Any, hint: Any) -> Any:
    """Check a plain value against a dataclass field's type and convert it (Enums from
    strings, ints to floats); ``ValueError`` when it does not fit."""
    candidates = typing.get_args(hint) or (hint,)
    if value is None and type(None) in candidates:
        return None
    for cand in candidates:
        if isinstance(cand, type) and issubclass(cand, enum.Enum):
            if isinstance(value, cand):
                return value
            try:
                return cand(value)
            except ValueError:
                choices = ", ".join(str(m.value) for m in cand)
                raise ValueError(f"{value!r} is not one of {choices}") from None
    is_number = isinstance(value, (int, float)) and not isinstance(value, bool)
    if bool in candidates:
        if not isinstance(value, bool):
            raise ValueError(f"expected true or false, got {value!r}")
        return value
    if int in candidates:
        if not (is_number and float(value).is_integer()):
            raise ValueError(f"expected an integer, got {value!r}")
        return int(value)
    if float in candidates:
        if not is_number:
            raise ValueError(f"expected a number, got {value!r}")
        return float(value)
    return value


def make_options(kind: PlannerKind | str, options: Mapping[str, Any] | None = None) -> Any:
    """The options dataclass of ``kind`` built from a plain mapping.

    Raises
    ------
    ValueError
        Unknown planner, unknown key (the message lists the valid ones) or a bad value.
    """
    kind = planner_kind(kind)
    cls = _options_class(kind)
    options = dict(options or {})
    allowed = option_names(kind)
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise ValueError(f"unknown option {unknown[0]!r} for planner {kind.value} "
                         f"(valid: {', '.join(allowed)})")
    hints = typing.get_type_hints(cls)
    values = {}
    for key, value in options.items():
        try:
            values[key] = _convert(value, hints[key])
        except ValueError as exc:
            raise ValueError(f"option {key!r}: {exc}") from None
    if kind.is_ompl:
        from planner.motion.ompl_options import OmplPlanner

        values["planner"] = OmplPlanner(kind.ompl_name)
    try:
        return cls(**values)
    except TypeError as exc:  # e.g. a non-numeric value compared in __post_init__
        raise ValueError(f"bad option value for planner {kind.value}: {exc}") from None


def _ompl_runner(problem: Problem, options: Any, rng: np.random.Generator) -> PlanResult:
    from planner.motion.ompl_backend import plan_ompl

    return plan_ompl(problem, options, rng)


_RUNNERS: dict[type, Callable[[Problem, Any, np.random.Generator], PlanResult]] = {
    ConnectOptions: plan_connect,
    RrtOptions: plan_rrt,
    InspectionOptions: plan_inspection,
    TourOptions: plan_viewpoint_tour,
}


def run_planner(problem: Problem, kind: PlannerKind | str = DEFAULT_MOTION_PLANNER,
                options: Mapping[str, Any] | None = None, seed: int = 0) -> PlanResult:
    """Run planner ``kind`` on ``problem`` with ``options``, seeded with ``seed``.

    Parameters
    ----------
    problem
        The problem (needs a goal for the motion planners).
    kind
        A :class:`PlannerKind` or its name, e.g. ``"rrt"`` or ``"ompl:RRTConnect"``.
    options
        Option keys of the planner's options dataclass (see :func:`option_names`); strings are
        accepted for Enum fields. ``None`` means all defaults.
    seed
        Seeds the run's only ``numpy.random.Generator``: the same seed gives the same path.

    Raises
    ------
    ValueError
        Unknown planner or option, or a bad option value (raised before planning starts).
    """
    opts = make_options(kind, options)
    runner = _RUNNERS.get(type(opts), _ompl_runner)
    return runner(problem, opts, np.random.default_rng(seed))
