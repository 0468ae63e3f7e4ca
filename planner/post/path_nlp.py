"""Path smoothing as a nonlinear program in CasADi/IPOPT.

The waypoints ``Q`` (``N x n``, radians) are the decision variables:

* objective: the length of the waypoint chain in the cost metric (``joints``: joint positions;
  ``ee``: the end effector; ``cspace``: joint-space steps), each norm smoothed as
  ``sqrt(d^2 + eps^2)``, plus a small weight on its energy (squared steps, which spaces the
  waypoints evenly);
* the start is fixed; a goal problem keeps the end effector of the last waypoint within the goal
  tolerance (less a margin);
* every step moves each joint by at most ``h`` radians, joints ``1..n-1`` stay in
  ``(-pi, pi)`` (a relative joint passing ``+-pi`` folds two links), limited joints within limits;
* obstacles: for every step, every link and every convex obstacle piece it can reach, a
  separating line between the piece and the four end points of the link at both waypoints, with
  the margin grown by a bound on how far the swept link strays from their hull (see
  :func:`_sagittas`), so the whole motion clears the piece, not just its ends;
* every waypoint keeps its joints inside the world bounds and its non-adjacent links apart;
* *keepers* — waypoints assigned inspection points — keep seeing them: the point stays in range
  and inside the field of view, each with a relative margin (or at least as well inside as the
  initial guess has it; the ellipse ``J <= 1`` of the viewpoint solver would be stricter than
  visibility and reject views the path already has), the camera keeps a standoff from the point,
  and the sight segment stays clear of every piece within camera range of the point.

The NLP is posed in units of the arm's reach (:func:`planner.core.symbolic.scaled_geometry`).
Build once, solve many: the per-step, per-waypoint, step-cost and keeper blocks are SX functions
built once per arm, world, metric and margins (:class:`_Blocks`) and mapped over the path
(``Function.map``; keepers grouped by the obstacle pieces near their points, the points'
positions being parameters); a solver is cached per structure (:func:`cache_key`: waypoint
count, keepers, metric, options) and re-solved with new bounds and parameters (start, goal,
margins, view limits). A solve stops at its deadline through IPOPT's iteration callback.
"""

from __future__ import annotations

import itertools
import logging
import math
import time
import weakref
from dataclasses import dataclass, replace
from typing import Any

import casadi as ca
import numpy as np

from planner.core.arm import COURSE_REACH, wrap_angle
from planner.core.budget import Deadline
from planner.core.checks import require_counts
from planner.core.metrics import Metric, joint_delta, normalise
from planner.core.problem import Problem
from planner.core.symbolic import (
    ConvexPiece,
    ParamLayout,
    bearing_offset,
    convex_pieces,
    forward_kinematics,
    ipopt_options,
    link_pairs,
    scaled_geometry,
    separating_line,
    standoff,
)

log = logging.getLogger(__name__)

#: Keeps relative joints this far (radians) from +-pi, where two links fold onto each other.
FOLD_GUARD = 1e-3
#: The first step, which leaves the fixed start, keeps at most this share of the start's
#: clearance as its obstacle margin (fraction).
START_CLEARANCE_SHARE = 0.5
#: A step's margin leaves at least this share of the initial guess's slack in its rows
#: (fraction), so the guess is strictly feasible.
GUESS_SLACK_SHARE = 0.1
#: A sight line keeps at most this share of its fixed target's distance to a piece as the
#: target's margin (fraction).
TARGET_CLEARANCE_SHARE = 0.5
#: The step bound is at least the initial guess's largest step grown by this (fraction), so the
#: guess is feasible.
STEP_BOUND_SLACK = 1e-6
#: The goal tolerance less the goal margin is never below this share of the tolerance (fraction).
MIN_GOAL_TOLERANCE_SHARE = 0.5
#: Default lengths of :class:`NlpOptions` left at ``None``, as fractions of the arm's reach (for
#: the course arm, :data:`~planner.core.arm.COURSE_REACH` = 230 units: margin 1.5, self margin 0.5,
#: goal margin 0.25, standoff 3 units).
LENGTH_FRACTIONS = {"margin": 1.5 / COURSE_REACH, "self_margin": 0.5 / COURSE_REACH,
                    "goal_margin": 0.25 / COURSE_REACH, "standoff": 3.0 / COURSE_REACH}


@dataclass(frozen=True)
class NlpOptions:
    """Options of the smoothing NLP (:class:`PathNlp`).

    Attributes
    ----------
    step
        Largest joint motion per step ``h`` (radians) the resampled path aims at; the waypoint
        count is chosen from it (within ``min_waypoints``/``max_waypoints``). 0.35 against 0.25
        (the same paths, paired): the NLP stage on room_inspection's tours took 0.35 s against
        0.52 (median, 16 paths) at a mean cost of 312.5 against 318.5, on room_motion 0.34 s
        against 0.40 at 193.0 against 193.5, on cluttered_motion 0.48 s against 0.87 at a median
        of 391.2 against 395.0 (12 paths each); snake_inspection 3.7 s against 3.4 at 1415
        against 1420; every output valid.
    min_waypoints, max_waypoints
        Range of the waypoint count ``N``. When ``max_waypoints`` is too few for ``step`` the
        step bound grows to fit.
    waypoint_buckets
        Waypoint counts are rounded up to one of these (so solvers are reused across paths).
    margin
        Clearance kept from obstacles and the world's border (workspace units).
    self_margin
        Clearance kept between non-adjacent links (workspace units).
    goal_margin
        The end effector ends at most ``tolerance - goal_margin`` from the goal (workspace units).
        These three and ``standoff`` left at ``None`` are :data:`LENGTH_FRACTIONS` of the arm's
        reach (:meth:`for_arm`), so the NLP fits an arm of any size.
    view_margin
        Keepers keep their points within ``(1 - view_margin)`` of the camera range and of half the
        field of view (fraction), or as far inside as the initial guess already is.
    standoff
        Keepers' cameras stay at least this far from their points (workspace units; ``None``:
        see ``goal_margin``).
    energy_weight
        Weight of the energy term relative to the length (dimensionless).
    length_eps
        Smoothing of the Euclidean norms in the length objective, ``sqrt(d^2 + eps^2)``
        (fraction of the arm's reach).
    mu_init
        IPOPT's initial barrier parameter; small because the initial guess is a valid path.
    repair_attempts
        Re-solves with the margin doubled when the exact check rejects a solution.
    max_iter
        IPOPT iteration limit per solve.
    tol, acceptable_tol
        IPOPT tolerances.
    max_time_s
        IPOPT wall-clock limit per solve (seconds).
    ipopt_options
        Further IPOPT options as ``(name, value)`` pairs (without the ``ipopt.`` prefix).
    expand
        Evaluate the NLP as one SX graph (CasADi's ``expand``): a slower build, faster solves.
    """

    step: float = 0.35
    min_waypoints: int = 16
    max_waypoints: int = 48
    waypoint_buckets: tuple[int, ...] = (16, 24, 32, 48, 64, 96)
    margin: float | None = None
    self_margin: float | None = None
    goal_margin: float | None = None
    view_margin: float = 0.05
    standoff: float | None = None
    energy_weight: float = 0.01
    length_eps: float = 0.01
    mu_init: float = 1e-3
    ipopt_options: tuple[tuple[str, Any], ...] = ()
    repair_attempts: int = 2
    max_iter: int = 150
    tol: float = 1e-4
    acceptable_tol: float = 1e-3
    max_time_s: float = 10.0
    expand: bool = False

    def __post_init__(self) -> None:
        for name in ("step", "margin", "max_time_s", "tol", "acceptable_tol", "length_eps", "mu_init"):
            v = getattr(self, name)
            if not (v is None and name in LENGTH_FRACTIONS) and not (v > 0.0 and math.isfinite(v)):
                raise ValueError(f"{name} must be positive and finite (lengths: or None), got {v}")
        for name in ("self_margin", "goal_margin", "standoff", "energy_weight"):
            v = getattr(self, name)
            if not (v is None and name in LENGTH_FRACTIONS) and not (v >= 0.0 and math.isfinite(v)):
                raise ValueError(f"{name} must be >= 0 and finite (lengths: or None), got {v}")
        if not 0.0 <= self.view_margin < 1.0:
            raise ValueError(f"view_margin must be in [0, 1), got {self.view_margin}")
        if not 3 <= self.min_waypoints <= self.max_waypoints:
            raise ValueError("need 3 <= min_waypoints <= max_waypoints, got "
                             f"{self.min_waypoints}, {self.max_waypoints}")
        buckets = tuple(sorted(int(b) for b in self.waypoint_buckets))
        if not buckets or buckets[0] < 3:
            raise ValueError(f"waypoint_buckets must be counts >= 3, got {self.waypoint_buckets}")
        object.__setattr__(self, "waypoint_buckets", buckets)
        object.__setattr__(self, "ipopt_options", tuple((str(k), v) for k, v in self.ipopt_options))
        require_counts(self, ("repair_attempts",), 0)
        require_counts(self, ("max_iter",), 1)

    def for_arm(self, arm: Any) -> NlpOptions:
        """These options with every length left at ``None`` set from the arm's reach
        (:data:`LENGTH_FRACTIONS`; workspace units)."""
        unset = {k: f * arm.reach for k, f in LENGTH_FRACTIONS.items() if getattr(self, k) is None}
        return replace(self, **unset) if unset else self

    def waypoint_count(self, needed: int) -> int:
        """The waypoint count used for a path that needs ``needed`` waypoints: clipped to
        ``[min_waypoints, max_waypoints]``, rounded up to a bucket when one fits."""
        n = min(max(needed, self.min_waypoints), self.max_waypoints)
        return min(next((b for b in self.waypoint_buckets if b >= n), n), self.max_waypoints)


@dataclass(frozen=True)
class NlpSolution:
    """One solve of :class:`PathNlp`.

    Attributes
    ----------
    path
        Waypoints ``(N, n)`` (radians, free joints wrapped).
    success
        IPOPT's own verdict (the caller re-checks the path exactly anyway).
    status
        IPOPT's return status.
    iterations
        IPOPT iterations.
    solve_time_s
        Solve time (seconds).
    stopped
        A time cap (the options' ``max_time_s``) or the solve's deadline stopped IPOPT.
    """

    path: np.ndarray
    success: bool
    status: str
    iterations: int
    solve_time_s: float
    stopped: bool = False


# ---------------------------------------------------------------------- stopping
#: IPOPT return statuses that mean a time cap or the deadline stopped the solve.
TIME_STATUSES = frozenset({"User_Requested_Stop", "Maximum_WallTime_Exceeded", "Maximum_CpuTime_Exceeded"})


class _StopCallback(ca.Callback):
    """IPOPT's iteration callback: asks for a stop once the current solve's deadline expires
    (so a cancelled deadline stops a solve within one iteration)."""

    def __init__(self, name: str, nx: int, ng: int, n_p: int) -> None:
        ca.Callback.__init__(self)
        self._sizes = {"f": 1, "x": nx, "lam_x": nx, "g": ng, "lam_g": ng, "lam_p": n_p}
        #: The deadline of the solve running now (``None``: never stop).
        self.deadline: Deadline | None = None
        self.construct(name, {})

    def get_n_in(self) -> int:
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ca.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:
        return "stop"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self._sizes[ca.nlpsol_out(i)])

    def eval(self, arg: Any) -> list[int]:
        return [int(self.deadline is not None and self.deadline.expired())]


# ---------------------------------------------------------------------- blocks
class _Rows:
    """The NLP's constraint rows ``lbg <= g <= ubg``, added block by block."""

    def __init__(self) -> None:
        self._g: list[Any] = []
        self._lbg: list[np.ndarray] = []
        self._ubg: list[np.ndarray] = []
        #: Row range in ``g`` of every block, by label.
        self.blocks: dict[str, slice] = {}
        self._count = 0

    def add(self, expr: Any, lo: float, hi: float, label: str) -> slice:
        """Add ``lo <= e <= hi`` for every entry ``e`` of ``expr`` (column-major); returns its rows."""
        rows = expr.numel()
        self._g.append(ca.vec(expr))
        self._lbg.append(np.broadcast_to(np.asarray(lo, float), (rows,)))
        self._ubg.append(np.broadcast_to(np.asarray(hi, float), (rows,)))
        block = self.blocks[label] = slice(self._count, self._count + rows)
        self._count += rows
        return block

    def g(self) -> Any:
        """Every row's expression, stacked."""
        return ca.vertcat(*self._g)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``lbg`` and ``ubg``."""
        return np.concatenate(self._lbg), np.concatenate(self._ubg)


@dataclass(frozen=True)
class _KeeperBlock:
    """One keeper as SX functions, for the obstacle pieces near its point.

    ``g(q, target, limits, margin, target_margins, aux)``: rows ``>= 0`` (view, range, standoff,
    sight lines); ``init(q, target, margin, target_margins)``: the sight lines' initial auxiliary
    values; ``n_aux`` auxiliary variables.
    """

    g: ca.Function
    init: ca.Function
    n_aux: int


class _Blocks:
    """The symbolic pieces of the smoothing NLP that depend only on the arm, the world, the
    metric and the margins: per step, per waypoint, the step cost, and keepers by the pieces near
    their point. Built once (SX functions) and shared by every :class:`PathNlp` of that geometry,
    whatever its waypoint count and keepers (:func:`_blocks`)."""

    def __init__(self, arm: Any, world: Any, metric: Metric, options: NlpOptions) -> None:
        self.scale = arm.reach
        self.arm_s, self.world_s = scaled_geometry(arm, world, self.scale)
        self.pieces = convex_pieces(self.world_s)
        self.metric, self.options = metric, options
        self.step, self.step_init, self.n_step_aux = self._step_block()
        self.waypoint, self.waypoint_init, self.n_way_aux = self._waypoint_block()
        self.step_cost = self._step_cost()
        self._keepers: dict[tuple[int, ...], _KeeperBlock] = {}
        self._near: dict[bytes, tuple[int, ...]] = {}

    def _reachable(self) -> list[tuple[int, ConvexPiece]]:
        """``(link, piece)`` pairs: the pieces each link can reach."""
        arm = self.arm_s
        radii = np.cumsum(arm.links)
        base = np.asarray(arm.base)
        out = []
        for j in range(arm.n_joints):
            out += [(j, pc) for pc in self.pieces if float(pc.distance(base)) <= radii[j]]
        return out

    def _step_block(self) -> tuple[ca.Function, ca.Function, int]:
        """One step: separating lines between the hull of each link at both ends of the step and
        every piece it can reach; ``m`` = (margin, weight of the sagitta bound)."""
        n = self.arm_s.n_joints
        qa, qb = ca.SX.sym("qa", n), ca.SX.sym("qb", n)
        m = ca.SX.sym("m", 2)                     # the margin, the weight of the sagitta bound
        pairs = self._reachable()
        aux = ca.SX.sym("aux", 2 * len(pairs))
        pa, _ = forward_kinematics(self.arm_s, qa)
        pb, _ = forward_kinematics(self.arm_s, qb)
        sag = _sagittas(self.arm_s, qb - qa)
        g, init = [], []
        for k, (j, piece) in enumerate(pairs):
            hull = [pa[j], pa[j + 1], pb[j], pb[j + 1]]
            gk, phi0, off0 = separating_line(hull, piece.vertices, aux[2 * k], aux[2 * k + 1],
                                             m[0] + m[1] * sag[j], 0.0, b_axes=piece.outward_normals)
            g.append(gk)
            init += [phi0, off0]
        f = ca.Function("step", [qa, qb, aux, m], [_column(g)])
        fi = ca.Function("step_init", [qa, qb, m], [_column(init)])
        return f, fi, 2 * len(pairs)

    def _waypoint_block(self) -> tuple[ca.Function, ca.Function, int]:
        """One waypoint: joints inside the world bounds (margin ``m``), non-adjacent links apart."""
        arm, world = self.arm_s, self.world_s
        n = arm.n_joints
        q, m = ca.SX.sym("q", n), ca.SX.sym("m")
        pairs = link_pairs(n)
        aux = ca.SX.sym("aux", 2 * len(pairs))
        pts, _ = forward_kinematics(arm, q)
        xmin, ymin, xmax, ymax = world.bounds
        radii = np.concatenate(([0.0], np.cumsum(arm.links)))
        bx, by = arm.base
        g = []
        for i in range(1, n + 1):
            x, y = pts[i]
            r = radii[i]
            g += [x - xmin - m] if bx - r <= xmin else []
            g += [xmax - m - x] if bx + r >= xmax else []
            g += [y - ymin - m] if by - r <= ymin else []
            g += [ymax - m - y] if by + r >= ymax else []
        init = []
        half = 0.5 * self.options.self_margin / self.scale
        for k, (i, j) in enumerate(pairs):
            gk, phi0, off0 = separating_line([pts[i], pts[i + 1]], [pts[j], pts[j + 1]], aux[2 * k],
                                             aux[2 * k + 1], half, half)
            g.append(gk)
            init += [phi0, off0]
        f = ca.Function("waypoint", [q, aux, m], [_column(g)])
        fi = ca.Function("waypoint_init", [q], [_column(init)])
        return f, fi, 2 * len(pairs)

    def _step_cost(self) -> ca.Function:
        """``(qa, qb) -> (length, energy)`` of one step in the metric, smoothed
        (``sqrt(d^2 + eps^2)`` per norm; NLP units, or radians for ``cspace``)."""
        n = self.arm_s.n_joints
        qa, qb = ca.SX.sym("qa", n), ca.SX.sym("qb", n)
        eps2 = self.options.length_eps ** 2
        if self.metric is Metric.CSPACE:
            d2 = ca.sumsqr(qb - qa)
            return ca.Function("step_cost", [qa, qb], [ca.sqrt(d2 + eps2), d2])
        pa, _ = forward_kinematics(self.arm_s, qa)
        pb, _ = forward_kinematics(self.arm_s, qb)
        joints = range(n, n + 1) if self.metric is Metric.EE else range(1, n + 1)
        length, energy = 0.0, 0.0
        for j in joints:
            dx, dy = pb[j][0] - pa[j][0], pb[j][1] - pa[j][1]
            d2 = dx * dx + dy * dy
            length, energy = length + ca.sqrt(d2 + eps2), energy + d2
        return ca.Function("step_cost", [qa, qb], [length, energy])

    def near(self, target_s: np.ndarray) -> tuple[int, ...]:
        """Indices of the pieces within camera range of a target (NLP units): those its sight
        lines must clear (remembered per target: every NLP of a path asks for each kept point)."""
        key = np.asarray(target_s, dtype=float).tobytes()
        found = self._near.get(key)
        if found is None:
            reach = math.inf if self.arm_s.range is None else self.arm_s.range
            found = self._near[key] = tuple(i for i, pc in enumerate(self.pieces)
                                            if float(pc.distance(target_s)) <= reach)
        return found

    def target_margins(self, target_s: np.ndarray, near: tuple[int, ...]) -> np.ndarray:
        """Per near piece, the margin the fixed target end of a sight line keeps (NLP units):
        what its distance to the piece allows, at most the obstacle margin."""
        return np.array([min(float(self.pieces[i].distance(target_s)) * TARGET_CLEARANCE_SHARE,
                             self.options.margin / self.scale) for i in near])

    def keeper(self, near: tuple[int, ...]) -> _KeeperBlock:
        """The keeper functions for a point whose sight lines must clear the pieces ``near``."""
        block = self._keepers.get(near)
        if block is None:
            block = self._keepers[near] = self._keeper_block(near)
        return block

    def _keeper_block(self, near: tuple[int, ...]) -> _KeeperBlock:
        """The point in range (``|ee - p| <= range_limit``), in view (bearing offset within
        ``+-angle_limit``, radians), the standoff, and the sight segment clear of ``near``."""
        arm = self.arm_s
        q, target, limits = ca.SX.sym("q", arm.n_joints), ca.SX.sym("target", 2), ca.SX.sym("limits", 2)
        m, t_margins = ca.SX.sym("m"), ca.SX.sym("t_margins", len(near))
        aux = ca.SX.sym("aux", 2 * len(near))
        tp = (target[0], target[1])
        pts, heading = forward_kinematics(arm, q)
        ee = pts[-1]
        g = [1.0 - (bearing_offset(heading, ee, tp) / limits[1]) ** 2]
        if arm.range is not None:
            dx, dy = tp[0] - ee[0], tp[1] - ee[1]
            g.append(1.0 - (dx * dx + dy * dy) / (limits[0] * limits[0]))
        stand = self.options.standoff / self.scale
        if stand > 0.0:
            g.append(standoff(pts, tp, stand) / (stand * stand))
        init = []
        for k, i in enumerate(near):
            piece = self.pieces[i]
            gk, phi0, off0 = separating_line([ee, tp], piece.vertices, aux[2 * k], aux[2 * k + 1],
                                             [m, t_margins[k]], 0.0, b_axes=piece.outward_normals)
            g.append(gk)
            init += [phi0, off0]
        f = ca.Function("keeper", [q, target, limits, m, t_margins, aux], [_column(g)])
        fi = ca.Function("keeper_init", [q, target, m, t_margins], [_column(init)])
        return _KeeperBlock(f, fi, 2 * len(near))


def _sagittas(arm: Any, d: ca.SX) -> list[ca.SX]:
    """Per link, how far (NLP units) the link strays during a step of joint motion ``d``
    (radians) from the hull of its end points at both ends of the step.

    Joint ``j + 1``'s position along the step is ``p(t) = base + sum_k L_k e^{i theta_k(t)}`` with
    ``theta_k' = w_k = d_0 + ... + d_k``, so ``|p''| <= sum_{k <= j} L_k w_k^2``, and a curve
    strays from its chord by at most ``max |p''| / 8``. Every point of link ``j`` at time ``t``
    lies between its two end points, the inner of which strays less: so link ``j`` stays within
    ``sum_{k <= j} L_k w_k^2 / 8`` of the hull. Adding it to the margin makes a separating line
    hold for the whole swept link, not just its end positions.
    """
    out, acc, w = [], 0.0, 0.0
    for j, length in enumerate(arm.links):
        w = w + d[j]
        acc = acc + length * w * w
        out.append(acc / 8.0)
    return out


def _column(exprs: list[Any]) -> ca.SX:
    """Expressions stacked into one SX column (an empty ``0 x 1`` one for none)."""
    return ca.vertcat(*exprs) if exprs else ca.SX(0, 1)


_BLOCKS: weakref.WeakKeyDictionary[Any, dict[tuple, _Blocks]] = weakref.WeakKeyDictionary()


def _blocks(arm: Any, world: Any, metric: Metric, options: NlpOptions) -> _Blocks:
    """The cached :class:`_Blocks` of an arm (by value) and world (by identity, held weakly),
    metric and the options that shape them (their lengths set: :meth:`NlpOptions.for_arm`)."""
    per_world = _BLOCKS.setdefault(world, {})
    key = (arm, metric, options.self_margin, options.standoff, options.length_eps, options.margin)
    blocks = per_world.get(key)
    if blocks is None:
        blocks = per_world[key] = _Blocks(arm, world, metric, options)
    return blocks


@dataclass(frozen=True)
class _KeeperGroup:
    """Keepers whose points have the same near pieces: one mapped keeper function.

    Attributes
    ----------
    near
        The pieces their sight lines clear.
    members
        Indices into the NLP's keepers.
    """

    near: tuple[int, ...]
    members: tuple[int, ...]

    @property
    def param(self) -> str:
        """The group's parameter block: per member (column) target (2), limits (2), target margins."""
        return "keepers_" + "_".join(map(str, self.near))


# ---------------------------------------------------------------------- the NLP
class PathNlp:
    """The smoothing NLP for one geometry, waypoint count and keeper layout; solve many times.

    Parameters
    ----------
    problem
        Supplies the arm, the world, the goal and the inspection points (a solve may pass another
        problem of the same arm, world and points, e.g. with another start or goal).
    n_waypoints
        ``N``.
    keepers
        ``(waypoint index, inspection point index)`` pairs: that waypoint must keep seeing that
        point. Indices refer to the resampled path.
    options
        Margins and solver settings.
    metric
        The metric whose length is minimised; default the problem's cost metric.
    """

    def __init__(self, problem: Problem, n_waypoints: int,
                 keepers: tuple[tuple[int, int], ...] = (),
                 options: NlpOptions | None = None, metric: Metric | None = None) -> None:
        t0 = time.perf_counter()
        self.problem = problem
        self.options = (options if options is not None else NlpOptions()).for_arm(problem.arm)
        self.metric = Metric(metric) if metric is not None else problem.cost_metric
        self.n_waypoints = n_waypoints
        self.keepers = tuple(keepers)
        self.n_joints = problem.arm.n_joints
        self.has_goal = problem.goal is not None
        self.blocks = _blocks(problem.arm, problem.world, self.metric, self.options)
        self.scale = self.blocks.scale
        self.groups = self._groups(problem)
        self._build()
        self._q_lo, self._q_hi = self._joint_bounds()
        #: Time spent building (seconds).
        self.build_time_s = time.perf_counter() - t0
        log.debug("path NLP N=%d, %d keepers: %d variables, %d constraints, built in %.2f s",
                  n_waypoints, len(self.keepers), self._nx, len(self._lbg), self.build_time_s)

    def _groups(self, problem: Problem) -> tuple[_KeeperGroup, ...]:
        """The keepers grouped by the pieces near their points."""
        by_near: dict[tuple[int, ...], list[int]] = {}
        for k, (_, p) in enumerate(self.keepers):
            near = self.blocks.near(problem.inspection.points[p] / self.scale)
            by_near.setdefault(near, []).append(k)
        return tuple(_KeeperGroup(near, tuple(ks)) for near, ks in by_near.items())

    def _build(self) -> None:
        """Declare the variables and parameters, add every constraint family, build the solver."""
        n, N = self.n_joints, self.n_waypoints
        Q = ca.MX.sym("Q", n, N)
        self._layout = ParamLayout(ca.MX)
        margin = self._layout.add("margin")                      # obstacle margin (NLP units)
        pair_margin = self._layout.add("pair_margin", 2, N - 1)  # per step: margin, sagitta weight
        goal = self._layout.add("goal", 2)                       # goal position (NLP units)
        rows = _Rows()
        xs = [ca.vec(Q), ca.vec(self._add_step_rows(rows, Q, pair_margin)),
              ca.vec(self._add_waypoint_rows(rows, Q, margin))]
        self._goal_row = self._add_goal_row(rows, Q, goal)
        xs += [ca.vec(a) for a in self._add_keeper_rows(rows, Q, margin)]
        L, E = self.blocks.step_cost.map(N - 1)(Q[:, :-1], Q[:, 1:])
        objective = ca.sum2(L) + self.options.energy_weight * (N - 1) * ca.sum2(E)
        x = ca.vertcat(*xs)
        self._nx, self._n_q = x.numel(), n * N
        g = rows.g()
        self._lbg, self._ubg = rows.bounds()
        #: Row range of every constraint block, by label (for diagnostics).
        self.row_blocks = dict(rows.blocks)
        self._stop = _StopCallback(f"stop_{id(self)}", self._nx, g.numel(), self._layout.size)
        self._solver = ca.nlpsol("path_smoothing", "ipopt",
                                 {"x": x, "p": self._layout.vector(), "f": objective, "g": g},
                                 self._solver_options())

    def _add_step_rows(self, rows: _Rows, Q: ca.MX, pair_margin: ca.MX) -> ca.MX:
        """Per step: separating lines between the swept links and the obstacle pieces (margin
        per step), and the step bound (scaled per solve). Returns the steps' auxiliary variables."""
        N, b = self.n_waypoints, self.blocks
        A_step = ca.MX.sym("A_step", b.n_step_aux, N - 1)
        if b.n_step_aux:
            rows.add(b.step.map(N - 1)(Q[:, :-1], Q[:, 1:], A_step, pair_margin), 0.0, math.inf,
                     "step clearance")
        self._step_rows = rows.add(Q[:, 1:] - Q[:, :-1], -1.0, 1.0, "step bound")
        return A_step

    def _add_waypoint_rows(self, rows: _Rows, Q: ca.MX, margin: ca.MX) -> ca.MX:
        """Waypoints ``1..N-1``: joints inside the world bounds, non-adjacent links apart.
        Returns the waypoints' auxiliary variables."""
        N, b = self.n_waypoints, self.blocks
        A_way = ca.MX.sym("A_way", b.n_way_aux, N - 1)
        rows.add(b.waypoint.map(N - 1)(Q[:, 1:], A_way, ca.repmat(margin, 1, N - 1)), 0.0, math.inf,
                 "waypoint clearance")
        return A_way

    def _add_goal_row(self, rows: _Rows, Q: ca.MX, goal: ca.MX) -> slice | None:
        """The last end effector near the goal (its bound is set per solve); ``None`` without a goal."""
        if not self.has_goal:
            return None
        pts_last, _ = forward_kinematics(self.blocks.arm_s, Q[:, -1])
        ex, ey = pts_last[-1]
        return rows.add(ca.vertcat((ex - goal[0]) ** 2 + (ey - goal[1]) ** 2), -math.inf, 0.0, "goal")

    def _add_keeper_rows(self, rows: _Rows, Q: ca.MX, margin: ca.MX) -> list[ca.MX]:
        """Every keeper keeps seeing its point, one mapped call per group. Returns the groups'
        sight-line auxiliary variables."""
        aux = []
        for group in self.groups:
            block, count = self.blocks.keeper(group.near), len(group.members)
            data = self._layout.add(group.param, 4 + len(group.near), count)
            cols = [self.keepers[k][0] for k in group.members]
            A = ca.MX.sym(f"A_{group.param}", block.n_aux, count)
            rows.add(block.g.map(count)(Q[:, cols], data[0:2, :], data[2:4, :], ca.repmat(margin, 1, count),
                                        data[4:, :], A), 0.0, math.inf, f"keepers {group.near}")
            aux.append(A)
        return aux

    def _solver_options(self) -> dict[str, Any]:
        """IPOPT's options: silent, the options' limits and barrier start, the stop callback,
        the user's extras last."""
        o = self.options
        opts = ipopt_options(max_iter=o.max_iter, max_wall_time_s=o.max_time_s, tol=o.tol,
                             acceptable_tol=o.acceptable_tol, expand=o.expand, extra=o.ipopt_options,
                             mu_init=o.mu_init)
        opts["iteration_callback"] = self._stop
        return opts

    def _joint_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-joint variable bounds (radians): the limits, relative joints kept off ``+-pi``."""
        arm = self.problem.arm
        lo, hi = arm.lower.copy(), arm.upper.copy()
        lo[1:] = np.maximum(lo[1:], -math.pi + FOLD_GUARD)
        hi[1:] = np.minimum(hi[1:], math.pi - FOLD_GUARD)
        return lo, hi

    # ------------------------------------------------------------------ solving
    def solve(self, initial: np.ndarray, margin: float | None = None, deadline: Deadline | None = None,
              problem: Problem | None = None, sagitta: float = 1.0) -> NlpSolution:
        """Smooth the resampled path ``initial`` (``(N, n)``, radians; ``initial[0]`` the start).

        Parameters
        ----------
        initial
            The initial guess, which also fixes the start (its first waypoint) and, for keepers,
            is where they start from.
        margin
            Obstacle and border clearance (workspace units); default the options' margin.
        deadline
            IPOPT stops at the first iteration after it expires (or is cancelled); the options'
            ``max_time_s`` caps every solve as well.
        problem
            The problem solved (its start, goal and points); default the one built for. Must have
            this NLP's arm, world and inspection points.
        sagitta
            Weight of the swept-link bound (:func:`_sagittas`) in the step margins (fraction):
            1 proves the swept motion clear; less trusts the exact check that follows.
        """
        problem = problem if problem is not None else self.problem
        q0 = unwrap(problem.arm, normalise(problem.arm, initial))   # relative joints in (-pi, pi)
        if q0.shape != (self.n_waypoints, self.n_joints):
            raise ValueError(f"expected an initial path of shape {(self.n_waypoints, self.n_joints)}, "
                             f"got {q0.shape}")
        m_s = (self.options.margin if margin is None else float(margin)) / self.scale
        steps = self._step_margins(q0, m_s, sagitta, problem)
        x0 = self._initial_x(q0, steps, m_s, problem)
        lbx, ubx = self._variable_bounds(q0)
        # keep the initial guess inside the variable bounds
        x0[: self._n_q] = np.clip(x0[: self._n_q], lbx[: self._n_q], ubx[: self._n_q])
        lbg, ubg = self._constraint_bounds(q0, problem)
        params = self._parameters(q0, steps, m_s, problem)
        t0 = time.perf_counter()
        self._stop.deadline = deadline
        try:
            sol = self._solver(x0=x0, p=params, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        finally:
            self._stop.deadline = None
        return self._solution(np.asarray(sol["x"]).ravel(), initial, time.perf_counter() - t0)

    def _parameters(self, q0: np.ndarray, steps: np.ndarray, m_s: float, problem: Problem) -> np.ndarray:
        """The parameter vector for the unwrapped initial guess ``q0`` (radians), the steps'
        margins and sagitta weights ``steps`` ``(2, N - 1)`` and the obstacle margin ``m_s``
        (NLP units)."""
        goal = (problem.goal.position / self.scale) if self.has_goal else np.zeros(2)
        limits = self._view_limits(q0, problem)
        groups = {}
        for group in self.groups:
            cols = []
            for k in group.members:
                target_s = problem.inspection.points[self.keepers[k][1]] / self.scale
                cols.append(np.concatenate((target_s, limits[:, k],
                                            self.blocks.target_margins(target_s, group.near))))
            groups[group.param] = np.stack(cols, axis=1)
        return self._layout.pack(margin=m_s, pair_margin=steps, goal=goal, **groups)

    def _step_margins(self, q0: np.ndarray, m_s: float, sagitta: float, problem: Problem) -> np.ndarray:
        """Per step (columns), the obstacle margin (NLP units) and the sagitta weight, ``(2, N - 1)``.

        The margin is ``m_s``, but never more than the initial guess's own slack in the step's
        rows (less :data:`GUESS_SLACK_SHARE` of it; never below 0), so the guess stays feasible
        where it can; the first step, which leaves the fixed start, keeps at most a share of the
        start's clearance.
        """
        N, b = self.n_waypoints, self.blocks
        out = np.empty((2, N - 1))
        out[0], out[1] = m_s, sagitta
        if b.n_step_aux:
            QT = q0.T
            aux = b.step_init.map(N - 1)(QT[:, :-1], QT[:, 1:], out)
            slack = np.asarray(b.step.map(N - 1)(QT[:, :-1], QT[:, 1:], aux, np.array([0.0, sagitta])))
            out[0] = np.clip((1.0 - GUESS_SLACK_SHARE) * slack.min(axis=0), 0.0, m_s)
        _, start_clear = problem.validity.check(q0[:1])
        out[0, 0] = min(out[0, 0], START_CLEARANCE_SHARE * float(start_clear[0]) / self.scale)
        return out

    def _view_limits(self, q0: np.ndarray, problem: Problem) -> np.ndarray:
        """Per keeper (columns): range limit (NLP units) and angle limit (radians) for this
        initial guess, ``(2, K)``."""
        arm = problem.arm
        keep = 1.0 - self.options.view_margin
        out = np.empty((2, len(self.keepers)))
        if not self.keepers:
            return out
        w = np.array([k[0] for k in self.keepers])
        d = problem.inspection.points[[k[1] for k in self.keepers]] - arm.end_effector(q0[w])
        dist = np.hypot(d[:, 0], d[:, 1])
        off = np.abs(wrap_angle(np.arctan2(d[:, 1], d[:, 0]) - arm.heading(q0[w])))
        r = arm.sensor_range
        out[0] = (np.minimum(np.maximum(keep * r, dist), r) if math.isfinite(r) else 1.0) / self.scale
        out[1] = np.minimum(np.maximum(keep * 0.5 * arm.fov, off), 0.5 * arm.fov)
        return out

    def _initial_x(self, q0: np.ndarray, steps: np.ndarray, m_s: float, problem: Problem) -> np.ndarray:
        """The full initial guess: the waypoints ``q0`` (radians), then every auxiliary block
        initialised from them (step margins ``steps``, margin ``m_s``, NLP units)."""
        N, b = self.n_waypoints, self.blocks
        QT = q0.T
        x0 = [QT.ravel(order="F")]
        if b.n_step_aux:
            x0.append(np.asarray(b.step_init.map(N - 1)(QT[:, :-1], QT[:, 1:], steps)).ravel(order="F"))
        if b.n_way_aux:
            x0.append(np.asarray(b.waypoint_init.map(N - 1)(QT[:, 1:])).ravel(order="F"))
        for group in self.groups:
            block, count = b.keeper(group.near), len(group.members)
            cols = [self.keepers[k][0] for k in group.members]
            targets = problem.inspection.points[[self.keepers[k][1] for k in group.members]].T / self.scale
            t_margins = np.stack([b.target_margins(t, group.near) for t in targets.T], axis=1)
            init = block.init.map(count)(QT[:, cols], targets, m_s, t_margins.reshape(len(group.near), count))
            x0.append(np.asarray(init).ravel(order="F"))
        return np.concatenate(x0)

    def _variable_bounds(self, q0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of every variable: the joint bounds, the first waypoint fixed at ``q0[0]``
        (radians), the auxiliary variables free."""
        N, n = self.n_waypoints, self.n_joints
        lbx = np.full(self._nx, -math.inf)
        ubx = np.full(self._nx, math.inf)
        lo = np.tile(self._q_lo, N)
        hi = np.tile(self._q_hi, N)
        lo[:n] = hi[:n] = q0[0]
        lbx[: self._n_q], ubx[: self._n_q] = lo, hi
        return lbx, ubx

    def _constraint_bounds(self, q0: np.ndarray, problem: Problem) -> tuple[np.ndarray, np.ndarray]:
        """Constraint bounds for the initial guess ``q0``: the step bound at least its largest
        step (radians), the goal tolerance less the margin (never below a share of it)."""
        o, goal = self.options, problem.goal
        lbg, ubg = self._lbg.copy(), self._ubg.copy()
        steps = np.abs(np.diff(q0, axis=0)).max()
        h = max(o.step, steps * (1.0 + STEP_BOUND_SLACK))
        lbg[self._step_rows] *= h
        ubg[self._step_rows] *= h
        if self.has_goal:
            tol = max(goal.tolerance - o.goal_margin, MIN_GOAL_TOLERANCE_SHARE * goal.tolerance)
            ubg[self._goal_row] = (tol / self.scale) ** 2
        return lbg, ubg

    def _solution(self, x: np.ndarray, initial: np.ndarray, solve_time_s: float) -> NlpSolution:
        """The path in the solution vector ``x``, with the solver's statistics."""
        arm = self.problem.arm
        stats = self._solver.stats()
        path = normalise(arm, x[: self._n_q].reshape(self.n_waypoints, self.n_joints))
        path[0] = initial[0]
        status = str(stats.get("return_status", ""))
        return NlpSolution(path=path, success=bool(stats.get("success", False)), status=status,
                           iterations=int(stats.get("iter_count", 0)), solve_time_s=solve_time_s,
                           stopped=status in TIME_STATUSES)


def unwrap(arm: Any, path: np.ndarray) -> np.ndarray:
    """A path's waypoints as continuous joint values: each step adds the motion's
    :func:`planner.core.metrics.joint_delta`, so the values follow the motions exactly (radians)."""
    path = np.asarray(path, dtype=float)
    if len(path) < 2:
        return path.copy()
    steps = joint_delta(arm, path[:-1], path[1:])
    out = np.concatenate((path[:1], path[:1] + np.cumsum(steps, axis=0)))
    return out


# ---------------------------------------------------------------------- cache
_CACHE: weakref.WeakKeyDictionary[Any, dict[tuple, PathNlp]] = weakref.WeakKeyDictionary()


def cache_key(problem: Problem, n_waypoints: int, keepers: tuple[tuple[int, int], ...],
              options: NlpOptions, metric: Metric | None = None) -> tuple:
    """What a built :class:`PathNlp` depends on, besides the world (by identity): the arm, whether
    there is a goal, the metric, ``N``, every keeper's waypoint, point and near pieces (targets,
    start, goal and margins are parameters or bounds, set per solve), and the options."""
    metric = Metric(metric) if metric is not None else problem.cost_metric
    options = options.for_arm(problem.arm)
    blocks = _blocks(problem.arm, problem.world, metric, options)
    shape = tuple((w, p, blocks.near(problem.inspection.points[p] / blocks.scale)) for w, p in keepers)
    return (problem.arm, problem.goal is not None, metric, n_waypoints, shape, options)


def built_path_nlp(problem: Problem, n_waypoints: int, keepers: tuple[tuple[int, int], ...],
                   options: NlpOptions, metric: Metric | None = None) -> PathNlp | None:
    """The cached :class:`PathNlp` of this structure, ``None`` when it has not been built yet."""
    return _CACHE.get(problem.world, {}).get(cache_key(problem, n_waypoints, keepers, options, metric))


def path_nlp(problem: Problem, n_waypoints: int, keepers: tuple[tuple[int, int], ...],
             options: NlpOptions, metric: Metric | None = None) -> tuple[PathNlp, bool]:
    """The :class:`PathNlp` of this structure (:func:`cache_key`), built once and reused by
    every problem of the same world and arm (e.g. with another start, goal or cost metric).

    Returns the NLP and whether it was built by this call.
    """
    per_world = _CACHE.setdefault(problem.world, {})
    key = cache_key(problem, n_waypoints, keepers, options, metric)
    nlp = per_world.get(key)
    if nlp is not None:
        return nlp, False
    nlp = per_world[key] = PathNlp(problem, n_waypoints, keepers, options, key[2])
    return nlp, True


# ---------------------------------------------------------------------- resampling
def resample(arm: Any, path: np.ndarray, n_waypoints: int,
             knots: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Resample a path to ``n_waypoints`` waypoints evenly spread along its motions.

    Spacing is even in the largest joint motion (radians), so every step moves each joint by
    about the same most. The waypoints ``knots`` (indices into ``path``; the first and the last
    always) are kept exactly, e.g. those that must keep seeing inspection points.

    Returns
    -------
    resampled
        ``(n_waypoints, n)`` (radians, free joints wrapped); it follows the input's motions, so
        it traces the same joint-space curve.
    slots
        Index in ``resampled`` of every knot, in the order of ``sorted(set(knots))``.
    """
    U = unwrap(arm, path)
    m = len(U)
    extra = np.zeros(0, dtype=int) if knots is None else np.asarray(knots, dtype=int)
    knots = np.unique(np.concatenate(([0, m - 1], extra))).astype(int)
    if n_waypoints < len(knots):
        raise ValueError(f"{n_waypoints} waypoints cannot hold {len(knots)} kept waypoints")
    arc = np.concatenate(([0.0], np.cumsum(np.abs(np.diff(U, axis=0)).max(axis=1))))
    total = arc[-1]
    frac = arc[knots] / total if total > 0.0 else knots / max(m - 1, 1)
    slots = np.round(frac * (n_waypoints - 1)).astype(int)
    slots[0], slots[-1] = 0, n_waypoints - 1
    for i in range(1, len(slots)):            # strictly increasing, room left for the rest
        slots[i] = max(slots[i], slots[i - 1] + 1)
    slots[-1] = n_waypoints - 1               # the forward pass may have pushed it past the end
    for i in range(len(slots) - 2, -1, -1):
        slots[i] = min(slots[i], slots[i + 1] - 1)
    out = np.empty((n_waypoints, U.shape[1]))
    for (k0, k1), (s0, s1) in zip(itertools.pairwise(knots), itertools.pairwise(slots)):
        at = np.linspace(arc[k0], arc[k1], s1 - s0 + 1)
        seg = np.clip(np.searchsorted(arc, at, side="right") - 1, k0, k1 - 1)
        span = arc[seg + 1] - arc[seg]
        t = np.clip(np.divide(at - arc[seg], span, out=np.zeros_like(at), where=span > 0), 0.0, 1.0)
        out[s0 : s1 + 1] = U[seg] + t[:, None] * (U[seg + 1] - U[seg])
        out[s0], out[s1] = U[k0], U[k1]
    return normalise(arm, out), slots
