"""OMPL 2 backend: OMPL's geometric planners and path simplifier on this project's models.

One adapter, :class:`_OmplSetup`, builds for a :class:`~planner.core.problem.Problem`

* the state space: a compound of one SO(2) component per free joint and one bounded 1-D real
  vector per limited joint (``Arm.joint_limits``), so OMPL interpolates exactly like
  :func:`planner.core.metrics.interpolate` (shortest arc, linear inside limits). OMPL's distance on
  it — and so :attr:`OmplOptions.range` — is the sum of absolute joint differences (radians);
* the state validity checker: :meth:`ArmValidity.is_valid_one` on plain floats;
* a motion validator that accepts a motion only when :meth:`MotionChecker.motion_valid`
  certifies it (the guarantee of our own planners). A few interpolated states are first
  checked with the plain-float state checker: a colliding state there rejects the motion
  without the vectorised certified check, which costs about a millisecond per motion;
* the goal as a sampleable region (end effector within the goal tolerance of the goal
  position) whose goal states are the goal configuration, or inverse-kinematics solutions of
  a position goal (:func:`planner.motion.space.make_goal_region`);
* the joints metric as the optimisation objective (used by RRTstar, FMT and the
  simplifier), and an end-effector projection for the KPIECE family.

OMPL's random generator is seeded from the run's ``numpy.random.Generator`` before any sampler
exists, so a seed reproduces a run. OMPL's console output is switched off. Every OMPL object
is dropped before a function returns: nanobind reports "leaked instances" at interpreter exit
for OMPL objects still holding Python callables.

Not offered: PRM and PRMstar (their worker thread deadlocks on Python callbacks), BFMT (it
crashed the process in libompl on 26 of 138 runs on the cluttered maps), and the informed planners
(InformedRRTstar, SORRTstar, BITstar, AORRTC), which need real-vector spaces.
"""

from __future__ import annotations

import atexit
import gc
import logging
import math
import os
import sys
import time
import weakref
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from planner.core.arm import Arm, wrap_float
from planner.core.budget import Deadline, resolve
from planner.core.metrics import Metric, joint_delta, path_cost
from planner.core.pathcheck import START_TOLERANCE
from planner.core.problem import Problem
from planner.core.result import PlanResult, Status, Tree
from planner.motion.goals import make_goal_region
from planner.motion.ompl_options import (
    BATCH_PLANNERS,
    GOAL_BIASED,
    OPTIMIZING,
    RANGED,
    OmplOptions,
    OmplPlanner,
    SimplifyMethod,
)
from planner.motion.run import build_result
from planner.motion.space import JointSpace

log = logging.getLogger(__name__)


#: Largest seed handed to OMPL's generator (OMPL rejects 0).
MAX_OMPL_SEED = 2**31 - 1


#: Interpolated states (fractions of the motion) checked with the plain-float state checker
#: before the certified check, most informative first: the end state, then bisection points.
PRECHECK_FRACTIONS = (1.0, 0.5, 0.25, 0.75)


#: Most configurations whose joint positions the joints-metric objective keeps.
FK_CACHE_SIZE = 200_000


# ---------------------------------------------------------------------- OMPL objects
class _Joints:
    """Reading and writing joint angles of OMPL compound states, with plain floats."""

    def __init__(self, arm: Arm) -> None:
        self.n = arm.n_joints
        space = JointSpace(arm)
        self.limited = tuple(bool(v) for v in space.limited)
        self.low = tuple(float(v) for v in space.low)
        self.high = tuple(float(v) for v in space.high)
        self.levers = tuple(float(v) for v in arm.lever_arms)

    def space(self) -> ob.CompoundStateSpace:
        """The compound state space: SO(2) per free joint, a bounded line per limited one."""
        space = ob.CompoundStateSpace()
        for limited, lo, hi in zip(self.limited, self.low, self.high):
            if limited:
                line = ob.RealVectorStateSpace(1)
                line.setBounds(lo, hi)
                space.addSubspace(line, 1.0)
            else:
                space.addSubspace(ob.SO2StateSpace(), 1.0)
        return space

    def reader(self) -> Callable[[ob.State], list[float]]:
        """A function returning the joint angles of a state as a list of floats."""
        idx = range(self.n)
        if not any(self.limited):
            return lambda s: [s[i].value for i in idx]
        lim = self.limited
        return lambda s: [s[i][0] if lim[i] else s[i].value for i in idx]

    def write(self, state: ob.State, q: Sequence[float]) -> None:
        """Set a state's joints to ``q`` (free joints wrapped to ``[-pi, pi)``)."""
        for i, (v, lim) in enumerate(zip(q, self.limited)):
            if lim:
                state[i][0] = float(v)
            else:
                state[i].value = wrap_float(float(v))

    def interpolate(self, a: Sequence[float], b: Sequence[float], t: float) -> list[float]:
        """Plain-float :func:`planner.core.metrics.interpolate` of one pair."""
        out = []
        for x, y, lim in zip(a, b, self.limited):
            d = y - x if lim else wrap_float(y - x)
            out.append(x + t * d if lim else wrap_float(x + t * d))
        return out


class _CertifiedMotionValidator(ob.MotionValidator):
    """Accepts a motion only if :meth:`MotionChecker.motion_valid` certifies it."""

    def __init__(self, si: ob.SpaceInformation, problem: Problem, joints: _Joints) -> None:
        super().__init__(si)
        self._motion = problem.motion
        self._state_valid = problem.validity.is_valid_one
        self._joints = joints
        self._read = joints.reader()
        self._resolution = problem.motion.options.resolution
        #: Motions asked about, and how many the plain-float pre-check rejected.
        self.checked = 0
        self.prechecked_out = 0

    def checkMotion(self, s1: ob.State, s2: ob.State) -> bool:  # noqa: N802 (OMPL's name)
        self.checked += 1
        a, b = self._read(s1), self._read(s2)
        joints = self._joints
        span = sum(abs(y - x if lim else wrap_float(y - x)) * r
                   for x, y, lim, r in zip(a, b, joints.limited, joints.levers))
        # interior states only for motions spanning more resolution steps than states looked at
        steps = max(1, math.ceil(span / self._resolution))
        for k, t in enumerate(PRECHECK_FRACTIONS):
            if k >= steps:
                break
            if not self._state_valid(b if t == 1.0 else joints.interpolate(a, b, t)):
                self.prechecked_out += 1
                return False
        return self._motion.motion_valid(np.asarray(a), np.asarray(b))


class _EndEffectorGoal(ob.GoalSampleableRegion):
    """End effector within the goal tolerance of the goal position, with finite goal states.

    ``sampleGoal`` hands out the goal states in turn (the first one first), so the planner's
    goal samples depend only on how often it asks.
    """

    def __init__(self, si: ob.SpaceInformation, arm: Arm, joints: _Joints, position: np.ndarray,
                 tolerance: float, configs: np.ndarray) -> None:
        super().__init__(si)
        self.setThreshold(float(tolerance))
        self._fk = arm.joint_positions_one
        self._read = joints.reader()
        self._joints = joints
        self._gx, self._gy = float(position[0]), float(position[1])
        self._configs = [[float(v) for v in q] for q in np.atleast_2d(configs)]
        self._handed_out = 0

    def distanceGoal(self, state: ob.State) -> float:  # noqa: N802 (OMPL's name)
        x, y = self._fk(self._read(state))[-1]
        return math.hypot(x - self._gx, y - self._gy)

    def sampleGoal(self, state: ob.State) -> None:  # noqa: N802 (OMPL's name)
        self._joints.write(state, self._configs[self._handed_out % len(self._configs)])
        self._handed_out += 1

    def maxSampleCount(self) -> int:  # noqa: N802 (OMPL's name)
        return len(self._configs)


class _JointsObjective(ob.OptimizationObjective):
    """Path cost in the ``joints`` metric (workspace units), the project's default cost.

    Batch planners ask for the cost of the same states' motions many times over, so joint
    positions are cached per configuration (the cache is emptied when it grows past
    :data:`FK_CACHE_SIZE` entries).
    """

    def __init__(self, si: ob.SpaceInformation, arm: Arm, joints: _Joints) -> None:
        super().__init__(si)
        self._fk = arm.joint_positions_one
        self._read = joints.reader()
        self._cache: dict[tuple[float, ...], list[tuple[float, float]]] = {}

    def _positions(self, state: ob.State) -> list[tuple[float, float]]:
        key = tuple(self._read(state))
        pts = self._cache.get(key)
        if pts is None:
            if len(self._cache) >= FK_CACHE_SIZE:
                self._cache.clear()
            pts = self._cache[key] = self._fk(key)[1:]
        return pts

    def stateCost(self, state: ob.State) -> ob.Cost:  # noqa: N802 (OMPL's name)
        return ob.Cost(0.0)

    def motionCost(self, s1: ob.State, s2: ob.State) -> ob.Cost:  # noqa: N802 (OMPL's name)
        pa, pb = self._positions(s1), self._positions(s2)
        return ob.Cost(sum(math.hypot(xb - xa, yb - ya) for (xa, ya), (xb, yb) in zip(pa, pb)))


class _EndEffectorProjection(ob.ProjectionEvaluator):
    """Projects a state to its end-effector position (the KPIECE planners' grid)."""

    def __init__(self, space: ob.StateSpace, arm: Arm, joints: _Joints) -> None:
        super().__init__(space)
        self._fk = arm.joint_positions_one
        self._read = joints.reader()

    def getDimension(self) -> int:  # noqa: N802 (OMPL's name)
        return 2

    def project(self, state: ob.State, projection: np.ndarray) -> None:
        x, y = self._fk(self._read(state))[-1]
        projection[0] = x
        projection[1] = y


def _quiet_ompl() -> None:
    """Switch off OMPL's console output (its default level is DEBUG)."""
    ou.setLogLevel(ou.LOG_NONE)


def _seed_ompl(rng: np.random.Generator) -> int:
    """Seed OMPL's generator from ``rng``; call before any OMPL sampler or planner exists.

    OMPL derives every sampler's seed from this one, so re-seeding before each run makes runs
    in one process as reproducible as runs in fresh processes.
    """
    seed = int(rng.integers(1, MAX_OMPL_SEED))
    ou.RNG.setSeed(seed)
    return seed


#: Setups not yet garbage-collected; see :func:`_mute_leak_report_at_exit`.
_LIVE_SETUPS: weakref.WeakSet[_OmplSetup] = weakref.WeakSet()


_EXIT_GUARD: list[bool] = []


def _mute_leak_report_at_exit() -> None:
    """At exit, silence stderr if an OMPL setup is still alive (e.g. held by a traceback).

    nanobind reports every OMPL object that holds a Python callable at interpreter exit as
    "leaked" on stderr, and this cannot be switched off from Python. Normally every setup is
    gone by then and nothing is muted; otherwise stderr is flushed (tracebacks are already
    out) and file descriptor 2 is pointed at ``/dev/null``.
    """
    gc.collect()
    if len(_LIVE_SETUPS):
        sys.stdout.flush()
        sys.stderr.flush()
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 2)
        os.close(devnull)


class _OmplSetup:
    """A ``SimpleSetup`` for a problem, owning every Python object OMPL calls back into.

    OMPL keeps only C++ references to the validity checker, motion validator, goal, objective
    and projection; this object holds the Python ones for as long as the setup lives.
    """

    def __init__(self, problem: Problem) -> None:
        if not _EXIT_GUARD:
            atexit.register(_mute_leak_report_at_exit)
            _EXIT_GUARD.append(True)
        _LIVE_SETUPS.add(self)
        self.problem = problem
        self.joints = joints = _Joints(problem.arm)
        self.read = read = joints.reader()
        self.space = joints.space()
        self.projection = _EndEffectorProjection(self.space, problem.arm, joints)
        self.space.registerDefaultProjection(self.projection)
        self.ss = og.SimpleSetup(self.space)
        self.si = self.ss.getSpaceInformation()
        state_valid = problem.validity.is_valid_one
        self.ss.setStateValidityChecker(lambda s: state_valid(read(s)))
        self.motion_validator = _CertifiedMotionValidator(self.si, problem, joints)
        self.si.setMotionValidator(self.motion_validator)
        self.objective = _JointsObjective(self.si, problem.arm, joints)
        self.ss.setOptimizationObjective(self.objective)
        self.goal: _EndEffectorGoal | None = None

    def set_goal(self, position: np.ndarray, tolerance: float, configs: np.ndarray) -> None:
        """Use the end-effector goal region with goal states ``configs`` ``(G, n)``."""
        self.goal = _EndEffectorGoal(self.si, self.problem.arm, self.joints, position, tolerance, configs)
        self.ss.setGoal(self.goal)

    def state(self, q: Sequence[float]) -> ob.State:
        """A new state (owned by Python) holding ``q``."""
        s = self.si.allocState()
        self.joints.write(s, q)
        return s

    def path(self, configs: np.ndarray) -> og.PathGeometric:
        """An OMPL path through the waypoints ``configs`` ``(N, n)`` (OMPL copies the states)."""
        return og.PathGeometric(self.si, [self.state(q) for q in configs])

    def configs(self, path: og.PathGeometric) -> np.ndarray:
        """Waypoints ``(N, n)`` of an OMPL path."""
        return np.array([self.read(s) for s in path.getStates()], dtype=float).reshape(-1, self.joints.n)


def _make_planner(si: ob.SpaceInformation, options: OmplOptions) -> ob.Planner:
    kind = options.planner
    planner = getattr(og, kind.value)(si)
    if options.range is not None and kind in RANGED:
        planner.setRange(options.range)
    if kind in GOAL_BIASED:
        planner.setGoalBias(options.goal_bias)
    if kind in BATCH_PLANNERS:
        planner.setNumSamples(options.batch_samples)
    return planner


def _trees(pd: ob.PlannerData, read: Callable[[ob.State], list[float]], n: int) -> tuple[Tree, ...]:
    """Search trees from OMPL planner data.

    Vertices are grouped by their tag (bidirectional planners tag the start tree and the goal
    tree differently); each connected component of a group, over edges inside the group,
    becomes one :class:`Tree`, rooted at a start vertex, else a goal vertex, else its first
    vertex, with parents in breadth-first order. Isolated vertices (unconnected samples of
    batch planners) are left out.
    """
    count = pd.numVertices()
    configs = np.array([read(pd.getVertex(i).getState()) for i in range(count)],
                       dtype=float).reshape(-1, n)
    tags = [pd.getVertex(i).getTag() for i in range(count)]
    nbrs: list[list[int]] = [[] for _ in range(count)]
    for u in range(count):
        for w in pd.getEdges(u):
            if tags[w] == tags[u]:
                nbrs[u].append(w)
                nbrs[w].append(u)
    roots = ([pd.getStartIndex(i) for i in range(pd.numStartVertices())]
             + [pd.getGoalIndex(i) for i in range(pd.numGoalVertices())] + list(range(count)))
    seen = np.zeros(count, dtype=bool)
    out = []
    for root in roots:
        if seen[root] or not nbrs[root]:
            continue
        order, parent = [root], {root: -1}
        seen[root] = True
        for u in order:
            for w in nbrs[u]:
                if not seen[w]:
                    seen[w] = True
                    parent[w] = u
                    order.append(w)
        local = {v: k for k, v in enumerate(order)}
        parents = np.array([-1 if parent[v] < 0 else local[parent[v]] for v in order], dtype=int)
        out.append(Tree(configs=configs[order], parents=parents))
    return tuple(out)


# ---------------------------------------------------------------------- planning
def plan_ompl(problem: Problem, options: OmplOptions | None = None,
              rng: np.random.Generator | None = None, deadline: Deadline | None = None) -> PlanResult:
    """Plan a motion to the problem's goal with an OMPL planner.

    Parameters
    ----------
    problem
        A problem with a goal.
    options
        Planner, budgets and planner parameters.
    rng
        The run's only source of randomness: it seeds OMPL's generator and the inverse
        kinematics of a position goal (default: a fresh unseeded generator).
    deadline
        The caller's deadline (also capped at ``options.max_time_s``); cancelling it stops OMPL
        at its next termination-condition poll.

    Returns
    -------
    PlanResult
        ``SOLVED`` with an exact solution, whose path starts at ``problem.start`` itself and
        whose ``cost`` is its joints-metric length; ``TIMEOUT`` when a budget ran out first;
        ``FAILED`` otherwise (no goal states, the planner gave up). ``time_s`` covers
        everything but extracting the trees for pictures; ``tree_size`` counts every vertex
        of OMPL's planner data (``trees`` leave out isolated samples). ``extra`` holds OMPL's seed and
        status, motion-check counts and, when simplified, the raw cost.
    """
    options = options or OmplOptions()
    rng = rng if rng is not None else np.random.default_rng()
    t0 = time.perf_counter()
    try:
        return _plan(problem, options, rng, t0, resolve(deadline, options.max_time_s))
    finally:
        gc.collect()  # the setup is unreachable now: free its OMPL objects before exit can


@dataclass
class _SolveOutcome:
    """What :func:`_solve` learnt, before it becomes a :class:`PlanResult`."""

    status: Status
    reason: str
    path: np.ndarray | None = None
    iterations: int = 0
    time_s: float = 0.0
    tree_size: int = 0
    trees: tuple[Tree, ...] = ()
    extra: dict[str, Any] = field(default_factory=dict)


def _plan(problem: Problem, options: OmplOptions, rng: np.random.Generator, t0: float,
          deadline: Deadline) -> PlanResult:
    out = _solve(problem, options, rng, t0, deadline)
    n = problem.arm.n_joints
    path = np.zeros((0, n)) if out.path is None else out.path
    return build_result(problem, f"ompl:{options.planner.value}", options, status=out.status, reason=out.reason,
                        started=t0, path=path, iterations=out.iterations, tree_size=out.tree_size,
                        trees=out.trees, time_s=out.time_s or None, extra=out.extra)


def _solve(problem: Problem, options: OmplOptions, rng: np.random.Generator, t0: float,
           deadline: Deadline) -> _SolveOutcome:
    if problem.goal is None:
        return _SolveOutcome(Status.FAILED, "the problem has no goal")
    _quiet_ompl()
    seed = _seed_ompl(rng)
    try:
        region = make_goal_region(problem, rng, ik_solutions=options.goal_samples)
    except ValueError as exc:
        return _SolveOutcome(Status.FAILED, str(exc))
    setup = _OmplSetup(problem)
    ss = setup.ss
    setup.set_goal(region.position, region.tolerance, region.configs)
    ss.setStartState(setup.state(problem.start))
    if options.planner in OPTIMIZING:
        # OMPL stops an optimising planner once the cost is below the threshold; no cost is
        # below 0, so without a threshold it optimises until the budget ends
        threshold = 0.0 if options.cost_threshold is None else options.cost_threshold
        setup.objective.setCostThreshold(ob.Cost(threshold))
    ss.setPlanner(_make_planner(setup.si, options))
    ss.setup()

    polls = [0]
    max_polls = options.max_iterations

    def budget_spent() -> bool:
        polls[0] += 1
        return polls[0] > max_polls or deadline.expired()

    status = ss.solve(ob.PlannerTerminationCondition(budget_spent))
    spent = polls[0] > max_polls or deadline.expired()
    out = _SolveOutcome(Status.FAILED, "", iterations=min(polls[0], max_polls))
    mv = setup.motion_validator
    out.extra = {"ompl_seed": seed, "ompl_status": status.asString(), "motion_checks": mv.checked,
                 "motions_prechecked_out": mv.prechecked_out}
    if ss.haveExactSolutionPath():
        _take_solution(setup, options, out)
    elif spent:
        out.status = Status.TIMEOUT
        out.reason = f"budget spent after {out.iterations} iterations (OMPL: {status.asString()})"
    else:
        out.reason = f"OMPL gave up: {status.asString()}"
    out.time_s = time.perf_counter() - t0
    pd = ob.PlannerData(setup.si)
    ss.getPlannerData(pd)
    out.tree_size = pd.numVertices()
    if options.record_tree:
        out.trees = _trees(pd, setup.read, problem.arm.n_joints)
    return out


def _take_solution(setup: _OmplSetup, options: OmplOptions, out: _SolveOutcome) -> None:
    """Read, optionally simplify and re-check OMPL's solution into ``out``."""
    problem = setup.problem
    raw = setup.configs(setup.ss.getSolutionPath())
    raw[0] = _restore(problem.arm, problem.start, raw[0])
    path = raw
    if options.simplify:
        path = _better(problem, raw, _simplify(setup, raw, SimplifyMethod.SIMPLIFY, options.simplify_time_s))
        out.extra["raw_cost"] = path_cost(problem.arm, raw, Metric.JOINTS)
    # defence in depth: never report as solved a path our own checkers reject
    if not (problem.motion.path_valid(path) and problem.goal_reached(path[-1])):
        out.reason = "OMPL's solution fails the certified motion check or the goal test"
        return
    out.status = Status.SOLVED
    out.path = path
    out.reason = f"goal reached after {out.iterations} iterations"


def _restore(arm: Arm, original: np.ndarray, q: np.ndarray) -> np.ndarray:
    """``original`` (a copy) when ``q`` is the same configuration up to wrapping, else ``q``.

    OMPL hands back free joints wrapped to ``[-pi, pi)``; this keeps the caller's spelling of
    the start and of the endpoints of a path given to the simplifier.
    """
    if np.abs(joint_delta(arm, original, q)).max() <= START_TOLERANCE:
        return np.array(original, dtype=float)
    return q


def _better(problem: Problem, before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """``after`` unless it is longer (joints metric) than ``before`` or fails the motion check."""
    arm = problem.arm
    if path_cost(arm, after, Metric.JOINTS) > path_cost(arm, before, Metric.JOINTS):
        log.debug("OMPL's simplifier lengthened the path; keeping the original")
        return before
    if not problem.motion.path_valid(after):
        log.warning("OMPL's simplifier returned a path failing the motion check; keeping the original")
        return before
    return after


# ---------------------------------------------------------------------- simplification
def _simplify(setup: _OmplSetup, configs: np.ndarray, method: SimplifyMethod, max_time_s: float) -> np.ndarray:
    path = setup.path(configs)
    simplifier = og.PathSimplifier(setup.si, None, setup.objective)
    if method is SimplifyMethod.SIMPLIFY:
        simplifier.simplify(path, max_time_s)
    elif method is SimplifyMethod.SIMPLIFY_MAX:
        simplifier.simplifyMax(path)
    elif method is SimplifyMethod.SMOOTH_BSPLINE:
        simplifier.smoothBSpline(path)
    else:
        step = (simplifier.reduceVertices if method is SimplifyMethod.REDUCE_VERTICES
                else simplifier.partialShortcutPath)
        deadline = time.perf_counter() + max_time_s
        while step(path) and time.perf_counter() < deadline:
            pass
    out = setup.configs(path)
    arm = setup.problem.arm
    out[0] = _restore(arm, configs[0], out[0])
    out[-1] = _restore(arm, configs[-1], out[-1])
    return out


def simplify_ompl(problem: Problem, path: np.ndarray, method: SimplifyMethod = SimplifyMethod.SIMPLIFY_MAX,
                  max_time_s: float = 1.0, rng: np.random.Generator | None = None) -> np.ndarray:
    """Shorten a path with OMPL's ``PathSimplifier`` under the certified motion check.

    OMPL knows nothing of inspection coverage: it keeps the first and the last waypoint and
    may drop or move any other. Every new motion is accepted only when the certified motion
    validator accepts it; shortcuts are judged by the joints-metric cost.

    Parameters
    ----------
    problem
        Supplies the arm, the state validity and the motion checker.
    path
        Waypoints ``(N, n)`` (radians) of a valid path.
    method
        Which simplifier operation runs.
    max_time_s
        Budget (seconds) of the time-bounded methods (``simplify``, ``reduce_vertices``,
        ``shortcut``); ``simplify_max`` and ``smooth_bspline`` run to completion.
    rng
        Seeds OMPL's generator, which draws the simplifier's random shortcuts.

    Returns
    -------
    numpy.ndarray
        The new waypoints ``(M, n)``, or a copy of ``path`` when the result would be longer
        in the joints metric. Endpoints are returned exactly as given.

    Raises
    ------
    ValueError
        ``path`` is not a valid path of ``problem`` (the simplifier assumes one).
    """
    method = SimplifyMethod(method)
    if not max_time_s > 0.0:
        raise ValueError(f"max_time_s must be a positive number of seconds, got {max_time_s}")
    path = np.array(path, dtype=float)
    if path.ndim != 2 or path.shape[1] != problem.arm.n_joints or len(path) == 0:
        raise ValueError(f"expected a path of shape (N, {problem.arm.n_joints}), got {path.shape}")
    if not problem.motion.path_valid(path):
        raise ValueError("the path to simplify is not valid (a waypoint or motion collides)")
    if len(path) < 3:
        return path
    rng = rng if rng is not None else np.random.default_rng()
    _quiet_ompl()
    _seed_ompl(rng)
    try:
        return _simplify_with_new_setup(problem, path, method, max_time_s)
    finally:
        gc.collect()


def _simplify_with_new_setup(problem: Problem, path: np.ndarray, method: SimplifyMethod,
                             max_time_s: float) -> np.ndarray:
    setup = _OmplSetup(problem)
    setup.si.setup()  # not ss.setup(): without a goal and planner that one crashes
    return _better(problem, path, _simplify(setup, path, method, max_time_s)).copy()


__all__ = ["OmplOptions", "OmplPlanner", "SimplifyMethod", "plan_ompl", "simplify_ompl"]
