"""Path smoothing as a nonlinear program in CasADi/IPOPT.

The waypoints ``Q`` (``N x n``, radians) are the decision variables:

* objective: the ``joints`` length of the waypoint chain, smoothed
  (``sqrt(|dP|^2 + eps^2)`` per joint and step), plus a small weight on its energy
  (squared steps, which spaces the waypoints evenly);
* the start is fixed; a goal problem keeps the end effector of the last waypoint within the goal
  tolerance (less a margin);
* every step moves each joint by at most ``h`` radians, joints ``1..n-1`` stay in
  ``(-pi, pi)`` (a relative joint passing ``+-pi`` folds two links), limited joints within limits;
* obstacles: for every step, every link and every convex obstacle piece it can reach, a
  separating line between the piece and the four end points of the link at both waypoints (their
  convex hull holds the swept link up to an arc error that the margin and ``h`` bound);
* every waypoint keeps its joints inside the world bounds and its non-adjacent links apart;
* *keepers* — waypoints assigned inspection points — keep seeing them: the point stays in range
  and inside the field of view, each with a relative margin (or at least as well inside as the
  initial guess has it; the ellipse ``J <= 1`` of the viewpoint solver would be stricter than
  visibility and reject views the path already has), the camera keeps a standoff from the point,
  and the sight segment stays clear of every piece within camera range of the point.

The NLP is posed in units of the arm's reach (:func:`planner.core.symbolic.scaled_geometry`). The
per-step and per-waypoint blocks are single SX functions mapped over the path
(``Function.map``); a built solver is cached per problem and structure (waypoint count and
keepers) and re-solved with new bounds and parameters.
"""

from __future__ import annotations

import itertools
import logging
import math
import time
import weakref
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from planner.core.arm import wrap_angle
from planner.core.metrics import joint_delta, normalise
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
#: A sight line keeps at most this share of its fixed target's distance to a piece as the
#: target's margin (fraction).
TARGET_CLEARANCE_SHARE = 0.5
#: The step bound is at least the initial guess's largest step grown by this (fraction), so the
#: guess is feasible.
STEP_BOUND_SLACK = 1e-6
#: The goal tolerance less the goal margin is never below this share of the tolerance (fraction).
MIN_GOAL_TOLERANCE_SHARE = 0.5


@dataclass(frozen=True)
class NlpOptions:
    """Options of the smoothing NLP (:class:`PathNlp`).

    Attributes
    ----------
    step
        Largest joint motion per step ``h`` (radians) the resampled path aims at; the waypoint
        count is chosen from it (within ``min_waypoints``/``max_waypoints``).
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
    view_margin
        Keepers keep their points within ``(1 - view_margin)`` of the camera range and of half the
        field of view (fraction), or as far inside as the initial guess already is.
    standoff
        Keepers' cameras stay at least this far from their points (workspace units).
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
    """

    step: float = 0.1
    min_waypoints: int = 32
    max_waypoints: int = 64
    waypoint_buckets: tuple[int, ...] = (16, 24, 32, 40, 48, 64, 80, 96)
    margin: float = 1.5
    self_margin: float = 0.5
    goal_margin: float = 0.25
    view_margin: float = 0.05
    standoff: float = 3.0
    energy_weight: float = 0.01
    length_eps: float = 0.01
    mu_init: float = 1e-3
    ipopt_options: tuple[tuple[str, Any], ...] = ()
    repair_attempts: int = 2
    max_iter: int = 150
    tol: float = 1e-4
    acceptable_tol: float = 1e-3
    max_time_s: float = 10.0

    def __post_init__(self) -> None:
        for name in ("step", "margin", "max_time_s", "tol", "acceptable_tol", "length_eps", "mu_init"):
            v = getattr(self, name)
            if not (v > 0.0 and math.isfinite(v)):
                raise ValueError(f"{name} must be positive and finite, got {v}")
        for name in ("self_margin", "goal_margin", "standoff", "energy_weight"):
            v = getattr(self, name)
            if not (v >= 0.0 and math.isfinite(v)):
                raise ValueError(f"{name} must be >= 0 and finite, got {v}")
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
        if self.repair_attempts < 0:
            raise ValueError(f"repair_attempts must be >= 0, got {self.repair_attempts}")
        if self.max_iter < 1:
            raise ValueError(f"max_iter must be >= 1, got {self.max_iter}")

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
    """

    path: np.ndarray
    success: bool
    status: str
    iterations: int
    solve_time_s: float


# ---------------------------------------------------------------------- building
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


class PathNlp:
    """The smoothing NLP for one problem, waypoint count and keeper layout; solve many times.

    Parameters
    ----------
    problem
        Supplies the arm, the world, the goal and the inspection points.
    n_waypoints
        ``N``.
    keepers
        ``(waypoint index, inspection point index)`` pairs: that waypoint must keep seeing that
        point. Indices refer to the resampled path.
    options
        Margins and solver settings.
    """

    def __init__(self, problem: Problem, n_waypoints: int,
                 keepers: tuple[tuple[int, int], ...] = (),
                 options: NlpOptions | None = None) -> None:
        t0 = time.perf_counter()
        self.problem = problem
        self.options = options if options is not None else NlpOptions()
        self.n_waypoints = n_waypoints
        self.keepers = keepers
        self.n_joints = problem.arm.n_joints
        self.has_goal = problem.goal is not None
        self.scale = problem.arm.reach
        self._arm_s, self._world_s = scaled_geometry(problem.arm, problem.world, self.scale)
        self.pieces = convex_pieces(self._world_s)
        self._build()
        self._q_lo, self._q_hi = self._joint_bounds()
        #: Time spent building (seconds).
        self.build_time_s = time.perf_counter() - t0
        log.debug("path NLP N=%d, %d keepers: %d variables, %d constraints, built in %.2f s",
                  n_waypoints, len(keepers), self._nx, len(self._lbg), self.build_time_s)

    def _build(self) -> None:
        """Declare the variables and parameters, add every constraint family, build the solver.

        Sets the solver, the constraint bounds and row blocks, the sizes of the variable blocks
        and the functions that initialise the auxiliary variables.
        """
        n, N = self.n_joints, self.n_waypoints
        Q = ca.MX.sym("Q", n, N)
        self._layout = ParamLayout(ca.MX)
        margin = self._layout.add("margin")                      # obstacle margin (NLP units)
        pair_margin = self._layout.add("pair_margin", 1, N - 1)  # per step: the first may be tighter
        goal = self._layout.add("goal", 2)                       # goal position (NLP units)
        view_limits = self._layout.add("view_limits", 2, len(self.keepers))  # per keeper: range, angle
        rows = _Rows()
        xs = [ca.vec(Q), ca.vec(self._add_step_rows(rows, Q, pair_margin)),
              ca.vec(self._add_waypoint_rows(rows, Q, margin))]
        self._goal_row = self._add_goal_row(rows, Q, goal)
        sight_aux = self._add_keeper_rows(rows, Q, view_limits, margin)
        if sight_aux:
            xs.append(ca.vertcat(*sight_aux))
        objective = self._objective(Q)
        x = ca.vertcat(*xs)
        self._nx = x.numel()
        self._n_q = n * N
        self._solver = ca.nlpsol("path_smoothing", "ipopt",
                                 {"x": x, "p": self._layout.vector(), "f": objective, "g": rows.g()},
                                 self._solver_options())
        self._lbg, self._ubg = rows.bounds()

    def _add_step_rows(self, rows: _Rows, Q: ca.MX, pair_margin: ca.MX) -> ca.MX:
        """Per step: separating lines between the swept links and the obstacle pieces (margin
        per step), and the step bound (scaled per solve). Returns the steps' auxiliary variables."""
        N = self.n_waypoints
        step_f, self._step_init, n_aux = self._step_block()
        A_step = ca.MX.sym("A_step", n_aux, N - 1)
        if n_aux:
            rows.add(step_f.map(N - 1)(Q[:, :-1], Q[:, 1:], A_step, pair_margin), 0.0, math.inf,
                     "step clearance")
        self._step_rows = rows.add(Q[:, 1:] - Q[:, :-1], -1.0, 1.0, "step bound")
        self._n_step_aux = n_aux * (N - 1)
        return A_step

    def _add_waypoint_rows(self, rows: _Rows, Q: ca.MX, margin: ca.MX) -> ca.MX:
        """Waypoints ``1..N-1``: joints inside the world bounds, non-adjacent links apart.
        Returns the waypoints' auxiliary variables."""
        N = self.n_waypoints
        way_f, self._way_init, n_aux = self._waypoint_block()
        A_way = ca.MX.sym("A_way", n_aux, N - 1)
        rows.add(way_f.map(N - 1)(Q[:, 1:], A_way, ca.repmat(margin, 1, N - 1)), 0.0, math.inf,
                 "waypoint clearance")
        self._n_way_aux = n_aux * (N - 1)
        return A_way

    def _add_goal_row(self, rows: _Rows, Q: ca.MX, goal: ca.MX) -> slice | None:
        """The last end effector near the goal (its bound is set per solve); ``None`` without a goal."""
        if not self.has_goal:
            return None
        pts_last, _ = forward_kinematics(self._arm_s, Q[:, -1])
        ex, ey = pts_last[-1]
        return rows.add(ca.vertcat((ex - goal[0]) ** 2 + (ey - goal[1]) ** 2), -math.inf, 0.0, "goal")

    def _add_keeper_rows(self, rows: _Rows, Q: ca.MX, view_limits: ca.MX, margin: ca.MX) -> list[ca.MX]:
        """Every keeper keeps seeing its point. Returns the sight lines' auxiliary variables and
        sets the function initialising them."""
        sight_aux, sight_init = [], []
        for k, (w, p) in enumerate(self.keepers):
            g_k, aux_k, init_k = self._keeper_block(Q[:, w], p, view_limits[0, k], view_limits[1, k], margin)
            rows.add(g_k, 0.0, math.inf, f"keeper {w} sees point {p}")
            sight_aux.append(aux_k)
            sight_init.append(init_k)
        self._sight_init = ca.Function("sight_init", [Q, margin], [ca.vertcat(*sight_init)]) if sight_init else None
        return sight_aux

    def _solver_options(self) -> dict[str, Any]:
        """IPOPT's options: silent, the options' limits and barrier start, the user's extras last."""
        o = self.options
        return ipopt_options(max_iter=o.max_iter, max_wall_time_s=o.max_time_s, tol=o.tol,
                             acceptable_tol=o.acceptable_tol, expand=True, extra=o.ipopt_options,
                             mu_init=o.mu_init)

    def _joint_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-joint variable bounds (radians): the limits, relative joints kept off ``+-pi``."""
        arm = self.problem.arm
        lo, hi = arm.lower.copy(), arm.upper.copy()
        lo[1:] = np.maximum(lo[1:], -math.pi + FOLD_GUARD)
        hi[1:] = np.minimum(hi[1:], math.pi - FOLD_GUARD)
        return lo, hi

    # one step: separating lines between link hulls and the pieces they can reach
    def _reachable(self) -> list[tuple[int, ConvexPiece]]:
        arm = self._arm_s
        radii = np.cumsum(arm.links)
        base = np.asarray(arm.base)
        out = []
        for j in range(arm.n_joints):
            out += [(j, pc) for pc in self.pieces if float(pc.distance(base)) <= radii[j]]
        return out

    def _step_block(self) -> tuple[ca.Function, ca.Function, int]:
        arm = self._arm_s
        n = arm.n_joints
        qa, qb = ca.SX.sym("qa", n), ca.SX.sym("qb", n)
        m = ca.SX.sym("m")
        pairs = self._reachable()
        aux = ca.SX.sym("aux", 2 * len(pairs))
        pa, _ = forward_kinematics(arm, qa)
        pb, _ = forward_kinematics(arm, qb)
        g, init = [], []
        for k, (j, piece) in enumerate(pairs):
            hull = [pa[j], pa[j + 1], pb[j], pb[j + 1]]
            gk, phi0, off0 = separating_line(hull, piece.vertices, aux[2 * k], aux[2 * k + 1], m, 0.0,
                                             b_axes=piece.outward_normals)
            g.append(gk)
            init += [phi0, off0]
        f = ca.Function("step", [qa, qb, aux, m], [ca.vertcat(*g) if g else ca.SX(0, 1)])
        fi = ca.Function("step_init", [qa, qb, m], [ca.vertcat(*init) if init else ca.SX(0, 1)])
        return f, fi, 2 * len(pairs)

    # one waypoint: joints inside the bounds, non-adjacent links apart
    def _waypoint_block(self) -> tuple[ca.Function, ca.Function, int]:
        arm, world = self._arm_s, self._world_s
        n = arm.n_joints
        q = ca.SX.sym("q", n)
        m = ca.SX.sym("m")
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
            if bx - r <= xmin:
                g.append(x - xmin - m)
            if bx + r >= xmax:
                g.append(xmax - m - x)
            if by - r <= ymin:
                g.append(y - ymin - m)
            if by + r >= ymax:
                g.append(ymax - m - y)
        init = []
        self_m = self.options.self_margin / self.scale
        for k, (i, j) in enumerate(pairs):
            gk, phi0, off0 = separating_line([pts[i], pts[i + 1]], [pts[j], pts[j + 1]], aux[2 * k],
                                             aux[2 * k + 1], 0.5 * self_m, 0.5 * self_m)
            g.append(gk)
            init += [phi0, off0]
        f = ca.Function("waypoint", [q, aux, m], [ca.vertcat(*g) if g else ca.SX(0, 1)])
        fi = ca.Function("waypoint_init", [q], [ca.vertcat(*init) if init else ca.SX(0, 1)])
        return f, fi, 2 * len(pairs)

    def _keeper_block(self, q: ca.MX, point: int, range_limit: ca.MX, angle_limit: ca.MX,
                      margin: ca.MX) -> tuple[ca.MX, ca.MX, ca.MX]:
        """The point in range (``|ee - p| <= range_limit``, NLP units) and in view (bearing offset
        within ``+-angle_limit``, radians), the standoff, and the sight segment clear of the
        pieces near the point."""
        arm = self._arm_s
        target_w = self.problem.inspection.points[point]
        target = target_w / self.scale
        tp = (float(target[0]), float(target[1]))
        pts, heading = forward_kinematics(arm, q)
        ee = pts[-1]
        g = [1.0 - (bearing_offset(heading, ee, tp) / angle_limit) ** 2]
        if arm.range is not None:
            dx, dy = tp[0] - ee[0], tp[1] - ee[1]
            g.append(1.0 - (dx * dx + dy * dy) / (range_limit * range_limit))
        stand = self.options.standoff / self.scale
        if stand > 0.0:
            g.append(standoff(pts, tp, stand) / (stand * stand))
        reach = math.inf if arm.range is None else arm.range
        near = [pc for pc in self.pieces if float(pc.distance(target)) <= reach]
        aux = ca.MX.sym(f"sight_{point}", 2 * len(near))
        init = []
        for k, piece in enumerate(near):
            # the target is fixed: its margin is what its distance to the piece allows
            t_margin = min(float(piece.distance(target)) * TARGET_CLEARANCE_SHARE,
                           self.options.margin / self.scale)
            gk, phi0, off0 = separating_line([pts[-1], tp], piece.vertices, aux[2 * k], aux[2 * k + 1],
                                             [margin, t_margin], 0.0, b_axes=piece.outward_normals)
            g.append(gk)
            init += [phi0, off0]
        return ca.vertcat(*g), aux, ca.vertcat(*init) if init else ca.MX(0, 1)

    def _objective(self, Q: ca.MX) -> ca.MX:
        arm = self._arm_s
        n = arm.n_joints
        qa, qb = ca.SX.sym("qa", n), ca.SX.sym("qb", n)
        pa, _ = forward_kinematics(arm, qa)
        pb, _ = forward_kinematics(arm, qb)
        length = 0.0
        energy = 0.0
        for j in range(1, n + 1):
            dx, dy = pb[j][0] - pa[j][0], pb[j][1] - pa[j][1]
            d2 = dx * dx + dy * dy
            length = length + ca.sqrt(d2 + self.options.length_eps ** 2)
            energy = energy + d2
        f = ca.Function("step_cost", [qa, qb], [length, energy])
        N = self.n_waypoints
        L, E = f.map(N - 1)(Q[:, :-1], Q[:, 1:])
        return ca.sum2(L) + self.options.energy_weight * (N - 1) * ca.sum2(E)

    # ------------------------------------------------------------------ solving
    def solve(self, initial: np.ndarray, margin: float | None = None) -> NlpSolution:
        """Smooth the resampled path ``initial`` (``(N, n)``, radians; ``initial[0]`` the start).

        Parameters
        ----------
        initial
            The initial guess, which also fixes the start (its first waypoint) and, for keepers,
            is where they start from.
        margin
            Obstacle and border clearance (workspace units); default the options' margin.
        """
        arm = self.problem.arm
        q0 = unwrap(arm, normalise(arm, initial))   # relative joints in (-pi, pi), joint 0 continuous
        if q0.shape != (self.n_waypoints, self.n_joints):
            raise ValueError(f"expected an initial path of shape {(self.n_waypoints, self.n_joints)}, "
                             f"got {q0.shape}")
        m_s = (self.options.margin if margin is None else float(margin)) / self.scale
        x0 = self._initial_x(q0, m_s)
        lbx, ubx = self._variable_bounds(q0)
        # keep the initial guess inside the variable bounds
        x0[: self._n_q] = np.clip(x0[: self._n_q], lbx[: self._n_q], ubx[: self._n_q])
        lbg, ubg = self._constraint_bounds(q0)
        params = self._parameters(q0, m_s)
        t0 = time.perf_counter()
        sol = self._solver(x0=x0, p=params, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        return self._solution(np.asarray(sol["x"]).ravel(), initial, time.perf_counter() - t0)

    def _parameters(self, q0: np.ndarray, m_s: float) -> np.ndarray:
        """The parameter vector for the unwrapped initial guess ``q0`` (radians) and the obstacle
        margin ``m_s`` (NLP units)."""
        problem = self.problem
        # the first step starts at the fixed start: do not demand more clearance than it has
        _, start_clear = problem.validity.check(q0[:1])
        pair_margin = np.full(self.n_waypoints - 1, m_s)
        pair_margin[0] = min(m_s, START_CLEARANCE_SHARE * float(start_clear[0]) / self.scale)
        goal = (problem.goal.position / self.scale) if self.has_goal else np.zeros(2)
        return self._layout.pack(margin=m_s, pair_margin=pair_margin, goal=goal,
                                 view_limits=self._view_limits(q0))

    def _view_limits(self, q0: np.ndarray) -> np.ndarray:
        """Per keeper (columns): range limit (NLP units) and angle limit (radians) for this
        initial guess, ``(2, K)``."""
        arm = self.problem.arm
        keep = 1.0 - self.options.view_margin
        out = np.empty((2, len(self.keepers)))
        for k, (w, p) in enumerate(self.keepers):
            ee = arm.end_effector(q0[w])
            d = self.problem.inspection.points[p] - ee
            dist = float(np.hypot(d[0], d[1]))
            off = abs(float(wrap_angle(math.atan2(d[1], d[0]) - arm.heading(q0[w]))))
            r = arm.sensor_range
            out[0, k] = (min(max(keep * r, dist), r) if math.isfinite(r) else 1.0) / self.scale
            out[1, k] = min(max(keep * 0.5 * arm.fov, off), 0.5 * arm.fov)
        return out

    def _initial_x(self, q0: np.ndarray, m_s: float) -> np.ndarray:
        """The full initial guess: the waypoints ``q0`` (radians), then every auxiliary block
        initialised from them (margin ``m_s``, NLP units)."""
        N = self.n_waypoints
        QT = q0.T
        x0 = [QT.ravel(order="F")]
        if self._n_step_aux:
            x0.append(np.asarray(self._step_init.map(N - 1)(QT[:, :-1], QT[:, 1:], m_s)).ravel(order="F"))
        if self._n_way_aux:
            x0.append(np.asarray(self._way_init.map(N - 1)(QT[:, 1:])).ravel(order="F"))
        if self._sight_init is not None:
            x0.append(np.asarray(self._sight_init(QT, m_s)).ravel())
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

    def _constraint_bounds(self, q0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Constraint bounds for the initial guess ``q0``: the step bound at least its largest
        step (radians), the goal tolerance less the margin (never below a share of it)."""
        o, goal = self.options, self.problem.goal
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
        return NlpSolution(path=path, success=bool(stats.get("success", False)),
                           status=str(stats.get("return_status", "")),
                           iterations=int(stats.get("iter_count", 0)), solve_time_s=solve_time_s)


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
_CACHE: weakref.WeakKeyDictionary[Problem, dict[tuple, PathNlp]] = weakref.WeakKeyDictionary()


def path_nlp(problem: Problem, n_waypoints: int, keepers: tuple[tuple[int, int], ...],
             options: NlpOptions) -> tuple[PathNlp, bool]:
    """The :class:`PathNlp` for this structure, built once per problem and reused.

    Returns the NLP and whether it was built by this call.
    """
    per_problem = _CACHE.setdefault(problem, {})
    key = (n_waypoints, keepers, options)
    nlp = per_problem.get(key)
    if nlp is not None:
        return nlp, False
    nlp = PathNlp(problem, n_waypoints, keepers, options)
    per_problem[key] = nlp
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
