"""Viewpoint IK: a valid configuration whose camera sees a given point.

The problem is a nonlinear program solved by IPOPT through CasADi, built once per (arm, world)
and re-solved with parameters (target point, reference configuration, margin):

* decision variables: the joint angles (limited joints bounded), plus an angle and an offset
  per separating line;
* objective (default, :attr:`ViewpointMode.CONSTRAINT`): stay close to the reference
  configuration ``q_ref`` (:func:`planner.core.symbolic.joint_closeness`) subject to the viewing cost
  ``J = (d / range)^2 + (2 * offset / fov)^2 <= 1 - margin``; or
  (:attr:`ViewpointMode.OBJECTIVE`) minimise ``J`` plus a small pull toward ``q_ref``;
* constraints: a standoff ``|ee - target| >= standoff`` (the bearing is undefined at the
  target); every joint inside the bounds; each link clear of each convex obstacle piece; the
  sight segment end effector -> target clear of each piece (no occlusion); non-adjacent links
  clear of each other; with self-occlusion, the sight segment clear of the other links. All
  clearances are separating lines (see :mod:`planner.core.symbolic`), non-convex obstacles are split
  into convex pieces, and the NLP is posed in units of the arm's reach.

The NLP is solved by CasADi's SQP (``sqpmethod``, L-BFGS Hessian, DAQP for the QPs: ~0.1 ms
per iteration, against IPOPT's ~1.5 ms fixed cost per call); when its answer from a start fails
the check, IPOPT solves again from that start (:attr:`ViewpointOptions.rescues`), and a hard
target (no constructive candidate sees it) is solved by IPOPT throughout. Every answer is
verified with the exact core predicates (:meth:`ArmValidity.is_valid` and
:meth:`Visibility.seen`); the solvers' status is reported but never trusted. Starts, in order:
constructive ones — the reference, the arm stretched toward the target and the best
configurations of a pool of valid configurations sampled once per solver, ranked by how well
they already see the target (:meth:`ViewpointSolver.ranked_starts`) — then random valid
configurations, up to ``max_starts``. The reference itself is the answer when it already sees
the target within the margin; when every start failed, the best verified constructive candidate
is (:attr:`ViewpointOptions.fallback`). A target inside an obstacle or beyond reach + range fails
at once, without a solve. What a solve needs of a target apart from the reference (visibility
check, shortlist, margins) is cached per solver, so solving the same points again is cheaper.

The seed's naive gradient descent on ``J`` is kept as :attr:`ViewpointMode.GRADIENT`, the
baseline of ``scripts/bench_viewpoint.py``.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import math
import os
import tempfile
import time
import weakref
from collections import OrderedDict
from collections.abc import Iterator
from dataclasses import dataclass
from enum import Enum
from typing import Any

import casadi as ca
import numpy as np

from planner.core.arm import Arm, wrap_angle
from planner.core.budget import Deadline, resolve
from planner.core.checks import require_counts
from planner.core.metrics import joint_delta, normalise
from planner.core.problem import Problem
from planner.core.symbolic import (
    NLPBuilder,
    ParamLayout,
    Point2,
    bounds_constraints,
    clear_of_each_other,
    clear_of_pieces,
    convex_pieces,
    forward_kinematics,
    ipopt_options,
    joint_closeness,
    link_pairs,
    scaled_geometry,
    standoff,
    visibility_cost,
)
from planner.core.validity import ArmValidity
from planner.core.visibility import Visibility
from planner.core.world import World

log = logging.getLogger(__name__)

#: Default clearance kept by the NLP, as a fraction of the arm's reach.
CLEARANCE_FRACTION = 0.005
#: Default standoff, as a fraction of the camera range (of the reach when the range is unlimited).
STANDOFF_FRACTION = 0.15
#: Default number of valid configurations sampled once per solver to rank starts from.
DEFAULT_POOL_SIZE = 4096
#: The pool sampler draws at most this many configurations per pool entry before giving up.
POOL_SAMPLES_PER_ENTRY = 64
#: Pool configurations of lowest ``J`` whose sight segment is tested for occlusion per solve.
POOL_SHORTLIST = 32
#: Score added to a start candidate whose sight segment to the target is blocked.
OCCLUSION_PENALTY = 10.0
#: The target-side margin of the sight segment is at most this fraction of the target's
#: distance to each piece, so points close to a wall stay feasible.
TARGET_MARGIN_FRACTION = 0.5
#: IPOPT may stop at an iterate whose constraints are violated by this fraction of the clearance.
ACCEPTABLE_VIOLATION_FRACTION = 0.2
#: Floor of that tolerance (units of the reach), for a zero clearance.
MIN_VIOLATION_TOL = 1e-8
#: Compiler flags of the JIT-compiled NLP functions (:attr:`ViewpointOptions.jit`).
JIT_FLAGS = ("-O2",)
#: Seed of the random starts of a solve given no generator.
DEFAULT_START_SEED = 0
#: Random configurations drawn per batch when sampling valid ones.
SAMPLE_BATCH = 256
#: Largest batch of random configurations when sampling many valid ones at once.
MAX_SAMPLE_BATCH = 16 * SAMPLE_BATCH
#: Viewing cost below which the gradient-descent baseline stops: ``J < 1`` is in range and
#: inside the field of view.
VISIBLE_COST = 1.0
#: Samples drawn when looking for one random valid start before giving up.
RANDOM_START_SAMPLES = 20 * SAMPLE_BATCH
#: Targets whose reference-free solve data (shortlist, visibility check) a solver keeps.
TARGET_CACHE_SIZE = 2048
#: How a failed result cut short by a time cap begins its reason.
TIME_REASON = "time budget used up"
#: Default solver iterations per start: the SQP needs a median of 7-14 here, and 15 or 50
#: give the same verified success (``scripts/bench_viewpoint.py``).
DEFAULT_MAX_ITER = 15
#: IPOPT iterations of a rescue solve (the issue-4 default of the IPOPT solver).
RESCUE_MAX_ITER = 100
#: Backtracking steps of the SQP's line search (CasADi's default).
SQP_LINE_SEARCH_STEPS = 3


class ViewpointMode(str, Enum):
    """How the viewpoint problem is posed."""

    #: minimise the distance to ``q_ref`` subject to ``J <= 1 - margin`` (default).
    CONSTRAINT = "constraint"
    #: minimise ``J`` plus ``reference_weight`` times the distance to ``q_ref``.
    OBJECTIVE = "objective"
    #: the seed's baseline: fixed-step gradient descent on ``J`` from the reference, without
    #: constraints, stopped at ``J < 1``.
    GRADIENT = "gradient"


class NlpMethod(str, Enum):
    """The NLP solver (both ship with CasADi)."""

    #: CasADi's ``sqpmethod``: SQP with a limited-memory BFGS Hessian, QPs by DAQP (default:
    #: ~0.1 ms per iteration here, measured ~3x cheaper per start than IPOPT at the same
    #: verified success, ``scripts/bench_viewpoint.py``).
    SQP = "sqp"
    #: IPOPT (interior point, exact Hessian, MUMPS): about 1.5 ms fixed cost per call.
    IPOPT = "ipopt"


class Symbolics(str, Enum):
    """CasADi expression type the NLP is built with."""

    #: scalar expression graphs.
    SX = "sx"
    #: matrix expression graphs, expanded to SX by the solver (``expand=True``).
    MX_EXPAND = "mx-expand"
    #: matrix expression graphs, not expanded.
    MX = "mx"


@dataclass(frozen=True)
class ViewpointOptions:
    """Options of :class:`ViewpointSolver`.

    Attributes
    ----------
    mode
        Formulation, or the gradient-descent baseline.
    margin
        Viewing margin: answers satisfy ``J <= 1 - margin`` in the NLP (dimensionless,
        ``[0, 1)``); success itself is decided by the exact visibility check.
    clearance
        Distance the NLP keeps between links, sight segment and obstacle pieces, between
        non-adjacent links, and from the bounds (workspace units); ``None``:
        :data:`CLEARANCE_FRACTION` of the reach.
    standoff
        Smallest camera-to-target distance (workspace units); ``None``:
        :data:`STANDOFF_FRACTION` of the range (of the reach when the range is unlimited).
    max_starts
        Starts tried per solve before giving up.
    max_time_s
        Wall-clock cap of one solve (seconds): no start begins after it, and IPOPT's own
        wall-time limit per start is set to it. Work is bounded by ``max_starts`` and
        ``max_iter`` (counts); this is only a safety cap.
    method
        The NLP solver: SQP (default) or IPOPT.
    max_iter
        Solver iterations per start (SQP or IPOPT).
    dual_tol
        SQP: it stops once the gradient of the Lagrangian is below this (radians squared per
        radian, the objective's unit) and the constraints are violated by at most
        :data:`ACCEPTABLE_VIOLATION_FRACTION` of the clearance (which absorbs it; the exact
        check has the last word anyway).
    tol, acceptable_tol, acceptable_iter
        IPOPT's convergence tolerances (of the NLP in units of the reach): it stops at
        ``tol``, or after ``acceptable_iter`` consecutive iterates within ``acceptable_tol``
        whose constraints are violated by at most that much.
    mu_strategy
        IPOPT barrier update, ``"adaptive"`` (measured fastest here) or ``"monotone"``.
    reference_weight
        Weight of the distance to ``q_ref`` (radians squared) in objective mode.
    symbolics
        Expression type of the NLP.
    jit
        Compile the NLP's functions with CasADi's JIT (needs a C compiler; see the benchmark).
    rescues
        SQP only: when the SQP's answer from a start fails the exact check, IPOPT solves again
        from the same start (more robust, ~3x the cost of an SQP solve), for at most this many
        starts per solve (0: never).
    rescue_iter
        IPOPT iterations of a rescue.
    fallback
        When every start failed, answer with the best constructive candidate that the exact
        check says sees the target (it is valid and sees it, but is not optimised toward
        ``q_ref``); ``False``: fail instead.
    pool_size
        Valid configurations sampled once per solver to rank constructive starts from.
    pool_seed
        Seed of the pool sampler (the pool is part of the built solver, like the NLP).
    gd_step
        Gradient-descent baseline: step per unit gradient (radians).
    gd_iterations
        Gradient-descent baseline: iterations per start.
    ipopt_options
        Extra options of the NLP solver as ``(name, value)`` pairs: IPOPT's (without the
        ``ipopt.`` prefix, e.g. ``(("mu_oracle", "loqo"),)``) or ``sqpmethod``'s.
    """

    mode: ViewpointMode = ViewpointMode.CONSTRAINT
    margin: float = 0.1
    clearance: float | None = None
    standoff: float | None = None
    max_starts: int = 10
    max_time_s: float = 2.0
    method: NlpMethod = NlpMethod.SQP
    max_iter: int = DEFAULT_MAX_ITER
    dual_tol: float = 1e-2
    tol: float = 1e-3
    acceptable_tol: float = 1e-2
    acceptable_iter: int = 3
    mu_strategy: str = "adaptive"
    reference_weight: float = 1e-3
    symbolics: Symbolics = Symbolics.SX
    jit: bool = False
    rescues: int = 1
    rescue_iter: int = RESCUE_MAX_ITER
    fallback: bool = True
    pool_size: int = DEFAULT_POOL_SIZE
    pool_seed: int = 0
    gd_step: float = 0.01
    gd_iterations: int = 200
    ipopt_options: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "mode", ViewpointMode(self.mode))
        object.__setattr__(self, "symbolics", Symbolics(self.symbolics))
        object.__setattr__(self, "method", NlpMethod(self.method))
        if not 0.0 <= self.margin < 1.0:
            raise ValueError(f"margin must be in [0, 1), got {self.margin}")
        for name in ("clearance", "standoff"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be a non-negative number of workspace units or None, got {v}")
        require_counts(self, ("rescues",), 0)
        require_counts(self, ("max_starts", "max_iter", "rescue_iter", "acceptable_iter", "pool_size",
                              "gd_iterations"), 1)
        for name in ("max_time_s", "dual_tol", "tol", "acceptable_tol", "gd_step"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        if self.mu_strategy not in ("adaptive", "monotone"):
            raise ValueError(f"mu_strategy must be 'adaptive' or 'monotone', got {self.mu_strategy!r}")
        if not self.reference_weight >= 0.0:
            raise ValueError(f"reference_weight must be >= 0, got {self.reference_weight}")
        object.__setattr__(self, "ipopt_options", tuple((str(k), v) for k, v in self.ipopt_options))


@dataclass(frozen=True, eq=False)
class ViewpointResult:
    """Outcome of one viewpoint solve.

    Attributes
    ----------
    config
        The configuration found (radians; free joints wrapped to ``[-pi, pi)``), or ``None``.
        When set, the exact checker says it is valid and sees the target.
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
        ``"ok"``, or one line on why the solve failed.
    origin
        Where a found ``config`` comes from: ``"nlp"`` (a local solve), ``"reference"`` (``q_ref``
        already saw the target within the margin) or ``"start"`` (every solve failed; the best
        constructive start that sees the target).
    """

    config: np.ndarray | None
    success: bool
    J: float
    solve_time_s: float
    iterations: int
    starts_used: int
    ipopt_status: str
    reason: str = "ok"
    origin: str = "nlp"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready fields (``config`` as a list or ``None``, ``J`` ``None`` when infinite)."""
        return {"config": None if self.config is None else self.config.tolist(),
                "success": self.success, "J": self.J if math.isfinite(self.J) else None,
                "solve_time_s": self.solve_time_s, "iterations": self.iterations,
                "starts_used": self.starts_used, "ipopt_status": self.ipopt_status,
                "reason": self.reason, "origin": self.origin}


def viewing_cost(arm: Arm, q: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Viewing cost ``J`` of configurations ``(B, n)`` (or one ``(n,)``) for a target ``(2,)``.

    ``J = (d / range)^2 + (2 * offset / fov)^2`` with ``d`` the camera-target distance
    (workspace units) and ``offset`` the wrapped bearing offset (radians); without a range
    limit the distance term is dropped. ``J <= 1`` means in range and inside the field of view.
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
    """A built NLP: solver, initial-guess function, bounds and the named parameters."""

    solver: ca.Function
    #: IPOPT on the same NLP when the SQP's answers are rescued (:attr:`ViewpointOptions.rescues`).
    rescue: ca.Function | None
    init: ca.Function
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    #: The parameter vector's layout: a solve packs its values by name.
    params: ParamLayout


@dataclass(frozen=True, eq=False)
class _Query:
    """The checked inputs of one solve."""

    #: The point to see ``(2,)`` (workspace units).
    target: np.ndarray
    #: Reference configuration ``(n,)`` (radians), or ``None``.
    q_ref: np.ndarray | None
    #: Viewing margin (dimensionless, ``[0, 1)``).
    margin: float


@dataclass(frozen=True, eq=False)
class _TargetData:
    """What a solve needs of one target independently of the reference (cached per solver)."""

    #: Why the target cannot be seen for sure (:meth:`ViewpointSolver.unreachable_reason`).
    reason: str | None
    #: The exact visibility check of the target.
    check: Visibility
    #: Constructive candidates ``(k, n)`` (radians): :meth:`ViewpointSolver.aim_at` when valid,
    #: then the pool shortlist; all valid.
    cand: np.ndarray
    #: Their viewing costs ``(k,)`` (dimensionless).
    J: np.ndarray
    #: Whether their sight segments are blocked by an obstacle ``(k,)``.
    blocked: np.ndarray
    #: Whether they see the target (exact check) ``(k,)``.
    good: np.ndarray
    #: Target-side margin of the sight segment per piece (units of the reach).
    margins: np.ndarray


class _NamedParamsBuilder(NLPBuilder):
    """An :class:`NLPBuilder` whose parameters are declared by name in a :class:`ParamLayout`.

    :meth:`parameter` declares in :attr:`layout`, and the NLP's ``p`` (also the parameter input
    of the initial-guess function) is ``layout.vector()``, so a solve passes
    ``layout.pack(name=value, ...)``.
    """

    def __init__(self, sym: type = ca.SX) -> None:
        super().__init__(sym)
        self.layout = ParamLayout(sym)

    def parameter(self, name: str, n: int) -> ca.SX | ca.MX:
        """A vector of ``n`` parameters named ``name`` (fixed per solve)."""
        return self.layout.add(name, n)

    @property
    def p(self) -> ca.SX | ca.MX:
        """All parameters, stacked in declaration order."""
        return self.layout.vector()


class ViewpointSolver:
    """Viewpoint IK for one arm in one world; build once, solve many times.

    Building samples the start pool and builds the NLP (a few tenths of a second); a solve
    costs ten or so SQP iterations (a few milliseconds). Inputs and outputs are in workspace units and radians.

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
        #: Length unit of the NLP (workspace units): the arm's reach.
        self.scale = arm.reach
        self._arm_s, self._world_s = scaled_geometry(arm, world, self.scale)
        #: Clearance kept by the NLP (workspace units).
        self.clearance = CLEARANCE_FRACTION * arm.reach if o.clearance is None else o.clearance
        camera_scale = arm.reach if arm.range is None else arm.range
        #: Smallest camera-target distance kept by the NLP (workspace units).
        self.standoff = STANDOFF_FRACTION * camera_scale if o.standoff is None else o.standoff
        #: Convex obstacle pieces (in units of the reach).
        self.pieces = convex_pieces(self._world_s)
        self._piece_edges = _stack_edges(self.pieces)
        self._cost = self._build_cost()
        rng = np.random.default_rng(o.pool_seed)
        self._pool_q = self.random_valid(rng, o.pool_size, POOL_SAMPLES_PER_ENTRY * o.pool_size)
        self._pool_ee = arm.end_effector(self._pool_q)
        self._pool_heading = arm.heading(self._pool_q)
        self._targets: OrderedDict[bytes, _TargetData] = OrderedDict()
        self._nlp = None if o.mode is ViewpointMode.GRADIENT else self._build_nlp()
        #: Time spent building the solver (seconds).
        self.build_time_s = time.perf_counter() - t0
        log.debug("viewpoint solver built in %.3f s: %d pieces, pool %d", self.build_time_s,
                  len(self.pieces), len(self._pool_q))

    @property
    def n_variables(self) -> int:
        """Decision variables of the NLP (0 for the baseline)."""
        return 0 if self._nlp is None else len(self._nlp.lbx)

    @property
    def n_constraints(self) -> int:
        """Constraint rows of the NLP (0 for the baseline)."""
        return 0 if self._nlp is None else len(self._nlp.lbg)

    # ------------------------------------------------------------------ building
    def _build_cost(self) -> ca.Function:
        """``(q, target) -> (J, dJ/dq)`` in workspace units (the baseline's gradient)."""
        q = ca.SX.sym("q", self.arm.n_joints)
        target = ca.SX.sym("target", 2)
        pts, heading = forward_kinematics(self.arm, q)
        J = visibility_cost(self.arm, pts, heading, (target[0], target[1]))
        return ca.Function("viewing_cost", [q, target], [J, ca.gradient(J, q)])

    def _build_nlp(self) -> _Nlp:
        """The viewpoint NLP (see the module docstring), posed in units of the reach."""
        arm, o = self._arm_s, self.options
        b = _NamedParamsBuilder(ca.SX if o.symbolics is Symbolics.SX else ca.MX)
        q = b.primary("q", arm.n_joints, arm.lower, arm.upper)
        # the parameter vector's order: target, q_ref, margin, target_margin
        target_p = b.parameter("target", 2)
        q_ref = b.parameter("q_ref", arm.n_joints)
        margin = b.parameter("margin", 1)
        target_margin = b.parameter("target_margin", len(self.pieces))
        target = (target_p[0], target_p[1])
        pts, heading = forward_kinematics(arm, q)
        objective = self._add_viewing(b, q, q_ref, margin, pts, heading, target)
        self._add_clearances(b, pts, target, target_margin)
        nlp = b.nlp(objective)
        solver = self._nlpsol(nlp, o.method)
        rescue = self._nlpsol(nlp, NlpMethod.IPOPT) if o.method is NlpMethod.SQP and o.rescues else None
        init = b.init_function()
        if o.symbolics is not Symbolics.SX:
            init = init.expand()
        return _Nlp(solver=solver, rescue=rescue, init=init, lbx=b.lbx, ubx=b.ubx, lbg=b.lbg, ubg=b.ubg,
                    params=b.layout)

    def _add_viewing(self, b: NLPBuilder, q: Any, q_ref: Any, margin: Any, pts: list[Point2], heading: Any,
                     target: Point2) -> Any:
        """The objective, with the viewing-cost constraint (constraint mode) and the standoff."""
        arm, o = self._arm_s, self.options
        J = visibility_cost(arm, pts, heading, target)
        closeness = joint_closeness(arm, q, q_ref)
        if o.mode is ViewpointMode.CONSTRAINT:
            objective = closeness
            b.constrain([1.0 - margin[0] - J], label="viewing cost")
        else:
            objective = J + o.reference_weight * closeness
        stand = self.standoff / self.scale
        if stand > 0.0:
            b.constrain([standoff(pts, target, stand) / (stand * stand)], label="standoff")
        return objective

    def _add_clearances(self, b: NLPBuilder, pts: list[Point2], target: Point2, target_margin: Any) -> None:
        """Bounds, links and sight segment clear of the obstacle pieces, links clear of each other
        and, with self-occlusion, the sight segment clear of the links."""
        arm = self._arm_s
        n = arm.n_joints
        c = self.clearance / self.scale
        radii = np.concatenate(([0.0], np.cumsum(arm.links)))
        bounds_constraints(b, self._world_s, pts, c, arm.base, radii)
        base = np.asarray(arm.base)
        for j in range(n):
            near = [p for p in self.pieces if float(p.distance(base)) <= radii[j + 1] + c]
            clear_of_pieces(b, f"link{j}", [pts[j], pts[j + 1]], near, c)
        for k, piece in enumerate(self.pieces):
            clear_of_pieces(b, f"sight{k}", [pts[-1], target], [piece], [c, target_margin[k]])
        for i, j in link_pairs(n):
            clear_of_each_other(b, f"links{i}_{j}", [pts[i], pts[i + 1]], [pts[j], pts[j + 1]], c)
        if arm.self_occlusion:
            for j in range(n - 1):
                clear_of_each_other(b, f"sight_link{j}", [pts[-1], target], [pts[j], pts[j + 1]], c)

    @property
    def _violation_tol(self) -> float:
        """Constraint violation the solvers may stop at (units of the reach)."""
        return max(ACCEPTABLE_VIOLATION_FRACTION * self.clearance / self.scale, MIN_VIOLATION_TOL)

    def _sqp_options(self) -> dict[str, Any]:
        """The ``nlpsol`` options of a silent ``sqpmethod``: L-BFGS Hessian, DAQP for the QPs."""
        o = self.options
        opts: dict[str, Any] = {
            "qpsol": "daqp", "qpsol_options": {"error_on_fail": False}, "error_on_fail": False,
            "hessian_approximation": "limited-memory", "max_iter": o.max_iter, "tol_du": o.dual_tol,
            "tol_pr": self._violation_tol, "max_iter_ls": SQP_LINE_SEARCH_STEPS,
            "print_header": False, "print_iteration": False, "print_status": False, "print_time": False}
        if o.symbolics is Symbolics.MX_EXPAND:
            opts["expand"] = True
        if o.method is NlpMethod.SQP:
            opts.update(dict(o.ipopt_options))
        return opts

    def _ipopt_options(self) -> dict[str, Any]:
        """The ``nlpsol`` options: silent IPOPT with the options' budgets and tolerances."""
        o = self.options
        violation_tol = self._violation_tol
        max_iter = o.max_iter if o.method is NlpMethod.IPOPT else o.rescue_iter
        return ipopt_options(max_iter=max_iter, max_wall_time_s=o.max_time_s, tol=o.tol,
                             acceptable_tol=o.acceptable_tol, expand=o.symbolics is Symbolics.MX_EXPAND,
                             extra=o.ipopt_options if o.method is NlpMethod.IPOPT else (),
                             acceptable_iter=o.acceptable_iter,
                             acceptable_constr_viol_tol=violation_tol, mu_strategy=o.mu_strategy)

    def _nlpsol(self, nlp: dict[str, Any], method: NlpMethod) -> ca.Function:
        """The solver ``method`` on ``nlp``, its functions compiled by CasADi's JIT when the
        options ask."""
        if method is NlpMethod.SQP:
            plugin, opts = "sqpmethod", self._sqp_options()
        else:
            plugin, opts = "ipopt", self._ipopt_options()
        if not self.options.jit:
            return ca.nlpsol("viewpoint", plugin, nlp, opts)
        jit_name = f"viewpoint_jit_{os.getpid()}_{id(self)}"
        jit_dir = os.path.join(tempfile.gettempdir(), "")
        opts.update({"jit": True, "compiler": "shell", "jit_name": jit_name, "jit_temp_suffix": False,
                     "jit_options": {"flags": list(JIT_FLAGS), "directory": jit_dir}})
        solver = ca.nlpsol("viewpoint", plugin, nlp, opts)
        # CasADi 3.8 writes the generated source to the working directory but cleans it up
        # (at exit) in the compiler's directory: move it there
        with contextlib.suppress(OSError):
            os.replace(f"{jit_name}.c", f"{jit_dir}{jit_name}.c")
        return solver

    # ------------------------------------------------------------------ solving
    def unreachable_reason(self, target: np.ndarray) -> str | None:
        """Why no configuration can see ``target`` for sure, or ``None`` (cheap tests only: those
        of :func:`reasons_unseeable`, and whether the solver's sampling found a valid
        configuration at all)."""
        reason = reasons_unseeable(self.validity, self.world, np.asarray(target, dtype=float)[None])[0]
        if reason is None and len(self._pool_q) == 0:
            return "sampling found no valid configuration of the arm"
        return reason

    def solve(self, target: np.ndarray, q_ref: np.ndarray | None = None,
              rng: np.random.Generator | None = None, margin: float | None = None,
              deadline: Deadline | None = None) -> ViewpointResult:
        """Find a valid configuration that sees ``target``.

        Parameters
        ----------
        target
            The point to see ``(2,)`` (workspace units).
        q_ref
            Reference configuration ``(n,)`` (radians): the answer stays close to it
            (constraint mode), and it is a start candidate. ``None``: each start is its own
            reference.
        rng
            Source of the random starts (used only once the constructive ones failed);
            ``None``: ``numpy.random.default_rng(DEFAULT_START_SEED)``.
        margin
            Viewing margin of this solve (``J <= 1 - margin``); ``None``: the options' margin.
        deadline
            No further start begins once it expired (on top of ``max_time_s``); ``None``: none.

        Returns
        -------
        ViewpointResult
            Never raises for a target that cannot be seen: ``success`` is ``False`` and
            ``reason`` says why.
        """
        t0 = time.perf_counter()
        query = self._query(target, q_ref, margin)
        data = self._target_data(query.target)
        if data.reason is not None:
            return ViewpointResult(None, False, math.inf, time.perf_counter() - t0, 0, 0, "", data.reason)
        rng = rng if rng is not None else np.random.default_rng(DEFAULT_START_SEED)
        return _Search(self, query, data, rng, t0, resolve(deadline, self.options.max_time_s)).run()

    def solve_many(self, targets: np.ndarray, q_refs: np.ndarray | None = None,
                   rng: np.random.Generator | None = None, margin: float | None = None,
                   deadline: Deadline | None = None) -> list[ViewpointResult]:
        """:meth:`solve` for each of ``targets`` ``(T, 2)`` in order, under one deadline.

        ``q_refs`` is ``None``, one reference ``(n,)`` for all, or one per target ``(T, n)``; the
        random starts of all solves come from the one ``rng``, in order, so the results equal
        those of the same :meth:`solve` calls in a loop. Once ``deadline`` expired the remaining
        targets fail at once, without work (reason :data:`TIME_REASON`). Repeated targets (and
        targets solved before) reuse the solver's per-target data.
        """
        targets = np.asarray(targets, dtype=float).reshape(-1, 2)
        refs: list[np.ndarray | None]
        if q_refs is None:
            refs = [None] * len(targets)
        else:
            q_refs = np.asarray(q_refs, dtype=float)
            refs = list(np.broadcast_to(q_refs, (len(targets), self.arm.n_joints)))
        rng = rng if rng is not None else np.random.default_rng(DEFAULT_START_SEED)
        out = []
        for target, q_ref in zip(targets, refs):
            if deadline is not None and deadline.expired():
                out.append(ViewpointResult(None, False, math.inf, 0.0, 0, 0, "", f"{TIME_REASON} before a start"))
            else:
                out.append(self.solve(target, q_ref=q_ref, rng=rng, margin=margin, deadline=deadline))
        return out

    def _query(self, target: np.ndarray, q_ref: np.ndarray | None, margin: float | None) -> _Query:
        """The checked inputs of one solve (``ValueError`` for a bad target, reference or margin)."""
        target = np.asarray(target, dtype=float).reshape(2)
        if not np.isfinite(target).all():
            raise ValueError(f"target must be finite, got {target}")
        if q_ref is not None:
            q_ref = self.arm.check_config_shape(q_ref)[0]
        margin = self.options.margin if margin is None else float(margin)
        if not 0.0 <= margin < 1.0:
            raise ValueError(f"margin must be in [0, 1), got {margin}")
        return _Query(target=target, q_ref=q_ref, margin=margin)

    def _run_nlp(self, start: np.ndarray, target_s: np.ndarray, q_ref: np.ndarray, margin: float,
                 target_margins: np.ndarray, rescue: bool = False) -> tuple[np.ndarray, int, str]:
        """One NLP solve from ``start`` (by the rescue solver when ``rescue``); returns the joint
        angles, iterations and status."""
        nlp = self._nlp
        solver = nlp.rescue if rescue else nlp.solver
        p = nlp.params.pack(target=target_s, q_ref=q_ref, margin=margin, target_margin=target_margins)
        args: dict[str, Any] = {"x0": nlp.init(start, p), "p": p, "lbx": nlp.lbx, "ubx": nlp.ubx,
                                "lbg": nlp.lbg, "ubg": nlp.ubg}
        sol = solver(**args)
        try:
            stats = solver.stats()
        except RuntimeError:  # CasADi's sqpmethod cannot report some early stops
            stats = {}
        q = np.asarray(sol["x"]).ravel()[: self.arm.n_joints]
        return q, int(stats.get("iter_count", 0)), str(stats.get("return_status", ""))

    def _target_margins(self, target_s: np.ndarray) -> np.ndarray:
        """Target-side margin of the sight segment per piece (units of the reach)."""
        a, d, normals, starts = self._piece_edges
        if len(starts) == 0:
            return np.zeros(0)
        w = target_s - a
        t = np.clip((w * d).sum(axis=1) / (d * d).sum(axis=1), 0.0, 1.0)
        e = w - t[:, None] * d
        dist = np.sqrt(np.minimum.reduceat((e * e).sum(axis=1), starts))
        inside = np.maximum.reduceat((w * normals).sum(axis=1), starts) <= 0.0
        dist = np.where(inside, 0.0, dist)
        return np.minimum(self.clearance / self.scale, TARGET_MARGIN_FRACTION * dist)

    def _descend(self, start: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, int]:
        """The seed's baseline: fixed-step gradient descent on ``J`` until ``J < 1``."""
        q = np.array(start, dtype=float)
        lo, hi = self.arm.lower, self.arm.upper
        for it in range(self.options.gd_iterations):
            J, grad = self._cost(q, target)
            if float(J) < VISIBLE_COST:
                return q, it
            q = np.clip(q - self.options.gd_step * np.asarray(grad).ravel(), lo, hi)
        return q, self.options.gd_iterations

    # ------------------------------------------------------------------ starts
    def aim_at(self, target: np.ndarray) -> np.ndarray:
        """The arm stretched straight toward ``target`` (radians, clipped to the limits).

        Its camera looks at the target from ``|target - base| - reach`` away: in range for any
        target beyond the reach but within reach + range, if nothing is in the way.
        """
        q = np.zeros(self.arm.n_joints)
        q[0] = math.atan2(target[1] - self.arm.base[1], target[0] - self.arm.base[0]) - self.arm.base_angle
        return np.clip(normalise(self.arm, q), self.arm.lower, self.arm.upper)

    def ranked_starts(self, target: np.ndarray, count: int = POOL_SHORTLIST,
                      q_ref: np.ndarray | None = None, check: Visibility | None = None) -> np.ndarray:
        """The constructive starts for ``target``: up to ``count`` configurations, best first.

        Candidates: the :data:`POOL_SHORTLIST` pool configurations of lowest viewing cost ``J``,
        and :meth:`aim_at` and ``q_ref`` when valid. Candidates that already see the target
        (exact check) come first, nearest to ``q_ref`` first; the rest follow by ``J``, plus
        :data:`OCCLUSION_PENALTY` when the sight segment is blocked by an obstacle. ``check``
        is accepted for compatibility and unused: the solver keeps its own per target.
        """
        target = np.asarray(target, dtype=float).reshape(2)
        return self._rank(self._target_data(target), q_ref)[0][:count]

    def _target_data(self, target: np.ndarray) -> _TargetData:
        """The reference-free part of a solve for ``target``, from the solver's cache.

        A pure function of the target and the built solver, so a cache hit changes nothing but
        the time; the least recently used entries go beyond :data:`TARGET_CACHE_SIZE`.
        """
        key = target.tobytes()
        data = self._targets.get(key)
        if data is not None:
            self._targets.move_to_end(key)
            return data
        data = self._new_target_data(target)
        self._targets[key] = data
        if len(self._targets) > TARGET_CACHE_SIZE:
            self._targets.popitem(last=False)
        return data

    def _new_target_data(self, target: np.ndarray) -> _TargetData:
        """Unreachable reason, exact visibility check, ranked pool shortlist and target margins."""
        reason = self.unreachable_reason(target)
        check = Visibility(self.arm, self.world, target[None, :])
        if reason is not None:
            empty = np.zeros((0, self.arm.n_joints))
            return _TargetData(reason, check, empty, np.zeros(0), np.zeros(0, bool), np.zeros(0, bool),
                               np.zeros(0))
        pool_J = self._pool_cost(target)
        short = min(POOL_SHORTLIST, len(pool_J))
        idx = np.argpartition(pool_J, short - 1)[:short] if short < len(pool_J) else np.arange(len(pool_J))
        aim = self.aim_at(target)[None]
        aim = aim[self.validity.is_valid(aim)]  # pool configurations are valid already
        cand = np.vstack((aim, self._pool_q[idx]))
        ee = np.vstack((self.arm.end_effector(aim).reshape(-1, 2), self._pool_ee[idx]))
        J = np.concatenate((viewing_cost(self.arm, aim, target).reshape(-1), pool_J[idx]))
        blocked = self.world.segments_blocked(ee, np.broadcast_to(target, ee.shape))
        good = check.seen(cand)[:, 0]
        if not good.any():
            # a hard target: the whole pool is checked once (a few ms, cached with the target)
            seeing = np.flatnonzero(check.seen(self._pool_q)[:, 0])
            seeing = seeing[np.argsort(pool_J[seeing], kind="stable")][:POOL_SHORTLIST]
            cand = np.vstack((cand, self._pool_q[seeing]))
            J = np.concatenate((J, pool_J[seeing]))
            blocked = np.concatenate((blocked, np.zeros(len(seeing), dtype=bool)))
            good = np.concatenate((good, np.ones(len(seeing), dtype=bool)))
        return _TargetData(None, check, cand, J, blocked, good, self._target_margins(target / self.scale))

    def _rank(self, data: _TargetData, q_ref: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """All constructive candidates best first (see :meth:`ranked_starts`): ``q_ref`` (when
        valid) and the target's shortlist, whether each is valid and sees the target (exact
        checks), and their viewing costs ``J``."""
        cand, J, blocked, good = data.cand, data.J, data.blocked, data.good
        if q_ref is not None and self.validity.is_valid(q_ref):
            target = data.check.points[0]
            ee = self.arm.end_effector(q_ref)
            cand = np.vstack((q_ref, cand))
            J = np.concatenate((viewing_cost(self.arm, q_ref, target).reshape(1), J))
            blocked = np.concatenate((self.world.segments_blocked(ee, target).reshape(1), blocked))
            good = np.concatenate((data.check.seen(q_ref).reshape(1), good))
        score = J + OCCLUSION_PENALTY * blocked
        if q_ref is not None and good.any():
            d = joint_delta(self.arm, cand, q_ref)
            # negative scores put the candidates that see the target first, the nearest first
            score = np.where(good, -1.0 / (1.0 + (d * d).sum(axis=1)), score)
        order = np.argsort(score, kind="stable")
        return cand[order], good[order], J[order]

    def _pool_cost(self, target: np.ndarray) -> np.ndarray:
        """Viewing cost of every pool configuration; ``inf`` beyond the range when enough are
        within it (the bearing is only computed for those)."""
        d = target - self._pool_ee
        dist2 = (d * d).sum(axis=1)
        if self.arm.range is not None:
            near = np.nonzero(dist2 <= self.arm.range ** 2)[0]
            if len(near) >= POOL_SHORTLIST:
                J = np.full(len(d), math.inf)
                J[near] = _cost_from(self.arm, self._pool_ee[near], self._pool_heading[near], target)
                return J
        return _cost_from(self.arm, self._pool_ee, self._pool_heading, target)

    def random_valid(self, rng: np.random.Generator, count: int = 1,
                     max_samples: int = RANDOM_START_SAMPLES) -> np.ndarray:
        """Up to ``count`` uniformly random valid configurations ``(k, n)``; ``k < count`` only
        when ``max_samples`` samples held too few."""
        arm = self.arm
        lo = np.where(arm.limited, arm.lower, -math.pi)
        hi = np.where(arm.limited, arm.upper, math.pi)
        found: list[np.ndarray] = [np.zeros((0, arm.n_joints))]
        have = drawn = 0
        batch = max(SAMPLE_BATCH, min(count, MAX_SAMPLE_BATCH))
        while have < count and drawn < max_samples:
            cand = rng.uniform(lo, hi, size=(batch, arm.n_joints))
            drawn += batch
            ok = cand[self.validity.is_valid(cand)]
            found.append(ok)
            have += len(ok)
        return np.concatenate(found)[:count]

    def random_starts(self, rng: np.random.Generator) -> Iterator[np.ndarray]:
        """Random valid configurations, one at a time, until sampling finds none."""
        while True:
            q = self.random_valid(rng, 1)
            if len(q) == 0:
                return
            yield q[0]


class _Search:
    """One solve: the starts in order, each solved and verified, until one gives a viewpoint.

    Starts: the constructive ones (:meth:`ViewpointSolver.ranked_starts`; the gradient baseline
    starts, as the seed did, from the reference itself), then random valid ones, up to
    ``max_starts``; for a hard target (no constructive candidate sees it) every start is solved
    by the rescue solver (IPOPT) rather than the SQP. A reference that already sees the target
    within the margin is the answer without a solve (it is the optimum of the constraint mode).
    When every start failed, the best constructive candidate that the exact check says sees the
    target is the answer.
    """

    def __init__(self, solver: ViewpointSolver, query: _Query, data: _TargetData, rng: np.random.Generator,
                 t0: float, budget: Deadline) -> None:
        self.solver, self.query, self.data, self.rng = solver, query, data, rng
        self.t0, self.budget = t0, budget
        self.check = data.check
        #: No constructive candidate sees the target: every start is solved by the rescue solver.
        self.hard = solver._nlp is not None and solver._nlp.rescue is not None and not data.good.any()
        self.iterations, self.used, self.rescued, self.status = 0, 0, 0, ""

    def run(self) -> ViewpointResult:
        """The verified viewpoint, or a failed result saying why."""
        s, query = self.solver, self.query
        fallback = None
        if s._nlp is None:
            constructive = np.zeros((0, s.arm.n_joints)) if query.q_ref is None else query.q_ref[None]
        else:
            cand, good, J = s._rank(self.data, query.q_ref)
            if query.q_ref is not None and good[0] and np.array_equal(cand[0], query.q_ref) \
                    and J[0] <= 1.0 - query.margin:
                self.used = 1
                return self._result(normalise(s.arm, query.q_ref), "reference")
            constructive = cand[: s.options.max_starts]
            fallback = cand[good][0] if good.any() and s.options.fallback else None
        q, reason = self._try(itertools.chain(constructive, s.random_starts(self.rng)))
        if q is not None:
            return self._result(q, "nlp")
        if fallback is not None:
            return self._result(normalise(s.arm, fallback), "start")
        log.debug("viewpoint of (%g, %g) failed: %s", query.target[0], query.target[1], reason)
        return ViewpointResult(None, False, math.inf, time.perf_counter() - self.t0, self.iterations,
                               self.used, self.status, reason)

    def _try(self, starts: Iterator[np.ndarray]) -> tuple[np.ndarray | None, str]:
        """Solve from each start until one verifies; the answer, or ``None`` and why not."""
        s, o = self.solver, self.solver.options
        for start in starts:
            if self.budget.expired():
                return None, f"{TIME_REASON} after {self.used} start(s)"
            self.used += 1
            q = normalise(s.arm, self._local(start, rescue=self.hard))
            if self._verified(q):
                return q, "ok"
            if not self.hard and s._nlp is not None and s._nlp.rescue is not None and self.rescued < o.rescues \
                    and not self.budget.expired():
                self.rescued += 1
                q = normalise(s.arm, self._local(start, rescue=True))
                if self._verified(q):
                    return q, "ok"
            if self.used >= o.max_starts:
                return None, f"no verified viewpoint from {o.max_starts} start(s)"
        return None, f"no valid start found after {self.used} start(s)"

    def _verified(self, q: np.ndarray) -> bool:
        """Whether ``q`` is finite, valid and sees the target (the exact checks)."""
        s = self.solver
        return bool(np.isfinite(q).all() and s.validity.is_valid(q) and self.check.seen(q)[0])

    def _local(self, start: np.ndarray, rescue: bool = False) -> np.ndarray:
        """One local solve from ``start`` (NLP, its rescue, or the baseline's descent)."""
        s, query = self.solver, self.query
        if s._nlp is None:
            q, its = s._descend(start, query.target)
        else:
            target_s = query.target / s.scale
            ref = query.q_ref if query.q_ref is not None else start
            q, its, self.status = s._run_nlp(start, target_s, ref, query.margin, self.data.margins, rescue)
        self.iterations += its
        return q

    def _result(self, q: np.ndarray, origin: str) -> ViewpointResult:
        J = float(viewing_cost(self.solver.arm, q, self.query.target))
        return ViewpointResult(q, True, J, time.perf_counter() - self.t0, self.iterations, self.used,
                               self.status, origin=origin)


def _stack_edges(pieces: tuple[Any, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Edges of all pieces stacked: starts ``a``, vectors ``d``, outward normals, and the index
    of each piece's first edge (for ``reduceat``)."""
    if not pieces:
        z = np.zeros((0, 2))
        return z, z, z, np.zeros(0, dtype=int)
    a = np.concatenate([p.vertices for p in pieces])
    d = np.concatenate([np.roll(p.vertices, -1, axis=0) - p.vertices for p in pieces])
    normals = np.concatenate([p.outward_normals for p in pieces])
    starts = np.cumsum([0] + [len(p.vertices) for p in pieces[:-1]])
    return a, d, normals, starts


# ---------------------------------------------------------------------- cache and convenience
_CACHE: weakref.WeakKeyDictionary[World, dict[tuple[Arm, ViewpointOptions], ViewpointSolver]] = (
    weakref.WeakKeyDictionary()
)


def reasons_unseeable(validity: ArmValidity, world: World, targets: np.ndarray) -> list[str | None]:
    """Why no configuration can see each of ``targets`` ``(P, 2)`` (workspace units) for sure,
    ``None`` where one may: the base lies in an obstacle, the target does, or it lies beyond
    reach + range. Geometry only (one batch, no solver to build), so a run can report its
    unseeable points cheaply, even after its deadline."""
    arm = validity.arm
    targets = np.asarray(targets, dtype=float).reshape(-1, 2)
    if validity.base_blocked:
        return ["the arm's base lies in an obstacle"] * len(targets)
    buried = world.in_obstacle(targets)
    dist = np.hypot(targets[:, 0] - arm.base[0], targets[:, 1] - arm.base[1])
    limit = arm.reach + arm.sensor_range
    out: list[str | None] = [None] * len(targets)
    for i in np.flatnonzero(buried | (dist > limit)).tolist():  # messages for the few flagged only
        x, y = targets[i].tolist()
        out[i] = (f"target ({x:g}, {y:g}) lies inside an obstacle" if buried[i] else
                  f"target ({x:g}, {y:g}) is {dist[i]:.1f} from the base, beyond reach + range = {limit:g}")
    return out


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
