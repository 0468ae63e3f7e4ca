"""Viewpoint IK: a valid configuration whose camera sees a given point.

The problem is a nonlinear program solved by IPOPT through CasADi, built once per (arm, world)
and re-solved with parameters (target point, reference configuration, margin):

* decision variables: the joint angles, plus an angle and an offset per separating line;
* objective (default mode): stay close to the reference configuration ``q_ref``
  (:func:`planner.symbolic.joint_closeness`), subject to the viewing cost
  ``J = (d / range)^2 + (2 * offset / fov)^2 <= 1 - margin``; or (objective mode) minimise ``J``
  plus a small pull toward ``q_ref``;
* constraints: a standoff ``|ee - target| >= standoff`` (the bearing is undefined at the target);
  every joint inside the bounds; each link clear of each convex obstacle piece, the sight
  segment end effector -> target clear of each piece (no occlusion), non-adjacent links clear
  of each other, with self-occlusion the sight segment clear of the other links — all as
  separating lines (see :mod:`planner.symbolic`). Limited joints are variable bounds.

Every answer is verified with the exact core predicates (:meth:`ArmValidity.is_valid` and
:meth:`Visibility.seen`); IPOPT's own status is reported but never trusted. A failed or
unverified solve is retried from other starts — the reference configuration, a constructive
guess (the arm stretched toward the target), then random valid configurations — up to
``max_starts``. Points no configuration can see because they lie inside an obstacle or beyond
reach + range fail at once, without a solve.

The seed's naive gradient descent on ``J`` is kept as :attr:`ViewpointMode.GRADIENT`, the
baseline of ``scripts/bench_viewpoint.py``.
"""

from __future__ import annotations

import logging
import math
import time
import weakref
from collections.abc import Iterator
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import casadi as ca
import numpy as np

from planner.arm import Arm, wrap_angle
from planner.metrics import joint_delta, normalise
from planner.problem import Problem
from planner.symbolic import (
    NLPBuilder,
    bounds_constraints,
    clear_of_each_other,
    clear_of_pieces,
    convex_pieces,
    forward_kinematics,
    joint_closeness,
    link_pairs,
    scaled_geometry,
    standoff,
    visibility_cost,
)
from planner.validity import ArmValidity
from planner.visibility import Visibility
from planner.world import World

log = logging.getLogger(__name__)

#: Default clearance of links and sight segment from obstacles, as a fraction of the arm's reach.
CLEARANCE_FRACTION = 0.005
#: Default standoff, as a fraction of the camera range (of the reach when the range is unlimited).
STANDOFF_FRACTION = 0.15
#: Random configurations drawn per batch when looking for a valid random start.
SAMPLE_BATCH = 64
#: Batches drawn before giving up on finding a valid random start.
SAMPLE_ROUNDS = 20
#: Valid configurations pre-sampled per solver to rank constructive starts (see ``pool_size``).
DEFAULT_POOL_SIZE = 4096
#: Pool configurations whose sight segment is tested for occlusion per solve (best by ``J``).
POOL_SHORTLIST = 32
#: Score added to a pool configuration whose sight segment to the target is blocked.
OCCLUSION_PENALTY = 10.0
#: Scale of the target-side margin of the sight segment: at most this fraction of the target's
#: distance to a piece, so points close to a wall stay feasible.
TARGET_MARGIN_FRACTION = 0.5


class ViewpointMode(str, Enum):
    """How the viewpoint NLP is posed."""

    #: minimise the distance to ``q_ref`` subject to ``J <= 1 - margin`` (default).
    CONSTRAINT = "constraint"
    #: minimise ``J`` (plus ``reference_weight`` times the distance to ``q_ref``).
    OBJECTIVE = "objective"
    #: the seed's baseline: plain gradient descent on ``J`` from the start, no constraints,
    #: stopped at ``J < 1``.
    GRADIENT = "gradient"


class Symbolics(str, Enum):
    """CasADi expression type the NLP is built with."""

    #: scalar expression graphs (fastest here).
    SX = "sx"
    #: matrix expression graphs expanded to SX by the solver (``expand=True``).
    MX_EXPAND = "mx-expand"
    #: matrix expression graphs, not expanded.
    MX = "mx"


@dataclass(frozen=True)
class ViewpointOptions:
    """Options of :class:`ViewpointSolver`.

    Attributes
    ----------
    mode
        NLP formulation (or the gradient-descent baseline).
    margin
        Required viewing margin: ``J <= 1 - margin`` (dimensionless, in ``[0, 1)``).
    clearance
        Distance kept between links, sight segment and obstacles, between non-adjacent links
        and from the bounds (workspace units); ``None``: ``CLEARANCE_FRACTION`` of the reach.
    standoff
        Smallest camera-to-target distance (workspace units); ``None``: ``STANDOFF_FRACTION`` of
        the range (of the reach for an unlimited range).
    max_starts
        Starts tried per solve (reference, constructive guess, random valid configurations).
    max_time_s
        Wall-clock budget of one :meth:`ViewpointSolver.solve` (seconds); no new start is
        begun after it and IPOPT's own wall-time limit is set to what is left.
    max_iter
        IPOPT iterations per start.
    tol, acceptable_tol
        IPOPT convergence tolerances (success is judged by the exact checker anyway).
    reference_weight
        Weight of the distance to ``q_ref`` (radians squared) in objective mode.
    symbolics
        Expression type of the NLP.
    jit
        Compile the NLP's functions with CasADi's JIT (needs a C compiler; see the benchmark).
    warm_multipliers
        Start IPOPT from the multipliers of the previous successful solve of this solver.
    gd_step
        Gradient-descent baseline: step per unit gradient (radians).
    gd_iterations
        Gradient-descent baseline: iterations per start.
    ipopt_options
        Extra IPOPT options as ``(name, value)`` pairs, e.g. ``(("mu_strategy", "adaptive"),)``.
    """

    mode: ViewpointMode = ViewpointMode.CONSTRAINT
    margin: float = 0.1
    clearance: float | None = None
    standoff: float | None = None
    max_starts: int = 10
    max_time_s: float = 2.0
    max_iter: int = 100
    tol: float = 1e-4
    acceptable_tol: float = 1e-3
    reference_weight: float = 1e-3
    symbolics: Symbolics = Symbolics.SX
    jit: bool = False
    warm_multipliers: bool = False
    gd_step: float = 0.01
    gd_iterations: int = 200
    pool_size: int = DEFAULT_POOL_SIZE
    pool_seed: int = 0
    ipopt_options: tuple[tuple[str, Any], ...] = (("mu_strategy", "adaptive"),)

    def __post_init__(self) -> None:
        object.__setattr__(self, "mode", ViewpointMode(self.mode))
        object.__setattr__(self, "symbolics", Symbolics(self.symbolics))
        if not 0.0 <= self.margin < 1.0:
            raise ValueError(f"margin must be in [0, 1), got {self.margin}")
        for name in ("clearance", "standoff"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be a non-negative number of workspace units or None, got {v}")
        if self.max_starts < 1:
            raise ValueError(f"max_starts must be >= 1, got {self.max_starts}")
        if not self.max_time_s > 0.0:
            raise ValueError(f"max_time_s must be positive, got {self.max_time_s}")
        if self.max_iter < 1 or self.gd_iterations < 1:
            raise ValueError("max_iter and gd_iterations must be >= 1")
        if not (self.tol > 0.0 and self.acceptable_tol > 0.0):
            raise ValueError("tol and acceptable_tol must be positive")
        if not (self.reference_weight >= 0.0 and self.gd_step > 0.0):
            raise ValueError("reference_weight must be >= 0 and gd_step > 0")
        object.__setattr__(self, "ipopt_options", tuple((str(k), v) for k, v in self.ipopt_options))


@dataclass(frozen=True, eq=False)
class ViewpointResult:
    """Outcome of one viewpoint solve.

    Attributes
    ----------
    config
        The configuration found (radians; free joints wrapped to ``[-pi, pi)``), or ``None``.
        When set it is valid and sees the target according to the exact checker.
    success
        Whether ``config`` is set.
    J
        Viewing cost of ``config`` (dimensionless; ``inf`` without one).
    solve_time_s
        Wall-clock time of the whole solve, all starts (seconds).
    iterations
        IPOPT (or gradient-descent) iterations over all starts.
    starts_used
        Starts tried (0 when the target was rejected without solving).
    ipopt_status
        IPOPT's return status of the last start (``""`` when none ran).
    reason
        One line: why the solve failed, or ``"ok"``.
    """

    config: np.ndarray | None
    success: bool
    J: float
    solve_time_s: float
    iterations: int
    starts_used: int
    ipopt_status: str
    reason: str = "ok"


def viewing_cost(arm: Arm, q: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The viewing cost ``J`` of configurations ``(B, n)`` (or one ``(n,)``) for a target (numpy).

    ``J = (d / range)^2 + (2 * offset / fov)^2`` with ``d`` the camera-target distance
    (workspace units) and ``offset`` the wrapped bearing offset (radians); the range term is
    dropped for an unlimited range. ``J <= 1`` means in range and inside the field of view.
    """
    q = np.asarray(q, dtype=float)
    return _cost_from(arm, arm.end_effector(q), arm.heading(q), np.asarray(target, dtype=float))


def _cost_from(arm: Arm, ee: np.ndarray, heading: np.ndarray, target: np.ndarray) -> np.ndarray:
    d = target - ee
    off = wrap_angle(np.arctan2(d[..., 1], d[..., 0]) - heading)
    J = (2.0 * off / arm.fov) ** 2
    if arm.range is not None:
        J = J + (d * d).sum(axis=-1) / (arm.range * arm.range)
    return J


@dataclass
class _Nlp:
    """A built NLP: solver, initial-guess function, bounds, and the last multipliers."""

    solver: ca.Function
    init: ca.Function
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    sight_rows: list[slice] = field(default_factory=list)
    lam_x: np.ndarray | None = None
    lam_g: np.ndarray | None = None


class ViewpointSolver:
    """Viewpoint IK for one arm in one world; build once, solve many times.

    The NLP is posed in units of the arm's reach (see :func:`planner.symbolic.scaled_geometry`);
    inputs and outputs are in workspace units.

    Parameters
    ----------
    arm, world
        The robot and the workspace.
    options
        Formulation, budgets and solver options.
    """

    def __init__(self, arm: Arm, world: World, options: ViewpointOptions | None = None) -> None:
        t0 = time.perf_counter()
        self.arm = arm
        self.world = world
        self.options = o = options if options is not None else ViewpointOptions()
        self.validity = ArmValidity(arm, world)
        #: Length unit of the NLP (workspace units).
        self.scale = arm.reach
        self._arm_s, self._world_s = scaled_geometry(arm, world, self.scale)
        #: Clearance kept by the NLP (workspace units).
        self.clearance = CLEARANCE_FRACTION * arm.reach if o.clearance is None else o.clearance
        camera_scale = arm.reach if arm.range is None else arm.range
        #: Smallest camera-target distance of the NLP (workspace units).
        self.standoff = STANDOFF_FRACTION * camera_scale if o.standoff is None else o.standoff
        #: Convex obstacle pieces, in NLP units.
        self.pieces = convex_pieces(self._world_s)
        self._cost = self._build_cost()
        self._pool_q, self._pool_ee, self._pool_heading = self._build_pool()
        self._nlp = None if o.mode is ViewpointMode.GRADIENT else self._build_nlp()
        #: Time spent building the solver (seconds).
        self.build_time_s = time.perf_counter() - t0

    # ------------------------------------------------------------------ building
    def _build_cost(self) -> ca.Function:
        """``(q, target) -> (J, dJ/dq)`` in workspace units (the baseline's gradient)."""
        q = ca.SX.sym("q", self.arm.n_joints)
        target = ca.SX.sym("target", 2)
        pts, heading = forward_kinematics(self.arm, q)
        J = visibility_cost(self.arm, pts, heading, (target[0], target[1]))
        return ca.Function("viewing_cost", [q, target], [J, ca.gradient(J, q)])

    def _build_pool(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Valid configurations sampled once (seeded by ``pool_seed``), with their cameras."""
        rng = np.random.default_rng(self.options.pool_seed)
        q = self.random_valid(rng, self.options.pool_size, rounds=self.options.pool_size)
        return q, self.arm.end_effector(q), self.arm.heading(q)

    def _build_nlp(self) -> _Nlp:
        arm, o = self._arm_s, self.options
        b = NLPBuilder(ca.SX if o.symbolics is Symbolics.SX else ca.MX)
        n = arm.n_joints
        q = b.primary("q", n, arm.lower, arm.upper)
        target_p = b.parameter("target", 2)
        q_ref = b.parameter("q_ref", n)
        margin = b.parameter("margin", 1)
        target_margin = b.parameter("target_margin", len(self.pieces))
        target = (target_p[0], target_p[1])
        pts, heading = forward_kinematics(arm, q)
        J = visibility_cost(arm, pts, heading, target)
        closeness = joint_closeness(arm, q, q_ref)
        if o.mode is ViewpointMode.CONSTRAINT:
            objective = closeness
            b.constrain([1.0 - margin[0] - J], label="viewing cost")
        else:
            objective = J + o.reference_weight * closeness
        stand = self.standoff / self.scale
        b.constrain([standoff(pts, target, stand) / (stand * stand)], label="standoff")

        c = self.clearance / self.scale
        radii = np.concatenate(([0.0], np.cumsum(arm.links)))
        bounds_constraints(b, self._world_s, pts, c, arm.base, radii)
        for j in range(n):
            near = [p for p in self.pieces if float(p.distance(np.asarray(arm.base))) <= radii[j + 1] + c]
            clear_of_pieces(b, f"link{j}", [pts[j], pts[j + 1]], near, c)
        sight_rows = [clear_of_pieces(b, f"sight{k}", [pts[-1], target], [piece], [c, target_margin[k]])[0]
                      for k, piece in enumerate(self.pieces)]
        for i, j in link_pairs(n):
            clear_of_each_other(b, f"links{i}_{j}", [pts[i], pts[i + 1]], [pts[j], pts[j + 1]], c)
        if arm.self_occlusion:
            for j in range(n - 1):
                clear_of_each_other(b, f"sight_link{j}", [pts[-1], target], [pts[j], pts[j + 1]], c)

        opts: dict[str, Any] = {
            "print_time": False,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.max_iter": o.max_iter,
            "ipopt.max_wall_time": o.max_time_s,
            "ipopt.tol": o.tol,
            "ipopt.acceptable_tol": o.acceptable_tol,
        }
        if o.warm_multipliers:
            opts["ipopt.warm_start_init_point"] = "yes"
        if o.symbolics is Symbolics.MX_EXPAND:
            opts["expand"] = True
        if o.jit:
            opts.update({"jit": True, "compiler": "shell", "jit_options": {"flags": ["-O2"]}})
        for key, value in o.ipopt_options:
            opts[f"ipopt.{key}"] = value
        solver = ca.nlpsol("viewpoint", "ipopt", b.nlp(objective), opts)
        init = b.init_function()
        if o.symbolics is not Symbolics.SX:
            init = init.expand()
        return _Nlp(solver=solver, init=init, lbx=b.lbx, ubx=b.ubx, lbg=b.lbg, ubg=b.ubg,
                    sight_rows=sight_rows)

    # ------------------------------------------------------------------ solving
    def unreachable_reason(self, target: np.ndarray) -> str | None:
        """Why no configuration can see ``target`` for sure, or ``None`` (cheap tests only)."""
        if self.validity.base_blocked:
            return "the arm's base lies in an obstacle"
        if bool(self.world.in_obstacle(target)):
            return f"target ({target[0]:g}, {target[1]:g}) lies inside an obstacle"
        dist = math.hypot(target[0] - self.arm.base[0], target[1] - self.arm.base[1])
        if dist > self.arm.reach + self.arm.sensor_range:
            return (f"target ({target[0]:g}, {target[1]:g}) is {dist:.1f} from the base, beyond "
                    f"reach + range = {self.arm.reach + self.arm.sensor_range:g}")
        if len(self._pool_q) == 0:
            return "no valid configuration found by sampling"
        return None

    def solve(self, target: np.ndarray, q_ref: np.ndarray | None = None,
              rng: np.random.Generator | None = None, margin: float | None = None) -> ViewpointResult:
        """Find a valid configuration that sees ``target``.

        Parameters
        ----------
        target
            The point to see ``(2,)`` (workspace units).
        q_ref
            Reference configuration ``(n,)`` (radians): the configuration the answer stays
            close to (constraint mode) and a start. ``None``: each start is its own reference.
        rng
            Source of the random starts; ``None`` uses ``numpy.random.default_rng(0)``.
        margin
            Viewing margin for this solve (``J <= 1 - margin``); ``None``: the options' margin.

        Returns
        -------
        ViewpointResult
            Never raises for an unreachable target: ``success`` is ``False`` with a reason.
        """
        t0 = time.perf_counter()
        o = self.options
        target = np.asarray(target, dtype=float).reshape(2)
        if not np.isfinite(target).all():
            raise ValueError(f"target must be finite, got {target}")
        if q_ref is not None:
            q_ref = self.arm.check_config_shape(q_ref)[0]
        margin = o.margin if margin is None else float(margin)
        if not 0.0 <= margin < 1.0:
            raise ValueError(f"margin must be in [0, 1), got {margin}")
        why = self.unreachable_reason(target)
        if why is not None:
            return ViewpointResult(None, False, math.inf, time.perf_counter() - t0, 0, 0, "", why)
        rng = rng if rng is not None else np.random.default_rng(0)
        check = Visibility(self.arm, self.world, target[None, :])
        target_s = target / self.scale
        target_margins = self._target_margins(target_s)
        deadline = t0 + o.max_time_s
        iterations, status, used = 0, "", 0
        reason = f"no verified viewpoint from {o.max_starts} start(s)"
        for start in self._starts(target, q_ref, rng):
            if used >= o.max_starts:
                break
            if time.perf_counter() >= deadline:
                reason = f"time budget of {o.max_time_s:g} s used up after {used} start(s)"
                break
            used += 1
            if self._nlp is None:
                q, its = self._descend(start, target)
            else:
                ref = q_ref if q_ref is not None else start
                q, its, status = self._run_nlp(start, target_s, ref, margin, target_margins)
            iterations += its
            q = normalise(self.arm, q)
            if np.isfinite(q).all() and self.validity.is_valid(q) and check.seen(q)[0]:
                J = float(viewing_cost(self.arm, q, target))
                return ViewpointResult(q, True, J, time.perf_counter() - t0, iterations, used, status)
        return ViewpointResult(None, False, math.inf, time.perf_counter() - t0, iterations, used,
                               status, reason)

    def _run_nlp(self, start: np.ndarray, target_s: np.ndarray, q_ref: np.ndarray, margin: float,
                 target_margins: np.ndarray) -> tuple[np.ndarray, int, str]:
        nlp = self._nlp
        p = np.concatenate((target_s, q_ref, [margin], target_margins))
        args: dict[str, Any] = {"x0": nlp.init(start, p), "p": p, "lbx": nlp.lbx, "ubx": nlp.ubx,
                                "lbg": nlp.lbg, "ubg": nlp.ubg}
        if self.options.warm_multipliers and nlp.lam_g is not None:
            args["lam_x0"], args["lam_g0"] = nlp.lam_x, nlp.lam_g
        sol = nlp.solver(**args)
        stats = nlp.solver.stats()
        if self.options.warm_multipliers and stats.get("success", False):
            nlp.lam_x, nlp.lam_g = np.asarray(sol["lam_x"]).ravel(), np.asarray(sol["lam_g"]).ravel()
        q = np.asarray(sol["x"]).ravel()[: self.arm.n_joints]
        return q, int(stats.get("iter_count", 0)), str(stats.get("return_status", ""))

    def _target_margins(self, target_s: np.ndarray) -> np.ndarray:
        """Target-side margin of the sight segment per piece (NLP units)."""
        dist = np.array([float(p.distance(target_s)) for p in self.pieces])
        return np.minimum(self.clearance / self.scale, TARGET_MARGIN_FRACTION * dist)

    def _descend(self, start: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, int]:
        """The seed's baseline: fixed-step gradient descent on ``J`` until ``J < 1``."""
        q = np.array(start, dtype=float)
        lo, hi = self.arm.lower, self.arm.upper
        for it in range(self.options.gd_iterations):
            J, grad = self._cost(q, target)
            if float(J) < 1.0:
                return q, it
            q = np.clip(q - self.options.gd_step * np.asarray(grad).ravel(), lo, hi)
        return q, self.options.gd_iterations

    # ------------------------------------------------------------------ starts
    def ranked_starts(self, target: np.ndarray, count: int = POOL_SHORTLIST,
                      q_ref: np.ndarray | None = None) -> np.ndarray:
        """The constructive starts for ``target``: up to ``count`` configurations, best first.

        Candidates are the :data:`POOL_SHORTLIST` pool configurations of lowest viewing cost
        ``J``, plus ``q_ref`` when it is valid. Those that already see the target (``J <= 1``,
        sight segment unblocked) come first, nearest to ``q_ref`` first; the others follow by
        ``J``, plus :data:`OCCLUSION_PENALTY` when occluded.
        """
        J = _cost_from(self.arm, self._pool_ee, self._pool_heading, target)
        short = min(POOL_SHORTLIST, len(J))
        idx = np.argpartition(J, short - 1)[:short] if short < len(J) else np.arange(len(J))
        cand, ee, J = self._pool_q[idx], self._pool_ee[idx], J[idx]
        if q_ref is not None and self.validity.is_valid(q_ref):
            cand = np.vstack((q_ref, cand))
            ee = np.vstack((self.arm.end_effector(q_ref), ee))
            J = np.concatenate((viewing_cost(self.arm, q_ref, target).reshape(1), J))
        blocked = self.world.segments_blocked(ee, np.broadcast_to(target, ee.shape))
        score = J + OCCLUSION_PENALTY * blocked
        good = (J <= 1.0) & ~blocked
        if q_ref is not None and good.any():
            d = joint_delta(self.arm, cand, q_ref)
            # negative scores sort the seeing candidates first, the nearest first
            score = np.where(good, -1.0 / (1.0 + (d * d).sum(axis=1)), score)
        return cand[np.argsort(score, kind="stable")[:count]]

    def random_valid(self, rng: np.random.Generator, count: int = 1,
                     rounds: int = SAMPLE_ROUNDS) -> np.ndarray:
        """Up to ``count`` uniformly random valid configurations ``(k, n)``, ``k < count`` only when
        ``rounds`` batches of :data:`SAMPLE_BATCH` samples held too few."""
        arm = self.arm
        lo = np.where(arm.limited, arm.lower, -math.pi)
        hi = np.where(arm.limited, arm.upper, math.pi)
        found: list[np.ndarray] = []
        have = 0
        batch = max(SAMPLE_BATCH, min(count, 16 * SAMPLE_BATCH))
        for _ in range(rounds):
            cand = rng.uniform(lo, hi, size=(batch, arm.n_joints))
            ok = cand[self.validity.is_valid(cand)]
            found.append(ok)
            have += len(ok)
            if have >= count:
                break
        return np.concatenate(found)[:count]

    def _starts(self, target: np.ndarray, q_ref: np.ndarray | None,
                rng: np.random.Generator) -> Iterator[np.ndarray]:
        """Starts in order: the constructive ones (:meth:`ranked_starts`), then random valid ones.

        The gradient-descent baseline starts, as the seed did, from the reference itself.
        """
        if self._nlp is None:
            if q_ref is not None:
                yield q_ref
        else:
            yield from self.ranked_starts(target, self.options.max_starts, q_ref)
        while True:
            q = self.random_valid(rng, 1)
            if len(q) == 0:
                return
            yield q[0]


# ---------------------------------------------------------------------- cache and convenience
_CACHE: weakref.WeakKeyDictionary[World, dict[tuple[Arm, ViewpointOptions], ViewpointSolver]] = (
    weakref.WeakKeyDictionary()
)


def get_solver(arm: Arm, world: World, options: ViewpointOptions | None = None) -> ViewpointSolver:
    """The cached :class:`ViewpointSolver` of ``(arm, world, options)``; built on first use.

    Worlds are compared by identity (the cache holds them weakly), arms and options by value.
    """
    options = options if options is not None else ViewpointOptions()
    per_world = _CACHE.setdefault(world, {})
    key = (arm, options)
    solver = per_world.get(key)
    if solver is None:
        solver = ViewpointSolver(arm, world, options)
        per_world[key] = solver
    return solver


def solve_viewpoint(problem_or_world: Problem | World, target: np.ndarray,
                    q_ref: np.ndarray | None = None, options: ViewpointOptions | None = None,
                    rng: np.random.Generator | None = None, arm: Arm | None = None) -> ViewpointResult:
    """Solve one viewpoint with the cached solver of a problem (or of a world and an arm).

    Parameters
    ----------
    problem_or_world
        A :class:`Problem`, or a :class:`World` (then ``arm``, default the course arm, is used).
    target, q_ref, rng
        See :meth:`ViewpointSolver.solve`.
    options
        Solver options (``None``: defaults).
    arm
        The robot when a world is given; must be ``None`` with a problem.
    """
    if isinstance(problem_or_world, Problem):
        if arm is not None:
            raise ValueError("give arm only with a World; a Problem has its own")
        arm, world = problem_or_world.arm, problem_or_world.world
    else:
        world = problem_or_world
        arm = arm if arm is not None else Arm()
    return get_solver(arm, world, options).solve(target, q_ref=q_ref, rng=rng)
