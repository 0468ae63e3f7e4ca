"""The planner registry: one table of every planner, one entry point for all callers.

:data:`REGISTRY` maps a planner's command-line name to its row: the options dataclass and the
runner (both loaded on first use, so asking for ``rrt-connect`` imports neither OMPL nor
CasADi), whether it plans inspection paths, and the options a row fixes (the OMPL rows, one per
:class:`~planner.motion.ompl_options.OmplPlanner`, are generated and fix ``planner``).
:class:`PlannerKind` is the Enum of those names. :func:`run_planner` takes a kind, a plain
mapping of options (as parsed from a command line or an experiment grid) and a seed, builds the
options dataclass — an unknown key or a bad value raises ``ValueError`` before anything runs —
and returns the planner's :class:`~planner.core.result.PlanResult`.

A new planner is one function ``plan_x(problem, options, rng) -> PlanResult``, one frozen
options dataclass, and one row in :data:`REGISTRY`.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from enum import Enum
from typing import Any

import numpy as np

from planner.core.budget import Deadline
from planner.core.problem import Problem
from planner.core.result import PlanResult
from planner.motion.ompl_options import OmplPlanner

#: ``runner(problem, options, rng, deadline=None) -> PlanResult``.
Runner = Callable[..., PlanResult]
#: Prefix of the kinds served by the OMPL backend.
OMPL_PREFIX = "ompl:"


@functools.cache
def _rrt_connect() -> tuple[type, Runner]:
    from planner.motion.connect import ConnectOptions, plan_connect

    return ConnectOptions, plan_connect


@functools.cache
def _prm() -> tuple[type, Runner]:
    from planner.motion.prm import PrmOptions, plan_prm

    return PrmOptions, plan_prm


@functools.cache
def _rrt() -> tuple[type, Runner]:
    from planner.motion.rrt import RrtOptions, plan_rrt

    return RrtOptions, plan_rrt


def _plan_ompl(problem: Problem, options: Any, rng: np.random.Generator,
               deadline: Deadline | None = None) -> PlanResult:
    from planner.motion.ompl_backend import plan_ompl  # imports OMPL

    return plan_ompl(problem, options, rng, deadline)


@functools.cache
def _ompl() -> tuple[type, Runner]:
    from planner.motion.ompl_options import OmplOptions

    return OmplOptions, _plan_ompl


@functools.cache
def _rrt_inspect() -> tuple[type, Runner]:
    from planner.inspection.rrt_inspect import InspectionOptions, plan_inspection

    return InspectionOptions, plan_inspection


@functools.cache
def _viewpoint_tour() -> tuple[type, Runner]:
    from planner.inspection.tour import TourOptions, plan_viewpoint_tour

    return TourOptions, plan_viewpoint_tour


@dataclass(frozen=True)
class PlannerEntry:
    """One row of :data:`REGISTRY`.

    Attributes
    ----------
    name
        Command-line name, e.g. ``"rrt-connect"`` or ``"ompl:RRTConnect"``.
    load
        Imports the planner's module and returns ``(options class, runner)``.
    inspection
        Whether it plans inspection paths (needs inspection points, not a goal).
    fixed
        Option values the row sets itself (not user options), as ``(name, value)`` pairs.
    """

    name: str
    load: Callable[[], tuple[type, Runner]]
    inspection: bool = False
    fixed: tuple[tuple[str, Any], ...] = ()

    @property
    def options_class(self) -> type:
        """The planner's frozen options dataclass."""
        return self.load()[0]

    @property
    def runner(self) -> Runner:
        """``runner(problem, options, rng) -> PlanResult``."""
        return self.load()[1]


#: Every planner, in the order the command line lists them.
REGISTRY: dict[str, PlannerEntry] = {e.name: e for e in (
    PlannerEntry("rrt-connect", _rrt_connect),
    PlannerEntry("rrt", _rrt),
    PlannerEntry("prm", _prm),
    *(PlannerEntry(OMPL_PREFIX + p.value, _ompl, fixed=(("planner", p),)) for p in OmplPlanner),
    PlannerEntry("rrt-inspect", _rrt_inspect, inspection=True),
    PlannerEntry("viewpoint-tour", _viewpoint_tour, inspection=True),
)}


def _member_name(name: str) -> str:
    """Enum member name of a registry name: ``rrt-connect`` -> ``RRT_CONNECT``,
    ``ompl:RRTConnect`` -> ``OMPL_RRT_CONNECT``."""
    if name.startswith(OMPL_PREFIX):
        return "OMPL_" + OmplPlanner(name[len(OMPL_PREFIX):]).name
    return name.upper().replace("-", "_")


class _Kind(str, Enum):
    """Base of :class:`PlannerKind`: what a kind says about its registry row."""

    @property
    def entry(self) -> PlannerEntry:
        """This kind's row of :data:`REGISTRY`."""
        return REGISTRY[self.value]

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
        return self.entry.inspection


#: Planners :func:`run_planner` can run (values are the command-line names), one per registry row.
PlannerKind = _Kind("PlannerKind", {_member_name(name): name for name in REGISTRY})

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


def option_names(kind: PlannerKind | str) -> tuple[str, ...]:
    """Option keys accepted by ``kind`` (the fields of its options dataclass it does not fix)."""
    entry = planner_kind(kind).entry
    fixed = {name for name, _ in entry.fixed}
    return tuple(f.name for f in dataclasses.fields(entry.options_class) if f.name not in fixed)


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
    cls = kind.entry.options_class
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
    values.update(kind.entry.fixed)
    try:
        return cls(**values)
    except TypeError as exc:  # e.g. a non-numeric value compared in __post_init__
        raise ValueError(f"bad option value for planner {kind.value}: {exc}") from None


def run_planner(problem: Problem, kind: PlannerKind | str = DEFAULT_MOTION_PLANNER,
                options: Mapping[str, Any] | None = None, seed: int = 0,
                deadline: Deadline | None = None) -> PlanResult:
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
    deadline
        The caller's deadline (the planner also keeps its own ``max_time_s``); cancelling it
        stops the planner, which returns its best result so far.

    Raises
    ------
    ValueError
        Unknown planner or option, or a bad option value (raised before planning starts).
    """
    return planner_with(planner_kind(kind).entry.runner)(problem, kind, options, seed, deadline)


def planner_with(runner: Runner) -> Callable[..., PlanResult]:
    """A :func:`run_planner`-like call that runs ``runner`` instead of the registry's row (same
    options checks and seeding), e.g. the PRM on a roadmap read from a file."""

    def run(problem: Problem, kind: PlannerKind | str, options: Mapping[str, Any] | None = None,
            seed: int = 0, deadline: Deadline | None = None) -> PlanResult:
        return runner(problem, make_options(kind, options), np.random.default_rng(seed), deadline=deadline)

    return run
