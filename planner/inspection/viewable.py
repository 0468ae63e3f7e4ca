"""Which inspection points some valid configuration can see: sampling first, then viewpoint IK.

A point counts as viewable once a *witness* is found: a valid configuration that sees it
according to the exact predicates (:class:`planner.core.validity.ArmValidity`,
:class:`planner.core.visibility.Visibility`). Witnesses come first from a batch of uniform valid
samples (limited joints sampled inside their limits), then from the viewpoint solver
(:mod:`planner.inspection.viewpoint`) for every point no sample saw. The count is therefore a lower bound:
a point without a witness is probably, not certainly, unseeable — except those the solver
rejects outright (inside an obstacle, beyond reach + range), whose reasons are kept.

Coverage "of the viewable points", as the inspection-planning literature reports it, divides
by this count.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from planner.core.checks import require_counts
from planner.core.problem import Problem
from planner.motion.space import JointSpace

#: Uniform configurations drawn for the sampling pass (the valid ones are used).
DEFAULT_SAMPLES = 4000
#: Viewpoint-solver starts per point that no sample saw.
DEFAULT_IK_STARTS = 3
#: Seed of the estimate ``planner info`` prints (the same problem always gets the same figure).
INFO_SEED = 0
#: Configurations per visibility call of the sampling pass (bounds the memory of one call).
SAMPLE_CHUNK = 1024


@dataclass(frozen=True)
class ViewableOptions:
    """Options of :func:`estimate_viewable`.

    Attributes
    ----------
    samples
        Uniform configurations drawn in the sampling pass (invalid ones are dropped).
    ik_starts
        Viewpoint-solver starts per point no sample saw; 0 skips the IK pass.
    ik_time_s
        Safety cap on one point's viewpoint solve (seconds); far above a normal solve, so
        the result depends on the seed only.
    """

    samples: int = DEFAULT_SAMPLES
    ik_starts: int = DEFAULT_IK_STARTS
    ik_time_s: float = 2.0

    def __post_init__(self) -> None:
        require_counts(self, ("samples", "ik_starts"), 0)
        if not (self.ik_time_s > 0.0 and math.isfinite(self.ik_time_s)):
            raise ValueError(f"ik_time_s must be a positive number of seconds, got {self.ik_time_s}")


@dataclass(frozen=True, eq=False)
class ViewableEstimate:
    """Result of :func:`estimate_viewable`.

    Attributes
    ----------
    viewable
        Boolean ``(P,)``: a witness was found for the point.
    witnesses
        ``(P, n)`` (radians): a valid configuration seeing each viewable point, NaN elsewhere.
    by_sampling, by_ik
        Points whose witness came from the start or a sample, and from the viewpoint solver.
    reasons
        Point index -> why no configuration can see it, for the points rejected outright.
    """

    viewable: np.ndarray
    witnesses: np.ndarray
    by_sampling: int
    by_ik: int
    reasons: dict[int, str] = field(default_factory=dict)

    @property
    def count(self) -> int:
        """Number of viewable points found."""
        return int(self.viewable.sum())

    @property
    def unseeable(self) -> list[int]:
        """Indices of the points without a witness."""
        return [int(i) for i in np.nonzero(~self.viewable)[0]]


def estimate_viewable(problem: Problem, options: ViewableOptions | None = None,
                      rng: np.random.Generator | None = None) -> ViewableEstimate:
    """Find a witness configuration for as many inspection points as the budgets allow.

    Parameters
    ----------
    problem
        A problem with inspection points (``ValueError`` without).
    options
        Sample count and solver starts.
    rng
        Source of the samples and of the solver's random starts (default: unseeded).
    """
    if problem.n_points == 0:
        raise ValueError("the problem has no inspection points")
    options = options or ViewableOptions()
    rng = rng if rng is not None else np.random.default_rng()
    witnesses = _Witnesses(problem)
    witnesses.record(np.asarray(problem.start, dtype=float)[None])
    witnesses.sampling_pass(options.samples, rng)
    by_sampling = int(witnesses.found.sum())
    reasons = witnesses.ik_pass(options, rng) if options.ik_starts else {}
    viewable = witnesses.found
    return ViewableEstimate(viewable=viewable, witnesses=witnesses.configs, by_sampling=by_sampling,
                            by_ik=int(viewable.sum()) - by_sampling, reasons=reasons)


class _Witnesses:
    """One witness configuration per inspection point, ``(P, n)`` (radians; NaN: none yet)."""

    def __init__(self, problem: Problem) -> None:
        self.problem = problem
        self.vis = problem.visibility
        self.configs = np.full((self.vis.n_points, problem.arm.n_joints), np.nan)

    @property
    def found(self) -> np.ndarray:
        """Points ``(P,)`` that have a witness."""
        return np.isfinite(self.configs[:, 0])

    def record(self, qs: np.ndarray) -> None:
        """Make configurations ``(k, n)`` the witnesses of the points they are the first to see."""
        seen = self.vis.seen(qs)
        new = ~self.found & seen.any(axis=0)
        self.configs[new] = qs[seen[:, new].argmax(axis=0)]

    def sampling_pass(self, samples: int, rng: np.random.Generator) -> None:
        """Witnesses among ``samples`` uniform configurations (the valid ones)."""
        qs = JointSpace(self.problem.arm).sampler(rng).uniform(samples)
        qs = qs[self.problem.validity.is_valid(qs)] if len(qs) else qs
        for s in range(0, len(qs), SAMPLE_CHUNK):
            self.record(qs[s : s + SAMPLE_CHUNK])

    def ik_pass(self, options: ViewableOptions, rng: np.random.Generator) -> dict[int, str]:
        """Witnesses from the viewpoint solver for the points still without one; returns why the
        points rejected outright cannot be seen."""
        missing = np.nonzero(~self.found)[0]
        if not len(missing):
            return {}
        # imported here: the sampling pass alone must not load CasADi
        from planner.inspection.viewpoint import ViewpointOptions, get_solver

        solver = get_solver(self.problem.arm, self.problem.world,
                            ViewpointOptions(max_starts=options.ik_starts, max_time_s=options.ik_time_s))
        reasons: dict[int, str] = {}
        for i in missing:
            if np.isfinite(self.configs[i, 0]):
                continue  # seen by the witness of an earlier point
            why = solver.unreachable_reason(self.vis.points[i])
            if why is not None:
                reasons[int(i)] = why
                continue
            res = solver.solve(self.vis.points[i], rng=rng)
            if res.success:
                self.record(res.config[None])
        return reasons
