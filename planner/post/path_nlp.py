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
    bearing_offset,
    convex_pieces,
    forward_kinematics,
    link_pairs,
    scaled_geometry,
    separating_line,
    standoff,
)

log = logging.getLogger(__name__)

#: Keeps relative joints this far (radians) from +-pi, where two links fold onto each other.
FOLD_GUARD = 1e-3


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
        self.options = o = options if options is not None else NlpOptions()
        self.n_waypoints = N = n_waypoints
        self.keepers = keepers
        arm = problem.arm
        self.scale = arm.reach
        self._arm_s, self._world_s = scaled_geometry(arm, problem.world, self.scale)
        self.pieces = convex_pieces(self._world_s)
        n = arm.n_joints
        self.n_joints = n

        Q = ca.MX.sym("Q", n, N)
        margin = ca.MX.sym("margin")             # obstacle margin (NLP units)
        pair_margin = ca.MX.sym("pair_margin", 1, N - 1)
        goal = ca.MX.sym("goal", 2)
        step_f, self._step_init, n_step_aux = self._step_block()
        way_f, self._way_init, n_way_aux = self._waypoint_block()
        A_step = ca.MX.sym("A_step", n_step_aux, N - 1)
        A_way = ca.MX.sym("A_way", n_way_aux, N - 1)
        xs = [ca.vec(Q), ca.vec(A_step), ca.vec(A_way)]
        gs, lbg, ubg = [], [], []

        def add(expr: Any, lo: float | np.ndarray, hi: float | np.ndarray, label: str) -> None:
            rows = expr.numel()
            gs.append(ca.vec(expr))
            lbg.append(np.broadcast_to(np.asarray(lo, float), (rows,)))
            ubg.append(np.broadcast_to(np.asarray(hi, float), (rows,)))
            self._labels.append((label, rows))

        self._labels: list[tuple[str, int]] = []
        # steps: obstacle hulls (margins per step: the first may be tighter) and the step bound
        if n_step_aux:
            g_step = step_f.map(N - 1)(Q[:, :-1], Q[:, 1:], A_step, pair_margin)
            add(g_step, 0.0, math.inf, "step clearance")
        add(Q[:, 1:] - Q[:, :-1], -1.0, 1.0, "step bound")      # scaled per solve (lbg/ubg)
        self._step_rows = self._rows_of("step bound")
        # waypoints 1..N-1: bounds and self-collision
        g_way = way_f.map(N - 1)(Q[:, 1:], A_way, ca.repmat(margin, 1, N - 1))
        add(g_way, 0.0, math.inf, "waypoint clearance")
        # goal
        pts_last, _ = forward_kinematics(self._arm_s, Q[:, -1])
        self.has_goal = problem.goal is not None
        if self.has_goal:
            ex, ey = pts_last[-1]
            add(ca.vertcat((ex - goal[0]) ** 2 + (ey - goal[1]) ** 2), -math.inf, 0.0, "goal")
            self._goal_row = self._rows_of("goal")
        # keepers
        sight_aux, sight_init = [], []
        view_limits = ca.MX.sym("view_limits", 2 * len(keepers))
        for k, (w, p) in enumerate(keepers):
            g_k, aux_k, init_k = self._keeper_block(Q[:, w], p, view_limits[2 * k], view_limits[2 * k + 1],
                                                    margin)
            add(g_k, 0.0, math.inf, f"keeper {w} sees point {p}")
            sight_aux.append(aux_k)
            sight_init.append(init_k)
        if sight_aux:
            xs.append(ca.vertcat(*sight_aux))
        self._sight_init = ca.Function("sight_init", [Q, margin], [ca.vertcat(*sight_init)]) if sight_init else None

        objective = self._objective(Q)
        x = ca.vertcat(*xs)
        p = ca.vertcat(margin, ca.vec(pair_margin), goal, view_limits)
        self._nx = x.numel()
        self._n_q = n * N
        self._n_step_aux = n_step_aux * (N - 1)
        self._n_way_aux = n_way_aux * (N - 1)
        opts = {
            "print_time": False,
            "expand": True,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.max_iter": o.max_iter,
            "ipopt.max_wall_time": o.max_time_s,
            "ipopt.tol": o.tol,
            "ipopt.acceptable_tol": o.acceptable_tol,
            "ipopt.mu_init": o.mu_init,
        }
        for key, value in o.ipopt_options:
            opts[f"ipopt.{key}"] = value
        self._solver = ca.nlpsol("path_smoothing", "ipopt", {"x": x, "p": p, "f": objective,
                                                             "g": ca.vertcat(*gs)}, opts)
        self._lbg = np.concatenate(lbg)
        self._ubg = np.concatenate(ubg)
        # variable bounds: start fixed per solve; relative joints away from +-pi; limits
        lo, hi = arm.lower.copy(), arm.upper.copy()
        lo[1:] = np.maximum(lo[1:], -math.pi + FOLD_GUARD)
        hi[1:] = np.minimum(hi[1:], math.pi - FOLD_GUARD)
        self._q_lo, self._q_hi = lo, hi
        #: Time spent building (seconds).
        self.build_time_s = time.perf_counter() - t0
        log.debug("path NLP N=%d, %d keepers: %d variables, %d constraints, built in %.2f s", N,
                  len(keepers), self._nx, len(self._lbg), self.build_time_s)

    def _rows_of(self, label: str) -> slice:
        start = 0
        for name, rows in self._labels:
            if name == label:
                return slice(start, start + rows)
            start += rows
        raise KeyError(label)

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
            t_margin = min(float(piece.distance(target)) * 0.5, self.options.margin / self.scale)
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
    def _view_limits(self, q0: np.ndarray) -> np.ndarray:
        """Per keeper: range limit (NLP units) and angle limit (radians) for this initial guess."""
        arm = self.problem.arm
        keep = 1.0 - self.options.view_margin
        out = np.empty(2 * len(self.keepers))
        for k, (w, p) in enumerate(self.keepers):
            ee = arm.end_effector(q0[w])
            d = self.problem.inspection.points[p] - ee
            dist = float(np.hypot(d[0], d[1]))
            off = abs(float(wrap_angle(math.atan2(d[1], d[0]) - arm.heading(q0[w]))))
            r = arm.sensor_range
            out[2 * k] = (min(max(keep * r, dist), r) if math.isfinite(r) else 1.0) / self.scale
            out[2 * k + 1] = min(max(keep * 0.5 * arm.fov, off), 0.5 * arm.fov)
        return out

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
        o = self.options
        problem = self.problem
        arm = problem.arm
        N, n = self.n_waypoints, self.n_joints
        q0 = unwrap(arm, normalise(arm, initial))   # relative joints in (-pi, pi), joint 0 continuous
        if q0.shape != (N, n):
            raise ValueError(f"expected an initial path of shape {(N, n)}, got {q0.shape}")
        margin = o.margin if margin is None else float(margin)
        m_s = margin / self.scale
        # the first step starts at the fixed start: do not demand more clearance than it has
        _, start_clear = problem.validity.check(q0[:1])
        pair_margin = np.full(N - 1, m_s)
        pair_margin[0] = min(m_s, 0.5 * float(start_clear[0]) / self.scale)
        goal = (problem.goal.position / self.scale) if self.has_goal else np.zeros(2)
        params = np.concatenate(([m_s], pair_margin, goal, self._view_limits(q0)))

        QT = q0.T
        x0 = [QT.ravel(order="F")]
        if self._n_step_aux:
            x0.append(np.asarray(self._step_init.map(N - 1)(QT[:, :-1], QT[:, 1:], m_s)).ravel(order="F"))
        if self._n_way_aux:
            x0.append(np.asarray(self._way_init.map(N - 1)(QT[:, 1:])).ravel(order="F"))
        if self._sight_init is not None:
            x0.append(np.asarray(self._sight_init(QT, m_s)).ravel())
        x0 = np.concatenate(x0)

        lbx = np.full(self._nx, -math.inf)
        ubx = np.full(self._nx, math.inf)
        lo = np.tile(self._q_lo, N)
        hi = np.tile(self._q_hi, N)
        lo[:n] = hi[:n] = q0[0]
        # keep the initial guess inside the variable bounds
        lbx[: self._n_q], ubx[: self._n_q] = lo, hi
        x0[: self._n_q] = np.clip(x0[: self._n_q], lo, hi)

        lbg, ubg = self._lbg.copy(), self._ubg.copy()
        steps = np.abs(np.diff(q0, axis=0)).max()
        h = max(o.step, steps * (1.0 + 1e-6))
        lbg[self._step_rows] *= h
        ubg[self._step_rows] *= h
        if self.has_goal:
            tol = max(problem.goal.tolerance - o.goal_margin, 0.5 * problem.goal.tolerance)
            ubg[self._goal_row] = (tol / self.scale) ** 2

        t0 = time.perf_counter()
        sol = self._solver(x0=x0, p=params, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        dt = time.perf_counter() - t0
        stats = self._solver.stats()
        x = np.asarray(sol["x"]).ravel()
        path = normalise(arm, x[: self._n_q].reshape(N, n))
        path[0] = initial[0]
        return NlpSolution(path=path, success=bool(stats.get("success", False)),
                           status=str(stats.get("return_status", "")),
                           iterations=int(stats.get("iter_count", 0)), solve_time_s=dt)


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
